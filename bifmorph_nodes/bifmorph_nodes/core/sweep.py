"""The sweep scheduler: locate the bifurcation boundary one ``b`` at a time, ROS-free.

A pure state machine fed one sensor sample at a time
(:meth:`SweepScheduler.on_sample`); it answers with typed events: gains to
send to the controller (:class:`GainsCommand`), phase changes, boundary
points and progress messages. Everything is driven by the sample times it
is given (never the wall clock), so a sweep is deterministic. The scheduler
node is a thin adapter that turns samples into calls and events into
messages; :func:`run_sweep` drives it against a
:class:`.loop_simulation.SampledLoopSimulation`.

Strategy ``'margin'`` (default), for each ``b``:

1. *approaching*: dwell-and-kick points from ``a_start`` towards the
   boundary; each kick's free response gives the two approaching modes
   (:func:`.onset.estimate_modes`) and the Zimmerman-Weissenburger flutter
   margin predicts the crossing (:func:`.onset.flutter_margin_prediction`);
   dwell points stay ``approach_margin`` short of the prediction.
2. *bisecting*: dwell-and-kick probes at the prediction, then regula falsi
   (Illinois) on the measured growth rate, safeguarded by bisection, each
   probe placed so that the next bracket is likely below the tolerance.
3. *confirming*: subcritical design (``beta < 0``): a probe just past the
   bracket must jump to the large limit cycle (:class:`.onset.JumpDetector`),
   whose amplitude is reported; otherwise the growth rate past the bracket
   is measured again and must still be positive.
4. *recovering*: the feedback is cut (or ``a`` moved past the fold of the
   subcritical branch) until ``|w|`` is back below ``rest_amplitude``.

Safeguards (issue 14; rules and tolerances in :mod:`.sweep_safeguards`): an
approach fit whose mode pair does not continue the previous one, or a
bisection probe whose least-damped mode is not one of the stable side's pair,
is measured again at the same ``a``; the prediction is trusted, and probes go,
at most ``trust_region`` of ``|a|`` past the last stable probe; a point needs
one mode on both ends of its bracket; when a rule keeps failing, or the
prediction is refuted, the sweep ramps from the last stable ``a`` in steps of
``fallback_step`` of ``|a|`` and says why (:class:`Progress`). A probe that
leaves ``|w|`` large is followed by a recovery to rest before the next.

Strategy ``'ramp'``: the paper's procedure -- fixed increments of ``a``, a
kick and a fixed wait at each, until the jump. Its onset lags the true one
(slow passage: just past the boundary the growth rate is tiny and the jump
takes longer than the wait); the bench measures by how much.

Safety in every phase: on the first sample with ``|w| >= amplitude_limit``
the feedback is cut (``GainsCommand(enabled=False)``) and the sweep aborts or
recovers and moves to the next ``b`` (``on_limit``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .controller import DEFAULT_GAINS_LEAD
from .criticality import DEFAULT_BETA, DEFAULT_FORCE_LIMIT, DEFAULT_GAMMA
from .feedback import FeedbackLaw
from .onset import (
    BOOTSTRAP_REPLICATES,
    JumpDetector,
    ModeEstimate,
    estimate_modes,
    flutter_margin_prediction,
)
from .sweep_safeguards import (
    DEFAULT_FALLBACK_PROBES,
    DEFAULT_FALLBACK_STEP,
    DEFAULT_REMEASUREMENTS,
    DEFAULT_TRUST_REGION_FACTOR,
    MODE_FREQUENCY_TOLERANCE,
    fallback_probe,
    mode_mismatch,
    pair_discontinuity,
)
from .validation import (
    ConvergenceError,
    ParameterError,
    require_choice,
    require_int,
    require_positive,
    require_range,
    require_real,
    require_sorted_finite,
)

#: Phases of a sweep, in the order they are met for each ``b``.
PHASES = ("idle", "approaching", "bisecting", "confirming", "recovering", "done", "aborted")
#: Strategies of :class:`SweepConfig`.
STRATEGIES = ("margin", "ramp")
#: What to do when ``|w|`` reaches the limit.
LIMIT_ACTIONS = ("abort", "recover")
#: How to bring the plant back to rest after a point.
RECOVERY_MODES = ("cut", "fold")
#: Default relative tolerance on ``a`` (issue 7: locate the point within +-0.1 %).
DEFAULT_TOLERANCE = 1e-3
#: Default start of the approach at b = 0: 14 % short of the sampled-loop Hopf
#: point at h = 0.0005 (-466.09), where the pair is still well separated.
DEFAULT_A_START = -400.0
#: Default largest approach step (4 % of the b = 0 point).
DEFAULT_A_STEP = -20.0
#: Default kick: a force of 1 for 20 samples (0.01 tau) gives |w| ~ 8e-4 at
#: mid-panel (m = 80): well above sensor noise, far below the unstable cycle
#: of the default design (0.0176 sqrt(|a - a_c|) = 0.012 at 0.1 % short of the
#: onset, criticality.DEFAULT_BETA). The cubic shifts the effective gain by
#: (3/4) beta w^2 = 0.005 (0.001 % of a). Measured with beta = -1e5 (ten times
#: stronger): kicks of 1, growing over the probes near the onset, biased the
#: growth rate by +0.01, so a stronger cubic needs a smaller kick.
DEFAULT_KICK_FORCE = 1.0
DEFAULT_KICK_SAMPLES = 20
#: Default ramp increment: 0.1 % of the b = 0 point, the resolution asked for.
DEFAULT_RAMP_STEP = -0.466
#: Rest under sensor noise: after the feedback is cut, when the largest |w| of the
#: last NOISE_FLOOR_BLOCKS flutter periods (~5 time units, over which the free decay
#: alone, e^(-tau/2), is 0.08) is still NOISE_FLOOR_RATIO of the largest of the
#: periods before, |w| stopped decaying: it is the noise floor. Windows longer than
#: the beat of the two modes (~6 time units) keep the beat from looking like a floor.
NOISE_FLOOR_BLOCKS = 25
NOISE_FLOOR_RATIO = 0.5
#: Fraction of the bracket kept clear of its ends when a regula falsi point
#: is placed (Illinois safeguard: a point glued to an end is replaced by bisection).
BRACKET_GUARD = 0.1
#: Systematic error of a probe's growth rate (per time unit), added to the
#: statistical one: what the kicked free-decay fit misses near the onset
#: (nonlinearity at the kick's amplitude, unmodelled modes). Measured against
#: the exact sampled-loop eigenvalues, default kick, m = 80, b = 0: 2.4e-4 and
#: 3e-4 at 0.05 % and 0.07 % from the onset.
GROWTH_RATE_ERROR_FLOOR = 5e-4
#: Frequency (rad per time unit) used to size amplitude blocks before any mode
#: has been measured: the b = 0 flutter frequency of the panel (31.7, NOTES.md).
NOMINAL_FREQUENCY = 31.7
#: Fraction of the tolerance by which a probe is placed past the root estimate,
#: so the bracket it closes is narrower than the tolerance even if the estimate
#: is off by 0.6 of it.
PROBE_OVERSHOOT = 0.4
#: Probes nearer each other than this many tolerances define the secant root estimate.
SECANT_SPAN = 10.0
#: A probe closing a bracket whose other end is known goes this fraction of the
#: tolerance away from that end: as far from the root as the tolerance allows.
CLOSE_FRACTION = 0.9
#: The first bisection probe goes this fraction of the tolerance short of the
#: flutter-margin prediction; with a good prediction the second probe, at
#: ``CLOSE_FRACTION`` past it, closes the bracket at once.
STRADDLE = 0.45
#: A probe whose record ends with |w| above this fraction of ``jump_amplitude``
#: leaves the plant too far from rest for the next probe: the plant is brought
#: to rest first. With the defaults that is 4e-3, five times the kicked response
#: (~8e-4): only a probe several % past the onset grows that far in a dwell, or
#: several unstable probes in a row. Below it the cubic shifts the effective gain
#: by (3/4)|beta| w^2 <= 0.12 (0.025 % of a, a quarter of the tolerance), and the
#: state stays inside the unstable cycle of an a 0.1 % short of the onset
#: (0.0176 sqrt(0.48) = 0.012, DEFAULT_KICK_FORCE's note); above it the next
#: probe may jump to the large cycle, whose fit reads as the onset (measured:
#: a bracket at -480.5 for an onset at -482.4 after probes 4 % past it).
PROBE_RESIDUE_FRACTION = 0.2
#: Fraction of a window (its end) over which the residue |w| is taken.
RESIDUE_FRACTION = 0.1


@dataclass(frozen=True)
class SweepConfig:
    """Everything a sweep needs; validated on construction.

    Parameters
    ----------
    b_values : sequence of float
        The ``b`` gains to visit, strictly increasing, not empty.
    strategy : {'margin', 'ramp'}
        Flutter-margin prediction + bracketing (default), or the paper's ramp.
    a_start : float
        First ``a`` of each ``b`` (on the stable side).
    a_step : float
        Signed, non-zero: the direction towards the boundary and the largest
        step between approach dwell points.
    approach_margin : float
        Approach points stay this fraction of ``|a|`` short of the predicted
        crossing, in (0, 0.5).
    approach_points : int
        Dwell points before the first prediction (>= 2).
    dwell : float
        Analysed window of a probe (> 0, time units).
    settle : float
        Time discarded after each gains change, covering the kick and the
        command's transport (>= kick duration; time units).
    kick_force : float
        Force added during a kick (!= 0).
    kick_samples : int
        Samples a kick lasts (>= 1).
    tolerance : float
        Bracket width on ``a`` relative to ``|a|``, in (0, 0.1).
    confidence_level : float
        Required probability that the bracket holds the onset, in (0, 1):
        each end's growth-rate sign must be right with probability
        ``sqrt(confidence_level)`` given its error.
    max_probes : int
        Probes (approach + bisection) allowed per ``b`` (>= approach_points + 1).
    confirm_offset : float
        Confirmation probe placed this fraction of ``|a|`` past the bracket (>= 0).
    confirm_kick_scale : float
        The confirmation kick relative to ``kick_force`` (>= 1): past the onset
        there is no unstable cycle to cross, and a larger (still linear) kick
        reaches the jump sooner.
    confirm_duration : float
        Longest wait for the jump (> 0, time units).
    jump_amplitude : float
        Smallest ``|w|`` that counts as the jump's limit cycle (> 0); the
        default design jumps to ~0.064 (criticality.DEFAULT_FORCE_LIMIT), and
        the confirmation kick starts at ~4e-3.
    amplitude_limit : float
        Safety limit on ``|w|`` (> jump_amplitude).
    on_limit : {'abort', 'recover'}
        After the limit: stop the sweep, or recover and go to the next ``b``.
    recovery : {'cut', 'fold'}
        Cut the feedback, or move ``a`` to ``recovery_margin`` short of the onset.
    recovery_margin : float
        Fraction of ``|a|`` short of the onset for ``'fold'`` recovery; must
        lie past the fold of the subcritical branch, in (0, 1).
    rest_amplitude : float
        ``|w|`` below which the plant counts as at rest (> 0).
    recovery_timeout : float
        Longest recovery (> 0, time units); the sweep aborts after it.
    ramp_step : float
        Signed, non-zero increment of the ramp strategy.
    ramp_dwell : float
        Wait at each ramp level (> 0, time units).
    max_ramp_levels : int
        Ramp levels allowed per ``b`` (>= 1).
    beta, gamma, force_limit : float
        Nonlinear gains and saturation sent with every command.
    mode_band : (float, float)
        Frequency band (rad per time unit) in which the modal pair is sought.
    trust_region : float, optional
        The flutter-margin prediction is trusted only within this fraction of
        ``|a|`` past the last stable probe, and no bisection probe goes further
        than that past it; in (approach_margin, 1). Default: twice
        ``approach_margin``.
    fallback_step : float
        Step of the fallback ramp from the last stable ``a``, a fraction of
        ``|a|`` in (tolerance, trust_region]
        (:data:`.sweep_safeguards.DEFAULT_FALLBACK_STEP`).
    max_fallback_probes : int
        Probes added to ``max_probes`` once the sweep falls back (>= 1).
    max_remeasurements : int
        Fresh dwells at the same ``a`` after a fit that breaks a safeguard,
        before the sweep falls back (>= 1).
    mode_tolerance : float
        Relative frequency difference within which two fits are the same mode,
        in (0, 1) (:data:`.sweep_safeguards.MODE_FREQUENCY_TOLERANCE`).
    """

    b_values: tuple[float, ...] = (0.0,)
    strategy: str = "margin"
    a_start: float = DEFAULT_A_START
    a_step: float = DEFAULT_A_STEP
    approach_margin: float = 0.03
    approach_points: int = 3
    dwell: float = 1.5
    settle: float = 0.05
    kick_force: float = DEFAULT_KICK_FORCE
    kick_samples: int = DEFAULT_KICK_SAMPLES
    tolerance: float = DEFAULT_TOLERANCE
    confidence_level: float = 0.95
    max_probes: int = 16
    confirm_offset: float = 0.01
    confirm_kick_scale: float = 5.0
    confirm_duration: float = 30.0
    jump_amplitude: float = 0.02
    amplitude_limit: float = 0.5
    on_limit: str = "recover"
    recovery: str = "cut"
    recovery_margin: float = 0.1
    rest_amplitude: float = 1e-3
    recovery_timeout: float = 200.0
    ramp_step: float = DEFAULT_RAMP_STEP
    ramp_dwell: float = 10.0
    max_ramp_levels: int = 2000
    beta: float = DEFAULT_BETA
    gamma: float = DEFAULT_GAMMA
    force_limit: float = DEFAULT_FORCE_LIMIT
    mode_band: tuple[float, float] = (0.0, math.inf)
    trust_region: float | None = None
    fallback_step: float = DEFAULT_FALLBACK_STEP
    max_fallback_probes: int = DEFAULT_FALLBACK_PROBES
    max_remeasurements: int = DEFAULT_REMEASUREMENTS
    mode_tolerance: float = MODE_FREQUENCY_TOLERANCE

    def __post_init__(self):
        values = require_sorted_finite("b_values", self.b_values)
        object.__setattr__(self, "b_values", values)
        require_choice("strategy", self.strategy, STRATEGIES)
        require_real("a_start", self.a_start)
        for name in ("a_step", "ramp_step", "kick_force"):
            if require_real(name, getattr(self, name)) == 0.0:
                raise ParameterError(f"{name} must be non-zero, got 0")
        if math.copysign(1, self.a_step) != math.copysign(1, self.ramp_step):
            raise ParameterError(
                f"ramp_step must point the same way as a_step ({self.a_step:g}), "
                f"got {self.ramp_step:g}")
        require_range("approach_margin", self.approach_margin, 0.0, 0.5,
                      low_open=True, high_open=True)
        require_int("approach_points", self.approach_points, minimum=2)
        for name in ("dwell", "confirm_duration", "jump_amplitude", "rest_amplitude",
                     "recovery_timeout", "ramp_dwell"):
            require_positive(name, getattr(self, name))
        require_positive("settle", self.settle, allow_zero=True)
        require_int("kick_samples", self.kick_samples, minimum=1)
        require_range("tolerance", self.tolerance, 0.0, 0.1, low_open=True, high_open=True)
        require_range("confidence_level", self.confidence_level, 0.0, 1.0,
                      low_open=True, high_open=True)
        require_int("max_probes", self.max_probes, minimum=self.approach_points + 1)
        require_positive("confirm_offset", self.confirm_offset, allow_zero=True)
        require_range("confirm_kick_scale", self.confirm_kick_scale, 1.0, math.inf)
        limit = require_positive("amplitude_limit", self.amplitude_limit)
        if not limit > self.jump_amplitude:
            raise ParameterError(
                f"amplitude_limit must be > jump_amplitude ({self.jump_amplitude:g}), "
                f"got {limit:g}")
        if not self.rest_amplitude < self.jump_amplitude:
            raise ParameterError(
                f"rest_amplitude must be < jump_amplitude ({self.jump_amplitude:g}), "
                f"got {self.rest_amplitude:g}")
        require_choice("on_limit", self.on_limit, LIMIT_ACTIONS)
        require_choice("recovery", self.recovery, RECOVERY_MODES)
        require_range("recovery_margin", self.recovery_margin, 0.0, 1.0,
                      low_open=True, high_open=True)
        require_int("max_ramp_levels", self.max_ramp_levels, minimum=1)
        require_real("beta", self.beta)
        require_real("gamma", self.gamma)
        force_limit = require_real("force_limit", self.force_limit, finite=False)
        if not force_limit > 0:
            raise ParameterError(f"force_limit must be > 0 (inf for none), got {force_limit}")
        band = tuple(self.mode_band)
        if len(band) != 2 or not 0 <= require_real("mode_band[0]", band[0]) < \
                require_real("mode_band[1]", band[1], finite=False):
            raise ParameterError(f"mode_band must be (low, high) with 0 <= low < high, "
                                 f"got {self.mode_band!r}")
        object.__setattr__(self, "mode_band", band)
        trust = DEFAULT_TRUST_REGION_FACTOR * self.approach_margin \
            if self.trust_region is None else self.trust_region
        object.__setattr__(self, "trust_region", require_range(
            "trust_region", trust, self.approach_margin, 1.0, low_open=True, high_open=True))
        require_range("fallback_step", self.fallback_step, self.tolerance, self.trust_region,
                      low_open=True)
        require_int("max_fallback_probes", self.max_fallback_probes, minimum=1)
        require_int("max_remeasurements", self.max_remeasurements, minimum=1)
        require_range("mode_tolerance", self.mode_tolerance, 0.0, 1.0,
                      low_open=True, high_open=True)

    @property
    def subcritical(self) -> bool:
        """True when the design jumps at the onset (destabilizing cubic, ``beta < 0``)."""
        return self.beta < 0

    @property
    def direction(self) -> float:
        """+1 or -1: the sign of the steps towards the boundary."""
        return math.copysign(1.0, self.a_step)


#: Default length of a probe's kick (time units): the scheduler node's
#: ``kick_duration``, DEFAULT_KICK_SAMPLES samples at the default h = 0.0005.
DEFAULT_KICK_DURATION = 0.01


def sampled_sweep_config(period: float, kick_duration: float = DEFAULT_KICK_DURATION,
                         **fields) -> SweepConfig:
    """The sweep's configuration for a plant with control period ``period``.

    The kick lasts ``kick_duration`` rounded to whole samples (at least one),
    so its impulse does not depend on ``h``; ``fields`` are the other
    :class:`SweepConfig` fields. The scheduler node and ``bifmorph campaign``
    both build their configuration here.
    """
    period = require_positive("period", period)
    samples = max(1, round(require_positive("kick_duration", kick_duration) / period))
    return SweepConfig(**{**fields, "kick_samples": samples})


# -- events ------------------------------------------------------------------------------


@dataclass(frozen=True)
class GainsCommand:
    """Gains for the controller, with an optional kick of ``kick_samples`` samples."""

    a: float
    b: float
    beta: float
    gamma: float
    force_limit: float
    enabled: bool
    kick_force: float = 0.0
    kick_samples: int = 0

    def law(self) -> FeedbackLaw:
        """The feedback law these gains describe."""
        return FeedbackLaw(self.a, self.b, self.beta, self.gamma, self.force_limit)


@dataclass(frozen=True)
class PhaseChange:
    """The scheduler entered ``phase`` (one of :data:`PHASES`)."""

    phase: str
    message: str


@dataclass(frozen=True)
class MeasuredBoundaryPoint:
    """A boundary point located by a sweep.

    Attributes
    ----------
    a, b : float
        The onset: for ``'margin'`` the zero of the growth rate interpolated
        in the final bracket; for ``'ramp'`` the level at which the jump was seen.
    a_lower, a_upper : float
        Bracket of the onset (``a_lower <= a_upper``).
    confidence_level : float
        Probability that the bracket holds the onset, from the growth rates
        at its ends and their errors; NaN for the ramp (whose bracket is
        biased by slow passage, not random).
    frequency : float
        Frequency of the critical mode at the onset (rad per time unit).
    amplitude : float
        Peak ``|w|`` of the limit cycle after the onset (the jump), or of the
        last confirmation probe when there was no jump.
    subcritical : bool
        True when a jump to a large limit cycle was observed.
    confirmed : bool
        True when the confirmation agreed with the bracket.
    strategy : str
    probes : int
        Dwell probes (or ramp levels) used.
    sim_time : float
        Simulated time from the start of this ``b`` to the point (recovery excluded).
    """

    a: float
    b: float
    a_lower: float
    a_upper: float
    confidence_level: float
    frequency: float
    amplitude: float
    subcritical: bool
    confirmed: bool
    strategy: str
    probes: int
    sim_time: float


@dataclass(frozen=True)
class BoundaryFound:
    """A new boundary point."""

    point: MeasuredBoundaryPoint


@dataclass(frozen=True)
class Progress:
    """A line for the node's log."""

    message: str


