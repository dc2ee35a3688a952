"""One campaign scenario with a plan (issue 15): every station's points and the damage map.

The same objects the nodes run: the scheduler node's plan
(:func:`.core.interrogation.plan.plan_legs`, :func:`~.core.interrogation.plan.leg_config`,
:class:`~.core.interrogation.plan.PlanRunner`) driven by
:func:`.core.interrogation.run.run_plan` against the plant and controller
nodes' loop (:class:`.core.loop.simulation.SampledLoopSimulation`, which moves its
pair between stations as the plant node does), and the detector's damage map
(:class:`.core.identification.damage_map.DamageMapper` on a
:class:`~.core.identification.station_predictions.PanelBoundaryModel` of the
healthy panel and the points' loop). Each point's prediction is the boundary
of the TRUE damaged panel at its station and kind on the same sampled loop.
"""
from __future__ import annotations

import time
from types import SimpleNamespace

from ...core.analysis.boundary import hopf_point, pitchfork_point
from ...core.analysis.stability import SampledLoop
from ...core.identification.damage_map import DamageMapper
from ...core.identification.observations import station_observations
from ...core.identification.station_predictions import PanelBoundaryModel
from ...core.interrogation import Progress
from ...core.interrogation.plan import (
    KIND_HOPF,
    PlanRunner,
    StationBoundaryFound,
    leg_config,
    plan_legs,
)
from ...core.interrogation.run import run_plan
from ...core.loop.feedback import FeedbackLaw
from ...core.loop.simulation import SampledLoopSimulation
from ...core.models.panel import PanelModel
from ...core.models.stations import station_plant
from ...core.validation import BifmorphError
from .scenario import detector_point, json_ready, point_record
from .spec import BASE_PANEL, Scenario


def interrogate_plan(scenario: Scenario, max_time: float) -> dict:
    """Run the scenario's plan and map the damage; returns its JSON-ready record.

    Record keys: ``points`` (station, kind, b, a, bracket, sigma, the true
    panel's prediction and the relative error), ``map`` (found damages with
    location, location std, level, level std and consistent locations; whether
    any was detected, low confidence, chi-square, summary) or ``map_error``,
    and ``truth`` (every damage's location, width and level).
    """
    started = time.process_time()
    period = scenario.control_period
    true_params = scenario.panel()
    simulation = SampledLoopSimulation(PanelModel(true_params), FeedbackLaw(0.0, 0.0), period,
                                       sensor_noise=scenario.noise, seed=scenario.noise_seed,
                                       enabled=False)
    plan = PlanRunner(plan_legs(**scenario.plan), lambda leg: leg_config(leg, period))
    events = run_plan(plan, simulation, max_time=max_time)
    found = [e for e in events if isinstance(e, StationBoundaryFound)]
    failures = [e.message for e in events
                if isinstance(e, Progress) and "no boundary point" in e.message]
    loop = SampledLoop(period, hold="integrator")  # the plant node's map, as the detector's
    detector_points = [_detector_point(f) for f in found]
    sigmas = [o.sigma for o in station_observations(detector_points)]
    points = [{"station": f.station, "kind": f.kind, "sigma": sigma,
               **point_record(f.point, _prediction(true_params, f, loop))}
              for f, sigma in zip(found, sigmas, strict=True)]
    damage_map, map_error = None, None
    if found:
        try:
            result = DamageMapper(PanelBoundaryModel(BASE_PANEL, loop)).fit(detector_points)
            damage_map = _map_record(result)
        except BifmorphError as error:
            map_error = f"{type(error).__name__}: {error}"
    return json_ready({
        "index": scenario.index, "scenario": scenario.to_dict(),
        "truth": {"damaged": any(d.level > 0 for d in scenario.damage),
                  "damages": [{"location": d.location, "width": d.width_sections
                               / BASE_PANEL.sections, "level": d.level}
                              for d in scenario.damage],
                  "stations": sorted(set(scenario.plan["stations"]))},
        "sweep": {"phase": plan.phase, "sim_time": simulation.time, "failures": failures},
        "points": points, "map": damage_map, "map_error": map_error,
        "cpu_time": time.process_time() - started})


def _detector_point(found: StationBoundaryFound) -> SimpleNamespace:
    """The detector's view of a point: :func:`.scenario.detector_point` with its station
    and kind."""
    return SimpleNamespace(**vars(detector_point(found.point)),
                           confirmed=found.point.confirmed, station=found.station,
                           kind=found.kind)


def _prediction(params, found: StationBoundaryFound, loop) -> float | None:
    """The true panel's boundary at the point's station, kind and ``b`` (None: no solve)."""
    plant = station_plant(params, found.station)
    try:
        if found.kind == KIND_HOPF:
            return hopf_point(plant, found.point.b, loop).a
        return pitchfork_point(plant, found.point.b, loop).a
    except BifmorphError:
        return None


def _map_record(result) -> dict:
    return {"detected": result.damage_detected,
            "damages": [{"location": d.location, "location_std": d.location_std,
                         "level": d.level, "level_std": d.level_std,
                         "consistent_locations": list(d.consistent_locations),
                         "split_locations": list(d.split_locations)}
                        for d in result.damages],
            "low_confidence": result.low_confidence, "chi2": result.chi2, "dof": result.dof,
            "fit_probability": result.fit_probability, "points_used": result.points_used,
            "summary": result.summary}
