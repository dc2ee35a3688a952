"""Identification of parameter variations from measured bifurcation boundaries.

Three estimators, all returning typed records:

- 2-DOF (Section 2.2): :func:`fit_two_dof_stiffness` reconstructs ``(k1, k2)``
  by least squares on Eq. (7) (residual in ``a``; batched Gauss-Newton shared
  with :func:`monte_carlo_two_dof`, the paper's 10,000-set study), beside the
  Cramer-Rao bound of the same design (:func:`cramer_rao_bound`).
- panel, model-based (Section 4.2): :class:`PanelDamageIdentifier` /
  :func:`identify_panel_damage` fit a single one-section damage at each
  candidate node to the measured Hopf points, say where the measurements can
  see damage at all (*identifiability*), and which locations the data cannot
  tell apart (*identifiable set*).
- model-less (Section 5): :func:`compare_boundaries` compares a measured
  boundary with a measured healthy baseline.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from scipy import interpolate, optimize, stats

from .panel import PanelModel, PanelParameters, section_damage
from .stability import (
    CriticalEigenvalue,
    critical_eigenvalue,
    require_loop,
    stiffness_row_sensitivities,
    tracked_eigenvalue,
)
from .two_dof import TwoDofParameters, hopf_a_and_sensitivity
from .validation import (
    BifmorphError,
    ConvergenceError,
    ParameterError,
    require_int,
    require_positive,
    require_range,
    require_real,
    require_sorted_finite,
)

#: Method names of :class:`DamageEstimateResult` (bifmorph_msgs/DamageEstimate METHOD_*).
METHOD_MODEL_BASED = "model-based"
METHOD_MODEL_LESS = "model-less"
#: Nine equally spaced ``b`` in [-2, 4] on the 2-DOF Hopf boundary (the paper's
#: Fig. 8 design is not given numerically; this one's Cramer-Rao bound for
#: k1 = k2 = 0.9, sigma_a = 0.05 is (0.0305, 0.0338), within 4 % of the paper's
#: Monte Carlo standard deviations 0.0293, 0.0331).
PAPER_B_VALUES = tuple(float(b) for b in np.linspace(-2.0, 4.0, 9))
#: Paper's Monte Carlo: noise on a (Section 2.2).
PAPER_SIGMA_A = 0.05
#: Paper's damaged 2-DOF system k1 = k2 = 0.9 (Section 2.2, Fig. 8).
PAPER_TRUE_K = (0.9, 0.9)
#: Gauss-Newton limits for the 2-DOF fit (quadratic convergence: ~5 iterations
#: from the healthy start at sigma_a = 0.05).
GAUSS_NEWTON_MAXITER = 30
GAUSS_NEWTON_TOLERANCE = 1e-12
#: Step halvings allowed when a Gauss-Newton step leaves the Hopf region.
MAX_STEP_HALVINGS = 20
#: Damage level used to decide identifiability (5 % loss on one section).
REFERENCE_LEVEL = 0.05
#: A location is identifiable when REFERENCE_LEVEL there moves some measured
#: point by more than this many of its standard deviations.
IDENTIFIABILITY_FACTOR = 3.0
#: Damage is detected when the best level exceeds this many standard deviations.
DETECTION_Z = 3.0
#: Confidence of the identifiable set and of the misfit test.
SET_CONFIDENCE = 0.95
#: Fitted levels are kept in [LEVEL_MIN, LEVEL_MAX]: damage is a loss of
#: stiffness (level >= 0; a bounded least-squares fit), and 0.95 is the largest
#: loss the model takes.
LEVEL_MIN = 0.0
LEVEL_MAX = 0.95
#: Levels below this are not refined nonlinearly (the linearization at level 0
#: is exact to O(level^2); measured: 10 % at x = 1/2 is linear to 0.003 %).
MIN_REFINE_LEVEL = 0.01
#: Larger linear estimates are implausible (a location that needs them is far
#: from the data anyway) and are not refined.
MAX_REFINE_LEVEL = 0.5
#: Only candidates whose linear chi-square is within this many identifiable-set
#: thresholds of the best are refined (the nonlinear correction is small: it
#: cannot move a far candidate to the top, and each refinement costs a Hopf
#: solve per point).
REFINE_WINDOW = 4.0
#: Newton iterations (and relative tolerance on a) of the model Hopf solve; 1e-8
#: is far below the measurement sigma (~5e-4 relative) and above eigenvalue noise.
TRACK_MAXITER = 12
TRACK_TOLERANCE = 1e-8
#: Doublings of the outward push (and of a bracket's half width): 0.01 * 2^12 = 41 |a|.
PUSH_DOUBLINGS = 12
#: A Newton step longer than this fraction of |a| is divergence, not convergence (from
#: the linear predictor the first step is < 2 % for levels up to 0.5 at x = 1/2); the
#: bracketed solve takes over.
NEWTON_MAX_STEP = 0.25
#: Brent iterations of the bracketed Hopf solve (superlinear: ~10-15 reach 1e-8).
BRACKET_MAXITER = 100
#: The model Hopf solve starts this fraction of |a| beyond its guess (the linear
#: prediction is within 0.01 % for 10 % mid damage; the push doubles until unstable).
OUTWARD_PUSH = 0.01
#: The final spectrum check accepts a growth rate worth this fraction of |a|.
HOPF_CHECK = 1e-6
#: A best fit whose chi-square tail probability is below this is a misfit (low confidence).
MISFIT_PROBABILITY = 0.01
#: Baselines with at least this many points are interpolated by a cubic spline:
#: the panel boundary is curved (da/db goes from -6.4 at b = -10 to -12.7 at
#: b = 10), so linear interpolation over a spacing of 3 errs by ~0.3 in a,
#: more than the measurement sigma (~0.2).
SPLINE_MIN_POINTS = 4
#: Fewer points than this flag the estimate as low confidence.
MIN_CONFIDENT_POINTS = 3
#: Relative error of the model boundary itself, added in quadrature to each
#: point's measurement sigma in the model-based fit. A sweep brackets a point
#: to ~0.02 %, tighter than the model is right: the zero-order-hold analysis
#: and the plant's trapezoidal steps differ by 0.016 % at h = 0.001, the
#: sweep's own bias is ~0.005 % (measured), and a real rig is further from
#: any model. Without it a healthy panel fits "0.3 % damage" (seen over ROS).
MODEL_ERROR = 5e-4
#: Candidates whose chi-square is within this of the smallest fit equally well.
TIE_CHI2 = 0.01
#: Levels closer than this are equal (for the least-damage rule among tied fits, and
#: as the refinement's stopping step): far below any level's std (>~ 1e-4) and far
#: above rounding (~1e-13).
TIE_LEVEL = 1e-9


#: Largest control period (per hold) at which the healthy m = 80 panel's sampled loop
#: (no latency) still goes unstable through flutter (omega ~ 30) first at every b in
#: [-4, 4]; measured by Hopf solves and the critical frequency. Mode 3 (omega ~ 89)
#: goes first at b = 4 from h = 0.00175 (integrator; 0.0018 both holds), at b = 0 from
#: h = 0.002 (zoh) / 0.0021 (integrator); b = -4 keeps flutter first to h = 0.002.
FLUTTER_FIRST_MAX_PERIOD = {"zoh": 0.0017, "integrator": 0.0017}


class UnsupportedLoopError(BifmorphError):
    """The loop's first instability is not the flutter mode the identifier models."""


