"""monitor: shows the node set in the Rerun viewer (views in :mod:`..views.monitor_views`).

Subscribes to every topic of the node set, converts the messages to plain
records and logs them on the ``sim_time`` timeline. It only depends on
topics, so running it beside ``replay`` reproduces the views of a bag.

Sinks (parameter ``sink``)::

    monitor --ros-args -p sink:=spawn                   # a native viewer on this machine
    monitor --ros-args -p sink:=connect -p url:=rerun+http://HOST:9876/proxy
    monitor --ros-args -p sink:=serve                   # headless: browse http://HOST:9090
    monitor --ros-args -p sink:=save -p path:=out/run.rrd   # then: rerun out/run.rrd

Give other processes that log to Rerun the same ``recording_id`` to merge
into one recording. The ``.rrd`` is finished (flushed, footer written) on
SIGINT and SIGTERM.

Replay a bag with the monitor running (``replay`` + ``monitor``) to get these
views again. A bag also opens directly in Rerun 0.41: ``rerun bag.mcap``, or
``rerun mcap convert bag.mcap -o bag.rrd``. Its MCAP reader decodes standard
ROS 2 types with the ``ros2msg`` decoder and ``bifmorph_msgs`` with
``ros2_reflection``, from the message definitions stored in the file (checked:
a SensorSample channel becomes one entity per topic with a
``bifmorph_msgs.msg.SensorSample:message`` struct column, one row per
message). That gives each topic's raw fields, not the views below.

Cost: the signals come from the plant's batched trace (``plant/trace``,
one ``SensorTrace`` per ``trace_batch`` samples, parameter ``signals:=trace``,
the default): DDS delivering every sample and command to a third process
cost the loop a quarter of its rate (issue 16), a message per 200 samples
costs it next to nothing. ``signals:=raw`` takes ``sensor/sample`` and
``actuator/command`` instead (a bag recorded without the trace, replayed):
they are not executor callbacks then, a second node, which no executor
spins, holds their best-effort subscriptions, and a wall-clock timer drains
them every ``flush_period`` as bytes unpacked by :mod:`.wire`. Either way the
time series keep every ``decimation``-th sample and go to the recording as
columns every ``send_period`` wall seconds. On shutdown the node logs its
own cost per high-rate sample.
"""
from __future__ import annotations

import math
import os
import signal
import time
from dataclasses import dataclass, replace

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from bifmorph_msgs.msg import (
    ActuatorCommand,
    BoundaryPoint,
    DamageEstimate,
    DamageMap,
    DeflectionShape,
    FeedbackGains,
    PlantStatus,
    SchedulerStatus,
    SensorSample,
    SensorTrace,
)

from ..core.validation import (
    ParameterError,
    require_choice,
    require_int,
    require_positive,
    require_sorted_finite,
)
from ..ros import topics
from ..ros.conversions import found_damage_from_msg
from ..ros.node_main import exit_after
from ..ros.panel_parameters import PANEL_ROWS, panel_parameter_specs, panel_parameters
from ..ros.parameters import ParameterSpec, ParameterTable
from ..ros.wire import COMMAND, SAMPLE
from ..views.boundary_jobs import BoundaryJobs, BoundaryRequest
from ..views.buffers import ProblemLog
from ..views.damage_map import DamageMapSnapshot
from ..views.entities import MONITOR_EVENTS, DisplayScales
from ..views.monitor_views import (
    DamageSnapshot,
    MeasuredPoint,
    MonitorViews,
    PlantSnapshot,
    SchedulerSnapshot,
)
from ..views.recording import SinkConfig, close_recording, open_recording

#: Subscriptions of the high-rate taps: best effort (the monitor never makes
#: the plant or controller resend) and deep enough for 0.3 s at 3000 Hz.
TAP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                     reliability=ReliabilityPolicy.BEST_EFFORT)
#: Wall seconds between looks at the background boundary computation.
JOB_POLL_PERIOD = 0.5
#: Where the signals come from: the plant's batched trace, or every sample and command.
SIGNAL_SOURCES = ("trace", "raw")


