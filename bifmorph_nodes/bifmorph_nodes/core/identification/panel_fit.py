"""The model-based panel fit (Section 4.2): one-section damage at each candidate node.

Each candidate's level comes from a linear least-squares fit on the sensitivities of
the healthy Hopf points, refined on the nonlinear model; the module also says where
the measurements can see damage at all (*identifiability*) and which locations the
data cannot tell apart (*identifiable set*).
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np
from scipy import stats

from ..analysis.stability import require_loop
from ..models.panel import PanelModel, PanelParameters
from ..validation import (
    ConvergenceError,
    ParameterError,
    require_int,
    require_positive,
    require_range,
    require_sorted_finite,
)
from .model_hopf import HealthyPoint, ModelHopfMixin
from .observations import as_observations
from .results import (
    DETECTION_Z,
    LEVEL_MAX,
    LEVEL_MIN,
    METHOD_MODEL_BASED,
    MIN_CONFIDENT_POINTS,
    DamageEstimateResult,
    candidate_nodes,
    default_candidate_locations,
    location_ranges,
)

#: Damage level used to decide identifiability (5 % loss on one section).
REFERENCE_LEVEL = 0.05
#: A location is identifiable when REFERENCE_LEVEL there moves some measured
#: point by more than this many of its standard deviations.
IDENTIFIABILITY_FACTOR = 3.0
#: Confidence of the identifiable set and of the misfit test.
SET_CONFIDENCE = 0.95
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
#: A best fit whose chi-square tail probability is below this is a misfit (low confidence).
MISFIT_PROBABILITY = 0.01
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


# ---------------------------------------------------------------------------------------
# measured points


# ---------------------------------------------------------------------------------------
# 2-DOF: least squares on Eq. (7)


# ---------------------------------------------------------------------------------------
# panel damage


class PanelDamageIdentifier(ModelHopfMixin):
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
        self.locations = tuple(float(x) for x in locations)
        self._nodes = candidate_nodes(locations, m)
        self._spacing = (float(np.min(np.diff(self.locations))) if len(self.locations) > 1
                         else 1.0 / m)
        if boundary is None:
            from ..analysis.boundary import hopf_point as boundary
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
        self._healthy: dict[float, HealthyPoint] = {}
        d2 = self.model.second_difference
        # d(stiffness)/d(S_r at node j) is row j of this operator
        # (panel.py: L = -diag(S_r) D4 + R_x diag(S_r) D2 - lambda D1)
        self._stiffness_by_ratio = (-(d2 @ d2) + baseline_params.inplane_load * d2).tocsr()
        second, third = self.model.vacuum_modal_frequencies(3)[1:]
        self._flutter_frequency_limit = 0.5 * (second + third)
        #: Count of nonlinear (damaged-model) Hopf solves, for budgets and tests.
        self.model_solves = 0

    # -- model boundary -----------------------------------------------------------------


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
        blind = (f"; damage at x in [{location_ranges(unseen, self._spacing)}] is not identifiable "
                 "from this boundary" if unseen else "")
        if detected:
            consistent = [x[j] for j in range(len(x)) if in_set[j]]
            return (f"damage detected: level {levels[best]:.3f} +- {level_std[best]:.3f} at "
                    f"x = {x[best]:.3f} +- {location_std:.3f} (consistent locations x in "
                    f"[{location_ranges(consistent, self._spacing)}]){blind}")
        if unexplained:
            where = ("not identifiable from this boundary" if not identifiable[best]
                     else f"not significant (level {levels[best]:.3f} +- {level_std[best]:.3f})")
            return (f"boundary deviates from the baseline model; best explained by damage near "
                    f"x = {x[best]:.3f}, which is {where}; no damage detected at identifiable "
                    f"locations x in [{location_ranges(seen, self._spacing)}]{blind}")
        if not unseen:
            return ("no damage detected: consistent with the healthy panel at every candidate "
                    "location")
        return (f"no damage detected at identifiable locations x in "
                f"[{location_ranges(seen, self._spacing)}]{blind}")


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


