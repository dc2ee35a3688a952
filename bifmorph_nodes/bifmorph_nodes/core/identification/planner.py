"""Interrogation planner: stations, ``b`` values and tolerances for a damage map.

Given ``K`` stations and a budget of boundary points, choose the station
positions, the ``b`` of each point and its precision (the sweep's
``tolerance``) so that every candidate location is identifiable, with the best
worst-case Cramér-Rao bound on the damage level (issue 15 item 4).

Observations
    Pitchfork (divergence) points only: at every station and ``b`` the point
    and its ``d a* / d level`` at all nodes come from statics
    (:func:`.analysis.station_boundary.static_pitchfork`, two sparse solves),
    exactly and on every loop (the hold keeps the static gain). A pair whose
    pitchfork is not the first crossing on the planner's loop (the origin is
    already unstable just before it) is left out. Hopf points are not planned:
    off mid-panel they are high modes or absent.
Noise model
    A point swept to relative bracket width ``tol`` is measured with
    ``tol |a| / (2 z)``, ``z = 1.96`` (the nominal 95 % interval of
    :meth:`.observations.BoundaryObservation.from_interval`): the sweep's
    default ``tol = 1e-3`` gives 0.026 % of ``|a|``. The map adds its model
    error in quadrature (``model_error |a|``, the detector's ``map_model_error``,
    :data:`.damage_map.MAP_MODEL_ERROR` = 1e-4), so the plan's sigma is
    ``hypot(tol |a| / (2 z), model_error |a|)``: the bound is the one the map
    reports, and a tolerance much tighter than the model error buys little.
Cost model
    A point at ``tol`` costs ``DEFAULT_TOLERANCE / tol`` budget units (1 at the
    sweep's default): its last probes must resolve a growth rate proportional
    to its distance from the onset, which takes a time proportional to the
    inverse of that rate.
Criterion (minimax CRB with a separation test)
    For a single damage of ``reference_level`` at candidate ``j`` with the
    points' sensitivities ``s_j`` and weights ``W = diag(sigma^-2)``:
    the level's bound is ``1 / sqrt(s_j^T W s_j)`` (the Fisher information
    of the level at a known location). ``j`` is *identifiable* when no
    candidate ``i`` farther than ``location_resolution`` explains its
    signature: ``chi2_ij = L^2 (G_jj - G_ij^2 / G_ii) >= chi2(1)_0.95`` with
    ``G = S^T W S`` (the chi-square difference the identifier's set uses).
    An unidentifiable candidate has an infinite bound. The plan minimises the
    number of unidentifiable candidates, then the worst bound, then the sum of
    log bounds.
Search (greedy + exchange, seconds)
    1. Stations: greedy on the station grid, each candidate set scored with
       every ``b`` of the grid at the default tolerance, then one exchange
       pass (swap a chosen station for an unchosen one while it improves).
    2. Points: greedy under the budget: each step adds a ``(station, b)``
       point at a tolerance, or tightens one already chosen, whichever
       improves the criterion most per budget unit spent.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from ..analysis.stability import Loop, SampledLoop, loop_matrices
from ..analysis.station_boundary import static_pitchfork
from ..interrogation.config import DEFAULT_TOLERANCE
from ..models.panel import PanelParameters
from ..models.stations import Station, station_plant
from ..validation import (
    ConvergenceError,
    ParameterError,
    require_int,
    require_positive,
    require_range,
    require_sorted_finite,
)
from .damage_map import MAP_MODEL_ERROR
from .observations import MAX_INTERVAL_Z
from .results import default_candidate_locations

#: Tolerances offered per point: the default and two halvings (cost 1, 2, 4).
DEFAULT_TOLERANCES = (1e-3, 5e-4, 2.5e-4)
#: ``b`` values offered: the range over which issue 15 measured the reshaping (-10 ... 10).
DEFAULT_B_GRID = (-10.0, -5.0, 0.0, 5.0, 10.0)
#: Station positions offered: every 1/20 of the panel (on the m = 80 grid every 4th node,
#: so each station's node is also a candidate damage location).
DEFAULT_STATION_GRID = tuple(k / 20 for k in range(1, 20))
#: Damage level the separation test assumes (the issue's 10 % cases).
REFERENCE_LEVEL = 0.1
#: Candidates closer than this are not required to be told apart (the campaign's
#: +-0.05 location criterion, issue 15 item 7).
LOCATION_RESOLUTION = 0.05
#: Chi-square difference that separates two locations (95 %, one degree of freedom).
SEPARATION_CHI2 = float(stats.chi2.ppf(0.95, 1))
#: The loop the nodes run by default (DESIGN.md): checks that each pitchfork comes first.
DEFAULT_LOOP = SampledLoop(0.0005, hold="integrator")
#: Just before the pitchfork (relative to |a*|) where the origin must still be stable.
FIRST_CROSSING_MARGIN = 1e-4
#: Relative difference of two scores below which they count as equal (ties go to the
#: earlier move in grid order, never to an exact float comparison).
SCORE_TIE = 1e-9


def sigma_of(a: float, tolerance: float, model_error: float = MAP_MODEL_ERROR) -> float:
    """Standard deviation of a point at ``a`` swept to relative ``tolerance``, as the map
    weighs it: the sweep's and the relative ``model_error`` in quadrature."""
    return math.hypot(tolerance / (2.0 * MAX_INTERVAL_Z), model_error) * abs(a)


