"""Where the damages of a map fit may be: location profiles, joint moves and splits.

The uncertainty part of :class:`.damage_map.DamageMapper` (a mixin: its methods use the
mapper's weighted observations ``_a``, ``_a0``, ``_s``, ``_sw``, ``_w``, its
``_refine`` and ``_linear_fits``, and the profile cache ``_linear_profiles`` that
each ``fit`` empties):

- the **profile** of a damage: the chi-square with the damage moved to every
  candidate, the others' levels refitted and their locations re-chosen nearby;
  its *consistent locations* are those not rejected against the best fit at
  95 % (``delta chi2 <= chi2_1`` quantile, times the reduced chi-square when that
  exceeds 1). Linearized with the fit's nonlinear correction held; its best
  candidates within :data:`PROFILE_WINDOW` thresholds refitted on the nonlinear
  model. A placement needing a level past :data:`.panel_fit.MAX_REFINE_LEVEL` is
  implausible and not consistent.
- **joint moves**: each damage, with the others re-placed, to its profile's best
  placement while the nonlinear refit lowers the chi-square.
- **splits**: where the parts of a damage may lie if it is two nearby damages.
- the level std: the Fisher std at the fit and the level's likelihood-weighted
  spread over the profile, in quadrature (the law of total variance over the
  location).
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize, stats

from ..validation import ConvergenceError
from .map_result import FoundDamage
from .panel_fit import MAX_REFINE_LEVEL, SET_CONFIDENCE, TIE_CHI2

#: Profile candidates within this many consistent-set thresholds (on the linearized
#: profile) are refitted on the nonlinear model.
PROFILE_WINDOW = 4.0
#: At most this many nonlinear refits per damage and profile, of this many Gauss-Newton
#: steps each (from the fit's levels the first step takes the chi2 to ~0.1 of its optimum).
PROFILE_REFITS = 4
PROFILE_GAUSS_NEWTON_STEPS = 2
#: A profile re-chooses each other damage's location within this many candidates of its
#: own (0.1 at m = 80: the campaign's matching radius, twice the location goal).
PROFILE_NEIGHBOURS = 8
#: Passes of location moves (each damage to its profile's best location).
LOCATION_PASSES = 3



@dataclass(frozen=True)
class MapFit:
    """One fitted damage model: its support, levels, chi-square, prediction and gradient."""

    support: tuple[int, ...]      # candidate indices, sorted
    levels: np.ndarray            # (n_candidates,), zero off the support
    chi2: float
    predicted: np.ndarray         # model a* at every point
    gradient: np.ndarray          # (n_points, n_candidates) d a* / d level at the fit


class LocationProfiles:
    """Profiles, joint moves and splits of a :class:`.damage_map.DamageMapper` fit."""

    def _found_damage(self, fit: MapFit, k: int, fisher_std: float) -> FoundDamage:
        """Damage ``k`` of ``fit`` with its locations and stds (module notes)."""
        x = np.array(self.locations)
        j = fit.support[k]
        threshold = self._threshold(fit)
        reduced = self._reduced_chi2(fit)
        profile, placements = self._profile(fit, k)
        # the level the damage needs at each placement; past MAX_REFINE_LEVEL implausible
        moved_level = np.array([
            placements[i][1][placements[i][0].index(i)] if i in placements else np.inf
            for i in range(len(x))])
        delta = np.where(moved_level <= MAX_REFINE_LEVEL, profile - fit.chi2, np.inf)
        consistent = np.flatnonzero(delta <= threshold)
        likelihood = np.exp(-0.5 * np.minimum(delta, 1e3) / reduced)
        likelihood[~np.isfinite(delta)] = 0.0
        spread = math.sqrt(float(likelihood @ (x - x[j]) ** 2 / likelihood.sum()))
        moved_level[~np.isfinite(delta)] = fit.levels[j]
        level_spread = math.sqrt(float(
            likelihood @ (moved_level - fit.levels[j]) ** 2 / likelihood.sum()))
        return FoundDamage(
            location=float(x[j]), location_std=max(spread, self._spacing / math.sqrt(12)),
            level=float(fit.levels[j]), level_std=math.hypot(fisher_std, level_spread),
            consistent_locations=tuple(float(x[i]) for i in consistent),
            split_locations=tuple(
                float(x[i]) for i in sorted(self._split_locations(fit, k, threshold))))

    def _profile(self, fit: MapFit, k: int, refits: int = PROFILE_REFITS):
        """chi2 with damage ``k`` of ``fit`` moved to every candidate, and where the rest go.

        The other damages' levels are refitted and their locations re-chosen
        within :data:`PROFILE_NEIGHBOURS` candidates of their own: with few
        points, two damages trade places jointly (seed-1616 scenario 39, 20 % at
        0.5375 + 15 % at 0.8625 against the fit's 0.525 + 0.8125, delta chi2
        0.02), and a profile that held the others in place called that truth
        inconsistent. Linearized on the healthy sensitivities with the fit's
        nonlinear correction held, then the best ``refits`` candidates within
        :data:`PROFILE_WINDOW` thresholds refitted on the nonlinear model
        (:data:`PROFILE_GAUSS_NEWTON_STEPS` steps from the fit's levels).

        Returns
        -------
        profile : ndarray
            chi2 at every candidate (inf where no support places damage ``k`` there).
        supports : dict
            ``{candidate: (support, levels)}`` of the best placement of the others.
        """
        own = fit.support[k]
        # computed once per fit and damage: _moved's last pass profiles every damage of
        # the fit it returns unchanged, and _found_damage profiles that fit again; the fit
        # is kept with its profile, so its id stays unique
        key = (id(fit), k)
        if key not in self._linear_profiles:
            self._linear_profiles[key] = (fit, *self._linear_profile(fit, k))
        _, linear, supports = self._linear_profiles[key]
        profile = linear.copy()
        threshold = self._threshold(fit)
        window = [j for j in np.argsort(profile, kind="stable")
                  if profile[j] - fit.chi2 <= PROFILE_WINDOW * threshold and j != own]
        for j in window[:refits]:
            support, levels = supports[int(j)]
            try:
                profile[j] = self._refine(support, levels, PROFILE_GAUSS_NEWTON_STEPS).chi2
            except ConvergenceError as error:
                self._failures.append(("profile", len(fit.support), str(error)))
        return profile, supports

    def _linear_profile(self, fit: MapFit, k: int):
        """The linearized part of :meth:`_profile`: chi2 and placements at every candidate."""
        own = fit.support[k]
        others = [j for i, j in enumerate(fit.support) if i != k]
        correction = fit.predicted - self._a0 - self._s @ fit.levels
        target = (self._a - self._a0 - correction) * self._w
        n = len(self.locations)
        nearby = [range(max(0, j - PROFILE_NEIGHBOURS), min(n, j + PROFILE_NEIGHBOURS + 1))
                  for j in others]
        rests = [rest for rest in itertools.product(*nearby) if len(set(rest)) == len(rest)]
        profile = np.full(n, np.inf)
        supports = {}
        for j in range(n):
            for rest in rests:
                if j in rest:
                    continue
                support = tuple(sorted(rest + (j,)))
                levels, norm = optimize.nnls(self._sw[:, support], target)
                if float(norm) ** 2 < profile[j]:
                    profile[j], supports[j] = float(norm) ** 2, (support, levels)
        profile[own], supports[own] = fit.chi2, (fit.support, fit.levels[list(fit.support)])
        return profile, supports

    def _moved(self, fit: MapFit) -> MapFit:
        """Move each damage (with the rest) to its profile's best placement while that lowers chi2.

        The linearized profile proposes the move; the nonlinear refit decides.
        """
        for _ in range(LOCATION_PASSES):
            moved = False
            for k in range(len(fit.support)):
                profile, supports = self._profile(fit, k, refits=0)
                j = int(np.argmin(profile))
                if profile[j] < fit.chi2 - TIE_CHI2:
                    candidate = self._refine(*supports[j])
                    if candidate.chi2 < fit.chi2 - TIE_CHI2 and np.all(
                            candidate.levels[list(candidate.support)] > 0):
                        fit, moved = candidate, True
                        break
            if not moved:
                return fit
        return fit

    def _split_locations(self, fit: MapFit, k: int, threshold: float) -> set[int]:
        """Candidates where the parts of damage ``k`` may lie if it is two nearby damages.

        A pair of damages within :data:`PROFILE_NEIGHBOURS` candidates moves every
        station's boundary like one damage between them (seed-1616 scenario 70:
        9.4 % at 0.7375 and 8.6 % at 0.8625 fitted as 14.9 % at 0.7875, chi2 0.19
        against the pair's 0.03 for 7 points): the selection keeps the single damage,
        and this says where its parts may be. A split (linearized at the fit, the rest
        held, the parts on either side of the damage) counts when it is not rejected
        against the fit and each part is at least ``detection_z`` times
        :attr:`identifiable_level_std`, the smallest level the map claims to see anywhere.
        """
        own, n = fit.support[k], len(self.locations)
        others = [j for i, j in enumerate(fit.support) if i != k]
        below = [j for j in range(max(0, own - PROFILE_NEIGHBOURS), own + 1) if j not in others]
        above = [j for j in range(own, min(n, own + PROFILE_NEIGHBOURS + 1)) if j not in others]
        floor = self.detection_z * self.identifiable_level_std
        found = set()
        # the parts straddle the damage (its location is their sensitivity-weighted mean)
        splits = {tuple(sorted(others + [lo, hi])) for lo in below for hi in above if lo < hi}
        for chi2, support, split_levels in self._linear_fits(sorted(splits), fit):
            if chi2 - fit.chi2 > threshold:
                break
            parts = [j for j in support if j not in others]
            if all(split_levels[support.index(j)] >= floor for j in parts):
                found.update(parts)
        return found

    def _reduced_chi2(self, fit: MapFit) -> float:
        """The fit's chi-square per degree of freedom, at least 1 (it scales the sets)."""
        return max(1.0, fit.chi2 / max(1, len(self._a) - 2 * len(fit.support)))

    def _threshold(self, fit: MapFit) -> float:
        return float(stats.chi2.ppf(SET_CONFIDENCE, 1)) * self._reduced_chi2(fit)
