"""The damage map's result: the map over the candidates and the damages found.

Produced by :class:`.damage_map.DamageMapper`; read by the detector node's
``DamageMap`` message (:func:`..ros.conversions`), the campaign's map summary
and the demo.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FoundDamage:
    """One damage of the selected model.

    Attributes
    ----------
    location, location_std : float
        Candidate node ``x`` and the likelihood-weighted spread over the profile
        (at least the candidate spacing / sqrt(12)).
    level, level_std : float
        Stiffness loss ``1 - S_r`` there and its std: the Fisher information of
        the nonlinear model (joint over all found damages) and the level's
        likelihood-weighted spread over the locations, in quadrature.
    consistent_locations : tuple of float
        Candidates where this damage (the others re-placed nearby) is not
        rejected at 95 % against the best fit.
    split_locations : tuple of float
        Candidates where a part of this damage may lie if it is two nearby damages
        (:meth:`.map_profiles.LocationProfiles._split_locations`); empty when no split is
        consistent. Messages from before the field: empty.
    """

    location: float
    location_std: float
    level: float
    level_std: float
    consistent_locations: tuple[float, ...]
    split_locations: tuple[float, ...] = ()


@dataclass(frozen=True)
class DamageMapResult:
    """The damage map and the selected multiple-damage model.

    Attributes
    ----------
    locations : tuple of float
        Candidate nodes.
    levels, level_std : tuple of float
        Map: level and std at every candidate (see the module notes).
    identifiable : tuple of bool
        ``level_std <= identifiable_level_std`` (the Cramer-Rao rule).
    identifiable_level_std : float
        The threshold used.
    damages : tuple of FoundDamage
        The selected damages, by location (empty: no damage).
    damage_detected : bool
    stations : tuple of float
        Stations that contributed points.
    points_used : int
    chi2 : float
        Weighted misfit of the selected nonlinear fit.
    dof : int
        ``points_used + len(features_used) - 2 * len(damages)`` (at least 1).
    fit_probability : float
        Chi-square tail probability of ``chi2`` (small: the model misfits).
    selection : tuple of (int, float)
        ``(K, chi2)`` of the best refined fit for every ``K`` tried.
    features_used : tuple of (int, str)
        ``(point index, feature)`` of every post-bifurcation feature that was a
        row of the fit (module notes, item 5).
    low_confidence : bool
        The selected fit is rejected (misfit), a model solve in its location
        profile failed (consistent locations may be missing; failed solves of
        alternative supports in the search are only named in the summary), or
        a found damage sits where the map is not identifiable.
    residual : float
        rms misfit of the points' ``a``.
    summary : str
        One human sentence.
    """

    locations: tuple[float, ...]
    levels: tuple[float, ...]
    level_std: tuple[float, ...]
    identifiable: tuple[bool, ...]
    identifiable_level_std: float
    damages: tuple[FoundDamage, ...]
    damage_detected: bool
    stations: tuple[float, ...]
    points_used: int
    chi2: float
    dof: int
    fit_probability: float
    selection: tuple[tuple[int, float], ...]
    low_confidence: bool
    residual: float
    summary: str
    features_used: tuple[tuple[int, str], ...] = ()
