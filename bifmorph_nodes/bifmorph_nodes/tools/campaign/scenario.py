"""One campaign scenario: the sweep, the prediction and the estimate, as a JSON record.

The same objects the nodes run: the scheduler node's sweep
(:func:`.core.interrogation.sampled_sweep_config`, :class:`.core.interrogation.SweepScheduler`)
driven by :func:`.core.interrogation.run_sweep` against the plant and controller
nodes' loop (:class:`.core.loop.simulation.SampledLoopSimulation`), and the
detector's :class:`.core.identification.PanelDamageIdentifier`, built from the
healthy panel and the loop of the points. The prediction is the Hopf point of
the TRUE damaged panel on the same sampled loop (the plant's integrator, as
``bifmorph demo`` predicts).
"""
from __future__ import annotations

import functools
import math
import time
from types import SimpleNamespace

import numpy as np

from ...core.analysis.boundary import hopf_point
from ...core.analysis.stability import SampledLoop, loop_matrices
from ...core.identification import PanelDamageIdentifier
from ...core.interrogation import (
    BoundaryFound,
    Progress,
    SweepScheduler,
    run_sweep,
    sampled_sweep_config,
)
from ...core.loop.feedback import FeedbackLaw
from ...core.loop.simulation import SampledLoopSimulation
from ...core.models.panel import PanelModel
from ...core.validation import BifmorphError, ConvergenceError, ParameterError
from .spec import BASE_PANEL, Scenario

#: A point "agrees" with the prediction within this relative error (issue 14, item 9).
AGREEMENT_TOLERANCE = 1e-3
#: The detector's stand-in for a confidence outside (0, 1) (detector_node._on_point).
FALLBACK_CONFIDENCE = 0.95
#: Half-width of the prediction's starting bracket around a measured point, relative:
#: 30 times the 0.1 % the sweep locates a point to.
PREDICTION_BRACKET = 0.03
#: Modes below this frequency (rad per time unit: ten times the flutter pair's ~31.7)
#: make the flutter band the sweep measures (the kicked ~89 mode and its neighbours
#: included); the aliased stiff modes near pi / h lie far above.
FLUTTER_BAND_LIMIT = 317.0
#: Relative bracket to which :func:`flutter_crossing` solves (far below the 0.1 % asked).
FLUTTER_TOLERANCE = 1e-7
#: Identifiers kept per worker process, one per control period.
IDENTIFIER_CACHE = 4


@functools.lru_cache(maxsize=IDENTIFIER_CACHE)
def worker_identifier(period: float, b_grid: tuple[float, ...]) -> PanelDamageIdentifier:
    """The detector's identifier for loop ``h = period``, built once per worker process.

    Its healthy quantities are computed for the whole ``b_grid`` in grid
    order before first use: each ``b`` is solved from its nearest cached
    neighbour, so a cache filled in the order scenarios happened to arrive
    would make results depend on scheduling.
    """
    identifier = PanelDamageIdentifier(BASE_PANEL, SampledLoop(period))
    for b in b_grid:
        identifier.healthy_point(b)
    return identifier


def predicted_points(model: PanelModel, b_values, period: float,
                     measured: dict | None = None,
                     stiff: dict | None = None) -> list[float | None]:
    """Flutter-mode Hopf ``a`` of ``model`` on the plant node's sampled loop at each ``b``.

    Where a point was measured at ``b`` (``measured[b]``), the solve starts
    from a bracket of +-``PREDICTION_BRACKET`` around it, checked to be stable
    at its near end and unstable at its far end (half the cost of the scan
    from ``a = 0``); a bracket that fails the check falls back to the scan.
    Where the loop's first crossing is a stiff mode above
    :data:`FLUTTER_BAND_LIMIT` (heavy damage at h = 0.001 takes a nearly
    undamped mode aliased to ~2980 rad/tau across at growth rates of ~0.002 per
    time unit), that crossing goes into ``stiff[b]`` and the prediction is the
    flutter mode's (:func:`flutter_crossing`), the boundary the sweep measures.
    None: no crossing found.
    """
    loop = SampledLoop(period, hold="integrator")
    measured = measured or {}
    out = []
    for b in b_values:
        bracket = None
        if b in measured:
            bracket = (measured[b] * (1 - PREDICTION_BRACKET),
                       measured[b] * (1 + PREDICTION_BRACKET))
        try:
            try:
                point = hopf_point(model, b, loop, a_bracket=bracket)
            except ParameterError:  # the bracket does not straddle a crossing: scan
                point = hopf_point(model, b, loop)
            if point.frequency > FLUTTER_BAND_LIMIT:
                if stiff is not None:
                    stiff[b] = {"a": point.a, "frequency": point.frequency}
                start = point.a if bracket is None else max(bracket, key=abs) / (
                    (1 + PREDICTION_BRACKET) / (1 - PREDICTION_BRACKET))
                try:
                    out.append(flutter_crossing(model, b, loop, start))
                except ConvergenceError:  # the band already grows at the bracket's near end
                    out.append(flutter_crossing(model, b, loop, point.a))
            else:
                out.append(point.a)
        except BifmorphError:
            out.append(None)
    return out


