"""The damage map and the multiple-damage fit against the core boundary solver.

Synthetic points come from the boundary of damaged panels (m = 8 sections: a
boundary solve costs milliseconds), three stations [0.25, 0.5, 0.75], their
pitchfork (divergence) points and the Hopf (flutter) points of the station at
1/2, the paper's, each at b = -5, 0, 5, with noise at the sweep's sigma (0.03 %
of |a|), seeded.
"""
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import optimize, stats

from bifmorph_nodes.core.analysis.boundary import hopf_point, pitchfork_point
from bifmorph_nodes.core.analysis.stability import SampledLoop
from bifmorph_nodes.core.identification import BoundaryObservation
from bifmorph_nodes.core.identification.damage_map import (
    IDENTIFIABLE_LEVEL_STD,
    MAP_MODEL_ERROR,
    SELECTION_ALPHA,
    DamageMapper,
    synthetic_points,
)
from bifmorph_nodes.core.identification.observations import (
    StationObservation,
    station_observations,
)
from bifmorph_nodes.core.identification.station_predictions import PanelBoundaryModel
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters, section_damage
from bifmorph_nodes.core.validation import ParameterError

SECTIONS = 8
LOOP = SampledLoop(0.0005, hold="zoh")
STATIONS = (0.25, 0.5, 0.75)
B_VALUES = (-5.0, 0.0, 5.0)
DESIGN = ([(s, "pitchfork", b) for s in STATIONS for b in B_VALUES]
          + [(0.5, "hopf", b) for b in B_VALUES])
#: The sweep's points: sigma 0.02-0.05 % of |a|.
RELATIVE_SIGMA = 3e-4


@pytest.fixture(scope="module")
def model():
    return PanelBoundaryModel(PanelParameters(sections=SECTIONS), LOOP)


def _damaged_plant(station, damages):
    regions = [section_damage(x, level, SECTIONS) for x, level in damages.items()]
    return PanelModel(PanelParameters(sections=SECTIONS, sensor_location=station,
                                      actuator_location=station, damage=tuple(regions)))


def _fit(model, damages, seed, **options):
    points = synthetic_points(model, DESIGN, damages, relative_sigma=RELATIVE_SIGMA,
                              rng=np.random.default_rng(seed))
    return DamageMapper(model, **options).fit(points)


@pytest.mark.parametrize("station,kind,b", [(0.25, "pitchfork", 0.0), (0.75, "pitchfork", 5.0),
                                            (0.5, "hopf", -5.0)])
def test_predictions_match_the_boundary_solver_and_its_finite_differences(model, station, kind,
                                                                          b):
    """a* and d a*/d level against boundary.py's solvers on explicitly damaged plants."""
    solve = pitchfork_point if kind == "pitchfork" else hopf_point
    damages = {0.25: 0.1, 0.5: 0.05}
    a, gradient = model.predict(station, kind, b, model.levels_vector(damages))
    reference = solve(_damaged_plant(station, damages), b, LOOP).a
    assert a == pytest.approx(reference, rel=1e-6)
    step = 1e-3
    for x in (0.25, 0.625):
        bumped = dict(damages)
        bumped[x] = bumped.get(x, 0.0) + step
        finite = (solve(_damaged_plant(station, bumped), b, LOOP).a - reference) / step
        j = model.locations.index(x)
        # forward difference: error O(step) of the curvature, ~1e-3 of the largest slope
        assert gradient[j] == pytest.approx(finite, abs=2e-3 * np.abs(gradient).max())


def test_healthy_panel_gives_no_damage_anywhere(model):
    result = _fit(model, {}, seed=1)
    assert not result.damage_detected and result.damages == ()
    assert all(result.identifiable)
    # the map's levels: one more damage fitted to noise, within 4 std of zero
    assert all(level <= 4 * std for level, std in zip(result.levels, result.level_std,
                                                       strict=True))
    assert result.points_used == len(DESIGN) and result.stations == STATIONS