def point_cost(tolerance: float) -> float:
    """Budget units of one point at ``tolerance`` (1 at the sweep's default,
    :data:`.interrogation.config.DEFAULT_TOLERANCE`)."""
    return DEFAULT_TOLERANCE / tolerance


@dataclass(frozen=True)
class PlannedPoint:
    """One boundary point of the plan.

    Attributes
    ----------
    station : float
    b : float
    tolerance : float
        The sweep's relative bracket width for this point.
    a : float
        The predicted healthy point (the sweep's direction is its sign).
    sigma : float
        Its standard deviation under the noise model (the model error included).
    kind : str
        'pitchfork'.
    """

    station: float
    b: float
    tolerance: float
    a: float
    sigma: float
    kind: str = "pitchfork"


@dataclass(frozen=True, eq=False)
class Plan:
    """A planned interrogation and its bound along the panel.

    Attributes
    ----------
    stations : tuple of float
        Station positions (only those the points use).
    points : tuple of PlannedPoint
    locations : ndarray
        Candidate damage locations.
    bounds : ndarray
        CRB standard deviation of the level at each candidate (``inf`` where
        not identifiable).
    separation : ndarray
        The smallest chi-square difference to a candidate farther than the resolution.
    cost, budget : float
        Budget units used and allowed.
    model_error : float
        The map's relative model error in every point's sigma.
    """

    stations: tuple[float, ...]
    points: tuple[PlannedPoint, ...]
    locations: np.ndarray
    bounds: np.ndarray
    separation: np.ndarray
    cost: float
    budget: float
    model_error: float

    @property
    def identifiable(self) -> np.ndarray:
        return np.isfinite(self.bounds)

    @property
    def worst_bound(self) -> float:
        return float(self.bounds.max())

    def parameters(self) -> dict:
        """The ROS parameter file's content: the plant's stations (the loop starts at the
        first), and the scheduler's plan, one entry per point in the order the scheduler
        runs them (by station, then ``b``), each with its tolerance and healthy ``a*``."""
        pts = sorted(self.points, key=lambda p: (p.station, p.b))
        first = pts[0].station
        return {
            "plant": {"ros__parameters": {"stations": list(self.stations),
                                          "sensor_location": first,
                                          "actuator_location": first}},
            "scheduler": {"ros__parameters": {
                "stations": [p.station for p in pts],
                "b_values": [p.b for p in pts],
                "kinds": [p.kind for p in pts],
                "tolerances": [p.tolerance for p in pts],
                "expected_a": [p.a for p in pts],
            }},
        }


@dataclass(frozen=True, eq=False)
class DesignSpace:
    """Precomputed pitchfork points and sensitivities on the (station, b) grid.

    ``a[i, k]`` and ``sensitivity[i, k]`` (``d a* / d level`` at the
    candidates) for station ``stations[i]`` and ``b_values[k]``;
    ``observable[i, k]`` is False where the pitchfork is not the first crossing.
    """

    stations: tuple[float, ...]
    b_values: tuple[float, ...]
    locations: np.ndarray
    a: np.ndarray
    sensitivity: np.ndarray
    observable: np.ndarray


