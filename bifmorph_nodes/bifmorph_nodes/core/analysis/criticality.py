"""Sub- or supercritical? The first Lyapunov coefficient, checked by simulation.

At a Hopf point of the continuous closed loop ``X' = J X + F(X)`` the
nonlinear terms decide what happens past it (Section 3 of the paper). Both
nonlinearities here are odd -- the panel's stretching ``S [int w'^2] w''`` and
the feedback ``beta y^3 - gamma y^5`` -- so there are no quadratic terms at
the origin and Kuznetsov's formula reduces to::

    l1 = Re <p, C(q, q, conj(q))> / (2 omega),   J q = i omega q,
    J^T p = -i omega p,   <q, q> = <p, q> = 1,

with ``C`` the trilinear third-derivative form of ``F``. ``l1 < 0``:
supercritical (a small stable cycle grows like ``sqrt(|a - a_c|)``);
``l1 > 0``: subcritical (an unstable cycle shrinks onto the point and the
state jumps to a large cycle, which exists back to the fold of the cycle
branch). The quintic ``gamma`` and the saturation do not enter ``l1``; they
bound the large cycle and so set the jump and the fold, which are measured by
direct simulation (:func:`limit_cycle_amplitude`, :func:`limit_cycle_fold`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..loop.feedback import FeedbackLaw
from ..validation import (
    ConvergenceError,
    ParameterError,
    require_int,
    require_positive,
    require_range,
    require_real,
)
from .boundary import BoundaryPoint
from .stability import ContinuousLoop, eigenvectors, loop_matrices, require_plant

#: Recommended cubic gain on ``w(x_s)`` for the panel (FeedbackLaw signs: ``beta < 0`` adds
#: stiffness at the actuator, like ``a < 0``, so it destabilizes). Measured, m = 80,
#: continuous loop: the b = 0 Hopf point turns subcritical below the neutral
#: (Bautin) gain -5686 (-3095 at b = -20, -7566 at b = 5, -11825 at b = 10);
#: -1e4 gives l1 = +1.79e-4 at b = 0 (subcritical for b up to about 8) with an
#: unstable cycle of amplitude 0.0176 sqrt(|a - a_c|) before the point, so a
#: kick below ~0.024 at 0.4 % before it decays and a larger one jumps.
DEFAULT_BETA = -1.0e4
#: Recommended quintic gain: none. With ``f = ... - gamma w^5`` either sign fails to
#: bound the jump for large kicks (measured: kicks of 0.3 diverge with gamma = +-1e7):
#: gamma > 0 adds stiffness (more flutter), gamma < 0 a negative stiffness that
#: grows past the pitchfork line (a = +30.4 at b = 0) into static divergence.
#: The saturation below bounds the cycle instead.
DEFAULT_GAMMA = 0.0
#: Recommended actuator saturation |f| <= 30. Measured with DEFAULT_BETA (continuous
#: loop, kicks in the first mode): the jump lands on a cycle of amplitude 0.064 at
#: b = 0 (0.069 at b = -20, 0.063 at b = 5) from kicks of 0.001 just past the point
#: and of 0.3 anywhere from a = 0 to 30 % past it, never diverging; the cycle branch
#: folds 2.6 % before the Hopf point at b = 0 (a = -455.4 vs -467.8; 6.4 % at
#: b = -20). The amplitude scales with the limit (0.079 and a 4.5 % fold at 40;
#: 0.112 and 9 % at 60), the fold with beta * limit^2.
DEFAULT_FORCE_LIMIT = 30.0
#: The recommended nonlinear design as a law (set ``a``, ``b`` with ``with_gains``).
DEFAULT_LAW = FeedbackLaw(beta=DEFAULT_BETA, gamma=DEFAULT_GAMMA,
                          force_limit=DEFAULT_FORCE_LIMIT)
#: ``|l1|`` below this fraction of the largest contribution counts as degenerate.
DEGENERATE_FRACTION = 1e-6
#: Scale of the vectors used to take the plant's third derivative by
#: polarization (exact for a cubic ``N``; a quintic part would enter at O(scale^2)).
POLARIZATION_SCALE = 1e-3


@dataclass(frozen=True, eq=False)
class HopfCriticality:
    """The first Lyapunov coefficient at a Hopf point and what it predicts.

    Attributes
    ----------
    point : BoundaryPoint
        The (continuous) Hopf point.
    law : FeedbackLaw
        The nonlinear gains used (its ``a``, ``b`` are the point's).
    lyapunov_coefficient : float
        ``l1`` (normalization ``<q, q> = <p, q> = 1``).
    kind : {'supercritical', 'subcritical', 'degenerate'}
    structural_part, feedback_part : float
        ``l1 = structural_part + beta * feedback_part``: the plant's own
        nonlinearity and the cubic feedback per unit ``beta``.
    neutral_beta : float
        The cubic gain at which ``l1 = 0`` (the Bautin point); ``inf`` if the
        cubic feedback cannot change the type.
    growth_slope : float
        ``d sigma / d a`` of the critical pair at the point.
    amplitude_coefficient : float
        Small cycles have ``y1`` amplitude ``amplitude_coefficient * sqrt(|a - a_c|)``
        on the side where they exist: past the point when supercritical (stable
        cycle), before it when subcritical (the unstable cycle, the threshold a
        kick must exceed to jump).
    mode : ndarray (complex)
        Critical eigenvector ``q`` of the closed loop, scaled so that ``y1`` of
        ``2 Re(q)`` is 1 (see :meth:`cycle_state`).
    """

    point: BoundaryPoint
    law: FeedbackLaw
    lyapunov_coefficient: float
    kind: str
    structural_part: float
    feedback_part: float
    neutral_beta: float
    growth_slope: float
    amplitude_coefficient: float
    mode: np.ndarray

    def cycle_state(self, amplitude: float, phase: float = 0.0) -> np.ndarray:
        """The first-order cycle state ``2 Re(q e^{i phase})`` with ``y1`` amplitude ``amplitude``.

        The normal form's cycle to leading order: a kick along it measures the
        unstable cycle of a subcritical point cleanly (a kick in another shape
        excites the partner mode too and transiently grows).
        """
        amplitude = require_real("amplitude", amplitude)
        return 2.0 * amplitude * (self.mode * complex(math.cos(phase), math.sin(phase))).real

    def predicted_amplitude(self, a: float) -> float | None:
        """Normal-form ``y1`` amplitude of the small cycle at ``a`` (None where there is none)."""
        offset = (a - self.point.a) * self.growth_slope  # sigma(a), to first order
        if self.kind == "degenerate" or offset * self.lyapunov_coefficient >= 0 and offset != 0:
            return None
        return self.amplitude_coefficient * math.sqrt(abs(a - self.point.a))


def classify_hopf(plant, point: BoundaryPoint,
                  law: FeedbackLaw | None = None) -> HopfCriticality:
    """First Lyapunov coefficient of the continuous closed loop at a Hopf point.

    Parameters
    ----------
    plant : SecondOrderPlant
        Its ``nonlinear_acceleration`` must be odd (no quadratic terms).
    point : BoundaryPoint
        A Hopf point of the :class:`.stability.ContinuousLoop` (from
        :func:`.boundary.hopf_point` or :func:`.continuation.continue_boundary`).
    law : FeedbackLaw, optional
        Supplies ``beta`` and ``cubic_output`` (default: linear feedback);
        ``a``, ``b`` are taken from ``point``.

    Returns
    -------
    HopfCriticality

    Raises
    ------
    ParameterError
        If ``point`` is not a continuous Hopf point, ``law`` is not a
        FeedbackLaw, or the plant has quadratic terms at the origin.
    """
    require_plant(plant)
    if not isinstance(point, BoundaryPoint) or point.kind != "hopf":
        raise ParameterError(f"point must be a Hopf BoundaryPoint, got {point!r}")
    if point.loop != ContinuousLoop():
        raise ParameterError(
            f"point must be on the continuous loop (the Lyapunov coefficient is of the "
            f"continuous closed loop), got {point.loop.describe()}")
    law = FeedbackLaw() if law is None else law
    if not isinstance(law, FeedbackLaw):
        raise ParameterError(f"law must be a FeedbackLaw, got {law!r}")
    law = law.with_gains(a=point.a, b=point.b)
    mats = loop_matrices(plant, ContinuousLoop())
    jac = mats.closed(point.a, point.b)
    ev = np.linalg.eigvals(jac)
    lam = complex(ev[np.argmin(np.abs(ev - 1j * point.frequency))])
    omega = lam.imag
    q, p = eigenvectors(jac, lam)  # p^H q = 1
    scale = 1.0 / np.linalg.norm(q)
    q, p = q * scale, p / scale    # <q, q> = 1, <p, q> = 1
    n = plant.dof
    structural = np.concatenate([np.zeros(n), _plant_trilinear(plant, q[:n])])
    outputs = plant.output_matrix_state()  # (y1, y2) of the full state, as the loop feeds back
    cq = outputs[law.cubic_output] @ q
    feedback = 6.0 * (cq * cq * np.conj(cq)) * mats.input  # C(q, q, q*) of beta y^3, per beta
    structural_part = float(np.vdot(p, structural).real / (2 * omega))
    feedback_part = float(np.vdot(p, feedback).real / (2 * omega))
    l1 = structural_part + law.beta * feedback_part
    size = max(abs(structural_part), abs(law.beta * feedback_part))
    if size == 0 or abs(l1) <= DEGENERATE_FRACTION * size:
        kind = "degenerate"
    else:
        kind = "subcritical" if l1 > 0 else "supercritical"
    neutral_beta = (-structural_part / feedback_part if feedback_part != 0 else math.inf)
    # d sigma / d a from the same eigenvectors (as in stability)
    slope = float((np.vdot(p, mats.input) * (mats.output[0] @ q)).real)
    y1 = abs(outputs[0] @ q)
    coefficient = (2.0 * y1 * math.sqrt(abs(slope / (omega * l1)))
                   if kind != "degenerate" else math.inf)
    mode = q / (2.0 * (outputs[0] @ q))  # y1 of 2 Re(mode) is 1, at phase 0
    return HopfCriticality(point, law, l1, kind, structural_part, feedback_part,
                           neutral_beta, slope, coefficient, mode)


def _plant_trilinear(plant, qw: np.ndarray) -> np.ndarray:
    """``C(q, q, conj q)`` of the plant's ``N`` from real evaluations (polarization).

    With ``q = r + i s``: ``C(q, q, q*) = C(r,r,r) + C(r,s,s) + i (C(s,s,s) + C(r,r,s))``,
    and ``C(x, x, y) = (N6(x + y) - N6(x - y) - 2 N6(y)) / 6`` with ``N6 = 6 N`` for cubic ``N``.
    """
    if plant.is_linear:
        return np.zeros(plant.dof, dtype=complex)
    r, s = qw.real, qw.imag
    size = max(np.abs(qw).max(), np.finfo(float).tiny)
    eps = POLARIZATION_SCALE / size

    def n6(x):
        return 6.0 * plant.nonlinear_acceleration(eps * x) / eps ** 3

    def c_xxy(x, y):
        return (n6(x + y) - n6(x - y) - 2.0 * n6(y)) / 6.0

    odd_defect = plant.nonlinear_acceleration(eps * r) + plant.nonlinear_acceleration(-eps * r)
    if np.abs(odd_defect).max() > 1e-6 * max(np.abs(plant.nonlinear_acceleration(eps * r)).max(),
                                             np.finfo(float).tiny):
        raise ParameterError("the plant's nonlinear_acceleration is not odd: quadratic terms at "
                             "the origin are not supported by this Lyapunov coefficient")
    return (n6(r) + c_xxy(s, r)) + 1j * (n6(s) + c_xxy(r, s))


# -- direct simulation of the continuous closed loop -------------------------------------

@dataclass(frozen=True, eq=False)
class CycleMeasurement:
    """Where a simulation of the continuous closed loop settled.

    Attributes
    ----------
    a : float
        The gain simulated.
    outcome : {'cycle', 'decayed', 'diverged', 'unsettled'}
        ``'cycle'``: the window amplitude stopped changing (a limit cycle, or
        a nonzero equilibrium); ``'decayed'``: it fell below ``decay_ratio``
        of the first window's, or fell clearly and ever faster (the collapse
        past a fold); ``'diverged'``: it exceeded
        ``divergence_amplitude`` or the integrator failed; ``'unsettled'``:
        none of these within ``max_time``.
    amplitude : float
        ``max |y1|`` over the last window.
    frequency : float
        Frequency of ``y1`` over the last window from its upward zero
        crossings (0 if fewer than two).
    time : float
        Simulated time.
    state : ndarray
        The final state (a warm start for a neighbouring gain).
    history : tuple of float
        The amplitude of every window.
    """

    a: float
    outcome: str
    amplitude: float
    frequency: float
    time: float
    state: np.ndarray
    history: tuple[float, ...]


#: Simulation step for the continuous loop: ``omega h = 0.063`` at the flutter
#: frequency (trapezoidal phase error ~3e-4); measured: the supercritical cycle
#: amplitudes 0.0168 (1.2 past) and 0.0534 (12 past) agree with h = 0.001 to 0.2 %.
SIMULATION_STEP = 0.002
#: Periods of the slowest oscillatory linear mode in one measurement window (2 time
#: units for the panel's flutter mode).
WINDOW_PERIODS = 10
#: Window when the critical eigenvalue is real (static jumps, e.g. the SDOF pitchfork).
STATIC_WINDOW = 10.0
#: Relative change of the window amplitude, over two consecutive windows, taken as settled.
SETTLE_TOLERANCE = 2e-3
#: Decayed: the window amplitude fell below this fraction of the first window's.
DECAY_RATIO = 0.05
#: Windows of ever faster decrease that count as a collapse (see ``_collapsing``).
COLLAPSE_WINDOWS = 3
#: Diverged: ``|y1|`` above this (the panel is far outside the model's range).
DIVERGENCE_AMPLITUDE = 2.0
#: Samples of ``y1`` per flutter period used for the amplitude (peak error < 0.3 %).
SAMPLES_PER_PERIOD = 40


def limit_cycle_amplitude(plant, law: FeedbackLaw, *, initial_state=None, kick: float | None = None,
                          step: float = SIMULATION_STEP, window: float | None = None,
                          max_time: float = 200.0, settle_tolerance: float = SETTLE_TOLERANCE,
                          decay_ratio: float = DECAY_RATIO,
                          divergence_amplitude: float = DIVERGENCE_AMPLITUDE) -> CycleMeasurement:
    """Simulate the continuous closed loop until it settles and measure the ``y1`` amplitude.

    Parameters
    ----------
    plant : SecondOrderPlant
    law : FeedbackLaw
        The full law (gains, nonlinear terms, saturation).
    initial_state : array_like, optional
        Start here (e.g. a state on a cycle at a neighbouring gain).
    kick : float, optional
        Otherwise start at rest displaced so that ``y1 = kick`` (the panel's
        first-mode shape when the plant has ``first_mode_state``, else the
        first output's direction).
    step, max_time : float
        Integrator step and time limit.
    window : float, optional
        Measurement window (default ``WINDOW_PERIODS`` periods of the
        slowest oscillatory linear mode at the law's gains, or ``STATIC_WINDOW``).
    settle_tolerance, decay_ratio, divergence_amplitude : float
        The outcome criteria (see :class:`CycleMeasurement`).

    Returns
    -------
    CycleMeasurement

    Raises
    ------
    ParameterError
        For bad arguments (exactly one of ``initial_state`` and ``kick``).
    """
    from ..loop.integrator import ClosedLoopIntegrator

    require_plant(plant)
    if not isinstance(law, FeedbackLaw):
        raise ParameterError(f"law must be a FeedbackLaw, got {law!r}")
    if (initial_state is None) == (kick is None):
        raise ParameterError("give exactly one of initial_state and kick")
    step = require_positive("step", step)
    default_window, chunk = _time_scales(plant, law, step)
    window = default_window if window is None else require_positive("window", window)
    max_time = require_positive("max_time", max_time)
    settle_tolerance = require_positive("settle_tolerance", settle_tolerance)
    decay_ratio = require_range("decay_ratio", decay_ratio, 0.0, 1.0, low_open=True,
                                high_open=True)
    divergence_amplitude = require_positive("divergence_amplitude", divergence_amplitude)
    state = (kicked_state(plant, require_real("kick", kick)) if initial_state is None
             else np.asarray(initial_state, dtype=float))
    solver = ClosedLoopIntegrator(plant, law, step, state)
    steps_per_window = max(1, int(round(window / step)))
    history: list[float] = []
    outcome, frequency = "unsettled", 0.0
    while len(history) * steps_per_window * step < max_time:
        samples, failed = _run_window(solver, steps_per_window, chunk)
        peak = float(np.max(np.abs(samples))) if samples.size else math.inf
        if failed or not math.isfinite(peak) or peak > divergence_amplitude:
            history.append(peak if math.isfinite(peak) else math.inf)
            outcome = "diverged"
            break
        history.append(peak)
        frequency = _zero_crossing_frequency(samples, chunk * step)
        if peak < decay_ratio * history[0] or peak == 0.0 or _collapsing(history, settle_tolerance):
            outcome = "decayed"
            break
        if len(history) >= 3 and all(
                abs(history[-k] - history[-k - 1]) <= settle_tolerance * peak for k in (1, 2)):
            outcome = "cycle"
            break
    final = solver.y if solver.status != "failed" else state
    return CycleMeasurement(law.a, outcome, history[-1], frequency,
                            len(history) * steps_per_window * step, final, tuple(history))


def kicked_state(plant, amplitude: float) -> np.ndarray:
    """A state at rest with ``y1 = amplitude``: the panel's first mode, else along ``C_1``."""
    if hasattr(plant, "first_mode_state"):
        return plant.first_mode_state(amplitude)
    row = plant.output_matrix[0]
    w = amplitude * row / float(row @ row)
    return np.concatenate([w, np.zeros(plant.dof)])


def _time_scales(plant, law, step: float) -> tuple[float, int]:
    """Default window and integrator steps between samples of ``y1``.

    The window is ``WINDOW_PERIODS`` periods of the slowest oscillatory
    linear mode at the law's gains (for the panel: the flutter pair). Not the
    least stable mode: away from the Hopf point that can be a stiff
    finite-difference mode (all of them have growth rate -0.5) with a period
    of 2e-4.
    """
    mats = loop_matrices(plant, ContinuousLoop())
    ev = np.linalg.eigvals(mats.closed(law.a, law.b))
    frequencies = np.abs(ev.imag)
    frequencies = frequencies[frequencies > 1e-9 * max(1.0, float(np.abs(ev).max()))]
    if frequencies.size == 0:  # static (pitchfork-type) dynamics: no period to resolve
        return STATIC_WINDOW, 1
    period = 2 * math.pi / float(frequencies.min())
    return WINDOW_PERIODS * period, max(1, int(period / SAMPLES_PER_PERIOD / step))


def _collapsing(history: list[float], tolerance: float) -> bool:
    """Falling clearly and ever faster: the collapse past the ghost of a fold.

    Approaching a cycle (or the origin) exponentially, the drops per window
    shrink; leaving the ghost of a folded branch they grow. So a run that has
    lost a fifth of its start and whose last ``COLLAPSE_WINDOWS`` drops are
    each well above the settling tolerance and not shrinking is heading for
    the origin, long before it reaches ``decay_ratio`` of the start.
    """
    if len(history) < COLLAPSE_WINDOWS + 1 or history[-1] > 0.8 * history[0]:
        return False
    drops = -np.diff(history[-COLLAPSE_WINDOWS - 1:])
    return bool(np.all(drops > 10 * tolerance * history[-1]) and np.all(np.diff(drops) >= 0))


def _run_window(solver, steps: int, chunk: int):
    samples = []
    done = 0
    while done < steps:
        n = min(chunk, steps - done)
        if solver.advance(n) is not None:
            return np.array(samples), True
        samples.append(solver.outputs()[0])
        done += n
    return np.array(samples), False


def _zero_crossing_frequency(samples: np.ndarray, dt: float) -> float:
    up = np.flatnonzero((samples[:-1] < 0) & (samples[1:] >= 0))
    if up.size < 2:
        return 0.0
    times = (up + samples[up] / (samples[up] - samples[up + 1])) * dt  # linear interpolation
    return float(2 * math.pi * (up.size - 1) / (times[-1] - times[0]))


#: Steps of ``a`` (as a fraction of ``|a_c|``) when walking the large cycle back toward 0.
FOLD_STEP = 0.005
#: Default width of the fold's bracket, as a fraction of ``|a_c|``.
FOLD_TOLERANCE = 1e-3
#: Where the walk starts: this fraction of ``|a_c|`` past the Hopf point, from ``kick``.
FOLD_START_OFFSET = 0.002
#: Settling criterion of the runs near the fold (the passage past a fold's ghost is
#: slow and must not be taken for a cycle).
FOLD_SETTLE_TOLERANCE = 2e-4


def limit_cycle_fold(plant, law: FeedbackLaw, hopf: BoundaryPoint, *, kick: float = 0.01,
                     relative_step: float = FOLD_STEP, tol: float = FOLD_TOLERANCE,
                     max_steps: int = 100, step: float = SIMULATION_STEP,
                     max_time: float = 200.0,
                     settle_tolerance: float = FOLD_SETTLE_TOLERANCE) -> BoundaryPoint:
    """The fold of the large limit-cycle branch, where a subcritical jump lands back.

    Direct simulation of the continuous loop: start just past the Hopf point
    (``FOLD_START_OFFSET``) from ``kick`` and let it settle on the large
    cycle; then reduce ``|a|`` in steps of ``relative_step * |a_c|``, each
    warm-started from the previous cycle, until the state collapses to the
    origin; bisect that bracket (always restarting from the last cycle) to
    ``tol * |a_c|``.

    Parameters
    ----------
    plant : SecondOrderPlant
    law : FeedbackLaw
        Nonlinear gains and saturation (``a`` is varied, ``b`` is the point's).
    hopf : BoundaryPoint
        The continuous Hopf point the branch starts from (or a pitchfork
        point: then the branch is of nonzero equilibria, as for the SDOF
        oscillator of Section 2.1).
    kick : float
        Initial ``y1`` displacement at the start.
    relative_step, tol : float
        Walk step and bracket width, as fractions of ``|a_c|``.
    max_steps : int
        Walk steps before giving up.
    step, max_time, settle_tolerance : float
        Integrator step, time limit and settling criterion of each run (see
        :func:`limit_cycle_amplitude`; tighter than there, so that the slow
        passage near the fold is not taken for a cycle).

    Returns
    -------
    BoundaryPoint
        ``kind='fold'``, ``a`` the bracket's midpoint, ``interval`` the
        bracket, ``amplitude`` and ``frequency`` of the last cycle found
        (nearest the fold), ``unstable_change=0`` (the origin's spectrum does
        not change at a cycle fold); ``status='guess'`` if a run did not
        settle or the bracket is wider than ``tol``.

    Raises
    ------
    ParameterError
        For bad arguments.
    ConvergenceError
        If the loop diverges instead of settling on a cycle, if the branch
        reaches the Hopf point (supercritical: no fold) or no collapse is met
        within ``max_steps``.
    """
    if not isinstance(hopf, BoundaryPoint) or hopf.kind not in ("hopf", "pitchfork"):
        raise ParameterError(f"hopf must be a Hopf (or pitchfork) BoundaryPoint, got {hopf!r}")
    if not isinstance(law, FeedbackLaw):
        raise ParameterError(f"law must be a FeedbackLaw, got {law!r}")
    relative_step = require_positive("relative_step", relative_step)
    tol = require_positive("tol", tol)
    max_steps = require_int("max_steps", max_steps, minimum=1)
    a_c = hopf.a
    unit = abs(a_c)
    outward = math.copysign(1.0, a_c)  # the direction in which |a| grows

    def measure(a, **start):
        return limit_cycle_amplitude(plant, law.with_gains(a=a, b=hopf.b), step=step,
                                     max_time=max_time, settle_tolerance=settle_tolerance,
                                     **start)

    alive = measure(a_c + outward * FOLD_START_OFFSET * unit, kick=kick)
    if alive.outcome != "cycle":
        raise ConvergenceError(
            f"no bounded cycle past the Hopf point a = {a_c:.6g}: the loop {alive.outcome} "
            f"from a kick of {kick:g}")
    # ``cycle``: the last settled cycle (amplitude, warm start); ``alive_a``: the last gain
    # that did not collapse (a run near the fold may still be passing its ghost: unsettled)
    cycle, alive_a, settled = alive, alive.a, True
    dead_a = None
    for _ in range(max_steps):
        a = alive_a - outward * relative_step * unit
        trial = measure(a, initial_state=cycle.state)
        if trial.outcome == "diverged":
            raise ConvergenceError(f"the loop diverged at a = {a:.6g} while following the cycle")
        if trial.outcome == "decayed":
            dead_a = a
            break
        alive_a, settled = a, trial.outcome == "cycle"
        if settled:
            cycle = trial
    if dead_a is None:
        raise ConvergenceError(f"the cycle did not collapse within {max_steps} steps "
                               f"(down to a = {alive_a:.6g})")
    while abs(alive_a - dead_a) > tol * unit:
        a = 0.5 * (alive_a + dead_a)
        trial = measure(a, initial_state=cycle.state)
        if trial.outcome == "decayed":
            dead_a = a
        elif trial.outcome == "diverged":
            raise ConvergenceError(f"the loop diverged at a = {a:.6g}")
        else:
            alive_a, settled = a, trial.outcome == "cycle"
            if settled:
                cycle = trial
    if outward * (alive_a - a_c) >= 0:
        raise ConvergenceError(
            f"the cycle collapses within {tol * unit:.3g} of the Hopf point a = {a_c:.6g}: "
            f"the branch is supercritical (or degenerate), there is no fold")
    lo, hi = sorted((alive_a, dead_a))
    width = hi - lo
    status = "converged" if settled and width <= tol * unit else "guess"
    return BoundaryPoint("fold", 0.5 * (lo + hi), hopf.b, cycle.frequency, (lo, hi), width,
                         status, ContinuousLoop(), 0, amplitude=cycle.amplitude)