Event = GainsCommand | PhaseChange | BoundaryFound | Progress


@dataclass(frozen=True)
class SweepStatus:
    """A snapshot of the scheduler (:meth:`SweepScheduler.status`)."""

    phase: str
    a: float | None
    b: float | None
    bracket: tuple[float | None, float | None]
    predicted_a: float | None
    growth_rate: float | None
    frequencies: tuple[float, ...]
    probes: int
    points: int
    sim_time: float | None


@dataclass
class _Probe:
    a: float
    growth_rate: float
    error: float
    frequency: float
    pair: tuple[ModeEstimate, ...]
    peak: float
    residue: float = 0.0  # peak |w| over the window's last RESIDUE_FRACTION


@dataclass
class _Dwell:
    """One dwell: gains sent at ``start``; the window after ``settle`` is recorded."""

    a: float
    duration: float
    start: float | None = None
    times: list = field(default_factory=list)
    w: list = field(default_factory=list)
    slope: list = field(default_factory=list)


class SweepScheduler:
    """The sweep state machine (see the module notes).

    Parameters
    ----------
    config : SweepConfig

    Call :meth:`start`, then :meth:`on_sample` for every sensor sample; act
    on the returned events in order.
    """

    def __init__(self, config: SweepConfig):
        if not isinstance(config, SweepConfig):
            raise ParameterError(f"config must be a SweepConfig, got {type(config).__name__}")
        self.config = config
        self.reset()

    # -- control -------------------------------------------------------------------

    def reset(self) -> None:
        """Back to ``idle``, forgetting the points found."""
        self.phase = "idle"
        self.points: list[MeasuredBoundaryPoint] = []
        self._queue: list[float] = []
        self._b: float | None = None
        self._a: float | None = None
        self._time: float | None = None
        self._period: float | None = None
        self._b_start: float | None = None
        self._dwell: _Dwell | None = None
        self._probes: list[_Probe] = []
        self._lower: _Probe | None = None
        self._upper: _Probe | None = None
        self._kept_side = 0
        self._predicted: float | None = None
        self._measured = 0  # dwell probes of this b, rejected fits included
        self._suspect: _Probe | None = None  # the last rejected fit, to be outvoted
        self._remeasured = 0
        self._fallback: str | None = None  # why the sweep ramps, once it does
        self._detector: JumpDetector | None = None
        self._jump_time: float | None = None
        self._onset: float | None = None
        self._last_step: int | None = None
        self._recovery_start: float | None = None
        self._confirm_start: float | None = None
        self._after_rest: tuple[float, str] | None = None  # the dwell and phase to resume
        self._needs_rest = False
        self._rest_block = 1
        self._enabled = False
        self._rest_peak = 0.0
        self._rest_count = 0
        self._rest_peaks = []
        self._ramp_level = 0

    def start(self, b_values=None) -> list[Event]:
        """Begin a sweep over ``b_values`` (default: the config's).

        Returns the first events (the first gains). Points found by earlier
        sweeps stay in :attr:`points`; :meth:`reset` clears them.
        """
        values = self.config.b_values if b_values is None else \
            require_sorted_finite("b_values", b_values)
        points = self.points
        self.reset()
        self.points = points
        self._queue = list(values)
        return self._next_b([])

    def stop(self) -> list[Event]:
        """Abort the sweep now: cut the feedback."""
        if self.phase in ("done", "aborted", "idle"):
            return []
        events = [self._cut()]
        self._enter("aborted", "stopped on request", events)
        return events

    def restart_current(self) -> list[Event]:
        """Measure the current ``b`` again from the start, e.g. after a plant fault.

        The feedback is cut and the plant brought to rest first, exactly as
        between two ``b`` values; the probes of the interrupted ``b`` are dropped.
        """
        if self.phase in ("idle", "done", "aborted") or self._b is None:
            return []
        self._queue.insert(0, self._b)
        self._dwell = None
        events: list[Event] = [self._cut()]
        self._enter("recovering", f"b={self._b:g}: restarting after a plant fault", events)
        self._reset_rest()
        return events

    def status(self) -> SweepStatus:
        """Phase, gains, bracket, prediction and the last measurement."""
        last = self._probes[-1] if self._probes else None
        return SweepStatus(
            phase=self.phase, a=self._a, b=self._b,
            bracket=(self._lower.a if self._lower else None,
                     self._upper.a if self._upper else None),
            predicted_a=self._predicted,
            growth_rate=last.growth_rate if last else None,
            frequencies=tuple(m.frequency for m in last.pair) if last else (),
            probes=self._measured if self.config.strategy == "margin" else self._ramp_level,
            points=len(self.points),
            sim_time=None if self._b_start is None or self._time is None
            else self._time - self._b_start)

    # -- the sample callback -------------------------------------------------------------

    def on_sample(self, step: int, sim_time: float, displacement: float,
                  slope: float) -> list[Event]:
        """Feed one sensor sample; returns the events it causes (often none).

        Parameters
        ----------
        step : int
            Sample index; a sample not newer than the last one is ignored
            (duplicated or out of order over the transport).
        sim_time : float
            Its simulated time: every duration of the sweep is measured on it.
        displacement, slope : float
            The two sensor outputs ``w(x_s)``, ``w'(x_s)``.
        """
        if self.phase in ("idle", "done", "aborted"):
            return []
        if self._last_step is not None and step <= self._last_step:
            return []
        self._last_step = step
        if self._time is not None and self._period is None and sim_time > self._time:
            self._period = sim_time - self._time
        self._time = sim_time
        if self._b_start is None:
            self._b_start = sim_time
        events: list[Event] = []
        if not (math.isfinite(displacement) and math.isfinite(slope)) or \
                abs(displacement) >= self.config.amplitude_limit:
            self._on_limit(displacement, events)
            return events
        if self.phase == "recovering":
            self._recover(displacement, events)
        elif self.phase == "confirming" and self.config.subcritical:
            self._confirm_jump(displacement, events)
        elif self.config.strategy == "ramp":
            self._ramp(displacement, events)
        else:
            dwell = self._record(sim_time, displacement, slope)
            if dwell is not None:
                self._on_probe(dwell, events)
        return events

    # -- dwell bookkeeping -----------------------------------------------------------------

    def _command(self, a: float, *, kick: bool = True, kick_scale: float = 1.0) -> GainsCommand:
        self._a = a
        self._enabled = True
        c = self.config
        return GainsCommand(a, self._b, c.beta, c.gamma, c.force_limit, True,
                            kick_scale * c.kick_force if kick else 0.0,
                            c.kick_samples if kick else 0)

    def _begin_dwell(self, a: float, duration: float, events: list[Event]) -> None:
        needs_rest, self._needs_rest = self._needs_rest, False
        if needs_rest and self.phase in ("approaching", "bisecting"):
            events.append(Progress(
                f"b={self._b:g}: the last probe ended above {PROBE_RESIDUE_FRACTION:g} x "
                f"jump_amplitude: back to rest before probing a={a:.6g}"))
            self._begin_after_rest(a, events)
            return
        events.append(self._command(a))
        self._dwell = _Dwell(a, duration, start=self._time)

    def _record(self, t: float, w: float, slope: float) -> _Dwell | None:
        """Store a sample of the running dwell; returns the dwell once complete.

        The window is complete when it spans ``duration`` from its own first
        sample, not from when the gains were sent: samples answered with the
        previous gains never arrive here (the scheduler node holds them back),
        so a controller slow to take new gains would otherwise leave a window
        of a few samples.
        """
        dwell = self._dwell
        if dwell.start is None:
            dwell.start = t
        if t - dwell.start < self.config.settle:
            return None
        if dwell.times and self._period and t - dwell.times[-1] > 1.5 * self._period:
            # samples were lost: the window must be uniform, so start it again here
            for column in (dwell.times, dwell.w, dwell.slope):
                column.clear()
        dwell.times.append(t)
        dwell.w.append(w)
        dwell.slope.append(slope)
        if t - dwell.times[0] < dwell.duration:
            return None
        self._dwell = None
        return dwell

    def _measure(self, dwell: _Dwell) -> _Probe:
        t = np.asarray(dwell.times)
        y = np.column_stack([dwell.w, dwell.slope])
        # the bootstrap errors only matter where the sign of the growth rate is in doubt
        bootstrap = 0 if self.phase == "approaching" else BOOTSTRAP_REPLICATES
        modes = estimate_modes(t, y, count=2, band=self.config.mode_band, bootstrap=bootstrap)
        peak = float(np.max(np.abs(y[:, 0])))
        end = max(1, int(RESIDUE_FRACTION * len(t)))
        residue = float(np.max(np.abs(y[-end:, 0])))
        if not modes:
            return _Probe(dwell.a, math.nan, math.inf, math.nan, (), peak, residue)
        critical = max(modes, key=lambda m: m.growth_rate)
        error = math.hypot(critical.growth_rate_error, GROWTH_RATE_ERROR_FLOOR)
        return _Probe(dwell.a, critical.growth_rate, error, critical.frequency, modes, peak,
                      residue)

    # -- margin strategy -------------------------------------------------------------------

    def _on_probe(self, dwell: _Dwell, events: list[Event]) -> None:
        probe = self._measure(dwell)
        self._measured += 1
        self._needs_rest = probe.residue >= PROBE_RESIDUE_FRACTION * self.config.jump_amplitude
        if not math.isfinite(probe.growth_rate):
            events.append(Progress(f"b={self._b:g}: no mode found at a={probe.a:.6g}; "
                                   f"probing again"))
            if self._out_of_probes():
                self._give_up("no modes in the records", events)
            else:
                self._begin_dwell(probe.a, self.config.dwell, events)
            return
        reason = self._distrust(probe, events)
        if reason is not None:
            self._reject(probe, reason, events)
            return
        self._suspect, self._remeasured = None, 0
        self._probes.append(probe)
        if self._sign_probability(probe) >= math.sqrt(self.config.confidence_level):
            if probe.growth_rate < 0:
                if self._lower is None or self._ahead(probe.a, self._lower.a):
                    self._lower = probe
                    self._kept_side = self._kept_side + 1 if self._kept_side > 0 else 1
            elif self._upper is None or self._ahead(self._upper.a, probe.a):
                self._upper = probe
                self._kept_side = self._kept_side - 1 if self._kept_side < 0 else -1
        events.append(Progress(
            f"b={self._b:g} {self.phase}: a={probe.a:.6g} growth rate {probe.growth_rate:+.5f} "
            f"+- {probe.error:.1e}, modes "
            + ", ".join(f"{m.frequency:.3f}/{m.growth_rate:+.4f}" for m in probe.pair)))
        if self.phase == "approaching":
            self._approach(probe, events)
        elif self.phase == "bisecting":
            self._bisect(events)
        else:  # confirming a supercritical onset: the growth rate past the bracket
            self._confirm_growth(probe, events)

    def _out_of_probes(self) -> bool:
        c = self.config
        budget = c.max_probes + (c.max_fallback_probes if self._fallback is not None else 0)
        return self._measured >= budget

    def _distrust(self, probe: _Probe, events: list[Event]) -> str | None:
        """Why the fit of ``probe`` breaks a safeguard (:mod:`.sweep_safeguards`); None if not.

        Approach: its pair must continue the last accepted pair, unless this is
        the re-measurement of a rejected fit and agrees with it (two against one:
        the earlier point was the outlier, and is dropped). Bisection: its
        least-damped mode must be one of the stable side's pair.
        """
        c = self.config
        if self.phase == "bisecting":
            reference = self._lower.pair if self._lower is not None else ()
            return mode_mismatch(reference, probe.frequency, tolerance=c.mode_tolerance)
        if self.phase != "approaching" or not self._probes:
            return None
        reference = self._probes[-1]
        reason = pair_discontinuity(reference.pair, probe.pair,
                                    frequency_tolerance=c.mode_tolerance)
        if reason is None:
            return None
        suspect = self._suspect
        if suspect is None or pair_discontinuity(
                suspect.pair, probe.pair, frequency_tolerance=c.mode_tolerance) is not None:
            return reason
        self._probes.remove(reference)
        if self._lower is reference:
            self._lower = None
        if self._upper is reference:
            self._upper = None
        events.append(Progress(
            f"b={self._b:g}: two fits at a={probe.a:.6g} agree; the point at "
            f"a={reference.a:.6g} was the outlier and is dropped"))
        return None

    def _reject(self, probe: _Probe, reason: str, events: list[Event]) -> None:
        """Measure again at the same ``a``; after repeated failure ramp, or give up."""
        c = self.config
        if self._remeasured < c.max_remeasurements and not self._out_of_probes():
            self._remeasured += 1
            self._suspect = probe
            events.append(Progress(
                f"b={self._b:g} {self.phase}: fit at a={probe.a:.6g} rejected, {reason}; "
                f"measuring again ({self._remeasured}/{c.max_remeasurements})"))
            self._begin_dwell(probe.a, c.dwell, events)
            return
        self._suspect, self._remeasured = None, 0
        reason = f"{reason} at a={probe.a:.6g}, {c.max_remeasurements + 1} fits in a row"
        if self._fallback is None and self._lower is not None:
            self._start_fallback(reason, events)
        else:
            self._give_up(reason, events)

    def _start_fallback(self, reason: str, events: list[Event]) -> None:
        """Ramp from the last stable ``a`` in steps of ``fallback_step`` of ``|a|``."""
        c = self.config
        self._fallback = reason
        self._predicted = None  # refuted or unusable: no root estimate leans on it again
        events.append(Progress(
            f"b={self._b:g}: falling back to a ramp in steps of {c.fallback_step:.2%} of |a| "
            f"from the last stable a={self._lower.a:.6g}: {reason}"))
        if self.phase != "bisecting":
            self._enter("bisecting", f"fallback ramp from a={self._lower.a:.6g}", events)
        self._bisect(events)

    @staticmethod
    def _sign_probability(probe: _Probe) -> float:
        """Probability that the sign of the measured growth rate is right."""
        return _normal_cdf(abs(probe.growth_rate) / max(probe.error, 1e-12))

    def _ahead(self, a: float, than: float) -> bool:
        """True if ``a`` lies further towards the boundary than ``than``."""
        return (a - than) * self.config.direction > 0

    def _approach(self, probe: _Probe, events: list[Event]) -> None:
        c = self.config
        if self._upper is not None:
            if self._lower is None:  # started past the boundary: step back
                events.append(Progress(f"b={self._b:g}: a={probe.a:.6g} is already unstable; "
                                       f"stepping back"))
                self._begin_after_rest(probe.a - c.a_step, events)
                return
            self._enter("bisecting", "the approach crossed the boundary", events)
            self._bisect(events)
            return
        approach = [p for p in self._probes if len(p.pair) == 2]
        self._predicted = None
        if len(approach) >= 2:
            recent = approach[-4:]
            try:
                prediction = flutter_margin_prediction(
                    [p.a for p in recent], [p.pair for p in recent])
            except ConvergenceError:
                prediction = None
            if prediction is not None:
                self._predicted = prediction.a
        last = probe.a
        if self._predicted is not None and len(approach) >= c.approach_points:
            distance = abs(self._predicted - last) / abs(self._predicted)
            if distance <= c.trust_region:
                events.append(Progress(f"b={self._b:g}: flutter margin predicts the onset "
                                       f"at a={self._predicted:.6g}"))
                self._enter("bisecting", f"straddling the predicted onset a={self._predicted:.6g}",
                            events)
                # first probe just short of the prediction; the next one closes the bracket
                offset = STRADDLE * c.tolerance * abs(self._predicted)
                self._begin_dwell(self._predicted - c.direction * offset, c.dwell, events)
                return
        if self._out_of_probes():
            self._give_up("the approach did not reach the boundary", events)
            return
        step = c.a_step
        if self._predicted is not None:
            target = self._predicted - c.direction * c.approach_margin * abs(self._predicted)
            step = c.direction * min(abs(target - last), abs(c.a_step))
        self._begin_dwell(last + step, c.dwell, events)

    def _bisect(self, events: list[Event]) -> None:
        c = self.config
        lo, hi = self._lower, self._upper
        if lo is not None and hi is not None and \
                abs(hi.a - lo.a) <= c.tolerance * max(abs(lo.a), abs(hi.a)):
            self._bracketed(events)
            return
        if self._out_of_probes():
            self._give_up("the probe budget ran out before the tolerance", events)
            return
        if hi is None and lo is not None and self._fallback is None and (
                self._predicted is None or not self._ahead(self._predicted, lo.a)):
            self._start_fallback(
                "the flutter-margin prediction was not confirmed: "
                f"a={lo.a:.6g} at or past it is stable", events)
            return
        self._begin_dwell(self._next_probe(), c.dwell, events)

    def _root_estimate(self) -> float | None:
        """The best estimate of the onset from the probes so far.

        The secant through the two probes with the smallest ``|growth rate|``
        when they lie within :data:`SECANT_SPAN` tolerances of each other (the
        growth rate is close to linear there); otherwise the flutter-margin
        prediction, since the growth rate bends sharply within ~1 % of the
        onset and a secant from far points overshoots.
        """
        finite = [p for p in self._probes if math.isfinite(p.growth_rate)]
        near = sorted(finite, key=lambda p: abs(p.growth_rate))[:2]
        root = None
        if len(near) == 2 and near[0].growth_rate != near[1].growth_rate:
            p, q = near
            if abs(q.a - p.a) <= SECANT_SPAN * self.config.tolerance * abs(p.a):
                root = p.a - p.growth_rate * (q.a - p.a) / (q.growth_rate - p.growth_rate)
            elif self._predicted is None:
                root = p.a - p.growth_rate * (q.a - p.a) / (q.growth_rate - p.growth_rate)
            else:
                root = self._predicted
        return root if root is not None and math.isfinite(root) else None

    def _next_probe(self) -> float:
        """Where to probe next: close the bracket to the tolerance with confident ends.

        The root is estimated by the secant through the probes nearest it
        (safeguarded: inside a known bracket, else Illinois regula falsi on
        its ends, bisection when that stalls). A probe meant to close the
        bracket from one side is put as far from the root as the tolerance
        allows, so its growth rate is as large, and its sign as sure, as possible.
        """
        c = self.config
        d = c.direction
        lo, hi = self._lower, self._upper
        root = self._root_estimate()
        if lo is not None and hi is not None:
            low, high = sorted((lo.a, hi.a))
            guard = BRACKET_GUARD * (high - low)
            if abs(self._kept_side) >= 3:  # one end kept three times: bisect
                return 0.5 * (lo.a + hi.a)
            if root is None or not low + guard <= root <= high - guard:
                s_lo, s_hi = lo.growth_rate, hi.growth_rate
                if self._kept_side >= 2:  # lower end replaced twice: the upper one is stale
                    s_hi /= 2 ** (self._kept_side - 1)
                elif self._kept_side <= -2:
                    s_lo /= 2 ** (-self._kept_side - 1)
                root = lo.a - s_lo * (hi.a - lo.a) / (s_hi - s_lo)
        elif root is None:
            known = lo if lo is not None else hi
            root = known.a + (c.a_step if lo is not None else -c.a_step) * 0.1
        span = c.tolerance * abs(root)
        up = root + d * PROBE_OVERSHOOT * span
        if lo is not None and self._ahead(lo.a + d * CLOSE_FRACTION * span, up):
            up = lo.a + d * CLOSE_FRACTION * span
        down = root - d * PROBE_OVERSHOOT * span
        if hi is not None and self._ahead(down, hi.a - d * CLOSE_FRACTION * span):
            down = hi.a - d * CLOSE_FRACTION * span
        if hi is None:
            if lo is None:
                return up
            if self._fallback is not None:
                last = self._probes[-1].a  # past lo when its sign was in doubt
                base = last if self._ahead(last, lo.a) else lo.a
                return fallback_probe(base, c.fallback_step, d)
            bound = fallback_probe(lo.a, c.trust_region, d)
            if not self._ahead(up, lo.a):
                up = lo.a + d * CLOSE_FRACTION * span
            return bound if self._ahead(up, bound) else up
        if lo is None:
            return down
        # both ends known but too far apart: the side that leaves the narrower bracket
        candidate = down if abs(hi.a - down) <= abs(up - lo.a) else up
        low, high = sorted((lo.a, hi.a))
        guard = BRACKET_GUARD * (high - low)
        return min(max(candidate, low + guard), high - guard)

    def _bracketed(self, events: list[Event]) -> None:
        c = self.config
        lo, hi = self._lower, self._upper
        mismatch = mode_mismatch(lo.pair, hi.frequency, tolerance=c.mode_tolerance)
        if mismatch is not None:  # a point needs one mode on both sides of its bracket
            self._give_up(f"the bracket's unstable end is another mode: {mismatch}", events)
            return
        low, high = sorted((lo.a, hi.a))
        self._onset = self._root_estimate()
        if self._onset is None or not low <= self._onset <= high:
            self._onset = lo.a - lo.growth_rate * (hi.a - lo.a) / (hi.growth_rate - lo.growth_rate)
        events.append(Progress(
            f"b={self._b:g}: onset bracketed in [{lo.a:.6g}, {hi.a:.6g}], "
            f"interpolated a={self._onset:.6g}"))
        a_confirm = hi.a + c.direction * c.confirm_offset * abs(hi.a)
        if c.subcritical:
            self._enter("confirming", f"waiting for the jump at a={a_confirm:.6g}", events)
            events.append(self._command(a_confirm, kick_scale=c.confirm_kick_scale))
            self._confirm_start = self._time
            # the jump is measured against the small responses of the bracketing probes
            self._detector = JumpDetector(self._block_samples(hi.frequency),
                                          min_amplitude=c.jump_amplitude,
                                          reference=max(lo.peak, hi.peak))
            self._jump_time = None
        else:
            self._enter("confirming", f"measuring the growth rate at a={a_confirm:.6g}", events)
            self._begin_dwell(a_confirm, c.dwell, events)

    def _block_samples(self, frequency: float) -> int:
        period = self._period or 1.0
        if not (math.isfinite(frequency) and frequency > 0):
            return 1
        return max(1, int(round(2 * math.pi / frequency / period)))

    def _confidence(self) -> float:
        lo, hi = self._lower, self._upper
        tiny = 1e-12
        z_lo = -lo.growth_rate / max(lo.error, tiny)
        z_hi = hi.growth_rate / max(hi.error, tiny)
        return float(_normal_cdf(z_lo) * _normal_cdf(z_hi))

    def _point(self, *, amplitude: float, subcritical: bool, confirmed: bool,
               frequency: float) -> MeasuredBoundaryPoint:
        lo, hi = self._lower, self._upper
        low, high = sorted((lo.a, hi.a))
        return MeasuredBoundaryPoint(
            a=self._onset, b=self._b, a_lower=low, a_upper=high,
            confidence_level=self._confidence(), frequency=frequency, amplitude=amplitude,
            subcritical=subcritical, confirmed=confirmed, strategy="margin",
            probes=self._measured, sim_time=self._time - self._b_start)

    def _confirm_jump(self, w: float, events: list[Event]) -> None:
        c = self.config
        detector = self._detector
        if self._time - self._confirm_start < c.settle:
            return
        detector.update(w)
        if detector.fired and self._jump_time is None:
            self._jump_time = self._time
            events.append(Progress(f"b={self._b:g}: jump to |w|={detector.amplitude:.3g} "
                                   f"after {self._time - self._confirm_start:.3g} time units"))
        peaks = detector.block_peaks
        if self._jump_time is not None:
            settled = len(peaks) >= 3 and abs(peaks[-1] - peaks[-2]) <= 0.02 * peaks[-1] \
                and abs(peaks[-2] - peaks[-3]) <= 0.02 * peaks[-1]
            if settled or self._time - self._jump_time >= c.confirm_duration:
                self._finish_point(self._point(
                    amplitude=peaks[-1], subcritical=True, confirmed=True,
                    frequency=self._upper.frequency), events)
        elif self._time - self._confirm_start >= c.confirm_duration:
            events.append(Progress(f"b={self._b:g}: no jump within {c.confirm_duration:g} "
                                   f"time units past the bracket"))
            self._finish_point(self._point(
                amplitude=detector.amplitude, subcritical=False, confirmed=False,
                frequency=self._upper.frequency), events)

    def _confirm_growth(self, probe: _Probe, events: list[Event]) -> None:
        confirmed = probe.growth_rate > 0
        if not confirmed:
            events.append(Progress(f"b={self._b:g}: growth rate {probe.growth_rate:+.5f} past "
                                   f"the bracket is not positive"))
        amplitude = max((m.amplitudes[0] for m in probe.pair), default=0.0)
        self._finish_point(self._point(
            amplitude=amplitude, subcritical=False, confirmed=confirmed,
            frequency=self._upper.frequency), events)

    def _finish_point(self, point: MeasuredBoundaryPoint, events: list[Event]) -> None:
        self.points.append(point)
        events.append(BoundaryFound(point))
        events.append(Progress(
            f"b={point.b:g}: boundary point a={point.a:.6g} in [{point.a_lower:.6g}, "
            f"{point.a_upper:.6g}] after {point.sim_time:.3g} time units, {point.probes} probes"))
        self._start_recovery(events)

    def _give_up(self, reason: str, events: list[Event]) -> None:
        events.append(Progress(f"b={self._b:g}: no boundary point ({reason})"))
        self._start_recovery(events)

    # -- ramp strategy -------------------------------------------------------------------------

    def _ramp(self, w: float, events: list[Event]) -> None:
        c = self.config
        if self._dwell.start is None:
            self._dwell.start = self._time
        if self._detector is None:
            self._detector = JumpDetector(self._block_samples(NOMINAL_FREQUENCY),
                                          min_amplitude=c.jump_amplitude)
        elapsed = self._time - self._dwell.start
        if elapsed >= c.settle:
            self._detector.update(w)
        if self._detector.fired:
            a = self._dwell.a
            previous = a - c.ramp_step
            low, high = sorted((previous, a))
            point = MeasuredBoundaryPoint(
                a=a, b=self._b, a_lower=low, a_upper=high, confidence_level=math.nan,
                frequency=math.nan, amplitude=self._detector.amplitude,
                subcritical=c.subcritical, confirmed=True, strategy="ramp",
                probes=self._ramp_level, sim_time=self._time - self._b_start)
            self._onset = a
            self._finish_point(point, events)
        elif elapsed >= c.settle + c.ramp_dwell:
            if self._ramp_level >= c.max_ramp_levels:
                self._give_up("the ramp ended without a jump", events)
                return
            self._ramp_level += 1
            self._begin_dwell(self._dwell.a + c.ramp_step, c.ramp_dwell, events)

    # -- recovery and the next b ---------------------------------------------------------------

    def _start_recovery(self, events: list[Event]) -> None:
        c = self.config
        if c.recovery == "cut" or self._onset is None:
            events.append(self._cut())
        else:
            a = self._onset - c.direction * c.recovery_margin * abs(self._onset)
            events.append(self._command(a, kick=False))
        self._enter("recovering", f"back to rest (|w| < {c.rest_amplitude:g})", events)
        self._reset_rest()

    def _reset_rest(self) -> None:
        self._recovery_start = self._time
        self._rest_peak, self._rest_count = 0.0, 0
        self._rest_peaks: list[float] = []
        self._after_rest = None
        # rest is judged on the peak |w| over blocks of one flutter period
        self._rest_block = self._block_samples(
            self._upper.frequency if self._upper else NOMINAL_FREQUENCY)

    def _begin_after_rest(self, a: float, events: list[Event]) -> None:
        """Recover, then resume the phase at a dwell at ``a`` (stepping back, residue)."""
        phase = self.phase
        self._start_recovery(events)
        self._after_rest = (a, phase)

    def _recover(self, w: float, events: list[Event]) -> None:
        c = self.config
        if self._recovery_start is None:  # entered before the first sample (restart_current)
            self._recovery_start = self._time
        self._rest_peak = max(self._rest_peak, abs(w))
        self._rest_count += 1
        if self._rest_count < self._rest_block:
            if self._time - self._recovery_start <= c.recovery_timeout:
                return
            if self._enabled:  # 'fold': the cycle survives, the fold lies further out
                events.append(self._cut())
                events.append(Progress(
                    f"still oscillating {c.recovery_timeout:g} time units after moving to "
                    f"a={self._a:.6g} (the fold lies further out): feedback cut"))
                self._recovery_start = self._time
                return
            self._enter("aborted", f"the plant did not come to rest within "
                        f"{c.recovery_timeout:g} time units", events)
            return
        peak, self._rest_peak, self._rest_count = self._rest_peak, 0.0, 0
        peaks = self._rest_peaks
        peaks.append(peak)
        # with sensor noise |w| never gets below rest_amplitude: once the feedback is
        # cut the free decay (e^(-tau/2), the aerodynamic damping) must still show over
        # NOISE_FLOOR_BLOCKS periods, so a peak that stopped falling is the noise floor
        n = NOISE_FLOOR_BLOCKS
        at_noise_floor = (not self._enabled and len(peaks) >= 2 * n
                          and max(peaks[-n:]) < c.jump_amplitude
                          and max(peaks[-n:]) >= NOISE_FLOOR_RATIO * max(peaks[-2 * n:-n]))
        if peak >= c.rest_amplitude and not at_noise_floor:
            return
        events.append(Progress(f"at rest after {self._time - self._recovery_start:.3g} "
                               f"time units of recovery"))
        if self._after_rest is not None:
            (a, phase), self._after_rest = self._after_rest, None
            self._enter(phase, f"b={self._b:g}: {phase} again from a={a:.6g}", events)
            self._begin_dwell(a, c.dwell, events)
            return
        self._next_b(events)

    def _next_b(self, events: list[Event]) -> list[Event]:
        c = self.config
        if not self._queue:
            self._enter("done", f"sweep finished: {len(self.points)} boundary points", events)
            return events
        self._b = self._queue.pop(0)
        self._b_start = self._time
        self._probes = []
        self._lower = self._upper = None
        self._kept_side = 0
        self._predicted = self._onset = None
        self._measured, self._suspect, self._remeasured, self._fallback = 0, None, 0, None
        self._needs_rest = False
        self._ramp_level = 0
        self._enter("approaching", f"b={self._b:g}: approaching from a={c.a_start:.6g} "
                    f"({c.strategy})", events)
        if c.strategy == "ramp":
            self._detector = None  # built on the first sample, once the period is known
            self._ramp_level = 1
            self._begin_dwell(c.a_start, c.ramp_dwell, events)
        else:
            self._begin_dwell(c.a_start, c.dwell, events)
        return events

    # -- safety ----------------------------------------------------------------------------------

    def _cut(self) -> GainsCommand:
        c = self.config
        self._enabled = False
        return GainsCommand(self._a if self._a is not None else 0.0,
                            self._b if self._b is not None else 0.0,
                            c.beta, c.gamma, c.force_limit, False)

    def _on_limit(self, w: float, events: list[Event]) -> None:
        c = self.config
        if self.phase == "recovering" and not self._enabled:
            self._recover(w, events)  # already cut: the limit cycle is still decaying
            return
        events.append(self._cut())
        message = f"|w| = {abs(w):.3g} reached the limit {c.amplitude_limit:g}: feedback cut"
        events.append(Progress(message))
        if c.on_limit == "abort":
            self._enter("aborted", message, events)
            return
        self._enter("recovering", message + "; recovering, then the next b", events)
        self._reset_rest()

    def _enter(self, phase: str, message: str, events: list[Event]) -> None:
        if phase == "bisecting":
            self._kept_side = 0
        self.phase = phase
        events.append(PhaseChange(phase, message))