def flutter_crossing(model: PanelModel, b: float, loop: SampledLoop, stable: float) -> float:
    """The first crossing beyond ``stable`` of the modes below :data:`FLUTTER_BAND_LIMIT`.

    Steps ``a`` by 1 % of ``|a|`` away from 0 until a mode of the band grows,
    then bisects on the band's largest growth rate to :data:`FLUTTER_TOLERANCE`
    relative (``stable`` must have every mode of the band decaying).

    Raises
    ------
    ConvergenceError
        If no mode of the band crosses within 10 times ``|stable|``.
    """
    mats = loop_matrices(model, loop)

    def band_growth(a: float) -> float:
        eigenvalues = np.linalg.eigvals(mats.closed(a, b))
        in_band = np.abs(np.angle(eigenvalues)) / loop.period <= FLUTTER_BAND_LIMIT
        return float(np.max(mats.growth_rates(eigenvalues[in_band])))

    if band_growth(stable) >= 0:
        raise ConvergenceError(f"the flutter band already grows at a = {stable:.6g}, b = {b:g}")
    near, far = stable, stable
    while band_growth(far) < 0:
        near, far = far, far * 1.01
        if abs(far) > 10 * abs(stable):
            raise ConvergenceError(f"no flutter-band crossing beyond a = {stable:.6g}, b = {b:g}")
    while abs(far - near) > FLUTTER_TOLERANCE * abs(far):
        middle = 0.5 * (near + far)
        near, far = (middle, far) if band_growth(middle) < 0 else (near, middle)
    return 0.5 * (near + far)


def run_scenario(scenario: Scenario, b_grid: tuple[float, ...], max_time: float) -> dict:
    """Interrogate one scenario; returns its JSON-ready record (see README, Campaigns).

    BLAS runs on one thread, as in a Dask worker (whose nanny sets
    ``OPENBLAS_NUM_THREADS=1``): a threaded eigen solve may round differently,
    and a serial run must give the parallel run's records. A scenario with a
    plan runs it (:func:`.map_scenario.interrogate_plan`).
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        if scenario.plan is not None:  # a plan's stations and the damage map (issue 15)
            from .map_scenario import interrogate_plan
            return interrogate_plan(scenario, max_time)
        return _interrogate(scenario, b_grid, max_time)


def _interrogate(scenario: Scenario, b_grid: tuple[float, ...], max_time: float) -> dict:
    started = time.process_time()
    period = scenario.control_period
    model = PanelModel(scenario.panel())
    simulation = SampledLoopSimulation(model, FeedbackLaw(0.0, 0.0), period,
                                       sensor_noise=scenario.noise, seed=scenario.noise_seed,
                                       enabled=False)
    scheduler = SweepScheduler(sampled_sweep_config(period, b_values=scenario.b_values))
    events = run_sweep(scheduler, simulation, max_time=max_time)
    found = [e.point for e in events if isinstance(e, BoundaryFound)]
    failures = [e.message for e in events
                if isinstance(e, Progress) and "no boundary point" in e.message]
    stiff: dict = {}
    predicted = dict(zip(scenario.b_values, predicted_points(
        model, scenario.b_values, period, {p.b: p.a for p in found}, stiff), strict=True))
    points = [point_record(p, predicted.get(p.b)) for p in found]
    estimate, estimate_error = None, None
    if found:
        try:
            result = worker_identifier(period, b_grid).identify(
                [detector_point(p) for p in found])
            estimate = _estimate_record(result, scenario)
        except BifmorphError as error:
            estimate_error = f"{type(error).__name__}: {error}"
    return json_ready({
        "index": scenario.index, "scenario": scenario.to_dict(),
        "truth": {"damaged": any(d.level > 0 for d in scenario.damage),
                  "station_level": scenario.station_level,
                  "max_level": max((d.level for d in scenario.damage), default=0.0)},
        "sweep": {"phase": scheduler.phase, "sim_time": simulation.time,
                  "failures": failures},
        "predicted": [predicted[b] for b in scenario.b_values],
        # the loop's first crossing where it is a stiff mode, not the flutter mode (or None)
        "stiff_crossing": [stiff.get(b) for b in scenario.b_values],
        "points": points, "estimate": estimate, "estimate_error": estimate_error,
        "cpu_time": time.process_time() - started})


def detector_point(point) -> SimpleNamespace:
    confidence = point.confidence_level
    if not 0 < confidence < 1:  # as the detector node does (e.g. NaN from a ramp)
        confidence = FALLBACK_CONFIDENCE
    return SimpleNamespace(a=point.a, b=point.b, a_lower=point.a_lower, a_upper=point.a_upper,
                           confidence_level=confidence, amplitude=point.amplitude)


def point_record(point, predicted: float | None) -> dict:
    record = {"b": point.b, "a": point.a, "a_lower": point.a_lower, "a_upper": point.a_upper,
              "confidence_level": point.confidence_level, "frequency": point.frequency,
              "amplitude": point.amplitude, "confirmed": point.confirmed,
              "probes": point.probes, "sim_time": point.sim_time, "predicted": predicted}
    if predicted is not None:
        error = (point.a - predicted) / abs(predicted)
        record.update(relative_error=error, covered=point.a_lower <= predicted <= point.a_upper,
                      agrees=abs(error) <= AGREEMENT_TOLERANCE)
    return record


def _estimate_record(result, scenario: Scenario) -> dict:
    best = result.locations.index(result.best_location)
    record = {"detected": result.damage_detected, "best_level": result.best_level,
              "best_level_std": result.best_level_std, "best_location": result.best_location,
              "best_location_std": result.best_location_std,
              "identifiable": result.identifiable[best],
              "consistent_set": list(result.identifiable_set),
              "low_confidence": result.low_confidence, "boundary_shift": result.boundary_shift,
              "residual": result.residual, "summary": result.summary}
    if scenario.damage:
        nearest = min(scenario.damage, key=lambda d: abs(d.location - result.best_location))
        record.update(location_error=result.best_location - nearest.location,
                      level_error=result.best_level - nearest.level)
    if scenario.station_level > 0:
        record["station_level_error"] = result.best_level - scenario.station_level
    return record


def json_ready(value):
    """NaN and inf as None (JSON has neither); tuples as lists."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    return value
