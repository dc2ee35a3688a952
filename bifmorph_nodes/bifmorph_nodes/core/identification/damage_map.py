"""The damage map of the whole panel and the fit of several simultaneous damages.

Fuses the boundary points of every station and kind (:mod:`.station_predictions`)
into one estimate over the candidate nodes:

1. **Linear model** (the paper's Eq. (8)): the shift of every point is a
   linear combination of one-section sensitivities,
   ``a_i - a0_i = sum_j s_ij l_j`` with ``s_ij = d a*_i / d level_j`` at the
   healthy panel, levels ``l_j >= 0``.
2. **Sparse non-negative fit with model selection**: for ``K = 1, 2, ...``
   damages the best supports by NNLS on the weighted sensitivities: every
   ``C(n, K)`` support linearized at the healthy panel (up to
   :data:`EXHAUSTIVE_SUPPORTS`), and each best ``K - 1`` fit grown by one
   candidate, linearized at that fit (a heavy damage bends the boundary away
   from the healthy sensitivities). The best :data:`REFINED_SUPPORTS` of each
   are refined on the NONLINEAR model (the boundary recomputed for the fitted
   damage): Gauss-Newton on the levels with the exact gradients; the best
   :data:`MOVED_FITS` are then moved, damage by damage with the others
   re-placed, to their profiles' best placements (:mod:`.map_profiles`).
   Selection is a sequence of chi-square tests from ``K = 0``: a healthy fit
   the test accepts (``chi2_0 <= chi2_n`` quantile ``1 - alpha``) ends it;
   otherwise go on to ``K + 1`` while it improves the fit significantly
   (``chi2_K - chi2_(K+1)`` above the ``chi2_2`` quantile ``1 - alpha``) with
   every level above ``detection_z`` standard deviations. ``K + 1`` is tried
   even when ``K``'s fit is acceptable: with 7 points a single damage fitted
   to two (seed-1616 scenario 12, 18 % + 13 %) kept a chi-square of 10.2 for 5
   degrees of freedom, which the goodness-of-fit test cannot reject, while the
   nested test compares like with like. A ``K`` without a plausible support
   (every fit needs a level past :data:`.panel_fit.MAX_REFINE_LEVEL`) is
   passed over, not the end: two heavy neighbouring damages may need two
   regions where one would need more than half the stiffness. Why chi-square
   tests and not AIC/BIC: the points' sigmas are known (the sweep's
   brackets), so the healthy fit's chi-square is an absolute test whose
   ``alpha`` bounds the false-alarm rate on a healthy panel, whatever the
   search over locations (the improvement and significance tests only lower
   it); AIC (penalty 2 per parameter) would add a damage to a healthy panel at
   least 14 % of the time (``P(chi2_2 > 4)`` at one location, more over the
   search), and BIC's penalty grows with the number of points, not with the
   noise.
3. **Uncertainties** (:mod:`.map_profiles`): each damage's *consistent
   locations* are the candidates where the damage, moved there with the
   others' levels refitted and their locations re-chosen nearby, is not
   rejected against the best fit at 95 %; its *split locations* where a part
   of it may lie if it is two nearby damages. Location std: the
   likelihood-weighted spread over the profile; level std: the Fisher
   information ``J^T W J`` of the nonlinear model at the fit (joint over the
   damages) and the level's likelihood-weighted spread over the profile, in
   quadrature (with few points a pair may trade places, and its levels with
   them).
4. **Map**: at every candidate a level and its std: a found damage's level
   and joint std; elsewhere the level of one more damage there fitted to the
   final residual, with the Cramer-Rao std ``1 / sqrt(F_jj)`` of the Fisher
   matrix ``F = S^T W S`` at the fitted state. Rule: a candidate is
   *identifiable* when that std is at most :data:`IDENTIFIABLE_LEVEL_STD`.
5. **Post-bifurcation features** (issue 15 item 3, with a
   :class:`.cycle_features.FeatureModel`): a Hopf point's measured limit-cycle
   amplitude and onset frequency are extra rows of every fit above, each as
   its part beyond ``a`` (``F - (dF/da) a``, an error independent of ``a``'s)
   with its own sigma, linear in the levels (secant sensitivities at the
   reference level). A feature of a point is a row exactly where the rule
   :func:`.cycle_features.feature_enters` holds at some candidate (its shift
   for 10 % there beyond ``k = 3`` sigmas); elsewhere it is left out and the
   fit is the one without it. Every row adds a degree of freedom to the
   chi-square tests. The result lists the features used.
"""
from __future__ import annotations