def test_ten_percent_at_the_quarter_point_is_located_and_graded(model):
    result = _fit(model, {0.25: 0.10}, seed=2)
    assert len(result.damages) == 1
    damage = result.damages[0]
    assert abs(damage.location - 0.25) <= 0.025
    assert damage.level == pytest.approx(0.10, abs=0.02)
    assert 0.25 in damage.consistent_locations
    assert damage.level_std < IDENTIFIABLE_LEVEL_STD
    assert result.fit_probability > SELECTION_ALPHA and not result.low_confidence


MULTIPLE = {0.5: 0.20, 0.25: 0.10}


@pytest.fixture(scope="module")
def multiple_points(model):
    return synthetic_points(model, DESIGN, MULTIPLE, relative_sigma=RELATIVE_SIGMA,
                            rng=np.random.default_rng(3))


@pytest.fixture(scope="module")
def multiple_result(model, multiple_points):
    return DamageMapper(model).fit(multiple_points)


def _chi2_at_truth(model, points, damages) -> float:
    """The chi-square of the true panel's boundary against ``points`` (the map's sigma):
    what the noise drew, the least a converged fit can beat."""
    levels = model.levels_vector(damages)
    a_true = np.array([model.predict(p.station, p.kind, p.b, levels)[0] for p in points])
    sigma = np.hypot([p.sigma for p in points], MAP_MODEL_ERROR * np.abs(a_true))
    return float(np.sum(((np.array([p.a for p in points]) - a_true) / sigma) ** 2))


def test_the_papers_multiple_case_finds_both_damages(model, multiple_points, multiple_result):
    """20 % at 1/2 plus 10 % at 1/4 (the paper: 'difficult to detect' from one station)."""
    result = multiple_result
    found = {d.location: d for d in result.damages}
    assert sorted(found) == [0.25, 0.5]
    assert found[0.5].level == pytest.approx(0.20, abs=0.02)
    assert found[0.25].level == pytest.approx(0.10, abs=0.02)
    # one damage cannot explain the points, two can: the selection's chi-square steps
    steps = dict(result.selection)
    chi2_0, chi2_1, chi2_2 = steps[0], steps[1], steps[2]
    dof = len(DESIGN)
    assert chi2_1 > stats.chi2.ppf(1 - SELECTION_ALPHA, dof - 2)
    assert chi2_2 <= _chi2_at_truth(model, multiple_points, MULTIPLE) < chi2_1 < chi2_0
    # a third damage, when tried, was not worth its two parameters
    assert chi2_2 - steps.get(3, chi2_2) <= stats.chi2.ppf(1 - SELECTION_ALPHA, 2)


def test_the_nonlinear_refinement_makes_the_two_damage_fit_consistent(model, multiple_points,
                                                                      multiple_result):
    """Eq. (8) alone, even at the true locations, is rejected; the refined fit is not."""
    healthy = [model.predict(p.station, p.kind, p.b, np.zeros(len(model.locations)))
               for p in multiple_points]
    a0 = np.array([h[0] for h in healthy])
    columns = [model.locations.index(x) for x in sorted(MULTIPLE)]
    sensitivities = np.array([h[1] for h in healthy])[:, columns]
    sigma = np.hypot([p.sigma for p in multiple_points], MAP_MODEL_ERROR * np.abs(a0))
    a = np.array([p.a for p in multiple_points])
    _, norm = optimize.nnls(sensitivities / sigma[:, None], (a - a0) / sigma)
    limit = stats.chi2.ppf(1 - SELECTION_ALPHA, len(multiple_points) - 4)
    assert norm ** 2 > 10 * limit
    # the refined fit is as good as the true panel (whose chi-square the noise decides:
    # 24.8 for 12 points with this seed, a 1.6 % tail)
    assert multiple_result.chi2 <= _chi2_at_truth(model, multiple_points, MULTIPLE)