def _normal_cdf(z: float) -> float:
    return 0.5 * math.erfc(-z / math.sqrt(2.0))


def run_sweep(scheduler: SweepScheduler, simulation, *, max_time: float,
              b_values=None, gains_lead: int = DEFAULT_GAINS_LEAD) -> list[Event]:
    """Drive ``scheduler`` against a :class:`.loop_simulation.SampledLoopSimulation`.

    The same semantics as the node set in lockstep: each sample is shown to
    the scheduler before the controller answers it; gains decided on sample
    k answer the samples from k + 1 + ``gains_lead`` on, and the samples
    before that (answered with the old gains) are shown only if ``|w|``
    reaches the amplitude limit (the scheduler node's rule), so this path and
    the nodes give the same points.

    Parameters
    ----------
    scheduler : SweepScheduler
    simulation : SampledLoopSimulation
    max_time : float
        Simulated time after which the run stops even if the sweep has not finished.
    b_values : sequence of float, optional
        Passed to :meth:`SweepScheduler.start`.
    gains_lead : int
        Samples between a decision and the first sample its gains answer (the
        scheduler node's ``gains_lead``).

    Returns
    -------
    list of Event
        Every event, in order.
    """
    require_positive("max_time", max_time)
    require_int("gains_lead", gains_lead, minimum=0)
    log: list[Event] = []
    start_step = simulation.step_count
    # decided on the first sample, as by the node's autostart
    scheduled = [(start_step + 1 + gains_lead, scheduler.start(b_values))]
    log.extend(scheduled[0][1])
    active_from = start_step + 1 + gains_lead
    end = simulation.time + max_time
    while True:
        step = simulation.step_count
        y1, y2 = simulation.read()
        while scheduled and scheduled[0][0] <= step:
            for event in scheduled.pop(0)[1]:
                if isinstance(event, GainsCommand):
                    simulation.set_gains(event.law(), enabled=event.enabled,
                                         kick_force=event.kick_force,
                                         kick_samples=event.kick_samples)
        events = []
        if step >= active_from or abs(y1) >= scheduler.config.amplitude_limit:
            events = scheduler.on_sample(step, simulation.time, y1, y2)
        log.extend(events)
        if any(isinstance(event, GainsCommand) for event in events):
            active_from = step + 1 + gains_lead
            scheduled.append((active_from, events))
        if scheduler.phase in ("done", "aborted") or simulation.time >= end:
            return log
        simulation.advance(y1, y2)