# ---------------------------------------------------------------------------------------
# measured points

#: Confidence of a bracket that states none (``as_observations``' default): the sweep's
#: default ``SweepConfig.confidence_level``.
NOMINAL_CONFIDENCE = 0.95
#: Largest normal quantile an interval's confidence may claim (that of
#: :data:`NOMINAL_CONFIDENCE`, 1.96): see :meth:`BoundaryObservation.from_interval`.
MAX_INTERVAL_Z = float(stats.norm.isf((1.0 - NOMINAL_CONFIDENCE) / 2))


@dataclass(frozen=True)
class BoundaryObservation:
    """One measured boundary point: ``a`` at fixed ``b`` with its standard deviation.

    Parameters
    ----------
    a, b : float
        Gains at the measured bifurcation point.
    sigma : float
        Standard deviation of ``a`` (> 0).
    amplitude, amplitude_sigma : float
        Limit-cycle amplitude at the point and its standard deviation (NaN if
        not measured; not used by the fits yet).
    confirmed : bool
        False when the sweep's confirmation past the bracket disagreed with it
        (e.g. under sensor noise). The point is still used with its sigma; the
        estimate is flagged (:func:`flag_unconfirmed`).
    """

    a: float
    b: float
    sigma: float
    amplitude: float = math.nan
    amplitude_sigma: float = math.nan
    confirmed: bool = True

    def __post_init__(self):
        object.__setattr__(self, "a", require_real("a", self.a))
        object.__setattr__(self, "b", require_real("b", self.b))
        object.__setattr__(self, "sigma", require_positive("sigma", self.sigma))
        object.__setattr__(self, "confirmed", bool(self.confirmed))

    @classmethod
    def from_interval(cls, a: float, b: float, lower: float, upper: float,
                      confidence: float = NOMINAL_CONFIDENCE, **extra) -> "BoundaryObservation":
        """From a bracket ``[lower, upper]`` on ``a`` that holds the onset with ``confidence``.

        ``sigma = (upper - lower) / (2 z)`` with ``z`` the normal quantile of
        ``confidence``, but ``z`` at most :data:`MAX_INTERVAL_Z` (that of 95 %).
        Why the cap: a sweep publishes only brackets at least as sure as its
        configured level (0.95), and their confidence is the probability that
        the signs of the growth rates at both ends are right. Far past that
        level it approaches 1 (exactly 1 when both ends are many errors from
        zero), which says the onset is surely *inside* the bracket, not that it
        is known better than the bracket's width: the uncapped normal model
        would give ``sigma -> 0`` (a confidence an ulp below 1 gave a sigma
        4x smaller than one of 0.95, and exactly 1 was refused). The bracket's
        width (the sweep's tolerance) then bounds the onset; with the cap its
        sigma is that of a nominal 95 % interval, ``width / 3.92``, for every
        confident point, continuously in the confidence (below 0.95 the normal
        quantile applies). The uniform distribution on the bracket,
        ``width / sqrt(12)`` (13 % larger), would be the other choice; the
        nominal interval is what the sweep was configured to deliver and what
        the detector already assumed for out-of-range confidences.

        ``confidence`` NaN means the bracket states none (the ramp strategy:
        slow passage biases it, it is not random) and gets the same capped
        sigma. Otherwise it must lie in (0, 1].
        """
        confidence = require_real("confidence", confidence, finite=False)
        if not math.isnan(confidence):
            confidence = require_range("confidence", confidence, 0.0, 1.0, low_open=True)
        lower, upper = require_real("a_lower", lower), require_real("a_upper", upper)
        if not upper > lower:
            raise ParameterError(f"a_upper must exceed a_lower, got [{lower:g}, {upper:g}]")
        # from the tail: 0.5 + confidence / 2 rounds to 1 near 1
        z = (MAX_INTERVAL_Z if math.isnan(confidence)
             else min(float(stats.norm.isf((1.0 - confidence) / 2)), MAX_INTERVAL_Z))
        return cls(a=a, b=b, sigma=(upper - lower) / (2 * z), **extra)


def as_observations(points, name: str = "points") -> tuple[BoundaryObservation, ...]:
    """Convert measured points to :class:`BoundaryObservation` records.

    The one rule every consumer (detector, ``bifmorph identify``, ``bifmorph
    bag analyze``) applies to a published point. Accepts observations, or
    objects with ``a``, ``b`` and either ``interval`` (``(a_lower,
    a_upper)``, e.g. :class:`.boundary.BoundaryPoint`) or
    ``a_lower``/``a_upper`` (the BoundaryPoint message), with an optional
    ``confidence_level`` (default :data:`NOMINAL_CONFIDENCE`; 1 and NaN are
    accepted, see :meth:`BoundaryObservation.from_interval`), ``confirmed``
    (default true) and ``amplitude``. Other fields (``subcritical``, ...)
    are ignored.
    """
    try:
        items = list(points)
    except TypeError:
        raise ParameterError(f"{name} must be a sequence of boundary points, got {points!r}") \
            from None
    if not items:
        raise ParameterError(f"{name} must not be empty")
    out = []
    for i, p in enumerate(items):
        if isinstance(p, BoundaryObservation):
            out.append(p)
            continue
        if not (hasattr(p, "a") and hasattr(p, "b")):
            raise ParameterError(f"{name}[{i}] must have a and b, got {p!r}")
        if hasattr(p, "interval"):
            lower, upper = p.interval
        elif hasattr(p, "a_lower") and hasattr(p, "a_upper"):
            lower, upper = p.a_lower, p.a_upper
        else:
            raise ParameterError(f"{name}[{i}] has no interval on a (interval or a_lower/a_upper)")
        # JSON writes NaN as null (e.g. a ramp point's confidence or amplitude)
        confidence = getattr(p, "confidence_level", NOMINAL_CONFIDENCE)
        amplitude = getattr(p, "amplitude", None)
        try:
            out.append(BoundaryObservation.from_interval(
                p.a, p.b, lower, upper, math.nan if confidence is None else confidence,
                amplitude=math.nan if amplitude is None else float(amplitude),
                confirmed=getattr(p, "confirmed", True)))
        except (TypeError, ValueError) as exc:  # ParameterError, or a non-number amplitude
            raise ParameterError(f"{name}[{i}]: {exc}") from None
    return tuple(out)


def flag_unconfirmed(result: "DamageEstimateResult", observations) -> "DamageEstimateResult":
    """``result`` flagged low confidence when some of its points were not confirmed.

    The one rule for unconfirmed points (the detector, ``bifmorph identify``
    and ``bifmorph bag analyze`` apply it): they stay in the fit with their
    interval's sigma (the bracket itself was measured), and the estimate says
    how many there were.
    """
    unconfirmed = sum(not p.confirmed for p in observations)
    if not unconfirmed:
        return result
    return dataclasses.replace(
        result, low_confidence=True,
        summary=f"{result.summary} (low confidence: {unconfirmed} unconfirmed boundary points)")


# ---------------------------------------------------------------------------------------
# 2-DOF: least squares on Eq. (7)


@dataclass(frozen=True)
class StiffnessEstimate:
    """Least-squares ``(k1, k2)`` from 2-DOF Hopf boundary points.

    Attributes
    ----------
    k1, k2 : float
    covariance : tuple of tuple of float
        2 x 2 covariance ``s^2 (J^T W J)^-1`` (``s = 1`` with known sigmas).
    k1_std, k2_std : float
    residual_rms : float
        rms of ``a_measured - a_model`` at the estimate.
    iterations : int
    converged : bool
    """

    k1: float
    k2: float
    covariance: tuple[tuple[float, float], tuple[float, float]]
    k1_std: float
    k2_std: float
    residual_rms: float
    iterations: int
    converged: bool