def design_space(params: PanelParameters | None = None, *, loop: Loop = DEFAULT_LOOP,
                 station_grid=DEFAULT_STATION_GRID, b_grid=DEFAULT_B_GRID,
                 candidate_locations=None) -> DesignSpace:
    """Evaluate every (station, b) pair once (two sparse solves and one eigenvalue check).

    Raises
    ------
    ParameterError
        For bad grids, or candidates off the panel's nodes.
    """
    params = PanelParameters() if params is None else params
    if not isinstance(params, PanelParameters):
        raise ParameterError(f"params must be PanelParameters, got {params!r}")
    stations = tuple(Station(x).position for x in require_sorted_finite("station_grid",
                                                                        station_grid))
    b_values = require_sorted_finite("b_grid", b_grid)
    m = params.sections
    locations = np.array(default_candidate_locations(m) if candidate_locations is None
                         else require_sorted_finite("candidate_locations", candidate_locations))
    nodes = [Station(x).node_index(m) for x in locations]
    if any(j is None for j in nodes):
        raise ParameterError(f"candidate_locations must be interior nodes k/{m}, "
                             f"got {locations.tolist()}")
    a = np.zeros((len(stations), len(b_values)))
    sens = np.zeros(a.shape + (len(locations),))
    observable = np.zeros(a.shape, dtype=bool)
    for i, x in enumerate(stations):
        plant = station_plant(params, x)
        mats = loop_matrices(plant, loop)
        for k, b in enumerate(b_values):
            try:
                a_star, slope = static_pitchfork(plant, b)
            except ConvergenceError:
                continue
            a[i, k], sens[i, k] = a_star, slope[nodes]
            before = mats.closed(a_star * (1.0 - FIRST_CROSSING_MARGIN), b)
            rates = mats.growth_rates(np.linalg.eigvals(before))
            observable[i, k] = bool(rates.max() < 0.0)
    return DesignSpace(stations, b_values, locations, a, sens, observable)


