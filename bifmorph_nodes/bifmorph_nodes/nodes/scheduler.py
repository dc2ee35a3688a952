"""scheduler: moves a at fixed b toward the boundary, detects the onset, records it.

A thin adapter over :class:`core.interrogation.SweepScheduler`: every
``sensor/sample`` is fed to the state machine; its events become
``controller/gains``, ``boundary/points`` (transient-local: a late or restarted
detector gets every point), ``scheduler/status`` and log lines. Services
``scheduler/start|stop|reset``. If the plant reports a fault (SAFE or
TRIPPED, e.g. the controller died), the sweep of the current b is restarted
once the plant runs again.

Lockstep runs are a pure function of their inputs: gains decided on sample
k apply from step k + 1 + ``gains_lead``, and ``controller/lease`` lets the
controller answer only the samples before that step, moved on every
``gains_lead // 2`` analysed samples. However slowly the scheduler keeps up,
the controller never answers a sample the scheduler could still decide
about; a lagging scheduler only slows the loop (the plant's watchdog repeats
a sample after 0.2 s and goes SAFE after its command timeout). A plant in
real-time mode (or a rig driver) cannot wait: there the lease is unlimited
and the gains land when they arrive; samples are held until the controller's
answers show the step they took effect.

Stations (issue 15): ``stations`` gives the station of every ``b_values``
entry, a plan of (station, b) pairs run as one sweep per station
(:mod:`.core.interrogation.plan`): between two stations the feedback is cut
and the gains name the next station, which moves the plant's pair there
with the panel at rest. ``kinds`` says which boundary each entry looks for:
``hopf`` (the flutter sweep) or ``pitchfork`` (the divergence at positive
``a``, by the sign change of the real mode's growth rate:
:mod:`.core.interrogation.pitchfork`, by default linear feedback from
``pitchfork_a_start`` in steps of ``pitchfork_a_step`` with kicks of
``pitchfork_kick_force``; ``pitchfork_beta``, ``pitchfork_gamma`` > 0: the
subcritical design, whose jump is confirmed and measured). Every point records
its station and kind. With ``stations`` at ``[0.0]`` and ``kinds`` at ``[hopf]``
(the defaults) every ``b`` is a Hopf sweep wherever the plant is, the paper's
single-station run.
"""
from __future__ import annotations

import math

from rclpy.node import Node

from bifmorph_msgs.msg import (
    ActuatorCommand,
    BoundaryPoint,
    FeedbackGains,
    LoopLease,
    PlantStatus,
    SchedulerStatus,
    SensorSample,
)
from bifmorph_msgs.srv import ResetSweep, StartSweep, StopSweep

from ..core.interrogation import (
    DEFAULT_KICK_DURATION,
    PHASES,
    GainsCommand,
    PhaseChange,
    Progress,
    SweepConfig,
)
from ..core.interrogation.pitchfork import KIND_PITCHFORK
from ..core.interrogation.pitchfork_jump import subcritical_design
from ..core.interrogation.plan import (
    KIND_HOPF,
    MOVING,
    PITCHFORK_A_START,
    PITCHFORK_A_STEP,
    PITCHFORK_KICK_FORCE,
    PITCHFORK_REST_AMPLITUDE,
    PlanRunner,
    StationBoundaryFound,
    StationGains,
    plan_legs,
)
from ..core.interrogation.plan import leg_config as plan_leg_config
from ..core.loop import controller as core_controller
from ..core.loop.controller import SAMPLE_STATION
from ..core.loop.feedback import FeedbackLaw
from ..core.validation import BifmorphError, ParameterError, require_int
from ..ros import topics
from ..ros.conversions import gains_to_msg, measured_point_to_msg
from ..ros.node_main import exit_after
from ..ros.parameters import ParameterSpec, ParameterTable

#: Samples held while waiting for the controller to confirm new gains; past
#: it (no controller answering) they are analysed as they come.
MAX_HELD_SAMPLES = 5000
#: Control period assumed until the first sample tells the plant's.
DEFAULT_PERIOD = 0.0005
#: Samples between a gains decision and the sample it applies to: the lease
#: lets the controller run this far ahead of the scheduler's analysis (renewed
#: every half of it), so a scheduler lagging less than half of it never slows
#: the loop (core.controller.DEFAULT_GAINS_LEAD, shared with run_sweep).
DEFAULT_GAINS_LEAD = core_controller.DEFAULT_GAINS_LEAD

