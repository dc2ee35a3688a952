"""plant: the simulated panel, sampled like a rig.

Publishes ``sensor/sample`` (w and w' at x_s) every control period h and
applies the latest ``actuator/command`` with a zero-order hold; publishes
``/clock`` (1 s of ROS time = 1 nondimensional time unit tau), the full
deflection ``plant/shape`` at a low rate, ``plant/status`` and, for the
monitor, ``plant/trace``: the answered samples with their forces, one
message per ``trace_batch`` (:mod:`.trace`).

Modes:

* ``lockstep`` (default): sample k+1 is computed only after the command
  answering sample k arrived, so a run is deterministic whatever the load.
  No command for ``command_timeout`` wall seconds puts the plant in the
  SAFE state: zero force, a published fault, and the structure rings down
  at ``safe_rate`` samples per wall second; a command answering the current
  sample resumes lockstep.
* ``real_time``: samples at ``real_time_factor / h`` per wall second; the
  newest command is held, and a sample whose command had not arrived by the
  next tick counts as late.

Stations (issue 15): ``stations`` lists the positions of the panel's
collocated sensor/actuator pairs (default ``[0.5]``, the paper's single
pair). One is active at a time: the plant starts at the one at
``actuator_location`` and moves to the station an ``actuator/command`` names
(``station_position``) before applying its force, so the switch lands on the
step the controller answered, as deterministic as a gains change; the
sensor and the actuator are then both at that station. Every sample (and
trace) says its station. A command naming no station of the list is
rejected: counted, zero force, no move.

Any ``|w|`` on the panel above ``hard_displacement_limit`` trips the plant:
force cut for good (until ``reset`` via the damage-scenario service), fault
published. A rig driver replaces this node by publishing and subscribing the
same topics. ``sensor/sample`` goes out and ``actuator/command`` comes in as
serialized bytes (:mod:`.wire`): the same bytes on the wire as typed
messages, without rclpy's per-message conversion, which cost more than the
step. A command whose bytes are not an ``ActuatorCommand`` is counted as
rejected and left unanswered (the watchdog says the sample again).
"""
from __future__ import annotations

import math
import struct
import time

from builtin_interfaces.msg import Time
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSCompatibility, qos_check_compatible
from rosgraph_msgs.msg import Clock

from bifmorph_msgs.msg import (
    ActuatorCommand,
    DeflectionShape,
    PlantStatus,
    SensorSample,
    SensorTrace,
)
from bifmorph_msgs.srv import SetDamageScenario

from ..core.loop.controller import PAPER_STATION, same_station
from ..core.loop.sampled_plant import SampledPlant
from ..core.models.panel import DamageRegion, PanelModel, PanelParameters
from ..core.validation import (
    ParameterError,
    require_choice,
    require_range,
    require_sorted_finite,
)
from ..ros import topics
from ..ros.conversions import damage_regions_from_msgs
from ..ros.node_main import exit_after
from ..ros.panel_parameters import panel_parameter_specs, panel_parameters
from ..ros.parameters import ParameterSpec, ParameterTable
from ..ros.trace import TraceBuffer
from ..ros.wire import COMMAND, SAMPLE

#: Default control period h: the sampled boundary lies 0.37 % from the
#: continuous one (h = 0.001: 1.33 %, twice as fast; h = 0.002: 8.7 %).
DEFAULT_CONTROL_PERIOD = 0.0005
#: |w| anywhere on the panel that trips the plant (W/h): well above the
#: designed limit cycle (~0.1) and the controller's cut (0.5).
DEFAULT_HARD_LIMIT = 1.0
MODES = ("lockstep", "real_time")
#: Wall seconds without an answer after which lockstep says the current
#: sample again (each watchdog tick, until the answer or the command timeout).
#: Reliable DDS repairs a lost message only at the writer's next heartbeat
#: (1-3 s), which would trip the timeout; the controller answers a repeated
#: step with the same command. 500 round trips of the loop here.
SAMPLE_REPEAT = 0.2
#: Wall seconds between looks of the lockstep watchdog.
WATCHDOG_PERIOD = 0.05

