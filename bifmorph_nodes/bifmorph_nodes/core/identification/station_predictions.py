"""Boundary points of several stations and their model predictions for multi-damage fits.

A *station* is a collocated sensor/actuator at ``x`` (``x_s = x_a``); each
measured boundary point belongs to one station and is of one *kind*:
``'hopf'`` (flutter, ``a < 0`` on the panel) or ``'pitchfork'`` (divergence, a
real eigenvalue through 0). The damage fits of :mod:`.damage_map` see the
panel only through :meth:`PanelBoundaryModel.predict`: for one observation
``(station, kind, b)`` and a damage state (a level at every candidate node)
it gives the boundary ``a*`` and its gradient ``d a* / d level_j`` at every
candidate. That is the one place to swap in other boundary solvers or
sensitivities (the pitchfork's already come from
:mod:`..analysis.station_boundary`).

Damage model: candidate ``j`` is an interior node ``x_j``; a level ``l_j``
is the paper's one-section stiffness loss centred there (:func:`..models.panel.section_damage`),
on top of the baseline's own ratio: ``S_r,j = S_r0,j (1 - l_j)``.
"""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import replace
from typing import Sequence

import numpy as np

from ..analysis.boundary import first_instability
from ..analysis.stability import (
    CONTINUOUS,
    critical_eigenvalue,
    require_loop,
    stiffness_row_sensitivities,
)
from ..analysis.station_boundary import static_pitchfork, stiffness_ratio_operator
from ..models.panel import PanelModel, PanelParameters, section_damage
from ..validation import (
    ConvergenceError,
    ParameterError,
    require_choice,
    require_range,
    require_real,
    require_sorted_finite,
)
from .model_hopf import ModelHopfMixin
from .observations import OBSERVATION_KINDS
from .results import LEVEL_MAX, candidate_nodes

#: The panel's Hopf (flutter) points lie at a < 0 (paper: a = -468.7 at b = 0).
HOPF_DIRECTION = -1
#: Damaged plants kept (each holds its cached loop matrices).
PLANT_CACHE_SIZE = 64
#: Levels are rounded to this before they key the caches (far below any level's std).
LEVEL_KEY_DECIMALS = 12