_DEFAULT = SweepConfig()
#: Parameters that map one-to-one onto SweepConfig fields (same names).
SWEEP_FIELDS = (
    ("b_values", [-4.0, -2.0, 0.0, 2.0, 4.0], "b gains to visit, strictly increasing at "
     "each station"),
    ("strategy", _DEFAULT.strategy, "margin (flutter-margin + bracketing) or ramp (paper)"),
    ("a_start", _DEFAULT.a_start, "first a of each b, on the stable side"),
    ("a_step", _DEFAULT.a_step, "signed largest step of a towards the boundary"),
    ("dwell", _DEFAULT.dwell, "analysed window of a probe (tau)"),
    ("settle", _DEFAULT.settle, "time discarded after a gains change (tau)"),
    ("kick_force", _DEFAULT.kick_force, "probe kick force (nondimensional)"),
    ("tolerance", _DEFAULT.tolerance, "bracket width on a relative to |a|"),
    ("confidence_level", _DEFAULT.confidence_level, "probability the bracket holds the onset"),
    ("max_probes", _DEFAULT.max_probes, "probes allowed per b"),
    ("confirm_offset", _DEFAULT.confirm_offset, "confirmation past the bracket, fraction of |a|"),
    ("confirm_duration", _DEFAULT.confirm_duration, "longest wait for the jump (tau)"),
    ("jump_amplitude", _DEFAULT.jump_amplitude, "smallest |w| counted as the jump (W/h)"),
    ("amplitude_limit", _DEFAULT.amplitude_limit, "safety: |w| at which the feedback is cut "
     "(W/h)"),
    ("on_limit", _DEFAULT.on_limit, "after the limit: abort or recover"),
    ("recovery", _DEFAULT.recovery, "cut the feedback or move a back past the fold"),
    ("recovery_margin", _DEFAULT.recovery_margin, "fold recovery: fraction of |a| short of the "
     "onset"),
    ("rest_amplitude", _DEFAULT.rest_amplitude, "|w| counted as at rest (W/h)"),
    ("recovery_timeout", _DEFAULT.recovery_timeout, "longest recovery (tau)"),
    ("ramp_step", _DEFAULT.ramp_step, "ramp strategy: signed increment of a"),
    ("ramp_dwell", _DEFAULT.ramp_dwell, "ramp strategy: wait per level (tau)"),
    ("beta", _DEFAULT.beta, "cubic gain of every command (flutter: beta < 0 is subcritical)"),
    ("gamma", _DEFAULT.gamma, "quintic gain sent with every command"),
    ("force_limit", _DEFAULT.force_limit, "actuator saturation sent with every command"),
)
#: The cross-field rules of SweepConfig, in words for ``ros2 param describe`` (a range's
#: ends are fixed numbers; these move with another parameter).
SWEEP_CONSTRAINTS = {
    "jump_amplitude": "> rest_amplitude and pitchfork_rest_amplitude, < amplitude_limit",
    "amplitude_limit": "> jump_amplitude",
    "rest_amplitude": "in (0, jump_amplitude)",
}
PARAMETERS = tuple(ParameterSpec(name, default, description,
                                 constraints=SWEEP_CONSTRAINTS.get(name, ""))
                   for name, default, description in SWEEP_FIELDS) + (
    ParameterSpec("kick_duration", DEFAULT_KICK_DURATION, "probe kick duration (tau; rounded "
                  "to whole samples of the plant's h, so the kick's impulse does not depend "
                  "on h)", low=0.0),
    ParameterSpec("autostart", True, "start the sweep at the first sensor sample"),
    ParameterSpec("gains_lead", DEFAULT_GAINS_LEAD, "samples between a decision and the sample "
                  "the new gains apply to", low=0, high=100000),
    ParameterSpec("stations", [SAMPLE_STATION], "station x in (0, 1) of each b_values entry "
                  "(consecutive entries at one station are one sweep); [0.0]: every b "
                  "wherever the plant is", constraints="one per b_values entry, or [0.0]"),
    ParameterSpec("kinds", [KIND_HOPF], "boundary each b_values entry looks for: hopf or "
                  "pitchfork; one for all entries, or one per entry",
                  constraints="each one of: hopf, pitchfork"),
    ParameterSpec("tolerances", [0.0], "sweep tolerance of each b_values entry (a planner's "
                  "precision); [0.0]: the tolerance parameter for all",
                  constraints="one per b_values entry, or one for all"),
    ParameterSpec("expected_a", [0.0], "expected a* of each b_values entry (a planner's "
                  "healthy prediction): its approach starts at 0.6 a* in steps of 0.05 a*; "
                  "[0.0]: the kind's a_start and a_step",
                  constraints="one per b_values entry, or [0.0]"),
    ParameterSpec("pitchfork_a_start", PITCHFORK_A_START, "pitchfork entries: first a, on "
                  "the stable side (nondimensional force per unit w)"),
    ParameterSpec("pitchfork_a_step", PITCHFORK_A_STEP, "pitchfork entries: step of a towards "
                  "the divergence"),
    ParameterSpec("pitchfork_kick_force", PITCHFORK_KICK_FORCE, "pitchfork entries: probe kick "
                  "force (nondimensional)"),
    ParameterSpec("pitchfork_rest_amplitude", PITCHFORK_REST_AMPLITUDE, "pitchfork entries: "
                  "|w| counted as at rest (W/h; by default a third of the flutter legs' "
                  "rest_amplitude: near a* the panel's residual is the next probe's amplitude, "
                  "which biases the point)", constraints="in (0, jump_amplitude)"),
    ParameterSpec("pitchfork_beta", 0.0, "pitchfork entries: cubic gain; 0 with "
                  "pitchfork_gamma 0: the linear (supercritical) design, of the sign of "
                  "pitchfork_a_step with pitchfork_gamma > 0: the subcritical design beta w^3 - "
                  "gamma w^5 (the jump confirmed and measured)"),
    ParameterSpec("pitchfork_gamma", 0.0, "pitchfork entries: quintic gain (> 0 with the "
                  "subcritical design: bounds the jump at |w| ~ sqrt(beta / gamma))", low=0.0),
    ParameterSpec("actuator_location", 0.5, "x_a of the rig, recorded with each point swept "
                  "without a station"),
    ParameterSpec("status_period", 0.05, "tau between status messages", low=0.0),
)
#: Phases in which no sweep runs (start is allowed, stop has nothing to stop).
_IDLE_PHASES = ("idle", "done", "aborted")
#: The move between two stations reads as a recovery: feedback cut, panel at rest.
_PHASE_CODES = {**{name: getattr(SchedulerStatus, f"PHASE_{name.upper()}") for name in PHASES},
                MOVING: SchedulerStatus.PHASE_RECOVERING}