PARAMETERS = (
    ParameterSpec("model", "panel", "plant model: panel", constraints="one of: panel",
                  read_only=True),
    *panel_parameter_specs(read_only=("sections",)),
    ParameterSpec("stations", [PAPER_STATION], "positions x in (0, 1) of the collocated "
                  "sensor/actuator stations, strictly increasing; the one at "
                  "actuator_location is active at start", constraints="strictly increasing, "
                  "each in (0, 1), one of them at actuator_location", read_only=True),
    ParameterSpec("scenario", "healthy", "name of the damage scenario (for records)"),
    ParameterSpec("damage_locations", [0.0], "centres of damaged regions, x in (0, 1); "
                  "[0.0] with level 0 = healthy"),
    ParameterSpec("damage_widths", [0.0125], "widths of damaged regions (x); one section "
                  "at m = 80 is 0.0125"),
    ParameterSpec("damage_levels", [0.0], "stiffness losses 1 - S_r in [0, 1)"),
    ParameterSpec("control_period", DEFAULT_CONTROL_PERIOD, "sample period h (tau)",
                  low=0.0, read_only=True),
    ParameterSpec("substeps", 1, "integrator steps per sample", low=1, high=1000,
                  read_only=True),
    ParameterSpec("mode", "lockstep", "lockstep or real_time",
                  constraints="one of: lockstep, real_time", read_only=True),
    ParameterSpec("real_time_factor", 0.05, "real_time mode: simulated tau per wall second",
                  low=0.0),
    ParameterSpec("command_timeout", 1.0, "lockstep: wall seconds without a command before "
                  "the SAFE state", low=0.0),
    ParameterSpec("safe_rate", 500.0, "SAFE state: samples per wall second while ringing "
                  "down with zero force", low=0.0),
    ParameterSpec("sensor_noise", 0.0, "std of white noise on w and w' (W/h)", low=0.0),
    ParameterSpec("noise_seed", 0, "seed of the sensor noise", low=0, high=2 ** 31),
    ParameterSpec("hard_displacement_limit", DEFAULT_HARD_LIMIT,
                  "trip when |w| anywhere exceeds it (W/h)", low=0.0),
    ParameterSpec("shape_period", 0.04, "tau between deflection-shape messages (0.04: five "
                  "per flutter period; each costs a subscriber such as the monitor ~2 ms)",
                  low=0.0),
    ParameterSpec("status_period", 0.05, "tau between status messages", low=0.0),
    ParameterSpec("clock_decimation", 10, "publish /clock every N samples", low=1, high=10000),
    ParameterSpec("wait_for_recorders", [""], "names of recorder nodes that must subscribe "
                  "to every topic of the loop before sample 0 ([\"\"]: none)",
                  read_only=True),
    ParameterSpec("trace_batch", 200, "answered samples per plant/trace message for the "
                  "monitor (200: 0.1 tau at h = 0.0005); 0: no trace", low=0, high=100000,
                  read_only=True),
)


def damage_from_lists(locations, widths, levels) -> tuple[DamageRegion, ...]:
    """Damage regions from three parallel parameter lists; level-0 entries are dropped."""
    if not len(locations) == len(widths) == len(levels):
        raise ParameterError(
            f"damage_locations, damage_widths and damage_levels must have the same length, "
            f"got {len(locations)}, {len(widths)}, {len(levels)}")
    regions = []
    for i, (x, w, lv) in enumerate(zip(locations, widths, levels, strict=True)):
        if lv == 0.0:
            continue
        try:
            regions.append(DamageRegion(location=x, width=w, level=lv))
        except ParameterError as error:  # say which entries of which lists
            raise ParameterError(
                f"damage region {i} (damage_locations[{i}] = {x:g}, damage_widths[{i}] = "
                f"{w:g}, damage_levels[{i}] = {lv:g}): {error}") from None
    return tuple(regions)


def validated_stations(positions) -> tuple[float, ...]:
    """The ``stations`` parameter as a tuple: strictly increasing positions in (0, 1).

    Raises
    ------
    ParameterError
        Naming the parameter, the value and what is allowed.
    """
    stations = require_sorted_finite("stations", positions)
    for i, x in enumerate(stations):
        require_range(f"stations[{i}]", x, 0.0, 1.0, low_open=True, high_open=True)
    return stations


def station_index(stations, position: float) -> int | None:
    """Index of the station at ``position`` in ``stations``; None if there is none."""
    return next((i for i, x in enumerate(stations) if same_station(x, position)), None)


def require_station(name: str, position: float, stations) -> float:
    """``position`` if a station lies there, else a ParameterError naming ``name``."""
    if station_index(stations, position) is None:
        raise ParameterError(
            f"{name} must be one of the stations {list(stations)} (a collocated "
            f"sensor/actuator pair), got {position:g}")
    return position