import itertools
import math
from typing import Sequence

import numpy as np
from scipy import optimize, stats

from ..validation import (
    ConvergenceError,
    ParameterError,
    require_int,
    require_positive,
    require_range,
)
from .cycle_features import MAP_FEATURES, FeatureModel
from .map_profiles import LocationProfiles, MapFit
from .map_result import DamageMapResult
from .observations import StationObservation, station_observations
from .panel_fit import MAX_REFINE_LEVEL, TIE_CHI2
from .results import DETECTION_Z, LEVEL_MAX, location_ranges
from .station_predictions import PanelBoundaryModel

#: A candidate is identifiable when the Cramer-Rao std of a damage level there is at
#: most this: a 95 % interval of +-0.02, the level tolerance issue 15 asks for.
IDENTIFIABLE_LEVEL_STD = 0.01
#: False-alarm rate of the selection's chi-square tests (the campaign allows 5 %).
SELECTION_ALPHA = 0.01
#: Relative error of the map's model boundary, added in quadrature to each point's
#: sigma. Smaller than the single-station fit's :data:`.panel_fit.MODEL_ERROR` (5e-4),
#: whose share for the zero-order-hold analysis against the plant's steps does not
#: apply: the map models the plant's own integrator loop (:class:`PanelBoundaryModel`),
#: so what is left is the sweep's own error (seed-1616 map campaign, 840 pitchfork
#: points: median 2e-6, 99 % within 7.8e-5, 5 above 1e-4, the largest 3.2e-4). At 5e-4 it was
#: 8x the sigma of a point swept to 2.5e-4, and a one-damage fit to two damages kept a
#: chi-square near 1 for 10 degrees of freedom: the test had no power to ask for the
#: second. Measured, that campaign's points re-mapped: 5e-4 -> 1e-4 found 89.9 -> 94.1 %
#: of the true damages, located 90.0 -> 92.2 %, levels within 0.03 82.4 -> 84.0 %, false
#: damages 0.9 -> 0.9 %, healthy panels with one 0/37 -> 0/37 (5e-5: 95.8 %, 94.4 %,
#: 85.7 %, false 2.6 %). A rig, further from any model, sets its own (the detector's
#: ``map_model_error``).
MAP_MODEL_ERROR = 1e-4
#: Most simultaneous damages tried (the paper's multiple case has 2).
MAX_DAMAGES = 3
#: Supports searched exhaustively up to this count (C(7, 3) = 35 at m = 8; C(79, 2) =
#: 3081 at m = 80); beyond it forward selection from the best smaller supports.
EXHAUSTIVE_SUPPORTS = 5000
#: Linear supports refined on the nonlinear model per K (and per forward step).
REFINED_SUPPORTS = 2
#: Gauss-Newton iterations on the levels (quadratic convergence: 2-3 from the linear fit).
GAUSS_NEWTON_MAXITER = 8
#: Largest level change of one Gauss-Newton step (a trust region: from the linear
#: fit the steps are < 0.02 for the paper's 20 % + 10 % case; a longer one is a
#: wrong support running away, whose boundary may not exist).
MAX_LEVEL_STEP = 0.1
#: Gauss-Newton stops when no level moves by more than this (far below any std).
LEVEL_STEP_TOLERANCE = 1e-7
#: The best refined fits of each search moved to their profiles' best placements.
MOVED_FITS = 4