def configured_legs(b_values, stations, kinds, tolerances=(), expected_a=()) -> tuple:
    """The plan's legs; ``stations`` ``[0.0]`` (or empty): every ``b`` wherever the plant is."""
    stations = list(stations)
    return plan_legs(b_values, [] if stations in ([], [SAMPLE_STATION]) else stations, kinds,
                     tolerances, [] if list(expected_a) == [0.0] else expected_a)


def leg_config(values: dict, leg, period: float = DEFAULT_PERIOD, **changes) -> SweepConfig:
    """The sweep's configuration for one leg of the plan (:func:`.plan.leg_config`)."""
    fields = {name: values[name] for name, _, _ in SWEEP_FIELDS}
    return plan_leg_config(leg, period, kick_duration=values["kick_duration"],
                           pitchfork_a_start=values["pitchfork_a_start"],
                           pitchfork_a_step=values["pitchfork_a_step"],
                           pitchfork_kick_force=values["pitchfork_kick_force"],
                           pitchfork_rest_amplitude=values["pitchfork_rest_amplitude"],
                           pitchfork_beta=values["pitchfork_beta"],
                           pitchfork_gamma=values["pitchfork_gamma"],
                           **{**fields, **changes})


def _config(values: dict) -> dict:
    legs = configured_legs(values["b_values"], values["stations"], values["kinds"],
                           values["tolerances"], values["expected_a"])
    rest = values["pitchfork_rest_amplitude"]
    if not 0.0 < rest < values["jump_amplitude"]:  # else named rest_amplitude by the sweep
        raise ParameterError(f"pitchfork_rest_amplitude must lie in (0, jump_amplitude = "
                             f"{values['jump_amplitude']:g}), got {rest:g}")
    for leg in legs:  # every leg's sweep is valid
        config = leg_config(values, leg)
        if leg.kind == KIND_PITCHFORK:
            subcritical_design(config, names=("pitchfork_beta", "pitchfork_gamma"))
    require_int("gains_lead", values["gains_lead"], minimum=0)
    return {**values, "legs": legs}


