"""The 2-DOF fit (Section 2.2): ``(k1, k2)`` from Hopf points, its Cramer-Rao bound, Monte Carlo."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..models.two_dof import TwoDofParameters, hopf_a_and_sensitivity
from ..validation import (
    ConvergenceError,
    ParameterError,
    require_int,
    require_positive,
    require_real,
    require_sorted_finite,
)
from .observations import BoundaryObservation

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