def _config(values: dict) -> dict:
    require_choice("model", values["model"], ("panel",))
    require_choice("mode", values["mode"], MODES)
    params = panel_parameters(values, damage_from_lists(
        values["damage_locations"], values["damage_widths"], values["damage_levels"]))
    stations = validated_stations(values["stations"])
    require_station("actuator_location", params.actuator_location, stations)
    for name in ("control_period", "real_time_factor", "command_timeout", "safe_rate",
                 "hard_displacement_limit", "shape_period", "status_period"):
        require_range(name, values[name], 0.0, math.inf, low_open=True)
    require_range("sensor_noise", values["sensor_noise"], 0.0, math.inf)
    recorders = tuple(name for name in values["wait_for_recorders"] if name)
    return {**values, "panel": params, "stations": stations, "wait_for_recorders": recorders}


def sim_time_parts(tau: float) -> tuple[int, int]:
    """``(sec, nanosec)`` of the ROS time of nondimensional time ``tau`` (1 s per unit)."""
    sec = math.floor(tau)
    return int(sec), min(int(round((tau - sec) * 1e9)), 999_999_999)


def set_sim_time(stamp: Time, tau: float) -> None:
    """Set ``stamp`` to the ROS time of nondimensional time ``tau``."""
    stamp.sec, stamp.nanosec = sim_time_parts(tau)