@dataclass(frozen=True)
class MonteCarloResult:
    """The paper's Monte Carlo of the 2-DOF reconstruction (Section 2.2).

    Attributes
    ----------
    true_k, b_values, sigma_a, sets, seed
        The design.
    mean, std : tuple of float
        Mean and standard deviation of the ``(k1, k2)`` estimates.
    crb : tuple of float
        Cramer-Rao bound on the standard deviations for the same design.
    efficiency : tuple of float
        ``crb / std`` (1 for an efficient estimator).
    failures : int
        Sets whose fit did not converge (excluded from the statistics).
    """

    true_k: tuple[float, float]
    b_values: tuple[float, ...]
    sigma_a: float
    sets: int
    seed: int | None
    mean: tuple[float, float]
    std: tuple[float, float]
    crb: tuple[float, float]
    efficiency: tuple[float, float]
    failures: int


def _known_or_default(params_known) -> TwoDofParameters:
    if params_known is None:
        return TwoDofParameters()
    if not isinstance(params_known, TwoDofParameters):
        raise ParameterError(f"params_known must be TwoDofParameters, got {params_known!r}")
    return params_known


def _batched_gauss_newton(a_meas: np.ndarray, b: np.ndarray, weights: np.ndarray,
                          k_start: np.ndarray, known: TwoDofParameters):
    """Weighted Gauss-Newton for many data sets at once.

    ``a_meas`` (N, n), ``b`` (n,), ``weights`` (n,) = 1/sigma^2, ``k_start`` (2,).
    Returns ``(k (N, 2), converged (N,), iterations)``.
    """
    consts = (known.m1, known.m2, known.c1, known.c2)
    count = a_meas.shape[0]
    k = np.tile(np.asarray(k_start, dtype=float), (count, 1))

    def misfit(kk, rows=slice(None)):
        a, d1, d2 = hopf_a_and_sensitivity(b, kk[:, :1], kk[:, 1:], *consts)
        r = a_meas[rows] - a
        cost = np.sum(weights * r * r, axis=1)
        return r, d1, d2, np.where(np.isfinite(cost), cost, np.inf)

    r, d1, d2, cost = misfit(k)
    converged = np.zeros(count, dtype=bool)
    iterations = 0
    while iterations < GAUSS_NEWTON_MAXITER:
        iterations += 1
        # normal equations (J^T W J) dk = J^T W r, J = [d1, d2]
        h11 = np.sum(weights * d1 * d1, axis=1)
        h12 = np.sum(weights * d1 * d2, axis=1)
        h22 = np.sum(weights * d2 * d2, axis=1)
        g1 = np.sum(weights * d1 * r, axis=1)
        g2 = np.sum(weights * d2 * r, axis=1)
        det = h11 * h22 - h12 * h12
        step = np.stack([(h22 * g1 - h12 * g2) / det, (h11 * g2 - h12 * g1) / det], axis=1)
        step[converged | ~np.isfinite(step).all(axis=1)] = 0.0
        scale = np.ones(count)
        trial = k + step
        r_t, d1_t, d2_t, cost_t = misfit(trial)
        bad = (cost_t > cost) & (np.abs(step).max(axis=1) > 0)
        for _ in range(MAX_STEP_HALVINGS):
            if not bad.any():
                break
            scale[bad] *= 0.5
            trial[bad] = k[bad] + scale[bad, None] * step[bad]
            r_b, d1_b, d2_b, cost_b = misfit(trial[bad], bad)
            r_t[bad], d1_t[bad], d2_t[bad], cost_t[bad] = r_b, d1_b, d2_b, cost_b
            bad = bad & (cost_t > cost)
        accept = ~bad
        k[accept], r[accept], d1[accept], d2[accept] = (trial[accept], r_t[accept],
                                                        d1_t[accept], d2_t[accept])
        cost[accept] = cost_t[accept]
        small = np.abs(scale[:, None] * step).max(axis=1) <= GAUSS_NEWTON_TOLERANCE * (
            1.0 + np.abs(k).max(axis=1))
        converged |= (small & np.isfinite(cost)) | (bad & np.isfinite(cost))
        if converged.all():
            break
    return k, converged, iterations


def _two_dof_design(b_values, true_k, known):
    b = np.asarray(require_sorted_finite("b_values", sorted(b_values)), dtype=float)
    if b.size < 2:
        raise ParameterError(f"b_values needs at least 2 values to identify (k1, k2), got {b.size}")
    k1 = require_positive("true_k[0]", true_k[0])
    k2 = require_positive("true_k[1]", true_k[1])
    a, d1, d2 = hopf_a_and_sensitivity(b, k1, k2, known.m1, known.m2, known.c1, known.c2)
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"b_values {list(b)} must all have a Hopf point for k = {true_k}")
    return b, a, np.stack([d1, d2], axis=1)


def cramer_rao_bound(b_values: Sequence[float] = PAPER_B_VALUES,
                     true_k: tuple[float, float] = PAPER_TRUE_K,
                     sigma_a: float = PAPER_SIGMA_A,
                     params_known: TwoDofParameters | None = None) -> tuple[float, float]:
    """Cramer-Rao bound on the std of ``(k1, k2)``: ``sqrt(diag((J^T J / sigma^2)^-1))``.

    ``J`` holds the sensitivities ``dg/dk`` of Eq. (8) at the design points.
    """
    known = _known_or_default(params_known)
    sigma_a = require_positive("sigma_a", sigma_a)
    _, _, jac = _two_dof_design(b_values, true_k, known)
    info = jac.T @ jac / sigma_a ** 2
    crb = np.sqrt(np.diag(np.linalg.inv(info)))
    return float(crb[0]), float(crb[1])