#: The display-scale parameters: the :class:`DisplayScales` field each sets, what it stretches.
DISPLAY_SCALE_PARAMETERS = {
    "b_display_scale": ("b", "(a, b) plane: b drawn this many times taller than a"),
    "velocity_display_scale": ("velocity", "limit cycle: dw/dtau drawn times this"),
    "deflection_display_scale": ("deflection", "panel view: w drawn times this"),
    "amplitude_display_scale": ("amplitude", "amplitude vs b: amplitude drawn times this"),
    "damage_map_display_scale": ("damage_map", "damage map: the level drawn times this"),
}

PARAMETERS = (
    ParameterSpec("sink", "save", "where the recording goes: spawn, connect, serve or save",
                  constraints="one of spawn, connect, serve, save", read_only=True),
    ParameterSpec("path", "out/bifmorph.rrd", ".rrd file written by sink 'save'",
                  read_only=True),
    ParameterSpec("url", "", "viewer URL for sink 'connect' (empty: the local default)",
                  read_only=True),
    ParameterSpec("grpc_port", 9876, "gRPC port for 'serve' and 'spawn'", low=1, high=65535,
                  read_only=True),
    ParameterSpec("web_port", 9090, "web viewer HTTP port for 'serve'", low=1, high=65535,
                  read_only=True),
    ParameterSpec("recording_id", "", "Rerun recording id; processes sharing it merge "
                  "(empty: random)", read_only=True),
    ParameterSpec("niceness", 19, "nice value of every monitor thread (0: normal priority; "
                  "19: the closed loop always runs first)", low=0, high=19, read_only=True),
    ParameterSpec("signals", "trace", "signal source: trace (plant/trace batches) or raw "
                  "(every sensor/sample and actuator/command, e.g. an old bag replayed)",
                  constraints="one of trace, raw", read_only=True),
    ParameterSpec("flush_period", 0.1, "signals raw: wall s between drains of the samples/"
                  "commands", low=0.01, high=2.0, read_only=True),
    ParameterSpec("send_period", 2.0, "wall s between sends of the buffered time series "
                  "(one chunk per series each: fewer chunks, a faster-loading recording)",
                  low=0.05, high=60.0, read_only=True),
    ParameterSpec("portrait_period", 0.5, "wall s between redraws of the limit cycle",
                  low=0.05, high=10.0, read_only=True),
    ParameterSpec("portrait_samples", 800, "samples in the limit cycle (800: two flutter "
                  "periods at h = 0.0005)", low=10, high=100000, read_only=True),
    ParameterSpec("decimation", 10, "keep every n-th sample/command in the time series "
                  "(10: 200 points per tau, 40 per flutter period, at h = 0.0005)",
                  low=1, high=1000, read_only=True),
    ParameterSpec("silence_report", 10.0, "wall s after start at which topics that never "
                  "published are reported", low=0.1, read_only=True),
    ParameterSpec("predict_boundary", True, "compute the healthy Hopf boundary at start "
                  "(background process, tens of CPU s at nice 19)", read_only=True),
    ParameterSpec("boundary_b_range", [-10.0, 10.0], "[b_min, b_max] of the predicted "
                  "boundary (force per unit w')", constraints="two increasing finite values",
                  read_only=True),
    ParameterSpec("control_period", 0.0005, "h of the plant's sampled loop (tau); 0: the "
                  "continuous loop", low=0.0, read_only=True),
    *panel_parameter_specs(read_only=PANEL_ROWS),
    *(ParameterSpec(name, 0.0, f"{what}; 0: as much as keeps the plot's frame the shape of "
                    "its view, however small the data", low=0.0, read_only=True)
      for name, (_, what) in DISPLAY_SCALE_PARAMETERS.items()),
    ParameterSpec("truth_locations", [0.0], "true damage locations, when known (a simulated "
                  "scenario), drawn on the damage map (X/l)", read_only=True,
                  constraints="one per truth_levels entry"),
    ParameterSpec("truth_levels", [0.0], "their stiffness losses in [0, 1); a level-0 entry "
                  "is no damage", read_only=True),
)