class PanelBoundaryModel(ModelHopfMixin):
    """Boundary ``a*`` and ``d a* / d level`` of the panel for any station, kind and damage.

    Every answer is cached per ``(station, kind, b, levels)``; damaged plants
    (with their loop matrices) per ``(station, levels)``.

    Parameters
    ----------
    baseline_params : PanelParameters
        The healthy panel; its sensor/actuator locations are replaced by each station.
    loop : ContinuousLoop or SampledLoop
        The loop the points were measured with (the pitchfork does not depend on
        it: the hold and the latency keep the static gain).
    candidate_locations : sequence of float, optional
        Interior nodes ``k/m`` (default: every interior node).

    Notes
    -----
    - Hopf: the first point of a station by :func:`..analysis.boundary.first_instability`
      towards ``a < 0``; every other by the identifier's model Hopf solve
      (:class:`.model_hopf.ModelHopfMixin`: Newton tracking the eigenvalue, a
      bracketed fallback, a whole-spectrum check) from the first-order prediction
      of the nearest solved point (in ``b`` along the boundary, and in the
      levels); the critical eigenvalue must be complex. Gradient: the
      exact eigenvalue derivative of the loop's own map
      (:func:`..analysis.stability.stiffness_row_sensitivities`) over ``d sigma / d a``.
    - Pitchfork: exact, from statics (:func:`..analysis.station_boundary.static_pitchfork`:
      ``a* = -(1 + b g1) / g0`` with the static gain ``g = C L^-1 B``, and its
      exact derivative).
    """

    def __init__(self, baseline_params: PanelParameters, loop=CONTINUOUS, *,
                 candidate_locations: Sequence[float] | None = None):
        if not isinstance(baseline_params, PanelParameters):
            raise ParameterError(
                f"baseline_params must be PanelParameters, got {baseline_params!r}")
        self.params = baseline_params
        self.loop = require_loop(loop)
        model = PanelModel(baseline_params)
        m = model.sections
        self.sections = m
        locations = (tuple(k / m for k in range(1, m)) if candidate_locations is None
                     else require_sorted_finite("candidate_locations", candidate_locations))
        self.locations = tuple(float(x) for x in locations)
        self._nodes = candidate_nodes(locations, m)
        self._baseline_ratio = model.stiffness_ratio[self._nodes]
        self._stiffness_by_ratio = stiffness_ratio_operator(model)
        self._plants: OrderedDict = OrderedDict()
        self._points: dict = {}
        # station -> [(b, levels, a, eigenvalue, gradient, slope)] of the solved Hopf points
        self._hopf_solved: dict = {}
        #: Boundary solves done (cache misses), for budgets and tests.
        self.solves = 0

    @property
    def candidate_count(self) -> int:
        return len(self.locations)

    def levels_vector(self, damages: dict[float, float] | None = None) -> np.ndarray:
        """A level vector over the candidates from ``{location: level}`` (none: healthy)."""
        levels = np.zeros(self.candidate_count)
        for x, level in (damages or {}).items():
            matches = [j for j, c in enumerate(self.locations) if abs(c - x) <= 1e-9]
            if not matches:
                raise ParameterError(f"damage location {x:g} is not a candidate location")
            levels[matches[0]] = require_range("level", level, 0.0, LEVEL_MAX)
        return levels

    def predict(self, station: float, kind: str, b: float, levels) -> tuple[float, np.ndarray]:
        """Boundary ``a*`` for damage ``levels`` and ``d a* / d level_j`` at every candidate.

        Parameters
        ----------
        station : float
        kind : {'hopf', 'pitchfork'}
        b : float
        levels : array_like (candidate_count,)
            Level at every candidate, each in [0, :data:`LEVEL_MAX`].

        Returns
        -------
        a : float
        gradient : ndarray (candidate_count,)

        Raises
        ------
        ConvergenceError
            When the boundary cannot be solved (or the first instability towards
            ``a < 0`` is not a Hopf point).
        """
        station = require_range("station", station, 0.0, 1.0, low_open=True, high_open=True)
        kind = require_choice("kind", kind, OBSERVATION_KINDS)
        b = require_real("b", b)
        levels = np.asarray(levels, dtype=float)
        if levels.shape != (self.candidate_count,) or not np.all(
                (levels >= 0) & (levels <= LEVEL_MAX)):
            raise ParameterError(
                f"levels must be {self.candidate_count} values in [0, {LEVEL_MAX}], got {levels}")
        level_key = tuple(np.round(levels, LEVEL_KEY_DECIMALS).tolist())
        key = (station, kind, b, level_key)
        if key not in self._points:
            plant = self._plant(station, level_key)
            if kind == "pitchfork":
                self._points[key] = self._pitchfork(plant, b, levels)
            else:
                self._points[key] = self._hopf(plant, station, b, levels)
            self.solves += 1
        a, gradient = self._points[key]
        return a, gradient.copy()

    def _plant(self, station: float, level_key: tuple) -> PanelModel:
        key = (station, level_key)
        if key in self._plants:
            self._plants.move_to_end(key)
            return self._plants[key]
        regions = [section_damage(x, level, self.sections)
                   for x, level in zip(self.locations, level_key, strict=True) if level > 0]
        params = self.params.with_damage(*self.params.damage, *regions)
        plant = PanelModel(replace(params, sensor_location=station, actuator_location=station))
        self._plants[key] = plant
        if len(self._plants) > PLANT_CACHE_SIZE:
            self._plants.popitem(last=False)
        return plant

    def _to_level_gradient(self, da_dratio: np.ndarray) -> np.ndarray:
        # S_r,j = S_r0,j (1 - level_j): d/dlevel_j = -S_r0,j d/dS_r,j
        return -self._baseline_ratio * da_dratio[self._nodes]

    def _pitchfork(self, plant: PanelModel, b: float, levels: np.ndarray
                   ) -> tuple[float, np.ndarray]:
        a, per_own_level = static_pitchfork(plant, b)
        # its level is a loss of the damaged plant's own ratio S_r,j = S_r0,j (1 - l_j)
        return a, per_own_level[self._nodes] / (1.0 - levels)

    def _hopf(self, plant: PanelModel, station: float, b: float, levels: np.ndarray
              ) -> tuple[float, np.ndarray]:
        solved = self._hopf_solved.setdefault(station, [])
        if solved:
            a, crit = self._hopf_solve(plant, b, *self._hopf_prediction(solved, b, levels))
        else:
            point = first_instability(plant, b, self.loop, direction=HOPF_DIRECTION)
            a, crit = point.a, critical_eigenvalue(plant, point.a, b, self.loop)
        if crit.is_real:
            raise ConvergenceError(
                f"station x = {station:g}, b = {b:g} ({self.loop.describe()}): the first "
                f"instability towards a < 0 is a real eigenvalue at a = {a:.6g}, not a Hopf point")
        dsigma_dratio = stiffness_row_sensitivities(plant, a, b, crit.eigenvalue,
                                                    self._stiffness_by_ratio, self.loop)
        gradient = self._to_level_gradient(-dsigma_dratio / crit.gradient[0])
        slope = -crit.gradient[1] / crit.gradient[0]          # da/db along the boundary
        solved.append((b, levels.copy(), a, crit.eigenvalue, gradient, slope))
        return a, gradient

    @staticmethod
    def _hopf_prediction(solved, b: float, levels: np.ndarray) -> tuple[float, complex]:
        """``(a, eigenvalue)`` predicted from the nearest solved point of the station.

        Same ``b``: the nearest damage state, first order in the levels; else
        the nearest ``b`` of the same damage state (or of any), first order in
        ``b`` along the boundary and in the levels.
        """
        def distance(entry):
            b_near, levels_near = entry[0], entry[1]
            return (abs(b_near - b), float(np.abs(levels_near - levels).sum()))

        b_near, levels_near, a, eigenvalue, gradient, slope = min(solved, key=distance)
        return a + slope * (b - b_near) + float(gradient @ (levels - levels_near)), eigenvalue
