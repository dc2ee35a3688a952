"""The post-bifurcation features as observations of the damage map (issue 15, item 3).

m = 8 on a sampled loop (h = 0.001: half the steps of h = 0.0005), three candidates
(0.25, 0.5, 0.75) so the settled-cycle simulations stay few (one Hopf point,
b = 0 at the station 1/2, beside the pitchforks of three stations). The
features of the damaged panel are simulated directly (``predict_features``),
not taken from the map's linear model; the Cramer-Rao check uses the
boundary solver's gradient and the closed-form noise.
"""
import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from bifmorph_nodes.core.analysis.limit_cycle import SWEEP_SETTLE_FRACTION
from bifmorph_nodes.core.analysis.stability import SampledLoop
from bifmorph_nodes.core.identification.cycle_features import (
    FIT_FREQUENCY_ERROR,
    FeatureModel,
    predict_features,
)
from bifmorph_nodes.core.identification.damage_map import (
    MAP_MODEL_ERROR,
    DamageMapper,
    synthetic_points,
)
from bifmorph_nodes.core.identification.observations import station_observations
from bifmorph_nodes.core.identification.station_predictions import PanelBoundaryModel
from bifmorph_nodes.core.models.panel import PanelParameters, section_damage
from bifmorph_nodes.core.validation import ParameterError

SECTIONS = 8
LOOP = SampledLoop(0.001, hold="zoh")
CANDIDATES = (0.25, 0.5, 0.75)
STATION = 0.5
BASELINE = PanelParameters(sections=SECTIONS)
DESIGN = ([(s, "pitchfork", b) for s in CANDIDATES for b in (-5.0, 5.0)]
          + [(STATION, "hopf", 0.0)])
RELATIVE_SIGMA = 3e-4
#: Damage on the station's node, at a level other than the secant's 0.1.
DAMAGE = {0.5: 0.12}


def _station_panel(damages=None) -> PanelParameters:
    regions = tuple(section_damage(x, level, SECTIONS) for x, level in (damages or {}).items())
    return PanelParameters(sections=SECTIONS, sensor_location=STATION,
                           actuator_location=STATION, damage=regions)


@pytest.fixture(scope="module")
def model():
    return PanelBoundaryModel(BASELINE, LOOP, candidate_locations=CANDIDATES)


@pytest.fixture(scope="module")
def healthy():
    return predict_features(_station_panel(), 0.0, loop=LOOP)


@pytest.fixture(scope="module")
def points(model, healthy):
    """The design's points for DAMAGE; the Hopf point carries its simulated features."""
    points = synthetic_points(model, DESIGN, DAMAGE, relative_sigma=RELATIVE_SIGMA,
                              rng=np.random.default_rng(7))
    damaged = predict_features(_station_panel(DAMAGE), 0.0, loop=LOOP, a_guess=healthy.a)
    *pitchforks, hopf = points
    return (*pitchforks, replace(hopf, amplitude=damaged.amplitude,
                                 frequency=damaged.frequency))


@pytest.fixture(scope="module")
def without_features(model, points):
    return DamageMapper(model).fit(points)


def _amplitude_sigma(features) -> float:
    """The closed form of the amplitude's noise beyond a (no sensor noise)."""
    return max(abs(features.sweep_reading - features.amplitude),
               SWEEP_SETTLE_FRACTION / math.sqrt(3.0) * features.amplitude)


def test_the_amplitude_on_the_station_node_shrinks_the_level_sd(model, points, healthy,
                                                                without_features):
    features = FeatureModel(BASELINE, CANDIDATES, loop=LOOP, features=("amplitude",))
    result = DamageMapper(model, features=features).fit(points)
    assert result.features_used == ((len(DESIGN) - 1, "amplitude"),)
    (damage,) = result.damages
    (alone,) = without_features.damages
    assert damage.location == alone.location == 0.5
    assert damage.level_std < alone.level_std
    assert abs(damage.level - DAMAGE[0.5]) <= 3 * damage.level_std
    assert result.dof == without_features.dof + 1
    # Cramer-Rao of one damage: 1/sd^2 = sum over the points' a of (da*/dl / sigma)^2
    # at the fitted level, plus (dA'/dl / sigma_A)^2 of the amplitude beyond a, from
    # the simulated cycles (secant over 10 %)
    j = CANDIDATES.index(0.5)
    levels = np.zeros(len(CANDIDATES))
    levels[j] = damage.level
    a_information = 0.0
    for p in points:
        a0 = model.predict(p.station, p.kind, p.b, np.zeros(len(CANDIDATES)))[0]
        gradient = model.predict(p.station, p.kind, p.b, levels)[1][j]
        a_information += (gradient / math.hypot(p.sigma, MAP_MODEL_ERROR * abs(a0))) ** 2
    tenth = predict_features(_station_panel({0.5: 0.1}), 0.0, loop=LOOP, a_guess=healthy.a)
    beyond = ((tenth.amplitude - healthy.amplitude)
              - healthy.amplitude_slope * (tenth.a - healthy.a)) / 0.1
    expected = 1.0 / math.sqrt(a_information + (beyond / _amplitude_sigma(healthy)) ** 2)
    assert damage.level_std == pytest.approx(expected, rel=1e-6)