@dataclass(frozen=True)
class MonitorConfig:
    """The monitor's validated parameters (see :data:`PARAMETERS`)."""

    sink: SinkConfig
    recording_id: str
    niceness: int
    signals: str
    flush_period: float
    send_period: float
    portrait_period: float
    portrait_samples: int
    decimation: int
    silence_report: float
    predict_boundary: bool
    boundary: BoundaryRequest
    scales: DisplayScales
    #: The true damages drawn on the damage map, (location, level) each.
    truth: tuple[tuple[float, float], ...] = ()


def build_config(values: dict) -> MonitorConfig:
    """Build the configuration from parameter values; raises ParameterError."""
    panel = {name: values[name] for name in PANEL_ROWS}
    panel_parameters(values)  # validates, naming the parameter
    b_range = require_sorted_finite("boundary_b_range", values["boundary_b_range"])
    if len(b_range) != 2 or not b_range[0] < b_range[1]:
        raise ParameterError(f"boundary_b_range must be [b_min, b_max] with b_min < b_max, "
                             f"got {list(values['boundary_b_range'])}")
    control_period = require_positive("control_period", values["control_period"],
                                      allow_zero=True)
    return MonitorConfig(
        truth=truth_from_lists(values["truth_locations"], values["truth_levels"]),
        sink=SinkConfig(kind=values["sink"], path=values["path"], url=values["url"],
                        grpc_port=values["grpc_port"], web_port=values["web_port"]),
        recording_id=values["recording_id"],
        niceness=require_int("niceness", values["niceness"], minimum=0, maximum=19),
        signals=require_choice("signals", values["signals"], SIGNAL_SOURCES),
        flush_period=require_positive("flush_period", values["flush_period"]),
        send_period=require_positive("send_period", values["send_period"]),
        portrait_period=require_positive("portrait_period", values["portrait_period"]),
        portrait_samples=require_int("portrait_samples", values["portrait_samples"],
                                     minimum=10),
        decimation=require_int("decimation", values["decimation"], minimum=1),
        silence_report=require_positive("silence_report", values["silence_report"]),
        predict_boundary=values["predict_boundary"],
        boundary=BoundaryRequest(panel=panel, control_period=control_period,
                                 b_range=b_range,
                                 label=f"healthy (predicted, h={control_period:g})"),
        scales=DisplayScales(**{
            field: require_positive(name, values[name], allow_zero=True) or None
            for name, (field, _) in DISPLAY_SCALE_PARAMETERS.items()}))


def truth_from_lists(locations, levels) -> tuple[tuple[float, float], ...]:
    """``truth_locations``/``truth_levels`` as (location, level) pairs, level-0 entries dropped.

    Raises
    ------
    ParameterError
        For lists of different lengths, a location outside [0, 1] or a level outside [0, 1).
    """
    if len(locations) != len(levels):
        raise ParameterError(f"truth_locations and truth_levels must have the same length, "
                             f"got {len(locations)} and {len(levels)}")
    for x, level in zip(locations, levels, strict=True):
        if not (0.0 <= x <= 1.0 and 0.0 <= level < 1.0):
            raise ParameterError(f"truth: location {x!r} must lie in [0, 1] and level "
                                 f"{level!r} in [0, 1)")
    return tuple((float(x), float(level)) for x, level in zip(locations, levels, strict=True)
                 if level != 0.0)


# -- messages -> records (pure) -------------------------------------------------------------

def enum_names(msg_class, prefix: str) -> dict[int, str]:
    """``{value: name}`` of a message's constants, e.g. ``PHASE_DONE`` -> ``'done'``."""
    return {getattr(msg_class, name): name[len(prefix):].lower()
            for name in dir(msg_class) if name.startswith(prefix)}