class PlantNode(Node):
    """Thin adapter over :class:`core.sampled_plant.SampledPlant`."""

    def __init__(self):
        super().__init__("plant")
        self._parameter_table = ParameterTable(self, PARAMETERS, _config, self._on_parameters)
        cfg = self._parameter_table.config
        self._cfg = cfg
        self._build_plant(cfg["panel"])
        self._state = PlantStatus.STATE_RUNNING
        self._fault = ""
        self._counts = {"late": 0, "stale": 0, "rejected": 0, "repeats": 0}
        self._repeated_step = -1  # the last sample said again (its warning is logged)
        self._force = 0.0
        self._answered = True  # real time: did the command for the last sample arrive?
        self._last_command_wall = time.monotonic()
        self._started = False
        self._waiting_for = ""  # what the first sample waits for, as last logged
        self._sample = b""  # the last sample's bytes, said again by the watchdog
        self._clock_msg = Clock()
        self._real_time = cfg["mode"] == "real_time"

        self._sample_pub = self.create_publisher(SensorSample, topics.SENSOR, topics.LOOP_QOS)
        self._clock_pub = self.create_publisher(Clock, topics.CLOCK, topics.CLOCK_QOS)
        self._shape_pub = self.create_publisher(DeflectionShape, topics.SHAPE, topics.MONITOR_QOS)
        self._status_pub = self.create_publisher(PlantStatus, topics.PLANT_STATUS,
                                                 topics.LATCHED_STREAM_QOS)
        # the monitor's batched trace (trace.py): one message per trace_batch answered samples
        self._trace = TraceBuffer(cfg["trace_batch"], cfg["control_period"]) \
            if cfg["trace_batch"] else None
        self._trace_pub = self.create_publisher(SensorTrace, topics.TRACE, topics.MONITOR_QOS)
        self._reading: tuple[int, float, float, float] | None = None  # last sample: k, t, y
        # the loop's two topics go serialized: rclpy's message conversion costs more than
        # the step (wire.py)
        self._command_sub = self.create_subscription(ActuatorCommand, topics.COMMAND,
                                                     self._on_command, topics.LOOP_QOS, raw=True)
        self.create_service(SetDamageScenario, topics.SET_DAMAGE_SCENARIO, self._on_set_scenario)
        if self._real_time:
            period = cfg["control_period"] / cfg["real_time_factor"]
            self._tick = self.create_timer(period, self._on_real_time_tick)
        else:
            self._watchdog = self.create_timer(WATCHDOG_PERIOD, self._on_watchdog)
            self._safe_timer = None
        # the first sample starts the loop once the controller and the recorders listen
        self._start_timer = self.create_timer(0.1, self._on_start)
        self.get_logger().info(
            f"plant ready: panel m={cfg['sections']}, h={cfg['control_period']:g}, "
            f"mode={cfg['mode']}, scenario={cfg['scenario']!r}, damage={self._describe()}, "
            f"stations={list(cfg['stations'])} (active: x={self._station:g})")

    # -- model -----------------------------------------------------------------------

    def _build_plant(self, params: PanelParameters, keep_state: bool = False) -> None:
        old = getattr(self, "_plant", None)
        self._panel = PanelModel(params)
        cfg = self._cfg
        self._plant = SampledPlant(self._panel, cfg["control_period"],
                                   substeps=cfg["substeps"], sensor_noise=cfg["sensor_noise"],
                                   seed=cfg["noise_seed"])
        if keep_state and old is not None:
            self._plant.state = old.state
            self._plant.step = old.step
        self._shape_every = max(1, round(cfg["shape_period"] / cfg["control_period"]))
        self._status_every = max(1, round(cfg["status_period"] / cfg["control_period"]))

    @property
    def _station(self) -> float:
        """Position of the active station: where the actuator is."""
        return self._panel.params.actuator_location

    def _move_to_station(self, position: float) -> None:
        """Sensor and actuator to the station at ``position``; the panel's state stays.

        Through the parameters, so that ``sensor_location`` and ``actuator_location``
        always say where the active pair is (and a later parameter change keeps it).
        """
        old = self._station
        result = self.set_parameters_atomically([
            Parameter("sensor_location", value=position),
            Parameter("actuator_location", value=position)])
        if not result.successful:  # a station of the validated list: cannot happen
            raise ParameterError(f"moving to station x={position:g}: {result.reason}")
        self.get_logger().info(f"station x={old:g} -> x={position:g} at sample "
                               f"{self._plant.step}")

    def _describe(self) -> str:
        damage = self._panel.params.damage
        return ", ".join(f"{r.level:.0%} at x={r.location:g} (width {r.width:g})"
                         for r in damage) or "none"

    def _on_parameters(self, cfg: dict) -> None:
        self._cfg = cfg
        if cfg["panel"] != self._panel.params:
            self._build_plant(cfg["panel"], keep_state=True)
            self.get_logger().info(f"plant model changed: damage={self._describe()}")

    def _on_set_scenario(self, request, response):
        p = self._panel.params

        def unless_unset(requested: float, current: float) -> float:
            # 0 (the field's default: a request that does not set it) and NaN keep the
            # current location; 0 is never a valid x in (0, 1)
            return current if requested == 0.0 or math.isnan(requested) else requested

        try:
            xs = unless_unset(request.sensor_location, p.sensor_location)
            xa = unless_unset(request.actuator_location, p.actuator_location)
            params = PanelParameters(
                sections=p.sections, flow_velocity=p.flow_velocity, inplane_load=p.inplane_load,
                poisson_ratio=p.poisson_ratio, mass_ratio=p.mass_ratio, sensor_location=xs,
                actuator_location=xa, damage=damage_regions_from_msgs(request.regions))
            require_station("actuator_location", xa, self._cfg["stations"])
        except ParameterError as error:
            response.success, response.message = False, str(error)
            return response
        self._cfg = {**self._cfg, "scenario": request.scenario or "unnamed", "panel": params}
        self._build_plant(params, keep_state=True)
        if self._state == PlantStatus.STATE_TRIPPED:
            self._plant.reset()
            self._set_state(PlantStatus.STATE_RUNNING, "")
        response.success = True
        response.message = f"scenario {self._cfg['scenario']!r}: damage {self._describe()}"
        self.get_logger().info(response.message)
        self._publish_status()
        return response

    # -- loop --------------------------------------------------------------------------

    def _missing_for_start(self) -> list[str]:
        """What sample 0 still waits for, in words; empty: the loop can start.

        The controller: a matched subscriber of the samples and a matched
        publisher of the commands (else nobody answers, or the answer is lost).
        Each recorder of ``wait_for_recorders``: a subscription on every topic of
        :data:`topics.RECORDED_FROM_START` that has a publisher (else its bag misses the
        run's start). And every subscriber of the plant's own topics on the graph
        has matched its publisher (else it misses sample 0); a reader whose QoS
        cannot match the offer never will, and is not waited for.
        """
        missing = []
        commanders = self.count_publishers(topics.COMMAND)
        if not self._sample_pub.get_subscription_count() or not commanders or \
                self._command_sub.get_publisher_count() < commanders:
            missing.append(f"a controller (a matched subscriber of {topics.SENSOR} and "
                           f"publisher of {topics.COMMAND})")
        for name in self._cfg["wait_for_recorders"]:
            absent = [topic for topic in topics.RECORDED_FROM_START if self.count_publishers(topic)
                      and name not in self._subscriber_names(topic)]
            if absent:
                missing.append(f"recorder {name!r} on {', '.join(absent)}")
        unmatched = [topic for topic, publisher, offer in (
                         (topics.SENSOR, self._sample_pub, topics.LOOP_QOS),
                         (topics.CLOCK, self._clock_pub, topics.CLOCK_QOS),
                         (topics.PLANT_STATUS, self._status_pub, topics.LATCHED_STREAM_QOS))
                     if publisher.get_subscription_count() < self._compatible_readers(topic, offer)]
        if unmatched:
            missing.append(f"the subscribers of {', '.join(unmatched)} to match")
        return missing

    def _compatible_readers(self, topic: str, offer) -> int:
        """Subscriptions to ``topic`` on the graph whose QoS can match ``offer``."""
        return sum(qos_check_compatible(offer, info.qos_profile)[0] != QoSCompatibility.ERROR
                   for info in self.get_subscriptions_info_by_topic(
                       self.resolve_topic_name(topic)))

    def _subscriber_names(self, topic: str) -> set[str]:
        """Names (bare and fully qualified) of the nodes subscribed to ``topic``."""
        names = set()
        for info in self.get_subscriptions_info_by_topic(self.resolve_topic_name(topic)):
            names.add(info.node_name)
            names.add(f"{info.node_namespace.rstrip('/')}/{info.node_name}")
        return names

    def _on_start(self) -> None:
        missing = "; ".join(self._missing_for_start())
        if missing:
            if missing != self._waiting_for:  # say what it waits for, again when that changes
                self._waiting_for = missing
                self.get_logger().info(f"waiting for {missing} before sample 0")
            return
        self._start_timer.cancel()
        self._started = True
        recorders = ", ".join(self._cfg["wait_for_recorders"]) or "none waited for"
        self.get_logger().info(f"controller matched (recorders: {recorders}): sample 0 goes out")
        self._last_command_wall = time.monotonic()
        self._publish_sample()
        self._publish_status()

    def _on_command(self, data: bytes) -> None:
        try:
            _, command = COMMAND.decode(data)
        except struct.error:  # not an ActuatorCommand's bytes: no answer to this sample
            self._counts["rejected"] += 1
            return
        if command.step != self._plant.step:
            self._counts["stale"] += 1
            return
        force = command.force
        station = command.station_position
        # the active station first: the station list is scanned only for a move
        moving = not same_station(station, self._station)
        if not math.isfinite(force) or (
                moving and station_index(self._cfg["stations"], station) is None):
            self._counts["rejected"] += 1
            force, moving = 0.0, False
        self._last_command_wall = time.monotonic()
        if moving:
            self._move_to_station(station)
        if self._real_time:
            self._force, self._answered = force, True
            return
        if self._state == PlantStatus.STATE_SAFE:
            self._leave_safe()
        if self._state == PlantStatus.STATE_TRIPPED:
            force = 0.0
        self._advance(force)

    def _advance(self, force: float) -> None:
        traced = None
        if self._trace is not None and self._reading is not None:
            traced = self._trace.add(*self._reading, force)
        try:
            self._plant.advance(force)
        except FloatingPointError as error:
            self._trip(str(error))
            self._plant.reset()
        if self._plant.max_abs_displacement > self._cfg["hard_displacement_limit"] and \
                self._state != PlantStatus.STATE_TRIPPED:
            self._trip(f"|w| = {self._plant.max_abs_displacement:.3g} exceeded the hard limit "
                       f"{self._cfg['hard_displacement_limit']:g}")
        self._publish_sample()
        if traced is not None:  # after the sample: the controller waits for that one
            set_sim_time(traced.header.stamp, traced.first_time)
            traced.sensor_location = self._panel.params.sensor_location
            traced.station_position = self._station
            self._trace_pub.publish(traced)

    def _publish_sample(self) -> None:
        # the loop's critical path: the controller waits for this message, so the
        # side streams go out after it
        plant = self._plant
        k, t = plant.step, plant.time
        y1, y2 = plant.read()
        self._reading = (k, t, y1, y2)
        self._sample = SAMPLE.encode(SAMPLE.header(*sim_time_parts(t)), k, t, y1, y2,
                                     self._panel.params.sensor_location, plant.period,
                                     self._station)
        self._sample_pub.publish(self._sample)
        if k % self._cfg["clock_decimation"] == 0:
            set_sim_time(self._clock_msg.clock, t)
            self._clock_pub.publish(self._clock_msg)
        if k % self._shape_every == 0:
            self._publish_shape()
        if k % self._status_every == 0:
            self._publish_status()

    def _publish_shape(self) -> None:
        plant = self._plant
        msg = DeflectionShape()
        set_sim_time(msg.header.stamp, plant.time)
        msg.step, msg.sim_time = plant.step, plant.time
        msg.x = self._panel.node_positions.tolist()
        msg.w = self._panel.deflection(plant.state).tolist()
        msg.velocity = [0.0, *plant.state[self._panel.dof:].tolist(), 0.0]
        self._shape_pub.publish(msg)

    def _publish_status(self) -> None:
        plant = self._plant
        msg = PlantStatus(state=self._state, step=plant.step, sim_time=plant.time,
                          mode=PlantStatus.MODE_REAL_TIME if self._real_time
                          else PlantStatus.MODE_LOCKSTEP,
                          late_commands=self._counts["late"],
                          stale_commands=self._counts["stale"],
                          rejected_commands=self._counts["rejected"],
                          max_abs_displacement=plant.max_abs_displacement,
                          fault=self._fault, scenario=self._cfg["scenario"])
        set_sim_time(msg.header.stamp, plant.time)
        self._status_pub.publish(msg)

    # -- faults ------------------------------------------------------------------------

    def _set_state(self, state: int, fault: str) -> None:
        self._state, self._fault = state, fault
        self._publish_status()

    def _trip(self, reason: str) -> None:
        self.get_logger().error(f"TRIPPED at t={self._plant.time:.4f}: {reason}; force cut")
        self._set_state(PlantStatus.STATE_TRIPPED, reason)

    def _on_watchdog(self) -> None:
        if not self._started or self._state != PlantStatus.STATE_RUNNING:
            return
        waited = time.monotonic() - self._last_command_wall
        if self._plant.step == 0 and waited > SAMPLE_REPEAT:
            # a controller found on the graph may not have matched our publisher yet
            # when sample 0 went out: say it again (the same bytes, so the noise
            # drawn for it stays) rather than declare a fault
            self._last_command_wall = time.monotonic()
            self._sample_pub.publish(self._sample)
        elif waited > self._cfg["command_timeout"]:
            reason = (f"no actuator command for sample {self._plant.step} in {waited:.2f} s "
                      f"(timeout {self._cfg['command_timeout']:g} s): SAFE, zero force")
            self.get_logger().error(reason)
            self._set_state(PlantStatus.STATE_SAFE, reason)
            self._safe_timer = self.create_timer(1.0 / self._cfg["safe_rate"], self._on_safe_tick)
        elif waited > SAMPLE_REPEAT:  # the sample or its answer may be lost: say it again
            if self._repeated_step != self._plant.step:  # say why once per sample
                self._repeated_step = self._plant.step
                self.get_logger().warning(
                    f"no answer to sample {self._plant.step} in {waited:.2f} s: repeating it "
                    f"every {WATCHDOG_PERIOD:g} s until the command timeout")
            self._counts["repeats"] += 1
            self._sample_pub.publish(self._sample)

    def _on_safe_tick(self) -> None:
        self._advance(0.0)

    def _leave_safe(self) -> None:
        if self._safe_timer is not None:
            self._safe_timer.cancel()
            self.destroy_timer(self._safe_timer)
            self._safe_timer = None
        self.get_logger().info(f"commands are back at sample {self._plant.step}: lockstep resumed")
        self._set_state(PlantStatus.STATE_RUNNING, "")

    def _on_real_time_tick(self) -> None:
        if not self._started:
            return
        if not self._answered:
            self._counts["late"] += 1
        self._answered = False
        force = 0.0 if self._state == PlantStatus.STATE_TRIPPED else self._force
        self._advance(force)

    def destroy_node(self):
        c = self._counts
        self.get_logger().info(
            f"plant stopping at t={self._plant.time:.4f} (step {self._plant.step}): "
            f"{c['late']} late, {c['stale']} stale, {c['rejected']} rejected commands, "
            f"{c['repeats']} samples repeated, "
            f"max |w| {self._plant.max_abs_displacement:.3g}")
        return super().destroy_node()


def main(args=None):
    """Console script ``plant``."""
    exit_after(PlantNode, args)


if __name__ == "__main__":
    main()