def test_where_the_rule_says_no_the_fit_is_unchanged(model, points, without_features):
    """Noise far above every shift (3 sigma > any 10 % shift): no feature enters."""
    features = FeatureModel(BASELINE, CANDIDATES, loop=LOOP, sensor_noise=0.05,
                            fit_frequency_error=1.0)
    (station_features,) = [features.observations(*entry) for entry in DESIGN
                           if entry[1] == "hopf"]
    assert all(f.entered_at == () for f in station_features.values())
    result = DamageMapper(model, features=features).fit(points)
    assert result.features_used == ()
    assert result == without_features


def test_a_point_without_measured_features_adds_none(model, points, without_features):
    bare = [replace(p, amplitude=math.nan, frequency=math.nan) for p in points]
    features = FeatureModel(BASELINE, CANDIDATES, loop=LOOP)
    result = DamageMapper(model, features=features).fit(bare)
    assert result.features_used == () and result == without_features


def test_the_feature_sensitivities_match_a_finite_difference(healthy):
    """The map's secant over 10 % against a step of 5 %, and the noise's closed forms."""
    features = FeatureModel(BASELINE, CANDIDATES, loop=LOOP)
    observations = features.observations(STATION, "hopf", 0.0)
    assert features.observations(STATION, "pitchfork", 0.0) == {}
    step = 0.05
    half = predict_features(_station_panel({0.5: step}), 0.0, loop=LOOP, a_guess=healthy.a)
    j = CANDIDATES.index(0.5)
    for name, slope in (("amplitude", healthy.amplitude_slope),
                        ("frequency", healthy.frequency_slope)):
        f = observations[name]
        assert f.slope == slope
        assert f.healthy == pytest.approx(healthy.value(name) - slope * healthy.a, rel=1e-12)
        finite = ((half.value(name) - healthy.value(name)) - slope * (half.a - healthy.a)) / step
        # secant over 0.1 vs 0.05: the curvature in the level, a few % of the slope
        assert f.gradient[j] == pytest.approx(finite, rel=0.1), name
    assert observations["amplitude"].sigma == pytest.approx(_amplitude_sigma(healthy))
    assert observations["frequency"].sigma == FIT_FREQUENCY_ERROR


def test_a_feature_model_over_other_candidates_is_refused(model):
    with pytest.raises(ParameterError, match="features must be a FeatureModel"):
        DamageMapper(model, features=FeatureModel(BASELINE, (0.25, 0.5), loop=LOOP))
    with pytest.raises(ParameterError, match="features must be among"):
        FeatureModel(BASELINE, CANDIDATES, features=("phase",))
    with pytest.raises(ParameterError, match="fit_frequency_error"):
        FeatureModel(BASELINE, CANDIDATES, fit_frequency_error=0.0)


def test_message_like_points_carry_their_features():
    """NaN or 0: not measured; a sweep that saw no jump read no cycle: amplitude NaN."""
    fields = dict(a=-420.0, b=0.0, a_lower=-420.2, a_upper=-419.8, station=0.5, kind="hopf",
                  amplitude=0.07, frequency=29.5, subcritical=True)
    (jumped, waited, bare, default) = station_observations([
        SimpleNamespace(**fields), SimpleNamespace(**{**fields, "subcritical": False}),
        SimpleNamespace(**{**fields, "amplitude": math.nan, "frequency": math.nan}),
        SimpleNamespace(**{**fields, "amplitude": 0.0, "frequency": 0.0})])
    assert (jumped.amplitude, jumped.frequency) == (0.07, 29.5)
    assert math.isnan(waited.amplitude) and waited.frequency == 29.5
    assert math.isnan(bare.amplitude) and math.isnan(bare.frequency)
    # a message's default 0: not measured
    assert math.isnan(default.amplitude) and math.isnan(default.frequency)