def fisher_information(sensitivity: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """``G = S^T W S`` over the candidates' levels, ``W = diag(sigma^-2)``.

    ``sensitivity`` is (points, candidates): ``d a_k / d level_j``.
    """
    weighted = np.asarray(sensitivity, dtype=float) / np.asarray(sigma, dtype=float)[:, None]
    return weighted.T @ weighted


def bound_profile(sensitivity: np.ndarray, sigma: np.ndarray, locations: np.ndarray, *,
                  reference_level: float = REFERENCE_LEVEL,
                  resolution: float = LOCATION_RESOLUTION):
    """``(bounds, separation)`` of the criterion (module docstring) for one design."""
    gram = fisher_information(sensitivity, sigma)
    info = np.diag(gram).copy()
    with np.errstate(divide="ignore", invalid="ignore"):
        explained = gram ** 2 / info[:, None]          # [i, j]: G_ij^2 / G_ii
        chi2 = reference_level ** 2 * (info[None, :] - explained)
    far = np.abs(locations[:, None] - locations[None, :]) > resolution
    chi2 = np.where(far & (info[:, None] > 0), chi2, np.inf)
    separation = chi2.min(axis=0) if len(locations) > 1 else np.full(len(locations), np.inf)
    with np.errstate(divide="ignore"):
        bounds = np.where((info > 0) & (separation >= SEPARATION_CHI2),
                          1.0 / np.sqrt(info), np.inf)
    return bounds, separation


def _score(bounds: np.ndarray, separation: np.ndarray, raw: np.ndarray):
    """Criterion to minimise, lexicographically: the unidentifiable count; their
    separation deficit ``sum log(SEPARATION_CHI2 / separation)`` over the candidates below
    the threshold (which moves before the count does); the log worst bound of the
    identifiable ones; the sum of log known-location bounds."""
    finite = np.isfinite(bounds)
    worst = float(np.log(bounds[finite]).max()) if finite.any() else math.inf
    with np.errstate(divide="ignore"):
        deficit = float(np.sum(np.log(SEPARATION_CHI2 / np.clip(separation, 1e-300,
                                                                  SEPARATION_CHI2))))
        progress = float(np.sum(np.log(raw)))
    return float(np.count_nonzero(~finite)), deficit, worst, progress


def _better(gain: tuple, best: tuple | None) -> bool:
    """Lexicographic ``gain > best`` with relative ties (:data:`SCORE_TIE`)."""
    if best is None:
        return True
    for g, b in zip(gain, best, strict=True):
        if abs(g - b) > SCORE_TIE * max(1.0, abs(g), abs(b)):
            return g > b
    return False


class _Design:
    """Chosen (station index, b index) -> tolerance, evaluated on the design space."""

    def __init__(self, space: DesignSpace, reference_level: float, resolution: float,
                 model_error: float):
        self.space, self.level, self.resolution = space, reference_level, resolution
        self.model_error = model_error

    def sigma(self, pair, tolerance: float) -> float:
        return sigma_of(self.space.a[pair], tolerance, self.model_error)

    def evaluate(self, chosen: dict) -> tuple[float, float, float, float]:
        """The criterion (:func:`_score`) of a design."""
        if not chosen:
            return float(len(self.space.locations)), math.inf, math.inf, math.inf
        keys = sorted(chosen)
        rows = np.array([self.space.sensitivity[i, k] for i, k in keys])
        sigma = np.array([self.sigma(pair, chosen[pair]) for pair in keys])
        bounds, separation = bound_profile(rows, sigma, self.space.locations,
                                           reference_level=self.level,
                                           resolution=self.resolution)
        with np.errstate(divide="ignore"):
            raw = 1.0 / np.sqrt(np.diag(fisher_information(rows, sigma)))
        return _score(bounds, separation, raw)


def _choose_stations(design: _Design, count: int, tolerance: float) -> list[int]:
    space = design.space
    pairs = {i: [(i, k) for k in range(len(space.b_values)) if space.observable[i, k]]
             for i in range(len(space.stations))}

    def score(indices):
        return design.evaluate({p: tolerance for i in indices for p in pairs[i]})

    chosen: list[int] = []
    for _ in range(count):
        best, pick = None, None
        for i in range(len(space.stations)):
            if i in chosen or not pairs[i]:
                continue
            gain = tuple(-v for v in score(chosen + [i]))
            if _better(gain, best):
                best, pick = gain, i
        if pick is None:
            break
        chosen.append(pick)
    improved = True
    while improved:  # exchange: swap one chosen station for another while it helps
        improved = False
        current = tuple(-v for v in score(chosen))
        for slot in range(len(chosen)):
            for i in range(len(space.stations)):
                if i in chosen or not pairs[i]:
                    continue
                trial = chosen[:slot] + [i] + chosen[slot + 1:]
                gain = tuple(-v for v in score(trial))
                if _better(gain, current):
                    chosen, current, improved = trial, gain, True
    return sorted(chosen)


def plan_interrogation(params: PanelParameters | None = None, *, station_count: int | None = None,
                       stations=None, budget: float = 20.0, loop: Loop = DEFAULT_LOOP,
                       station_grid=DEFAULT_STATION_GRID, b_grid=DEFAULT_B_GRID,
                       tolerances=DEFAULT_TOLERANCES, candidate_locations=None,
                       reference_level: float = REFERENCE_LEVEL,
                       resolution: float = LOCATION_RESOLUTION,
                       model_error: float = MAP_MODEL_ERROR,
                       space: DesignSpace | None = None) -> Plan:
    """Plan stations, ``b`` values and tolerances (module docstring: model and search).

    Parameters
    ----------
    params : PanelParameters, optional
        The healthy panel (its sensor/actuator locations are replaced per station).
    station_count : int, optional
        ``K``: choose this many stations from ``station_grid``.
    stations : sequence of float, optional
        Or use exactly these stations (added to the grid if not on it).
    budget : float
        Budget units (a point at the default tolerance costs 1).
    loop : ContinuousLoop or SampledLoop
        The loop the nodes run (checks that each pitchfork comes first).
    station_grid, b_grid, tolerances, candidate_locations
        The search grids (defaults: module constants, every second node).
    reference_level, resolution : float
        Of the separation test.
    model_error : float
        The map's relative model error (module docstring, noise model; the
        detector's ``map_model_error``).
    space : DesignSpace, optional
        A precomputed design space (then ``params``, ``loop`` and the grids are
        taken from it).

    Returns
    -------
    Plan

    Raises
    ------
    ParameterError
        For bad arguments (exactly one of ``station_count`` and ``stations``),
        a budget below one point, or no observable pitchfork at the stations.
    """
    if (station_count is None) == (stations is None):
        raise ParameterError("give exactly one of station_count and stations")
    budget = require_positive("budget", budget)
    tolerances = tuple(sorted((require_range(f"tolerances[{i}]", t, 0.0, 0.1, low_open=True,
                                             high_open=True)
                               for i, t in enumerate(tolerances)), reverse=True))
    if not tolerances or budget < point_cost(tolerances[0]):
        raise ParameterError(f"budget must afford one point (cost {point_cost(tolerances[0]):g} "
                             f"at tolerance {tolerances[0]:g}), got {budget:g}")
    reference_level = require_range("reference_level", reference_level, 0.0, 1.0,
                                    low_open=True, high_open=True)
    resolution = require_positive("resolution", resolution)
    model_error = require_positive("model_error", model_error, allow_zero=True)
    if stations is not None:
        fixed = sorted({Station(x).position for x in stations})
        grid = fixed if space is None else list(space.stations)
    else:
        station_count = require_int("station_count", station_count, minimum=1)
        grid = list(station_grid)
    if space is None:
        space = design_space(params, loop=loop, station_grid=grid, b_grid=b_grid,
                             candidate_locations=candidate_locations)
    design = _Design(space, reference_level, resolution, model_error)
    if stations is not None:
        missing = [x for x in fixed if not any(abs(x - s) <= 1e-12 for s in space.stations)]
        if missing:
            raise ParameterError(f"stations {missing} are not in the design space's grid")
        chosen_stations = [i for i, s in enumerate(space.stations)
                           if any(abs(x - s) <= 1e-12 for x in fixed)]
    else:
        chosen_stations = _choose_stations(design, station_count, tolerances[0])
    candidates = [(i, k) for i in chosen_stations for k in range(len(space.b_values))
                  if space.observable[i, k]]
    if not candidates:
        raise ParameterError(f"no observable pitchfork at the stations "
                             f"{[space.stations[i] for i in chosen_stations]}")
    chosen = _greedy_points(design, candidates, tolerances, budget)
    pairs = sorted(chosen)
    sigmas = [design.sigma(p, chosen[p]) for p in pairs]
    bounds, separation = bound_profile(
        np.array([space.sensitivity[p] for p in pairs]), np.array(sigmas),
        space.locations, reference_level=reference_level, resolution=resolution)
    points = tuple(PlannedPoint(space.stations[i], space.b_values[k], chosen[(i, k)],
                                float(space.a[i, k]), sigma)
                   for (i, k), sigma in zip(pairs, sigmas, strict=True))
    used = tuple(sorted({p.station for p in points}))
    cost = sum(point_cost(t) for t in chosen.values())
    return Plan(used, points, space.locations, bounds, separation, cost, budget, model_error)


def _greedy_points(design: _Design, candidates, tolerances, budget: float) -> dict:
    """Add or tighten points while the budget lasts, best criterion gain per unit first."""
    chosen: dict = {}
    spent = 0.0
    current = design.evaluate(chosen)
    while True:
        best, move = None, None
        for pair in candidates:
            old = chosen.get(pair)
            for tol in tolerances:
                if old is not None and tol >= old:
                    continue
                extra = point_cost(tol) - (point_cost(old) if old is not None else 0.0)
                if spent + extra > budget * (1.0 + SCORE_TIE):
                    continue
                trial = dict(chosen)
                trial[pair] = tol
                score = design.evaluate(trial)
                gain = tuple(_drop(c, s) / extra for c, s in zip(current, score, strict=True))
                if _better(gain, best):
                    best, move = gain, (pair, tol, extra, score)
        if move is None or not _better(best, (0.0, 0.0, 0.0, 0.0)):
            if not chosen:
                raise ConvergenceError("no point improves the criterion (the budget affords "
                                       "none, or no pair is observable)")
            return chosen
        pair, tol, extra, current = move
        chosen[pair] = tol
        spent += extra


def _drop(before: float, after: float) -> float:
    """``before - after``; 0 when both are infinite, and the largest float when ``after``
    alone is finite (any finite value beats an infinite one)."""
    if math.isinf(before):
        return 0.0 if math.isinf(after) else np.finfo(float).max
    return before - after