def fit_two_dof_stiffness(points, params_known: TwoDofParameters | None = None, *,
                          sigma: float | None = None) -> StiffnessEstimate:
    """Least-squares ``(k1, k2)`` from measured Hopf points ``(a_i, b_i)`` (Eq. (7)).

    Parameters
    ----------
    points : sequence
        ``(a, b)`` pairs, or :class:`BoundaryObservation` records (their sigmas
        weight the fit).
    params_known : TwoDofParameters, optional
        Known masses and dampers; its ``k1, k2`` are the starting guess.
    sigma : float, optional
        Standard deviation of every ``a`` (overrides observation sigmas). Without
        any sigma the covariance is scaled by the residual variance.

    Returns
    -------
    StiffnessEstimate

    Raises
    ------
    ParameterError
        Fewer than 2 points, non-finite values, or a bad sigma.
    ConvergenceError
        If Gauss-Newton does not converge.
    """
    known = _known_or_default(params_known)
    try:
        rows = list(points)
    except TypeError:
        raise ParameterError(f"points must be a sequence of (a, b) pairs, got {points!r}") \
            from None
    if len(rows) < 2:
        raise ParameterError(f"points needs at least 2 boundary points, got {len(rows)}")
    if all(isinstance(p, BoundaryObservation) for p in rows):
        a = np.array([p.a for p in rows])
        b = np.array([p.b for p in rows])
        sig = np.array([p.sigma for p in rows])
        scaled = False
    else:
        try:
            pairs = [(require_real(f"points[{i}] a", p[0]), require_real(f"points[{i}] b", p[1]))
                     for i, p in enumerate(rows)]
        except (TypeError, IndexError):
            raise ParameterError("points must be (a, b) pairs or BoundaryObservation records") \
                from None
        a, b = np.array(pairs).T
        sig = np.ones_like(a)
        scaled = sigma is None
    if sigma is not None:
        sig = np.full_like(a, require_positive("sigma", sigma))
    weights = 1.0 / sig ** 2
    k, converged, iterations = _batched_gauss_newton(a[None, :], b, weights,
                                                     np.array([known.k1, known.k2]), known)
    if not converged[0]:
        raise ConvergenceError(f"2-DOF stiffness fit did not converge in {iterations} iterations")
    k1, k2 = k[0]
    a_fit, d1, d2 = hopf_a_and_sensitivity(b, k1, k2, known.m1, known.m2, known.c1, known.c2)
    resid = a - a_fit
    jac = np.stack([d1, d2], axis=1)
    cov = np.linalg.inv(jac.T @ (weights[:, None] * jac))
    if scaled:
        dof = max(1, a.size - 2)
        cov = cov * float(np.sum(weights * resid ** 2)) / dof
    return StiffnessEstimate(
        k1=float(k1), k2=float(k2),
        covariance=((float(cov[0, 0]), float(cov[0, 1])), (float(cov[1, 0]), float(cov[1, 1]))),
        k1_std=float(math.sqrt(cov[0, 0])), k2_std=float(math.sqrt(cov[1, 1])),
        residual_rms=float(np.sqrt(np.mean(resid ** 2))), iterations=iterations,
        converged=True)


def monte_carlo_two_dof(true_k: tuple[float, float] = PAPER_TRUE_K,
                        b_values: Sequence[float] = PAPER_B_VALUES,
                        sigma_a: float = PAPER_SIGMA_A, sets: int = 10000,
                        seed: int | None = 0,
                        params_known: TwoDofParameters | None = None) -> MonteCarloResult:
    """The paper's Monte Carlo: noisy ``a`` on the exact boundary, refit every set.

    All sets are fitted at once by a batched Gauss-Newton (10,000 sets take
    well under a second).

    Parameters
    ----------
    true_k : (float, float)
        Stiffnesses generating the exact boundary (paper: 0.9, 0.9).
    b_values : sequence of float
        Design (default :data:`PAPER_B_VALUES`).
    sigma_a : float
        Standard deviation of the noise on ``a`` (paper: 0.05).
    sets : int
        Number of noisy data sets (paper: 10,000).
    seed : int or None
        Seed of ``numpy.random.default_rng``.
    params_known : TwoDofParameters, optional
        Masses, dampers and the starting guess (healthy by default).
    """
    known = _known_or_default(params_known)
    sets = require_int("sets", sets, minimum=2)
    sigma_a = require_positive("sigma_a", sigma_a)
    b, a_true, _ = _two_dof_design(b_values, true_k, known)
    rng = np.random.default_rng(seed)
    a_meas = a_true[None, :] + sigma_a * rng.standard_normal((sets, b.size))
    k, converged, _ = _batched_gauss_newton(a_meas, b, np.full(b.size, 1.0 / sigma_a ** 2),
                                            np.array([known.k1, known.k2]), known)
    good = k[converged]
    mean = good.mean(axis=0)
    std = good.std(axis=0, ddof=1)
    crb = cramer_rao_bound(b, true_k, sigma_a, known)
    return MonteCarloResult(
        true_k=(float(true_k[0]), float(true_k[1])), b_values=tuple(float(v) for v in b),
        sigma_a=sigma_a, sets=sets, seed=seed, mean=(float(mean[0]), float(mean[1])),
        std=(float(std[0]), float(std[1])), crb=crb,
        efficiency=(crb[0] / float(std[0]), crb[1] / float(std[1])),
        failures=int(np.count_nonzero(~converged)))


# ---------------------------------------------------------------------------------------
# panel damage


@dataclass(frozen=True)
class DamageEstimateResult:
    """A damage estimate; mirrors bifmorph_msgs/DamageEstimate.

    Attributes
    ----------
    method : {'model-based', 'model-less'}
    locations : tuple of float
        Candidate locations (x = X/l); empty for the model-less method.
    levels, level_std : tuple of float
        Fitted loss ``1 - S_r`` at each location and its standard deviation.
    identifiable : tuple of bool
        Whether a :data:`REFERENCE_LEVEL` damage there would move some measured
        point by more than :data:`IDENTIFIABILITY_FACTOR` of its sigma.
    best_location, best_location_std : float
        Best-fitting location and its spread (NaN for model-less).
    best_level, best_level_std : float
        Level there (model-less: graded from the calibration, NaN without one).
    identifiable_set : tuple of float
        Locations whose fit is statistically indistinguishable from the best.
    damage_detected : bool
        Model-based: the best level is significantly > 0 at an identifiable
        location. Model-less: the boundary shift is significant.
    low_confidence : bool
        Few points, a poor fit, or a best location that is not identifiable.
    residual : float
        rms misfit in units of ``a`` (model-less: rms of ``a - a_baseline``).
    points_used : int
    boundary_shift : float
        Weighted mean relative shift ``(a - a_healthy) / a_healthy``.
    summary : str
        One human sentence.
    """

    method: str
    locations: tuple[float, ...]
    levels: tuple[float, ...]
    level_std: tuple[float, ...]
    identifiable: tuple[bool, ...]
    best_location: float
    best_location_std: float
    best_level: float
    best_level_std: float
    identifiable_set: tuple[float, ...]
    damage_detected: bool
    low_confidence: bool
    residual: float
    points_used: int
    boundary_shift: float
    summary: str


def default_candidate_locations(sections: int) -> tuple[float, ...]:
    """Every second interior node, ``x = 2/m, 4/m, ..., 1 - 2/m`` (39 at m = 80)."""
    sections = require_int("sections", sections, minimum=4)
    return tuple(k / sections for k in range(2, sections - 1, 2))


def _ranges(values: Sequence[float], spacing: float) -> str:
    """``"0.05-0.2, 0.3"``: consecutive candidates merged into ranges."""
    if not values:
        return "none"
    groups = [[values[0]]]
    for v in values[1:]:
        if v - groups[-1][-1] <= spacing * 1.5:
            groups[-1].append(v)
        else:
            groups.append([v])
    return ", ".join(f"{g[0]:.3g}" if len(g) == 1 else f"{g[0]:.3g}-{g[-1]:.3g}" for g in groups)


@dataclass(frozen=True)
class _HealthyPoint:
    a: float
    slope: float                 # da/db along the healthy boundary
    eigenvalue: complex          # the critical (flutter) eigenvalue there
    sensitivity: np.ndarray      # da/dlevel at every candidate, on the identifier's loop