class DamageMapper(LocationProfiles):
    """Multiple-damage fit and damage map from station observations.

    Parameters
    ----------
    model : PanelBoundaryModel
        Predictions ``model.predict(station, kind, b, levels) -> (a, gradient)``
        over ``model.locations`` (anything with that method and attribute).
    max_damages : int
        Largest number of simultaneous damages tried (:data:`MAX_DAMAGES`).
    alpha : float
        False-alarm rate of the selection tests (:data:`SELECTION_ALPHA`).
    detection_z : float
        Every selected damage's level must exceed this many stds.
    identifiable_level_std : float
        The map's identifiability threshold (:data:`IDENTIFIABLE_LEVEL_STD`).
    model_error : float
        Relative model error added in quadrature to every point's sigma
        (:data:`MAP_MODEL_ERROR`).
    features : FeatureModel, optional
        The points' post-bifurcation features as observations where they carry
        information (module notes, item 5); None: ``a`` only.
    """

    def __init__(self, model: PanelBoundaryModel, *, max_damages: int = MAX_DAMAGES,
                 alpha: float = SELECTION_ALPHA, detection_z: float = DETECTION_Z,
                 identifiable_level_std: float = IDENTIFIABLE_LEVEL_STD,
                 model_error: float = MAP_MODEL_ERROR, features: FeatureModel | None = None):
        if not (hasattr(model, "predict") and hasattr(model, "locations")):
            raise ParameterError(f"model must have predict() and locations, got {model!r}")
        self.model = model
        self.locations = tuple(model.locations)
        self.max_damages = require_int("max_damages", max_damages, minimum=0)
        self.alpha = require_range("alpha", alpha, 0.0, 0.5, low_open=True)
        self.detection_z = require_positive("detection_z", detection_z)
        self.identifiable_level_std = require_positive("identifiable_level_std",
                                                       identifiable_level_std)
        self.model_error = require_positive("model_error", model_error, allow_zero=True)
        if features is not None and (not isinstance(features, FeatureModel)
                                     or features.locations != self.locations):
            raise ParameterError(f"features must be a FeatureModel over the model's candidates "
                                 f"{self.locations}, got {features!r}")
        self.features = features
        spacing = np.diff(self.locations)
        self._spacing = float(spacing.min()) if len(spacing) else 1.0

    # -- model evaluation -------------------------------------------------------------

    def _evaluate(self, levels: np.ndarray, support: tuple[int, ...]) -> MapFit:
        pairs = [self.model.predict(o.station, o.kind, o.b, levels) for o in self._obs]
        # the points' a, then the feature rows (linear in the levels)
        predicted = np.concatenate([[p[0] for p in pairs],
                                    self._feature_healthy + self._feature_gradient @ levels])
        gradient = np.vstack([[p[1] for p in pairs], self._feature_gradient])
        resid = (self._a - predicted) * self._w
        return MapFit(support, levels, float(resid @ resid), predicted, gradient)

    def _refine(self, support: tuple[int, ...], start: np.ndarray,
                steps: int = GAUSS_NEWTON_MAXITER) -> MapFit:
        """Gauss-Newton on the levels of ``support`` (bounded to [0, LEVEL_MAX])."""
        levels = np.zeros(len(self.locations))
        levels[list(support)] = np.clip(start, 0.0, LEVEL_MAX)
        fit = self._evaluate(levels, support)
        for _ in range(steps):
            jac = fit.gradient[:, support] * self._w[:, None]
            step = np.linalg.lstsq(jac, (self._a - fit.predicted) * self._w, rcond=None)[0]
            step *= min(1.0, MAX_LEVEL_STEP / max(float(np.abs(step).max()), 1e-300))
            new = levels.copy()
            new[list(support)] = np.clip(levels[list(support)] + step, 0.0, LEVEL_MAX)
            if np.max(np.abs(new - levels)) <= LEVEL_STEP_TOLERANCE:
                break
            levels = new
            fit = self._evaluate(levels, support)
        return fit

    def _linear_fits(self, supports,
                     about: MapFit) -> list[tuple[float, tuple[int, ...], np.ndarray]]:
        """NNLS of each support on the model linearized at ``about``: ``(chi2, support, levels)``.

        ``a ~ about.predicted + G (l - about.levels)`` with ``G`` its gradient (the healthy
        sensitivities at the healthy fit). A support whose NNLS sets a level to 0 is a
        smaller model and is dropped; one that needs a level above
        :data:`.panel_fit.MAX_REFINE_LEVEL` is implausible (and its model boundary may not
        exist) and is dropped too.
        """
        sens = about.gradient * self._w[:, None]
        target = (self._a - about.predicted) * self._w + sens @ about.levels
        out = []
        for support in supports:
            levels, norm = optimize.nnls(sens[:, support], target)
            if np.all(levels > 0) and np.all(levels <= MAX_REFINE_LEVEL):
                out.append((float(norm) ** 2, support, levels))
        out.sort(key=lambda item: (item[0], item[1]))
        return out

    def _proposals(self, count: int, previous: list[MapFit]):
        """``(linearization point, supports)`` pairs to search for ``count`` damages.

        Every support linearized at the healthy panel (while there are at most
        :data:`EXHAUSTIVE_SUPPORTS`), and each previous fit's support grown by the
        candidates it lacks (usually one; more after a passed-over ``K``), linearized
        at that fit: a heavy damage bends the boundary away from the healthy
        sensitivities (seed-1616 scenario 89, 28 % + 11 %: the true support ranked
        53rd of 381 healthy-linear fits), but not the part of it already fitted.
        """
        n = len(self.locations)
        if math.comb(n, count) <= EXHAUSTIVE_SUPPORTS:
            yield self._healthy, list(itertools.combinations(range(n), count))
        for fit in previous:
            if fit.support or math.comb(n, count) > EXHAUSTIVE_SUPPORTS:
                free = [j for j in range(n) if j not in fit.support]
                yield fit, sorted({tuple(sorted(fit.support + extra)) for extra in
                                   itertools.combinations(free, count - len(fit.support))})

    def _best_of(self, count: int, previous: list[MapFit]) -> list[MapFit]:
        """Refined fits of ``count`` damages, best first (failed solves are skipped)."""
        chosen = {}
        for about, supports in self._proposals(count, previous):
            linear = self._linear_fits(supports, about)
            if not linear:
                continue
            # the REFINED_SUPPORTS best, and those tied with the last of them (no exact-tie cut)
            cut = linear[min(REFINED_SUPPORTS, len(linear)) - 1][0] + TIE_CHI2
            for i, (_, support, levels) in enumerate(linear[: 2 * REFINED_SUPPORTS]):
                if (i < REFINED_SUPPORTS or linear[i][0] <= cut) and support not in chosen:
                    # start from the linearization's levels
                    chosen[support] = levels
        fits = []
        for support, levels in chosen.items():
            try:
                fit = self._refine(support, levels)
            except ConvergenceError as error:
                self._failures.append(("search", count, str(error)))
                continue
            if np.all(fit.levels[list(fit.support)] > 0):
                fits.append(fit)
        fits.sort(key=lambda f: (f.chi2, f.support))
        # the best moved before they are judged: from a wrong pair the right one may lie
        # two joint moves away (seed-1616 scenario 89)
        for i, fit in enumerate(fits[:MOVED_FITS]):
            try:
                fits[i] = self._moved(fit)
            except ConvergenceError as error:
                self._failures.append(("move", count, str(error)))
        fits.sort(key=lambda f: (f.chi2, f.support))
        return fits

    # -- the estimate ------------------------------------------------------------------

    def fit(self, points) -> DamageMapResult:
        """Select and fit the damages behind ``points`` and build the map.

        Parameters
        ----------
        points : sequence
            Measured boundary points (see :func:`.observations.station_observations`).

        Returns
        -------
        DamageMapResult

        Raises
        ------
        ConvergenceError
            When the healthy boundary of some point cannot be solved.
        """
        self._obs = station_observations(points)
        # (stage, damage count, message) of every failed model solve
        self._failures: list[tuple[str, int, str]] = []
        # {(id(fit), damage): (fit, profile, supports)}: LocationProfiles._linear_profile
        self._linear_profiles: dict = {}
        healthy_levels = np.zeros(len(self.locations))
        pairs = [self.model.predict(o.station, o.kind, o.b, healthy_levels) for o in self._obs]
        a0 = np.array([p[0] for p in pairs])
        sigma = np.hypot([o.sigma for o in self._obs], self.model_error * np.abs(a0))
        rows = self._feature_rows()
        self._features_used = tuple((i, f.feature) for i, f, _ in rows)
        self._feature_healthy = np.array([f.healthy for _, f, _ in rows])
        self._feature_gradient = np.array([f.gradient for _, f, _ in rows]).reshape(
            len(rows), len(self.locations))
        # every row of the fits: the points' a, then the features that entered
        self._a = np.concatenate([[o.a for o in self._obs], [y for _, _, y in rows]])
        self._a0 = np.concatenate([a0, self._feature_healthy])
        self._s = np.vstack([[p[1] for p in pairs], self._feature_gradient])
        self._w = 1.0 / np.concatenate([sigma, [f.sigma for _, f, _ in rows]])
        self._sw = self._s * self._w[:, None]
        self._rw = (self._a - self._a0) * self._w
        n = len(self._a)
        self._healthy = MapFit((), healthy_levels, float(self._rw @ self._rw), self._a0, self._s)
        best = self._healthy
        selection = [(0, best.chi2)]
        previous = [best]
        # why the search stopped short of a fit the test accepts (for the summary)
        stopped = f"at most {self.max_damages} damages are tried"
        for count in range(1, self.max_damages + 1):
            if not best.support and best.chi2 <= stats.chi2.ppf(1 - self.alpha, max(1, n)):
                break
            if n - 2 * count < 1:
                stopped = (f"{n} points are too few for {count} damage(s) (each takes a "
                           "location and a level, and one degree of freedom must remain)")
                break
            fits = self._best_of(count, previous)
            if not fits:
                stopped = f"no plausible support of {count} damage(s) (levels in (0, 0.5])"
                continue
            selection.append((count, fits[0].chi2))
            gain = best.chi2 - fits[0].chi2
            if gain <= stats.chi2.ppf(1 - self.alpha, 2) or not self._significant(fits[0]):
                stopped = f"{count} damage(s) improve the fit only insignificantly"
                break
            best, previous = fits[0], fits
        return self._result(best, selection, stopped)

    def _feature_rows(self) -> list:
        """``(point index, FeatureObservation, observed value)`` of every feature that enters.

        A measured feature (finite) of a point is a row where the rule holds at
        some candidate (:attr:`.cycle_features.FeatureObservation.entered_at`).
        """
        if self.features is None:
            return []
        rows = []
        for i, o in enumerate(self._obs):
            for name, feature in self.features.observations(o.station, o.kind, o.b).items():
                value = getattr(o, name)
                if math.isfinite(value) and feature.entered_at:
                    rows.append((i, feature, feature.observed(value, o.a)))
        return rows

    def _covariance(self, fit: MapFit) -> np.ndarray:
        jac = fit.gradient[:, fit.support] * self._w[:, None]
        return np.linalg.pinv(jac.T @ jac)

    def _significant(self, fit: MapFit) -> bool:
        std = np.sqrt(np.diag(self._covariance(fit)))
        return bool(np.all(fit.levels[list(fit.support)] > self.detection_z * std))

    def _result(self, fit: MapFit, selection, stopped: str) -> DamageMapResult:
        n = len(self._a)
        resid = (self._a - fit.predicted)
        weighted = resid * self._w
        sens = fit.gradient * self._w[:, None]
        info = np.einsum("ij,ij->j", sens, sens)
        with np.errstate(divide="ignore", invalid="ignore"):
            level_std = np.where(info > 0, 1.0 / np.sqrt(info), np.inf)
            extra = np.where(info > 0, (weighted @ sens) / info, 0.0)
        levels = np.clip(extra, 0.0, LEVEL_MAX)
        identifiable = level_std <= self.identifiable_level_std
        damages = []
        if fit.support:
            joint_std = np.sqrt(np.diag(self._covariance(fit)))
            for k, j in enumerate(fit.support):
                damages.append(self._found_damage(fit, k, joint_std[k]))
                levels[j], level_std[j] = fit.levels[j], damages[-1].level_std
        dof = max(1, n - 2 * len(fit.support))
        probability = float(stats.chi2.sf(fit.chi2, dof))
        misfit = probability < self.alpha
        blind = any(not identifiable[self.locations.index(d.location)] for d in damages)
        # a failed search solve only lost an alternative; an accepted fit explains the points
        # anyway, and a rejected one is a misfit. A failed profile loses consistent locations.
        incomplete = any(stage != "search" for stage, _, _ in self._failures)
        low_confidence = bool(misfit or incomplete or blind)
        stations = tuple(sorted({o.station for o in self._obs}))
        points = len(self._obs)
        return DamageMapResult(
            locations=self.locations, levels=tuple(float(v) for v in levels),
            level_std=tuple(float(v) for v in level_std),
            identifiable=tuple(bool(v) for v in identifiable),
            identifiable_level_std=self.identifiable_level_std, damages=tuple(damages),
            damage_detected=bool(damages), stations=stations, points_used=points,
            chi2=fit.chi2, dof=dof, fit_probability=probability,
            selection=tuple((int(k), float(c)) for k, c in selection),
            low_confidence=low_confidence,
            residual=float(np.sqrt(np.mean(resid[:points] ** 2))),
            summary=self._summary(damages, identifiable, stations,
                                  f"{stopped}, chi2 {fit.chi2:.4g} for {dof} dof" if misfit
                                  else ""),
            features_used=self._features_used)

    def _summary(self, damages, identifiable, stations, misfit: str) -> str:
        seen = [x for x, ok in zip(self.locations, identifiable, strict=True) if ok]
        unseen = [x for x, ok in zip(self.locations, identifiable, strict=True) if not ok]
        where = (f"stations x = {', '.join(f'{s:g}' for s in stations)}; identifiable at "
                 f"x in [{location_ranges(seen, self._spacing)}]")
        if unseen:
            where += f", not at x in [{location_ranges(unseen, self._spacing)}]"
        notes = (f"; low confidence: the chi-square test rejects this fit ({misfit})"
                 if misfit else "")
        if self._features_used:
            names = [f for _, f in self._features_used]
            notes += "; features used: " + ", ".join(
                f"{names.count(f)} {f}" for f in MAP_FEATURES if f in names)
        if self._failures:
            notes += (f"; {len(self._failures)} model boundary solves failed (first: "
                      f"{self._failures[0][2]})")
        if not damages:
            # a rejected healthy fit is a deviation the points cannot place, not a healthy panel
            verdict = "boundary deviates, no damage located" if misfit else "no damage detected"
            return f"{verdict} ({where}){notes}"
        found = "; ".join(
            f"level {d.level:.3f} +- {d.level_std:.3f} at x = {d.location:.3f} +- "
            f"{d.location_std:.3f} (consistent x in "
            f"[{location_ranges(d.consistent_locations, self._spacing)}]"
            + (f"; split x in [{location_ranges(d.split_locations, self._spacing)}]"
               if d.split_locations else "") + ")" for d in damages)
        return f"{len(damages)} damage(s) detected: {found} ({where}){notes}"


def map_damage(points, model: PanelBoundaryModel, **options) -> DamageMapResult:
    """One-shot :class:`DamageMapper` fit (``options`` go to its constructor)."""
    return DamageMapper(model, **options).fit(points)


def synthetic_points(model: PanelBoundaryModel, design: Sequence[tuple[float, str, float]],
                     damages: dict[float, float] | None = None, *, relative_sigma: float,
                     rng: np.random.Generator | None = None):
    """Observations of the model boundary for ``damages`` at ``design`` ``(station, kind, b)``.

    Each point has ``sigma = relative_sigma * |a|`` and, with ``rng``, Gaussian
    noise of that sigma (what a sweep delivers: 0.02-0.05 % of ``|a|``).
    """
    relative_sigma = require_positive("relative_sigma", relative_sigma)
    levels = model.levels_vector(damages)
    out = []
    for station, kind, b in design:
        a = model.predict(station, kind, b, levels)[0]
        sigma = relative_sigma * abs(a)
        noisy = a + (rng.standard_normal() * sigma if rng is not None else 0.0)
        out.append(StationObservation(station=station, kind=kind, a=noisy, b=b, sigma=sigma))
    return tuple(out)
