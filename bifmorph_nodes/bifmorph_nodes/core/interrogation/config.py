"""The sweep's configuration: strategies, tolerances, kicks, limits and their defaults."""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..analysis.criticality import DEFAULT_BETA, DEFAULT_FORCE_LIMIT, DEFAULT_GAMMA
from ..validation import (
    ParameterError,
    require_choice,
    require_int,
    require_positive,
    require_range,
    require_real,
    require_sorted_finite,
)
from .safeguards import (
    DEFAULT_FALLBACK_PROBES,
    DEFAULT_FALLBACK_STEP,
    DEFAULT_REMEASUREMENTS,
    DEFAULT_TRUST_REGION_FACTOR,
    MODE_FREQUENCY_TOLERANCE,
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


#: Probes under sensor noise (:mod:`..analysis.fed_back_noise`): a record whose
#: white noise on ``w`` exceeds NOISY_RATIO of its peak ``|w|`` puts the sweep in
#: its noisy regime for the rest of the run. Noise-free records measure below
#: 1e-3 (the second differences of the modes themselves); 0.1 % of the cycle
#: amplitude (6.4e-5) on the default kick's ~1.2e-3 is 0.05.
NOISY_RATIO = 0.01


#: In the noisy regime the probing kick is scaled (up to NOISY_KICK_SCALE) so
#: that its response reaches NOISY_KICK_PEAK of ``jump_amplitude`` (3e-3 with
#: the defaults): the fed-back noise's error falls as the kick grows, while the
#: cubic shifts the effective gain by (3/4) |beta| w^2 = 0.05 (0.01 % of a) and the
#: record stays below the rest threshold (PROBE_RESIDUE_FRACTION).
NOISY_KICK_PEAK = 0.15


NOISY_KICK_SCALE = 3.0


#: Dwell of a bisection probe in the noisy regime (time units). Measured on the
#: panel loop (m = 80, h = 0.0005, b = 0, noise 6.4e-5, kicked |w| ~ 3e-3, 12
#: seeds): the growth rate 0.1 % short of the onset scatters by 0.05 over 1.5,
#: 0.015 over 4.5 and 0.014 (0.008 past the onset) over 9 time units; a longer
#: window resolves the close pair (0.5 rad per time unit apart) and the
#: random walk of the fed-back noise averages down.
NOISY_DWELL = 9.0


#: The control period at which NOISY_DWELL was measured. The fed-back noise's
#: growth-rate error grows like sqrt(h / T) (:mod:`..analysis.fed_back_noise`: each
#: sample adds an independent force kick ``a n h``), so at a longer period the
#: noisy dwell is longer in proportion: the same samples, the same error. Measured
#: at h = 0.001 with 9-time-unit dwells (seed-2026 campaign): growth-rate errors
#: ~0.015 against ~0.01 at h = 0.0005, and 84 % of the points within 0.1 %.
NOISY_DWELL_PERIOD = 0.0005


#: The long dwells only where they can reach the tolerance: noise up to this
#: fraction of the (scaled) kicked response. Above it (1 % of the cycle amplitude:
#: 0.2) even 9-time-unit windows leave growth-rate errors of ~0.09 (measured, m =
#: 40), the tolerance is out of reach and long dwells only use up the time; the
#: sweep keeps its dwell and, out of probes, publishes the point unconfirmed.
NOISY_LONG_DWELL_RATIO = 0.05


#: Bracket width in the noisy regime, in tolerances. With growth-rate errors of
#: ~0.01 (h = 0.0005) to ~0.015 (h = 0.001), both ends are sure of their sign
#: (97.5 %) only ~0.4 to ~1 (0.1 % to 0.25 %) from the onset, where the growth
#: rate changes by ~0.05 to ~0.026 per unit of a (measured on the sampled loop's
#: eigenvalues). The point is the zero of a line fitted through all probes near
#: the bracket (:meth:`.bisection.BisectionMixin._regression_root`), refined until
#: its standard error is NOISY_ROOT_ERROR tolerances; the interval holds the
#: bracket and that zero +- its error at the confidence level.
NOISY_TOLERANCE_SCALE = 5.0


#: Standard error of the noisy point (the regression's zero), in tolerances, at
#: which the sweep stops refining it: |error| < tolerance at 99.99 % if the probes'
#: errors were exact; they are estimates, and at a third of the tolerance 5 % of
#: the points still missed it (seed-4243 validation, h = 0.001). Until then it
#: probes again at the zero: growth-rate errors of ~0.01 put one probe's zero
#: ~0.1 % off, and with the bracket's 3-4 probes 7 % of the points missed 0.1 %.
NOISY_ROOT_ERROR = 0.25


#: The regression's standard error needs this many probes near the bracket:
#: with fewer, its chi-square scale has one degree of freedom and says little.
NOISY_ROOT_PROBES = 4


#: Probes the refinement may add beyond ``max_probes`` (per b): with the bracket's
#: own, the 16 of the default budget ran out for 15 % of the points at h = 0.001.
NOISY_REFINEMENT_PROBES = 8


#: A probe's growth rate whose own fit scatters (bootstrap) more than this many
#: times the error the noise explains (the fed-back noise and the floor) did not
#: resolve its pair: it cannot be a bracket's stable end (a growing record is
#: growing whatever the split of its pair). Measured under 0.1 % noise:
#: resolved fits scatter 0.01-7 times that; one that split the flutter mode into
#: 31.63/31.95, both at -0.72 +- 0.35, 0.45 % past the onset, 35 times.
UNRESOLVED_FIT_RATIO = 10.0


#: A probe whose response ends larger than it started, with the linear force
#: ``|a w|`` at SATURATION_FRACTION of ``force_limit`` or more, grew into the
#: saturation; the fit reads the saturated cycle as neutral (measured: growth
#: rates of +-0.01 at 12-27 % past the onset with force_limit = 10 and 1 % noise),
#: so the probe counts as growing at least at its mean rate over the window.
SATURATION_FRACTION = 0.5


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
        (:data:`.safeguards.DEFAULT_FALLBACK_STEP`).
    max_fallback_probes : int
        Probes added to ``max_probes`` once the sweep falls back (>= 1).
    max_remeasurements : int
        Fresh dwells at the same ``a`` after a fit that breaks a safeguard,
        before the sweep falls back (>= 1).
    mode_tolerance : float
        Relative frequency difference within which two fits are the same mode,
        in (0, 1) (:data:`.safeguards.MODE_FREQUENCY_TOLERANCE`).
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