class PanelDamageIdentifier:
    """Model-based damage identification on the panel, with cached healthy quantities.

    The detector keeps one instance and calls :meth:`identify` after every
    new boundary point; the healthy Hopf point, its critical eigenvalue and
    the linear sensitivities at every candidate are computed once per ``b``.

    Notes
    -----
    1. Healthy Hopf ``a0(b)`` of the loop (``boundary`` for the first ``b``,
       then Newton on the critical eigenvalue from the nearest known ``b``).
    2. Linear sensitivities ``s_j(b) = da/dlevel`` for one-section damage at
       every candidate node, all at once from the left/right critical
       eigenvectors of the loop's own closed-loop matrix
       (:func:`.stability.stiffness_row_sensitivities`: ``dz = u^H dM v``, with
       the exact derivative of the sampled map; the stiffness depends on
       ``S_r`` row by row, so ``dA/dS_r,j`` is one row). Measured against a
       finite difference of :meth:`model_boundary`: within 2 % (or 0.02
       absolute where ``|s| < 1``) for the continuous loop and h <= 0.0017,
       b in [-4, 4], every candidate.
    3. Bounded (level >= 0) weighted least squares of the level at every
       candidate, then Gauss-Newton with secant derivatives on the *nonlinear*
       model boundary (damaged plant, Newton Hopf solve) at the
       ``refine_candidates`` best identifiable candidates.
    4. Best location by chi-square; identifiable set by the chi-square
       difference (``chi2(1)`` quantile, scaled by the reduced chi-square when
       the fit is worse than the sigmas say). Damage is *detected* only when
       the best location is identifiable and its level exceeds ``detection_z``
       standard deviations; a boundary that rejects the healthy model but is
       best explained at a location that is not identifiable is reported as
       such, with ``low_confidence``.
    5. A refined candidate whose model Hopf point cannot be solved (Newton,
       then a bracketed solve) is excluded from the fit and named in the
       summary, with ``low_confidence``; if it is the best candidate,
       :meth:`identify` raises :class:`.validation.ConvergenceError`.

    Continuity: the estimate is a continuous function of the points' ``a``
    and ``sigma`` away from genuine ties -- a change of 1e-9 relative keeps
    the best location and moves the level by < 1e-6 (tested). Ties are
    decided with tolerances (:data:`TIE_CHI2`, :data:`TIE_LEVEL`), never on
    exact float equality, so the same points give the same estimate on any
    machine to those tolerances (BLAS rounding differs by ~1e-13 relative).

    The loop must go unstable through flutter first: a loop whose first
    instability is another mode (mode 3 at h = 0.0025; see
    :data:`FLUTTER_FIRST_MAX_PERIOD`) is refused with
    :class:`UnsupportedLoopError` at its first ``b``.

    Identifiability depends on the design: with x_s = x_a = 1/2, m = 80 and
    sigma = 0.05 % of ``|a|``, damage at x = 1/4 is not identifiable for
    ``b`` in [-10, 2] (5 % there moves ``a`` by <= 0.13 %, under 3 sigma) but
    becomes marginally identifiable once points with ``b`` >~ 4 are measured
    (0.157 % at b = 5), where the fit then finds ~10 % over x ~ 0.12-0.35.

    Parameters
    ----------
    baseline_params : PanelParameters
        The healthy panel (its ``damage`` is the baseline's own, usually none).
    loop : ContinuousLoop or SampledLoop
        The loop the measurements were taken with.
    candidate_locations : sequence of float, optional
        Node-aligned candidates (default :func:`default_candidate_locations`).
    boundary : callable, optional
        ``boundary(plant, b, loop)`` returning a Hopf point (an object with
        ``.a``) or ``a``; seeds the healthy boundary. Default
        :func:`.boundary.hopf_point`.
    reference_level, identifiability_factor, detection_z : float
        See :data:`REFERENCE_LEVEL`, :data:`IDENTIFIABILITY_FACTOR`, :data:`DETECTION_Z`.
    refine_candidates : int
        Candidates refined on the nonlinear model (0 for linear only).
    refine_steps : int
        Nonlinear model evaluations per refined candidate.
    model_error : float
        Relative error of the model boundary, added in quadrature to every
        point's sigma (:data:`MODEL_ERROR`).
    """

    def __init__(self, baseline_params: PanelParameters, loop, *,
                 candidate_locations: Sequence[float] | None = None,
                 boundary: Callable | None = None,
                 reference_level: float = REFERENCE_LEVEL,
                 identifiability_factor: float = IDENTIFIABILITY_FACTOR,
                 detection_z: float = DETECTION_Z,
                 refine_candidates: int = 2, refine_steps: int = 1,
                 model_error: float = MODEL_ERROR):
        if not isinstance(baseline_params, PanelParameters):
            raise ParameterError(
                f"baseline_params must be PanelParameters, got {baseline_params!r}")
        self.params = baseline_params
        self.loop = require_loop(loop)
        self.model = PanelModel(baseline_params)
        m = self.model.sections
        locations = (default_candidate_locations(m) if candidate_locations is None
                     else require_sorted_finite("candidate_locations", candidate_locations))
        nodes = []
        for x in locations:
            k = round(x * m)
            if abs(x * m - k) > 1e-9 or not 1 <= k <= m - 1:
                raise ParameterError(
                    f"candidate_locations must be interior nodes k/{m}, got {x:g}")
            nodes.append(k - 1)
        self.locations = tuple(float(x) for x in locations)
        self._nodes = np.array(nodes)
        self._spacing = (float(np.min(np.diff(self.locations))) if len(self.locations) > 1
                         else 1.0 / m)
        if boundary is None:
            from .boundary import hopf_point as boundary
        if not callable(boundary):
            raise ParameterError(f"boundary must be callable(plant, b, loop), got {boundary!r}")
        self._boundary = boundary
        self.reference_level = require_range("reference_level", reference_level, 0.0, LEVEL_MAX,
                                             low_open=True)
        self.identifiability_factor = require_positive("identifiability_factor",
                                                       identifiability_factor)
        self.detection_z = require_positive("detection_z", detection_z)
        self.refine_candidates = require_int("refine_candidates", refine_candidates, minimum=0)
        self.refine_steps = require_int("refine_steps", refine_steps, minimum=1)
        self.model_error = require_positive("model_error", model_error, allow_zero=True)
        self._healthy: dict[float, _HealthyPoint] = {}
        d2 = self.model.second_difference
        # d(stiffness)/d(S_r at node j) is row j of this operator
        # (panel.py: L = -diag(S_r) D4 + R_x diag(S_r) D2 - lambda D1)
        self._stiffness_by_ratio = (-(d2 @ d2) + baseline_params.inplane_load * d2).tocsr()
        second, third = self.model.vacuum_modal_frequencies(3)[1:]
        self._flutter_frequency_limit = 0.5 * (second + third)
        #: Count of nonlinear (damaged-model) Hopf solves, for budgets and tests.
        self.model_solves = 0

    # -- model boundary -----------------------------------------------------------------

    def healthy_point(self, b: float) -> _HealthyPoint:
        """Healthy Hopf point, boundary slope and sensitivities at ``b`` (cached)."""
        b = require_real("b", b)
        if b in self._healthy:
            return self._healthy[b]
        if self._healthy:  # Newton from the nearest known b, first-order predictor
            near_b = min(self._healthy, key=lambda v: abs(v - b))
            near = self._healthy[near_b]
            a, crit = self._hopf_solve(self.model, b, near.a + near.slope * (b - near_b))
        else:
            point = self._boundary(self.model, b, self.loop)
            a = float(getattr(point, "a", point))
            crit = critical_eigenvalue(self.model, a, b, self.loop)
        self._require_flutter(a, b, crit)
        entry = _HealthyPoint(a=a, slope=-crit.gradient[1] / crit.gradient[0],
                              eigenvalue=crit.eigenvalue,
                              sensitivity=self._sensitivity(a, b, crit))
        self._healthy[b] = entry
        return entry

    def _require_flutter(self, a: float, b: float, crit: CriticalEigenvalue) -> None:
        """Refuse a loop whose first instability at ``b`` is not the flutter mode."""
        if crit.frequency < self._flutter_frequency_limit:
            return
        raise UnsupportedLoopError(
            f"loop {self.loop.describe()}: its first instability at b = {b:g} (a = {a:.4g}) is "
            f"a mode at omega = {crit.frequency:.4g} rad/tau, not the panel's flutter mode "
            f"(omega below {self._flutter_frequency_limit:.4g}); the identifier needs a loop "
            f"that goes unstable through flutter first: a shorter control period or less "
            f"latency (measured on the healthy m = 80 panel without latency, b in [-4, 4]: "
            f"h <= {FLUTTER_FIRST_MAX_PERIOD['zoh']:g} with hold 'zoh', "
            f"h <= {FLUTTER_FIRST_MAX_PERIOD['integrator']:g} with hold 'integrator')")

    def _sensitivity(self, a: float, b: float, crit: CriticalEigenvalue) -> np.ndarray:
        """``da/dlevel`` at every candidate, on the identifier's own loop."""
        dsigma_dratio = stiffness_row_sensitivities(self.model, a, b, crit.eigenvalue,
                                                    self._stiffness_by_ratio, self.loop)
        # level = 1 - S_r / S_r0 on top of the baseline ratio: dS_r = -S_r0 dlevel
        da_dlevel = self.model.stiffness_ratio * dsigma_dratio / crit.gradient[0]
        return da_dlevel[self._nodes]

    def _hopf_solve(self, plant: PanelModel, b: float, a: float, near: complex | None = None):
        """Hopf point ``(a, critical eigenvalue)`` of ``plant`` at ``b`` from a guess ``a``.

        Newton on the critical eigenvalue (:meth:`_hopf_newton`); if it fails,
        a bracketed solve (:meth:`_hopf_bracketed`). Either answer passes the
        same spectrum check: no mode grows faster than :data:`HOPF_CHECK` of
        ``|a|`` allows.

        Raises
        ------
        ConvergenceError
            When neither solve finds the point (the message gives both reasons).
        """
        try:
            return self._hopf_newton(plant, b, a, near)
        except ConvergenceError as newton_error:
            try:
                return self._hopf_bracketed(plant, b, a)
            except ConvergenceError as bracket_error:
                raise ConvergenceError(f"{bracket_error} (Newton: {newton_error})") from None

    def _hopf_newton(self, plant: PanelModel, b: float, a: float, near: complex | None = None):
        """Newton from a close guess ``a``; raises ConvergenceError rather than wander.

        With ``near`` (the healthy panel's critical eigenvalue at ``b``, which
        a damaged panel's flutter eigenvalue at the predicted ``a`` is close
        to) Newton tracks the eigenvalue nearest it from ``a``. Without, the
        critical mode is identified on the unstable side (the guess pushed
        away from 0 by :data:`OUTWARD_PUSH` until the spectrum has a growing mode):
        on the stable side the spectral abscissa is a plateau (-0.5, modes the
        gains hardly move) with a second mode close to the critical one, where
        nearest-eigenvalue tracking could jump. Newton then follows that mode
        by Rayleigh-quotient tracking; a step longer than :data:`NEWTON_MAX_STEP`
        of ``|a|`` (or away from the guess' sign) ends it, and the whole spectrum
        is checked at the end.
        """
        start, lam = a, near
        if near is None:
            push = math.copysign(OUTWARD_PUSH * max(1.0, abs(a)), a)  # away from a = 0
            for _ in range(PUSH_DOUBLINGS):
                crit = critical_eigenvalue(plant, a + push, b, self.loop)
                if crit.growth_rate > 0:
                    break
                push *= 2.0
            else:
                raise ConvergenceError(f"no instability found beyond a = {a:.9g} at b = {b:g}")
            a, lam = a + push, crit.eigenvalue
        for _ in range(TRACK_MAXITER):
            crit = tracked_eigenvalue(plant, a, b, lam, self.loop)
            step = -crit.growth_rate / crit.gradient[0]
            if not abs(step) <= NEWTON_MAX_STEP * max(1.0, abs(a)):
                raise ConvergenceError(
                    f"Hopf Newton solve at b = {b:g} left the neighbourhood of its guess "
                    f"a = {start:.9g} (step {step:.3g} from a = {a:.9g})")
            a, lam = a + step, crit.eigenvalue
            if abs(step) <= TRACK_TOLERANCE * max(1.0, abs(a)):
                break
        else:
            raise ConvergenceError(
                f"Hopf Newton solve at b = {b:g} did not converge in {TRACK_MAXITER} "
                f"iterations (last a = {a:.9g})")
        return a, self._checked(plant, a, b)

    def _hopf_bracketed(self, plant: PanelModel, b: float, a: float):
        """Brent's method on the spectral abscissa between a stable and an unstable ``a``.

        The bracket grows from the guess: the unstable end outward (away from
        0) and the stable end inward, each by doubling steps of
        :data:`OUTWARD_PUSH` of ``|a|`` (the inward end stops at ``a = 0``,
        where the healthy open loop is stable).
        """
        def rate(value):
            return critical_eigenvalue(plant, value, b, self.loop).growth_rate

        direction = math.copysign(1.0, a) if a != 0 else -1.0
        width = OUTWARD_PUSH * max(1.0, abs(a))
        outer = inner = None
        for _ in range(PUSH_DOUBLINGS):
            if outer is None and rate(a + direction * width) > 0:
                outer = a + direction * width
            if inner is None:
                candidate = a - direction * min(width, abs(a))
                if rate(candidate) <= 0:
                    inner = candidate
            if outer is not None and inner is not None:
                break
            width *= 2.0
        else:
            raise ConvergenceError(
                f"no bracket of a stable and an unstable a found around a = {a:.9g} at "
                f"b = {b:g} (searched {width:.3g} each way)")
        try:
            root = optimize.brentq(rate, inner, outer, xtol=TRACK_TOLERANCE * max(1.0, abs(a)),
                                   rtol=4 * np.finfo(float).eps, maxiter=BRACKET_MAXITER)
        except RuntimeError as error:  # brentq's "failed to converge"
            raise ConvergenceError(f"bracketed Hopf solve at b = {b:g}: {error}") from None
        return root, self._checked(plant, root, b)

    def _checked(self, plant: PanelModel, a: float, b: float) -> CriticalEigenvalue:
        """The critical eigenvalue at ``a``, which must be neutral (a Hopf point)."""
        check = critical_eigenvalue(plant, a, b, self.loop)
        if abs(check.growth_rate) > abs(check.gradient[0]) * HOPF_CHECK * max(1.0, abs(a)):
            raise ConvergenceError(
                f"Hopf solve at b = {b:g} ended at a = {a:.9g} where another mode is critical "
                f"(growth rate {check.growth_rate:.3g})")
        return check

    def model_boundary(self, location: float, level: float, b_values: Sequence[float]
                       ) -> np.ndarray:
        """``a`` of the Hopf point with one-section damage ``level`` at ``location``.

        Newton from the linear predictor at each ``b``, tracking the healthy critical
        eigenvalue (a bracketed solve if Newton fails; see :meth:`_hopf_solve`).
        """
        j = self.locations.index(location)
        region = section_damage(location, require_range("level", level, 0.0, LEVEL_MAX),
                                self.model.sections)
        plant = PanelModel(self.params.with_damage(*self.params.damage, region))
        out = []
        for b in b_values:
            healthy = self.healthy_point(b)
            a_guess = healthy.a + healthy.sensitivity[j] * level
            out.append(self._hopf_solve(plant, b, a_guess, healthy.eigenvalue)[0])
            self.model_solves += 1
        return np.array(out)

    # -- estimate -----------------------------------------------------------------------

    def identify(self, points) -> DamageEstimateResult:
        """Estimate one-section damage from measured boundary points.

        Parameters
        ----------
        points : sequence
            Measured Hopf points (see :func:`as_observations`).

        Returns
        -------
        DamageEstimateResult
            ``method = 'model-based'``.
        """
        obs = as_observations(points)
        b = np.array([p.b for p in obs])
        a = np.array([p.a for p in obs])
        healthy = [self.healthy_point(v) for v in b]
        a0 = np.array([h.a for h in healthy])
        sigma = np.hypot([p.sigma for p in obs], self.model_error * np.abs(a0))
        weights = 1.0 / sigma ** 2
        sens = np.array([h.sensitivity for h in healthy])           # (n_points, n_candidates)
        resid0 = a - a0

        info = weights @ (sens * sens)
        with np.errstate(divide="ignore", invalid="ignore"):
            levels = np.where(info > 0, (weights * resid0) @ sens / info, 0.0)
            level_std = np.where(info > 0, 1.0 / np.sqrt(info), np.inf)
        levels = np.clip(levels, LEVEL_MIN, LEVEL_MAX)
        fitted = resid0[:, None] - sens * levels[None, :]
        chi2 = weights @ (fitted * fitted)
        identifiable = (np.abs(sens) * self.reference_level / sigma[:, None]).max(axis=0) \
            > self.identifiability_factor

        n = len(obs)
        window = REFINE_WINDOW * stats.chi2.ppf(SET_CONFIDENCE, 1) * max(
            1.0, chi2.min() / (n - 1) if n > 1 else 1.0)
        order = self._refine_order(chi2, levels, identifiable, window)
        best_resid, failed = {}, {}
        for j in order:
            try:
                levels[j], level_std[j], chi2[j], best_resid[j] = self._refine(
                    j, b, a, a0, weights, levels[j])
            except ConvergenceError as error:
                failed[j] = str(error)
        best = self._best(chi2, levels)
        if best in failed:
            raise ConvergenceError(
                f"the best-fitting candidate x = {self.locations[best]:g} (linear level "
                f"{levels[best]:.3f}) has no model Hopf point: {failed[best]}")
        # a candidate the model cannot solve is out of the fit, not kept at its linear value
        chi2[list(failed)] = np.inf
        reduced = chi2[best] / (n - 1) if n > 1 else 1.0
        threshold = stats.chi2.ppf(SET_CONFIDENCE, 1) * max(1.0, reduced)
        delta = chi2 - chi2[best]
        in_set = delta <= threshold
        likelihood = np.exp(-0.5 * delta / max(1.0, reduced))
        x = np.array(self.locations)
        spread = math.sqrt(float(likelihood @ (x - x[best]) ** 2 / likelihood.sum()))
        location_std = max(spread, self._spacing / math.sqrt(12.0))
        resid_best = best_resid.get(best, fitted[:, best])
        misfit = n > 1 and stats.chi2.sf(chi2[best], n - 1) < MISFIT_PROBABILITY
        z = levels[best] / level_std[best]
        detected = bool(identifiable[best] and levels[best] > 0 and z > self.detection_z)
        chi2_healthy = float(weights @ (resid0 * resid0))
        unexplained = not detected and chi2_healthy - chi2[best] > self.detection_z ** 2
        low_confidence = bool(n < MIN_CONFIDENT_POINTS or misfit or unexplained or failed)
        relative_weights = weights * a0 ** 2          # 1 / sigma^2 of the relative shift
        shift = float(relative_weights @ (resid0 / a0) / relative_weights.sum())
        summary = self._summary(detected, unexplained, best, levels, level_std, location_std,
                                identifiable, in_set)
        if failed:
            summary += (f"; model Hopf solve failed at x = "
                        f"{', '.join(f'{self.locations[j]:g}' for j in sorted(failed))} "
                        "(excluded from the fit)")
        return DamageEstimateResult(
            method=METHOD_MODEL_BASED, locations=self.locations,
            levels=tuple(float(v) for v in levels), level_std=tuple(float(v) for v in level_std),
            identifiable=tuple(bool(v) for v in identifiable),
            best_location=self.locations[best], best_location_std=location_std,
            best_level=float(levels[best]), best_level_std=float(level_std[best]),
            identifiable_set=tuple(x[in_set].tolist()), damage_detected=detected,
            low_confidence=low_confidence, residual=float(np.sqrt(np.mean(resid_best ** 2))),
            points_used=n, boundary_shift=shift, summary=summary)

    def _refine_order(self, chi2, levels, identifiable, window) -> list[int]:
        """Candidates to refine: the ``refine_candidates`` best eligible ones by linear chi2.

        The cut is extended over candidates within :data:`TIE_CHI2` of the last
        one taken (up to twice ``refine_candidates``, which bounds the cost when
        uninformative points fit everywhere alike), so that which candidates
        are refined does not hinge on how rounding orders two (near-)equal
        chi-squares.
        """
        eligible = [j for j in range(len(chi2)) if identifiable[j]
                    and MIN_REFINE_LEVEL <= levels[j] <= MAX_REFINE_LEVEL
                    and chi2[j] - chi2.min() <= window]
        eligible.sort(key=lambda j: (chi2[j], j))
        if len(eligible) <= self.refine_candidates or self.refine_candidates == 0:
            return eligible[: self.refine_candidates]
        last = chi2[eligible[self.refine_candidates - 1]]
        tied = [j for j in eligible if chi2[j] <= last + TIE_CHI2]
        return tied[: 2 * self.refine_candidates]

    def _best(self, chi2, levels) -> int:
        """Index of the best candidate.

        Fits the data cannot tell apart (chi-square within :data:`TIE_CHI2` of
        the smallest, e.g. every candidate fits one point exactly): the least
        damage that explains the measured shift; levels within
        :data:`TIE_LEVEL` of that least one count as equal and the first such
        location is taken. No decision rests on an exact float comparison.
        """
        ties = np.flatnonzero(chi2 - chi2.min() <= TIE_CHI2)
        least = np.abs(levels[ties]).min()
        return int(ties[np.flatnonzero(np.abs(levels[ties]) <= least + TIE_LEVEL)[0]])

    def _refine(self, j, b, a, a0, weights, level):
        """Gauss-Newton with secant derivatives on the nonlinear model boundary.

        Each step evaluates the damaged model at the current level; the secant
        from the previous evaluation (the healthy boundary first) is the
        derivative. Returns the level after the last step with its std, the
        chi-square and residuals predicted there. The result is a smooth
        function of the points (the steps stop early only once a step moves
        the level by less than :data:`TIE_LEVEL`).
        """
        prev_level, prev_a = 0.0, a0
        for _ in range(self.refine_steps):
            model_a = self.model_boundary(self.locations[j], level, b)
            slope = (model_a - prev_a) / (level - prev_level)
            resid = a - model_a
            info = float(weights @ (slope * slope))
            prev_level, prev_a = level, model_a
            target = level + float(weights @ (slope * resid)) / info
            level = float(np.clip(target, MIN_REFINE_LEVEL, LEVEL_MAX))
            if abs(level - prev_level) <= TIE_LEVEL:
                break
        final = float(np.clip(target, LEVEL_MIN, LEVEL_MAX))
        resid = resid - slope * (final - prev_level)    # linear prediction at the final level
        return final, 1.0 / math.sqrt(info), float(weights @ (resid * resid)), resid

    def _summary(self, detected, unexplained, best, levels, level_std, location_std,
                 identifiable, in_set) -> str:
        x = self.locations
        seen = [x[j] for j in range(len(x)) if identifiable[j]]
        unseen = [x[j] for j in range(len(x)) if not identifiable[j]]
        blind = (f"; damage at x in [{_ranges(unseen, self._spacing)}] is not identifiable "
                 "from this boundary" if unseen else "")
        if detected:
            consistent = [x[j] for j in range(len(x)) if in_set[j]]
            return (f"damage detected: level {levels[best]:.3f} +- {level_std[best]:.3f} at "
                    f"x = {x[best]:.3f} +- {location_std:.3f} (consistent locations x in "
                    f"[{_ranges(consistent, self._spacing)}]){blind}")
        if unexplained:
            where = ("not identifiable from this boundary" if not identifiable[best]
                     else f"not significant (level {levels[best]:.3f} +- {level_std[best]:.3f})")
            return (f"boundary deviates from the baseline model; best explained by damage near "
                    f"x = {x[best]:.3f}, which is {where}; no damage detected at identifiable "
                    f"locations x in [{_ranges(seen, self._spacing)}]{blind}")
        if not unseen:
            return ("no damage detected: consistent with the healthy panel at every candidate "
                    "location")
        return (f"no damage detected at identifiable locations x in "
                f"[{_ranges(seen, self._spacing)}]{blind}")


