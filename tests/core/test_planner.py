"""The interrogation planner (core.identification.planner).

Independent references: a Monte-Carlo of the linearised least-squares fit
(its scatter is what the Fisher matrix's inverse predicts), the separation
chi-square recomputed as the residual of an explicit least-squares fit, the
static pitchfork's sensitivities against the eigenvector route, and issue 15:
one station at 1/2 leaves most of the panel unidentifiable, several stations
make every section identifiable.
"""
from __future__ import annotations

import numpy as np
import pytest

from bifmorph_nodes.core.analysis.boundary import pitchfork_point
from bifmorph_nodes.core.analysis.stability import CONTINUOUS
from bifmorph_nodes.core.analysis.station_boundary import level_sensitivities, static_pitchfork
from bifmorph_nodes.core.identification.damage_map import MAP_MODEL_ERROR, DamageMapper
from bifmorph_nodes.core.identification.observations import StationObservation
from bifmorph_nodes.core.identification.planner import (
    DEFAULT_LOOP,
    REFERENCE_LEVEL,
    SEPARATION_CHI2,
    bound_profile,
    design_space,
    fisher_information,
    plan_interrogation,
    point_cost,
    sigma_of,
)
from bifmorph_nodes.core.identification.station_predictions import PanelBoundaryModel
from bifmorph_nodes.core.models.panel import PanelParameters
from bifmorph_nodes.core.models.stations import station_plant
from bifmorph_nodes.core.validation import ParameterError

#: A coarse grid keeps the design space (one eigenvalue check per pair) to ~2 s.
STATION_GRID = tuple(k / 8 for k in range(1, 8))
B_GRID = (-10.0, 0.0, 10.0)


@pytest.fixture(scope="module")
def space():
    return design_space(station_grid=STATION_GRID, b_grid=B_GRID)


def test_static_pitchfork_equals_the_eigenvector_route():
    plant = station_plant(PanelParameters(), 0.375)
    for b in (-10.0, 7.0):
        a, slope = static_pitchfork(plant, b)
        point = pitchfork_point(plant, b, CONTINUOUS)
        assert a == pytest.approx(point.a, rel=1e-9)
        np.testing.assert_allclose(slope, level_sensitivities(plant, point), rtol=1e-6,
                                   atol=1e-6 * np.abs(slope).max())


def test_noise_and_cost_model():
    # tolerance 1e-3 is a 95 % bracket of width 0.1 % of |a|: sigma = 0.0255 % (issue: 0.02-0.05 %)
    assert sigma_of(-400.0, 1e-3, model_error=0.0) / 400.0 == pytest.approx(1e-3 / 3.92, rel=1e-3)
    # the map's model error adds in quadrature: at 2.5e-4 it outweighs the sweep's 6.4e-5
    assert sigma_of(-400.0, 2.5e-4) / 400.0 == pytest.approx(np.hypot(2.5e-4 / 3.92,
                                                                      MAP_MODEL_ERROR), rel=1e-3)
    assert point_cost(1e-3) == 1.0 and point_cost(2.5e-4) == 4.0


def test_the_bound_is_the_level_sd_the_map_reports(space):
    # the map's sd at every candidate for a healthy panel's exact points is the known-location
    # bound of its own weights (the model error included), from the sampled loop's
    # eigen-sensitivities instead of the planner's statics; a planner without the model
    # error promised 1.3-1.8x less than this map reports
    plan = plan_interrogation(space=space, station_count=3, budget=12)
    model = PanelBoundaryModel(PanelParameters(), DEFAULT_LOOP)
    healthy = np.zeros(len(model.locations))
    points = [StationObservation(station=p.station, kind=p.kind, b=p.b,
                                 a=model.predict(p.station, p.kind, p.b, healthy)[0],
                                 sigma=p.tolerance * abs(p.a) / (2 * 1.959964))
              for p in plan.points]
    result = DamageMapper(model).fit(points)
    assert not result.damage_detected
    at = [int(np.argmin(np.abs(np.array(result.locations) - x))) for x in plan.locations]
    identifiable = plan.identifiable
    assert identifiable.sum() >= 0.9 * len(identifiable)
    np.testing.assert_allclose(np.array(result.level_std)[at][identifiable],
                               plan.bounds[identifiable], rtol=0.02)