PHASES = enum_names(SchedulerStatus, "PHASE_")
PLANT_STATES = enum_names(PlantStatus, "STATE_")
PLANT_MODES = enum_names(PlantStatus, "MODE_")
POINT_KINDS = enum_names(BoundaryPoint, "KIND_")
METHODS = enum_names(DamageEstimate, "METHOD_")


def _name(names: dict[int, str], value: int) -> str:
    return names.get(value, f"unknown({value})")


def stamp_seconds(header) -> float:
    """A header stamp in seconds."""
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def scheduler_from_msg(msg: SchedulerStatus) -> SchedulerSnapshot:
    return SchedulerSnapshot(
        phase=_name(PHASES, msg.phase), strategy=msg.strategy, a=msg.a, b=msg.b,
        b_index=msg.b_index, b_count=msg.b_count, points_found=msg.points_found,
        growth_rate=msg.growth_rate, frequencies=tuple(msg.frequencies),
        predicted_a=msg.predicted_a, a_lower=msg.a_lower, a_upper=msg.a_upper,
        message=msg.message)


def plant_from_msg(msg: PlantStatus) -> PlantSnapshot:
    return PlantSnapshot(
        state=_name(PLANT_STATES, msg.state), mode=_name(PLANT_MODES, msg.mode),
        scenario=msg.scenario, fault=msg.fault, late_commands=msg.late_commands,
        stale_commands=msg.stale_commands, rejected_commands=msg.rejected_commands,
        max_abs_displacement=msg.max_abs_displacement)


def point_from_msg(msg: BoundaryPoint) -> MeasuredPoint:
    return MeasuredPoint(
        kind=_name(POINT_KINDS, msg.kind), a=msg.a, b=msg.b, a_lower=msg.a_lower,
        a_upper=msg.a_upper, frequency=msg.frequency, amplitude=msg.amplitude,
        subcritical=msg.subcritical, scenario=msg.scenario, index=msg.index)


def estimate_from_msg(msg: DamageEstimate) -> DamageSnapshot:
    return DamageSnapshot(
        method=_name(METHODS, msg.method).replace("_", "-"), scenario=msg.scenario,
        locations=tuple(msg.locations), levels=tuple(msg.levels),
        level_std=tuple(msg.level_std), identifiable=tuple(msg.identifiable),
        best_location=msg.best_location, best_location_std=msg.best_location_std,
        best_level=msg.best_level, best_level_std=msg.best_level_std,
        damage_detected=msg.damage_detected, low_confidence=msg.low_confidence,
        points_used=msg.points_used, summary=msg.summary)


def damage_map_from_msg(msg: DamageMap) -> DamageMapSnapshot:
    """What the damage-map view shows of a ``DamageMap`` (a failed one: no map, its name)."""
    return DamageMapSnapshot(
        locations=tuple(msg.locations), levels=tuple(msg.levels),
        level_std=tuple(msg.level_std), identifiable=tuple(msg.identifiable),
        stations=tuple(msg.stations),
        damages=tuple(found_damage_from_msg(d) for d in msg.damages),
        scenario=msg.scenario)


def lower_priority(niceness: int) -> str:
    """Set the nice value of every thread of this process; returns an error or ''.

    On Linux niceness is per thread, and the DDS threads exist before the
    node does, so each task in ``/proc/self/task`` is reniced; threads started
    later (Rerun's, the boundary process) inherit it from the main thread.
    Without it, the monitor's threads waking on every sample compete with the
    plant and controller for the two cores at exactly the loop's critical moments.
    """
    try:
        for task in os.listdir("/proc/self/task"):
            if os.getpriority(os.PRIO_PROCESS, int(task)) < niceness:
                os.setpriority(os.PRIO_PROCESS, int(task), niceness)
    except OSError as error:
        return f"could not renice the monitor to {niceness}: {error}"
    return ""


# -- the node ---------------------------------------------------------------------------------