class SchedulerNode(Node):
    """Thin adapter over :class:`core.interrogation.plan.PlanRunner`."""

    def __init__(self):
        super().__init__("scheduler")
        self._parameter_table = ParameterTable(self, PARAMETERS, _config, self._on_parameters)
        self._cfg = self._parameter_table.config
        self._plan = self._runner(self._cfg["legs"])
        self._sequence = 0
        self._active_from = 0  # first step answered with the latest gains (None: not yet)
        self._held: list[SensorSample] = []
        self._step = 0
        self._sample = None  # the last SensorSample (x_s, h for the records)
        self._scenario = ""
        self._plant_fault = False
        self._b_index = 0
        self._gains_pub = self.create_publisher(FeedbackGains, topics.GAINS, topics.LATCHED_QOS)
        self._point_pub = self.create_publisher(BoundaryPoint, topics.BOUNDARY,
                                                topics.BOUNDARY_QOS)
        self._status_pub = self.create_publisher(SchedulerStatus, topics.SCHEDULER_STATUS,
                                                 topics.LATCHED_STREAM_QOS)
        self._lease_pub = self.create_publisher(LoopLease, topics.LEASE,
                                                topics.LATCHED_STREAM_QOS)
        self._lockstep = True  # until the plant says it runs in real time
        self._leased_at = None  # the sample the last lease was granted on
        # the first lease goes out with the first sample analysed: a controller that
        # waits for it (wait_for_lease) starts the same way whenever this node came
        # up; one that does not runs free until then (a bound of 0 published here
        # would stall it while this node's sample subscription has not matched)
        self._lease_bound = 0  # the controller may have answered every sample before it
        self.create_subscription(SensorSample, topics.SENSOR, self._on_sample, topics.LOOP_QOS)
        self.create_subscription(ActuatorCommand, topics.COMMAND, self._on_command,
                                 topics.LOOP_QOS)
        self.create_subscription(PlantStatus, topics.PLANT_STATUS, self._on_plant_status,
                                 topics.LATCHED_QOS)
        self.create_service(StartSweep, topics.START_SWEEP, self._on_start)
        self.create_service(StopSweep, topics.STOP_SWEEP, self._on_stop)
        self.create_service(ResetSweep, topics.RESET_SWEEP, self._on_reset)
        self._status_every = 1
        self._started = False
        sweep = self._plan.scheduler.config
        plan = ", ".join((f"x={leg.station:g} " if leg.station else "")
                         + f"{leg.kind}: b={list(leg.b_values)}" for leg in self._plan.legs)
        self.get_logger().info(
            f"scheduler ready: strategy={sweep.strategy}, {plan}, "
            f"a_start={sweep.a_start:g}, tolerance={sweep.tolerance:.2%}, "
            f"|w| limit={sweep.amplitude_limit:g}, autostart={self._cfg['autostart']}")
        self._publish_status("")

    # -- parameters and services -----------------------------------------------------

    def _runner(self, legs, period: float = DEFAULT_PERIOD, **changes) -> PlanRunner:
        """A plan over ``legs`` for the plant's control period, with sweep field ``changes``."""
        return PlanRunner(legs, lambda leg: leg_config(self._cfg, leg, period, **changes))

    def _on_parameters(self, cfg: dict) -> None:
        self._cfg = cfg
        if self._plan.phase in _IDLE_PHASES:
            self._plan = self._runner(cfg["legs"])
            self.get_logger().info("sweep configuration updated")
        else:
            self.get_logger().warning("sweep configuration changed: applies to the next sweep")

    def _on_start(self, request, response):
        if self._plan.phase not in _IDLE_PHASES:
            status = self._plan.scheduler.status()
            response.success = False
            response.message = (f"a sweep is running ({status.phase} at b = {status.b}, "
                                f"{status.points} points so far): call {topics.STOP_SWEEP} "
                                f"first, or {topics.RESET_SWEEP} to also forget its points")
            return response
        try:
            changes = {"strategy": request.strategy} if request.strategy else {}
            # a request's entries take the configured kinds (one for all, or one each)
            legs = plan_legs(request.b_values, request.station_positions, self._cfg["kinds"]) \
                if request.b_values or request.station_positions else self._cfg["legs"]
            if request.scenario:
                self._scenario = request.scenario
            self._start(legs, **changes)
        except ParameterError as error:
            response.success, response.message = False, str(error)
            return response
        response.success = True
        response.message = "sweep started over " + "; ".join(
            f"b = {list(leg.b_values)}" + (f" at x = {leg.station:g}" if leg.station else "")
            for leg in self._plan.legs)
        return response

    def _start(self, legs=None, **changes) -> None:
        """Start the plan (default: the configured one) for the plant's control period."""
        period = self._sample.control_period if self._sample is not None else DEFAULT_PERIOD
        self._plan = self._runner(self._cfg["legs"] if legs is None else legs, period,
                                  **changes)
        self._started = True
        self._act(self._plan.start())

    def _on_stop(self, request, response):
        phase = self._plan.phase
        if phase in _IDLE_PHASES:
            response.success = False
            response.message = f"no sweep is running (phase {phase}): nothing to stop"
            return response
        self._act(self._plan.stop())
        response.success = True
        response.message = f"sweep stopped in phase {phase}: now {self._plan.phase}"
        return response

    def _on_reset(self, request, response):
        self._act(self._plan.stop())
        self._plan = self._runner(self._cfg["legs"])
        self._started = False
        self._publish_status("reset")
        response.success, response.message = True, "scheduler reset: idle, no points"
        return response

    def _on_plant_status(self, msg: PlantStatus) -> None:
        self._scenario = self._scenario or msg.scenario
        if self._lockstep and msg.mode == PlantStatus.MODE_REAL_TIME:
            # a real-time plant does not wait: a bound would only make commands late
            self._lockstep = False
            self._publish_lease(LoopLease.UNLIMITED)
            self.get_logger().info("plant in real time: no lease, gains land when they "
                                   "arrive")
        faulted = msg.state in (PlantStatus.STATE_SAFE, PlantStatus.STATE_TRIPPED)
        if faulted and not self._plant_fault:
            self.get_logger().error(f"plant fault: {msg.fault}")
        elif self._plant_fault and not faulted and \
                self._plan.phase not in _IDLE_PHASES:
            self.get_logger().warning("plant running again: restarting the current b")
            self._act(self._plan.restart_current())
        self._plant_fault = faulted

    # -- the loop ----------------------------------------------------------------------

    def _on_sample(self, msg: SensorSample) -> None:
        if msg.step == self._step and self._sample is not None:
            return  # the plant said the sample again (its answer was slow): seen already
        self._step = msg.step  # decisions made now apply from step + 1 + gains_lead
        self._handle(msg)
        if self._lockstep:
            self._renew_lease(msg.step)

    def _renew_lease(self, step: int) -> None:
        """Clear the controller up to the first step a decision on ``step`` can change."""
        lead = self._cfg["gains_lead"]
        if self._leased_at is None or not 0 <= step - self._leased_at < max(1, (lead + 1) // 2):
            self._leased_at, self._lease_bound = step, step + 1 + lead
            self._publish_lease(self._lease_bound)

    def _publish_lease(self, answer_before: int) -> None:
        msg = LoopLease(answer_before=answer_before, gains_sequence=self._sequence)
        msg.header.stamp = self.get_clock().now().to_msg()
        self._lease_pub.publish(msg)

    def _handle(self, msg: SensorSample) -> None:
        if self._sample is None:
            self._status_every = max(1, round(self._cfg["status_period"] / msg.control_period))
        self._sample = msg  # the newest: its station and x_s go with the points
        if not self._started and self._cfg["autostart"]:
            self._start()
        if msg.step % self._status_every == 0:
            self._publish_status("")
        if self._plant_fault:
            return  # samples of a safe ring-down are not a probe
        if self._active_from is not None and msg.step < self._active_from:
            # answered with the previous gains: not part of any analysis window, but
            # still watched
            if abs(msg.displacement) >= self._plan.scheduler.config.amplitude_limit:
                self._feed(msg)
            return
        if self._active_from is None:
            # real time: not yet known to be answered with the new gains
            self._held.append(msg)
            if len(self._held) > MAX_HELD_SAMPLES or \
                    abs(msg.displacement) >= self._plan.scheduler.config.amplitude_limit:
                self._release(self._held[-1].step)
            return
        self._feed(msg)

    def _on_command(self, msg: ActuatorCommand) -> None:
        """The controller's answers tell at which step the latest gains took effect."""
        if self._active_from is None and msg.gains_sequence == self._sequence:
            self._release(msg.step)

    def _release(self, step: int) -> None:
        """The latest gains answer samples from ``step`` on: feed the ones held since."""
        self._active_from = step
        held, self._held = self._held, []
        for sample in held:
            if sample.step >= step or abs(sample.displacement) >= \
                    self._plan.scheduler.config.amplitude_limit:
                self._feed(sample)

    def _feed(self, msg: SensorSample) -> None:
        try:
            events = self._plan.on_sample(msg.step, msg.sim_time, msg.displacement,
                                          msg.slope, msg.station_position)
        except (BifmorphError, ArithmeticError, ValueError) as error:
            # one bad analysis window must not kill the node
            self.get_logger().error(f"sweep analysis failed at step {msg.step}: {error}; "
                                    f"stopping the sweep (feedback cut)")
            events = self._plan.stop()
        if events:
            self._act(events)

    def _act(self, events) -> None:
        for event in events:
            if isinstance(event, StationGains):
                self._send_gains(event.command, event.station)
            elif isinstance(event, StationBoundaryFound):
                self._publish_point(event)
            elif isinstance(event, PhaseChange):
                self.get_logger().info(f"[{event.phase}] {event.message}")
                self._publish_status(event.message)
            elif isinstance(event, Progress):
                self.get_logger().info(event.message)

    def _send_gains(self, command: GainsCommand, station: float) -> None:
        self._sequence += 1
        # never before the lease's bound (the lead may have been lowered since)
        from_step = max(self._step + 1 + self._cfg["gains_lead"], self._lease_bound)
        # lockstep: the lease makes the controller switch exactly there; real time:
        # held until a command carrying this sequence shows where it did
        self._active_from = from_step if self._lockstep else None
        law = FeedbackLaw(a=command.a, b=command.b, beta=command.beta, gamma=command.gamma,
                          force_limit=command.force_limit)
        msg = gains_to_msg(law, enabled=command.enabled, sequence=self._sequence,
                           kick_force=command.kick_force, kick_samples=command.kick_samples,
                           from_step=from_step, station=station)
        msg.header.stamp = self.get_clock().now().to_msg()
        self._gains_pub.publish(msg)

    def _station(self, station: float) -> float:
        """A leg's station, or the last sample's for a leg swept wherever the plant is."""
        if station != SAMPLE_STATION:
            return station
        return self._sample.station_position if self._sample is not None else math.nan

    def _publish_point(self, found: StationBoundaryFound) -> None:
        sample, point = self._sample, found.point
        msg = measured_point_to_msg(
            point, index=len(self._plan.points) - 1, scenario=self._scenario,
            control_period=sample.control_period if sample else math.nan,
            sensor_location=sample.sensor_location if sample else math.nan,
            actuator_location=found.station if found.station != SAMPLE_STATION
            else self._cfg["actuator_location"],
            station=self._station(found.station), kind=found.kind)
        msg.header.stamp = self.get_clock().now().to_msg()
        self._point_pub.publish(msg)
        self.get_logger().info(
            f"boundary point {msg.index + 1} ({found.kind}, station x = "
            f"{msg.station_position:g}): b = {point.b:g}, a = {point.a:.3f} "
            f"[{point.a_lower:.3f}, {point.a_upper:.3f}], omega = {point.frequency:.2f}, "
            f"amplitude = {point.amplitude:.3g}, {point.probes} probes, "
            f"{point.sim_time:.1f} tau")

    def _publish_status(self, message: str) -> None:
        plan = self._plan
        status = plan.scheduler.status()
        nan = math.nan
        msg = SchedulerStatus(
            phase=_PHASE_CODES[plan.phase], strategy=plan.scheduler.config.strategy,
            a=nan if status.a is None else status.a, b=nan if status.b is None else status.b,
            b_index=plan.entry_index, b_count=plan.entry_count,
            points_found=len(plan.points),
            growth_rate=nan if status.growth_rate is None else status.growth_rate,
            frequencies=list(status.frequencies),
            predicted_a=nan if status.predicted_a is None else status.predicted_a,
            a_lower=nan if status.bracket[0] is None else status.bracket[0],
            a_upper=nan if status.bracket[1] is None else status.bracket[1],
            message=message, station_position=self._station(plan.leg.station))
        msg.header.stamp = self.get_clock().now().to_msg()
        self._status_pub.publish(msg)

def main(args=None):
    """Console script ``scheduler``."""
    exit_after(SchedulerNode, args)


if __name__ == "__main__":
    main()