def test_crb_matches_a_monte_carlo_of_the_linearised_fit(space):
    rng = np.random.default_rng(1217)
    pairs = [(1, 1), (3, 0), (5, 2), (6, 1)]  # stations 1/4, 1/2, 3/4, 7/8
    rows = np.array([space.sensitivity[p] for p in pairs])
    sigma = np.array([sigma_of(space.a[p], 1e-3) for p in pairs])
    gram = fisher_information(rows, sigma)
    draws = 4000
    noise = rng.standard_normal((draws, len(pairs))) * sigma
    w = 1.0 / sigma ** 2
    for j in (9, 19, 30):  # x = 0.25, 0.5, 0.775
        s = rows[:, j]
        level = (noise * w) @ s / (s * w @ s)    # the one-level fit of the shifts' noise
        assert level.std() == pytest.approx(gram[j, j] ** -0.5, rel=0.05)
    # two levels fitted together: their covariance is the inverse of the 2 x 2 block
    pick = [9, 30]
    design = rows[:, pick] / sigma[:, None]
    fits = np.linalg.lstsq(design, (noise / sigma).T, rcond=None)[0].T
    np.testing.assert_allclose(np.cov(fits.T), np.linalg.inv(gram[np.ix_(pick, pick)]),
                               rtol=0.08, atol=0.08 * np.abs(np.linalg.inv(
                                   gram[np.ix_(pick, pick)])).max())


def test_separation_is_the_misfit_of_the_best_other_location(space):
    pairs = [(1, 0), (1, 2), (3, 1)]
    rows = np.array([space.sensitivity[p] for p in pairs])
    sigma = np.array([sigma_of(space.a[p], 5e-4) for p in pairs])
    bounds, separation = bound_profile(rows, sigma, space.locations)
    j = 19  # x = 0.5
    signature = REFERENCE_LEVEL * rows[:, j] / sigma
    misfits = []
    for i, x in enumerate(space.locations):
        if abs(x - space.locations[j]) > 0.05:
            column = (rows[:, i] / sigma)[:, None]
            level, residual, *_ = np.linalg.lstsq(column, signature, rcond=None)
            misfits.append(float(residual[0]))
    assert separation[j] == pytest.approx(min(misfits), rel=1e-6)
    assert np.isfinite(bounds[j]) == (separation[j] >= SEPARATION_CHI2)


def test_five_stations_make_every_section_identifiable():
    # the end candidates (x = 0.025, 0.975) need a station near their end: with the map's
    # model error in the sigma, none of the coarse grid's tells them from their neighbours
    space = design_space(station_grid=(0.05, *STATION_GRID, 0.95), b_grid=B_GRID)
    plan = plan_interrogation(space=space, station_count=5, budget=20)
    assert len(plan.stations) <= 5
    assert plan.identifiable.all() and np.isfinite(plan.worst_bound)
    assert plan.cost <= 20 + 1e-9
    params = plan.parameters()
    assert params["plant"]["ros__parameters"]["stations"] == list(plan.stations)
    scheduler = params["scheduler"]["ros__parameters"]
    assert len(scheduler["b_values"]) == len(plan.points) == len(scheduler["tolerances"])
    assert set(scheduler["kinds"]) == {"pitchfork"}
    assert params["plant"]["ros__parameters"]["actuator_location"] == min(scheduler["stations"])


def test_one_station_at_mid_panel_leaves_most_of_the_panel_unidentifiable(space):
    plan = plan_interrogation(space=space, stations=[0.5], budget=20)
    assert plan.stations == (0.5,)
    mid = int(np.argmin(np.abs(plan.locations - 0.5)))
    assert plan.identifiable[mid]
    assert np.count_nonzero(~plan.identifiable) >= 0.45 * len(plan.locations)


def test_plan_validation(space):
    with pytest.raises(ParameterError, match="exactly one of station_count and stations"):
        plan_interrogation(space=space, station_count=2, stations=[0.5])
    with pytest.raises(ParameterError, match="budget must afford one point"):
        plan_interrogation(space=space, station_count=2, budget=0.5)
    with pytest.raises(ParameterError, match="not in the design space"):
        plan_interrogation(space=space, stations=[0.3], budget=5)