class MonitorNode(Node):
    """Logs the node set to Rerun; see the module docstring."""

    #: it takes messages from its subscriptions itself: see node_main.EXECUTOR_ENV
    events_executor = False

    def __init__(self):
        super().__init__("monitor")
        self._parameter_table = ParameterTable(self, PARAMETERS, build_config)
        cfg = self._parameter_table.config
        self._config = cfg
        failure = lower_priority(cfg.niceness)
        if failure:
            self.get_logger().warning(failure)
        self._received: dict[str, int] = {}
        self._drain_seconds = 0.0
        self._drained = 0
        self._cpu_start: float | None = None  # process CPU when the first sample arrived
        self._last_fit: tuple | None = None
        self._interrupted = False
        for signum in (signal.SIGINT, signal.SIGTERM):
            self._chain_interrupt(signum)
        self.recording, where = open_recording(cfg.sink, recording_id=cfg.recording_id)
        self.problems = ProblemLog(self._report_problem)
        self.views = MonitorViews(self.recording, scales=cfg.scales, problems=self.problems,
                                  portrait_samples=cfg.portrait_samples,
                                  decimation=cfg.decimation)
        self.get_logger().info(f"Rerun: {where} (recording {self.recording.get_recording_id()})")

        for msg_class, topic, handler, qos in (
                (FeedbackGains, topics.GAINS, self._on_gains, topics.LATCHED_QOS),
                (SchedulerStatus, topics.SCHEDULER_STATUS, self._on_scheduler,
                 topics.MONITOR_QOS),
                (PlantStatus, topics.PLANT_STATUS, self._on_plant, topics.MONITOR_QOS),
                (DeflectionShape, topics.SHAPE, self._on_shape, topics.MONITOR_QOS),
                (BoundaryPoint, topics.BOUNDARY, self._on_point, topics.BOUNDARY_QOS),
                (DamageEstimate, topics.ESTIMATE, self._on_estimate, topics.MONITOR_QOS),
                (DamageMap, topics.DAMAGE_MAP, self._on_damage_map, topics.MONITOR_QOS)):
            self.create_subscription(msg_class, topic, self._guarded(topic, handler), qos)

        self._taps = None
        self._tap_handlers = []
        # on the system clock: with use_sim_time, ROS time stands still before the
        # first /clock and after the plant stops, when the silence report matters
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        if cfg.signals == "trace":
            self.create_subscription(SensorTrace, topics.TRACE,
                                     self._guarded(topics.TRACE, self._on_trace),
                                     topics.MONITOR_QOS)
        else:  # the high-rate topics on a node no executor spins: drained by a timer
            self._taps = rclpy.create_node(f"{self.get_name()}_taps", context=self.context,
                                           use_global_arguments=False,
                                           start_parameter_services=False,
                                           enable_rosout=False)
            for msg_class, topic, handler in (
                    (SensorSample, topics.SENSOR, self._on_sample),
                    (ActuatorCommand, topics.COMMAND, self._on_command)):
                subscription = self._taps.create_subscription(  # taken as bytes: wire.py
                    msg_class, self.resolve_topic_name(topic), lambda msg: None, TAP_QOS,
                    raw=True)
                self._tap_handlers.append((subscription, topic, handler))
            self.create_timer(cfg.flush_period,
                              self._guarded("monitor", self._drain, count=False), clock=wall)
        self.create_timer(cfg.send_period,
                          self._guarded("monitor", self.views.flush_signals, count=False),
                          clock=wall)
        self.create_timer(cfg.portrait_period,
                          self._guarded("monitor", self.views.log_portrait, count=False),
                          clock=wall)

        self._jobs = BoundaryJobs()
        if cfg.predict_boundary:
            self._jobs.submit(cfg.boundary)
        self.create_timer(JOB_POLL_PERIOD,
                          self._guarded("monitor", self._poll_jobs, count=False), clock=wall)
        self._silence_timer = self.create_timer(cfg.silence_report, self._report_silence,
                                                clock=wall)

    # - plumbing -
    def _chain_interrupt(self, signum: int) -> None:
        """Note Ctrl-C/SIGTERM before the previous handler raises KeyboardInterrupt.

        A KeyboardInterrupt raised while rclpy converts a taken message comes
        back as pybind11's RuntimeError ("Unable to convert call argument"),
        which the guards below would swallow, leaving the node spinning
        forever; with the flag they re-raise the interrupt instead.
        """
        previous = signal.getsignal(signum)

        def handler(number, frame):
            self._interrupted = True
            if callable(previous):
                previous(number, frame)
            else:
                raise KeyboardInterrupt

        signal.signal(signum, handler)

    def _problem_or_interrupt(self, source: str, error: Exception) -> None:
        if self._interrupted:
            raise KeyboardInterrupt from error
        self.problems.note(source, "error handling a message", f"{type(error).__name__}: {error}")

    def _report_problem(self, text: str) -> None:
        self.get_logger().warning(text)
        self.views.event(MONITOR_EVENTS, text, "WARN")

    def _guarded(self, topic: str, handler, *, count: bool = True):
        """The callback, counting messages and turning any error into a counted problem."""
        def callback(*args):
            if count:
                self._received[topic] = self._received.get(topic, 0) + 1
            try:
                handler(*args)
            except Exception as error:  # noqa: BLE001 - one bad message never kills the monitor
                self._problem_or_interrupt(topic, error)
        return callback

    def _drain(self) -> None:
        started = time.perf_counter()
        count = 0
        for subscription, topic, handler in self._tap_handlers:
            with subscription.handle:
                for _ in range(TAP_QOS.depth):
                    try:
                        taken = subscription.handle.take_message(subscription.msg_type, True)
                    except Exception as error:  # noqa: BLE001 - see _chain_interrupt
                        self._problem_or_interrupt(topic, error)
                        break
                    if taken is None:
                        break
                    count += 1
                    self._received[topic] = self._received.get(topic, 0) + 1
                    try:
                        handler(taken[0])
                    except Exception as error:  # noqa: BLE001 - as in _guarded
                        self._problem_or_interrupt(topic, error)
        self._drain_seconds += time.perf_counter() - started
        self._drained += count
        if count and self._cpu_start is None:
            self._cpu_start = time.process_time()

    def _report_silence(self) -> None:
        self._silence_timer.cancel()
        signals = ((topics.TRACE,) if self._config.signals == "trace"
                   else (topics.SENSOR, topics.COMMAND))
        for topic in (*signals, topics.GAINS, topics.SCHEDULER_STATUS,
                      topics.PLANT_STATUS, topics.SHAPE, topics.BOUNDARY, topics.ESTIMATE):
            if not self._received.get(topic):
                # said of the start: the shutdown summary lists it after later messages too
                self.problems.note(topic, f"no message in the first "
                                   f"{self._config.silence_report:g} s", "")

    def _poll_jobs(self) -> None:
        for request, status, result in self._jobs.poll():
            if status != "ok":
                self.problems.note("monitor", "boundary computation failed",
                                   f"{request.label}: {result}")
            elif request is self._config.boundary:
                self.views.predicted_boundary(result, f"{request.label}, "
                                              f"b in {list(request.b_range)}")
                self.get_logger().info(f"predicted boundary: {len(result)} points")
            else:
                self.views.damaged_fit(request.sim_time, result, request.label)

    # - messages -
    def _on_trace(self, msg: SensorTrace) -> None:
        started = time.perf_counter()
        self.views.trace(msg.first_step, msg.first_time, msg.control_period, msg.displacement,
                         msg.slope, msg.force)
        self._drain_seconds += time.perf_counter() - started
        self._drained += len(msg.displacement)
        if self._cpu_start is None:
            self._cpu_start = time.process_time()

    def _on_sample(self, data: bytes) -> None:
        _, sample = SAMPLE.decode(data)
        self.views.sensor_sample(sample.step, sample.sim_time, sample.displacement, sample.slope,
                                 sample.control_period)

    def _on_command(self, data: bytes) -> None:
        header, command = COMMAND.decode(data)
        self.views.actuator_command(command.step, command.force, COMMAND.stamp_seconds(header))

    def _on_gains(self, msg: FeedbackGains) -> None:
        self.views.gains(self.views.clock.from_stamp(stamp_seconds(msg.header)), a=msg.a,
                         b=msg.b, enabled=msg.enabled, kick_force=msg.kick_force,
                         kick_samples=msg.kick_samples, sequence=msg.sequence)

    def _on_scheduler(self, msg: SchedulerStatus) -> None:
        self.views.scheduler_status(self.views.clock.from_stamp(stamp_seconds(msg.header)),
                                    scheduler_from_msg(msg))

    def _on_plant(self, msg: PlantStatus) -> None:
        self.views.plant_status(self.views.clock.observe(msg.sim_time), plant_from_msg(msg))

    def _on_shape(self, msg: DeflectionShape) -> None:
        self.views.deflection(self.views.clock.observe(msg.sim_time), msg.x, msg.w)

    def _on_point(self, msg: BoundaryPoint) -> None:
        self.views.boundary_point(self.views.clock.from_stamp(stamp_seconds(msg.header)),
                                  point_from_msg(msg))

    def _on_damage_map(self, msg: DamageMap) -> None:
        if msg.status != DamageMap.STATUS_OK:
            self.problems.note(topics.DAMAGE_MAP, "failed map", msg.reason)
            return
        t = self.views.clock.from_stamp(stamp_seconds(msg.header))
        self.views.damage_map(t, replace(damage_map_from_msg(msg), truth=self._config.truth))

    def _on_estimate(self, msg: DamageEstimate) -> None:
        t = self.views.clock.from_stamp(stamp_seconds(msg.header))
        estimate = estimate_from_msg(msg)
        self.views.damage_estimate(t, estimate)
        fit = (round(estimate.best_location, 3), round(estimate.best_level, 3))
        if self._config.predict_boundary and estimate.allows_fit and fit != self._last_fit:
            self._last_fit = fit
            base = self._config.boundary
            self._jobs.submit(BoundaryRequest(
                panel=base.panel, control_period=base.control_period, b_range=base.b_range,
                damage_location=estimate.best_location, damage_level=estimate.best_level,
                label=f"fit: {estimate.best_level:.3g} loss at x={estimate.best_location:.3g}",
                sim_time=t))

    def destroy_node(self):
        """Log what is buffered, report the counts, finish the recording."""
        try:
            try:
                self._drain()
            except (Exception, KeyboardInterrupt) as error:  # noqa: BLE001 - stopping anyway
                print(f"[monitor] final drain skipped: {type(error).__name__}: {error}",
                      flush=True)
            if self._jobs.busy:
                self.problems.note("monitor", "boundary computation unfinished at shutdown")
            self.views.flush_signals()
            drain = self._drain_seconds / self._drained * 1e6 if self._drained else math.nan
            cpu = ((time.process_time() - self._cpu_start) / self._drained * 1e6
                   if self._drained and self._cpu_start is not None else math.nan)
            summary = (f"monitor: {self.views.sensor.sent} samples and "
                       f"{self.views.command.sent} commands logged (signals "
                       f"{self._config.signals}, decimation {self._config.decimation}); per "
                       f"high-rate sample {drain:.1f} us handling, {cpu:.1f} us of process "
                       f"CPU (all threads); {self.problems.summary()}")
            if self.context.ok():
                self.get_logger().info(summary)
            else:  # after Ctrl-C rclpy's context is gone, and with it the rosout publisher
                print(f"[monitor] {summary}", flush=True)
            self.views.event(MONITOR_EVENTS, summary)
            failure = close_recording(self.recording)
            if failure:
                print(f"[monitor] Rerun sink: {failure}", flush=True)
        finally:
            self._jobs.close()
            if self._taps is not None:
                self._taps.destroy_node()
            super().destroy_node()


def main(args=None):
    """Console script ``monitor``."""
    exit_after(MonitorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