def test_false_alarms_on_a_healthy_panel_stay_at_the_selection_alpha(model):
    """The healthy fit's chi-square test is exact, so its alpha bounds the false alarms.

    Without the model error the points' sigmas are the true ones: the healthy
    chi-square must be chi2(n) distributed (mean n, Kolmogorov-Smirnov), and a
    damage is reported only past its 1 - alpha quantile.
    """
    trials = 60
    results = [_fit(model, {}, seed=100 + k, model_error=0.0) for k in range(trials)]
    healthy_chi2 = np.array([r.selection[0][1] for r in results])
    n = len(DESIGN)
    assert abs(healthy_chi2.mean() - n) < 4 * math.sqrt(2 * n / trials)
    assert stats.kstest(healthy_chi2, stats.chi2(n).cdf).pvalue > 1e-3
    # alpha = 1 %: 4 or more alarms in 60 have probability 0.3 %
    assert sum(r.damage_detected for r in results) <= 3


def test_identifiability_is_the_cramer_rao_bound_of_the_points(model):
    """One point: level std = sigma / |d a*/d level|; the rule is std <= the threshold."""
    point = synthetic_points(model, [(0.5, "hopf", 5.0)], relative_sigma=RELATIVE_SIGMA)
    result = DamageMapper(model).fit(point)
    a, gradient = model.predict(0.5, "hopf", 5.0, np.zeros(len(model.locations)))
    sigma = math.hypot(RELATIVE_SIGMA * abs(a), MAP_MODEL_ERROR * abs(a))
    expected = sigma / np.abs(gradient)
    np.testing.assert_allclose(result.level_std, expected, rtol=1e-9)
    assert result.identifiable == tuple(bool(v) for v in expected <= IDENTIFIABLE_LEVEL_STD)
    assert not all(result.identifiable) and any(result.identifiable)


def test_a_deviation_too_few_points_can_place_is_low_confidence_not_healthy(model):
    """Two points of one station: a damage takes two parameters and leaves no dof."""
    points = synthetic_points(model, [(0.5, "hopf", -5.0), (0.5, "hopf", 5.0)], {0.625: 0.05},
                              relative_sigma=RELATIVE_SIGMA, rng=np.random.default_rng(4))
    result = DamageMapper(model).fit(points)
    assert not result.damage_detected and result.low_confidence
    assert result.selection[0][1] > stats.chi2.ppf(1 - SELECTION_ALPHA, 2)
    assert result.summary.startswith("boundary deviates") and "too few" in result.summary


def test_old_points_mean_a_hopf_point_at_the_middle_station():
    old = BoundaryObservation(a=-420.0, b=0.0, sigma=0.1)
    (obs,) = station_observations([old])
    assert (obs.station, obs.kind, obs.a, obs.sigma) == (0.5, "hopf", -420.0, 0.1)


def test_message_like_points_carry_station_and_kind():
    """A bracket [a_lower, a_upper] at 95 % gives sigma = width / 3.92 (the shared rule)."""
    message = SimpleNamespace(a=55.0, b=0.0, a_lower=54.9, a_upper=55.1, station=0.25,
                              kind="PITCHFORK")
    (obs,) = station_observations([message])
    assert (obs.station, obs.kind) == (0.25, "pitchfork")
    assert obs.sigma == pytest.approx(0.2 / (2 * stats.norm.isf(0.025)))
    with pytest.raises(ParameterError, match=r"points\[0\].*kind"):
        station_observations([SimpleNamespace(**{**vars(message), "kind": "fold"})])


@pytest.mark.parametrize("fields,message", [
    ({"station": 1.0}, "station"), ({"kind": "flip"}, "kind"), ({"sigma": 0.0}, "sigma")])
def test_bad_observations_are_refused_by_name(fields, message):
    values = {"station": 0.25, "kind": "pitchfork", "a": 55.0, "b": 0.0, "sigma": 0.01, **fields}
    with pytest.raises(ParameterError, match=message):
        StationObservation(**values)


def test_candidates_must_be_interior_nodes():
    with pytest.raises(ParameterError, match="candidate_locations"):
        PanelBoundaryModel(PanelParameters(sections=SECTIONS), LOOP,
                           candidate_locations=[0.25, 0.3])