def identify_panel_damage(points, baseline_params: PanelParameters, loop, *,
                          candidate_locations: Sequence[float] | None = None,
                          boundary: Callable | None = None,
                          identifier: PanelDamageIdentifier | None = None,
                          **options) -> DamageEstimateResult:
    """One-shot model-based panel identification (see :class:`PanelDamageIdentifier`).

    Pass ``identifier`` (built once) to reuse its cached healthy quantities
    across calls; ``options`` go to the identifier's constructor.
    """
    if identifier is None:
        identifier = PanelDamageIdentifier(baseline_params, loop,
                                           candidate_locations=candidate_locations,
                                           boundary=boundary, **options)
    return identifier.identify(points)


# ---------------------------------------------------------------------------------------
# model-less


def compare_boundaries(measured_points, baseline_points, *,
                       shift_per_level: float | None = None,
                       detection_z: float = DETECTION_Z) -> DamageEstimateResult:
    """Model-less detection and grading (Section 5): measured vs healthy baseline boundary.

    The baseline ``a(b)`` is interpolated at every measured ``b`` inside the
    baseline's ``b`` range (a cubic spline from :data:`SPLINE_MIN_POINTS`
    points, else linearly; its sigma linearly); points outside it are not
    used. The relative shift ``(a - a_base) / a_base`` has the sigma of
    both points. Damage is detected when the weighted mean shift is more than
    ``detection_z`` sigmas from 0, or when the shifts as a whole reject 0 at
    the same tail probability (a shape change with zero mean).

    Parameters
    ----------
    measured_points, baseline_points : sequence
        Boundary points (see :func:`as_observations`); the baseline needs at
        least 2 distinct ``b`` unless the measured ``b`` coincide with it.
    shift_per_level : float, optional
        Calibration: relative shift per unit level (e.g. from a measured damaged
        run, :func:`calibrate_shift_per_level`, or a model: -0.995 for one
        section at x = 1/2). Without it, ``best_level`` is NaN.
    detection_z : float

    Returns
    -------
    DamageEstimateResult
        ``method = 'model-less'``; locations are not resolved; low confidence
        when some measured or baseline point was unconfirmed (:func:`flag_unconfirmed`).
    """
    measured = as_observations(measured_points, "measured_points")
    baseline = sorted(as_observations(baseline_points, "baseline_points"), key=lambda p: p.b)
    detection_z = require_positive("detection_z", detection_z)
    if shift_per_level is not None:
        shift_per_level = require_real("shift_per_level", shift_per_level)
        if shift_per_level == 0:
            raise ParameterError("shift_per_level must be nonzero, got 0")
    bb = np.array([p.b for p in baseline])
    if np.any(np.diff(bb) <= 0):
        raise ParameterError(f"baseline_points must have distinct b, got {bb.tolist()}")
    ab = np.array([p.a for p in baseline])
    sb = np.array([p.sigma for p in baseline])
    used = [p for p in measured if bb[0] - 1e-12 <= p.b <= bb[-1] + 1e-12]
    if not used:
        raise ParameterError(f"measured_points have no b inside the baseline range "
                             f"[{bb[0]:g}, {bb[-1]:g}]")
    b = np.array([p.b for p in used])
    a = np.array([p.a for p in used])
    if bb.size >= SPLINE_MIN_POINTS:
        a_base = interpolate.CubicSpline(bb, ab)(b)
    else:
        a_base = np.interp(b, bb, ab)
    sigma = np.sqrt(np.array([p.sigma for p in used]) ** 2 + np.interp(b, bb, sb) ** 2)
    rel = (a - a_base) / a_base
    rel_sigma = sigma / np.abs(a_base)
    w = 1.0 / rel_sigma ** 2
    shift = float(np.sum(w * rel) / np.sum(w))
    shift_std = float(1.0 / math.sqrt(np.sum(w)))
    z = shift / shift_std
    tail = 2 * stats.norm.sf(detection_z)
    shape_p = float(stats.chi2.sf(np.sum(w * rel * rel), rel.size))
    detected = bool(abs(z) > detection_z or shape_p < tail)
    if shift_per_level is None:
        level = level_std = math.nan
        grade = ""
    else:
        level = shift / shift_per_level
        level_std = shift_std / abs(shift_per_level)
        grade = f", graded level {level:.3f} +- {level_std:.3f}"
    n_used = len(used)
    verdict = "damage detected" if detected else "no significant change"
    summary = (f"{verdict}: boundary shift {100 * shift:+.2f} % +- {100 * shift_std:.2f} % vs "
               f"the baseline over {n_used} points (z = {z:.1f}){grade}; location not resolved "
               f"without a model")
    return flag_unconfirmed(DamageEstimateResult(
        method=METHOD_MODEL_LESS, locations=(), levels=(), level_std=(), identifiable=(),
        best_location=math.nan, best_location_std=math.nan, best_level=level,
        best_level_std=level_std, identifiable_set=(), damage_detected=detected,
        low_confidence=n_used < MIN_CONFIDENT_POINTS, residual=float(np.sqrt(np.mean(
            (a - a_base) ** 2))), points_used=n_used, boundary_shift=shift, summary=summary),
        [*used, *baseline])


def calibrate_shift_per_level(damaged_points, baseline_points, level: float) -> float:
    """Relative boundary shift per unit level from a run with known damage ``level``."""
    level = require_range("level", level, 0.0, 1.0, low_open=True, high_open=True)
    return compare_boundaries(damaged_points, baseline_points).boundary_shift / level
