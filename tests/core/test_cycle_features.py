"""Post-bifurcation features (core.identification.cycle_features) against independent numbers.

- the ``a`` column's secant sensitivity against the exact eigenvalue derivative the
  panel identifier uses (``stability.stiffness_row_sensitivities``);
- ``d omega / d a`` against a finite difference of the full spectrum;
- the noise model against its closed forms, and the rule at its threshold;
- the table: a feature enters exactly where ``|shift| > k sigma``.

A coarse panel (m = 20) on the continuous loop keeps the file fast.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bifmorph_nodes.core.analysis.limit_cycle import SWEEP_SETTLE_FRACTION
from bifmorph_nodes.core.analysis.stability import CONTINUOUS, critical_eigenvalue
from bifmorph_nodes.core.identification.cycle_features import (
    FEATURES,
    FIT_FREQUENCY_ERROR,
    feature_enters,
    feature_noise,
    feature_sensitivities,
    feature_table,
    predict_features,
)
from bifmorph_nodes.core.identification.observations import MAX_INTERVAL_Z
from bifmorph_nodes.core.identification.panel_fit import PanelDamageIdentifier
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters
from bifmorph_nodes.core.validation import ParameterError

SECTIONS = 20
BASELINE = PanelParameters(sections=SECTIONS)
LOCATIONS = (0.25, 0.5)  # off the station's node, and on it
LEVEL = 0.1


@pytest.fixture(scope="module")
def sensitivities():
    return feature_sensitivities(LOCATIONS, baseline=BASELINE, level=LEVEL, loop=CONTINUOUS)


def test_a_sensitivity_is_the_exact_eigenvalue_derivative(sensitivities):
    _, table = sensitivities
    exact = PanelDamageIdentifier(BASELINE, CONTINUOUS, candidate_locations=LOCATIONS
                                  ).healthy_point(0.0).sensitivity
    a_column = table[:, FEATURES.index("a")]
    # a secant over 10 %: the boundary is linear in the level to a few % (panel_fit)
    np.testing.assert_allclose(a_column, exact, rtol=0.05, atol=0.02 * abs(exact).max())
    # a_c < 0 moves towards 0; one section at m = 20 is 5 % of the panel: off the node ~10 %
    assert a_column[1] > 0 and abs(a_column[1]) > 5 * abs(a_column[0])


def test_frequency_slope_is_the_spectrum_finite_difference(sensitivities):
    healthy, _ = sensitivities
    plant = PanelModel(BASELINE)
    step = 1e-3 * abs(healthy.a)
    up, down = (critical_eigenvalue(plant, healthy.a + s, 0.0).frequency for s in (step, -step))
    assert healthy.frequency_slope == pytest.approx((up - down) / (2 * step), rel=0.05)
    assert healthy.frequency == pytest.approx(
        critical_eigenvalue(plant, healthy.a, 0.0).frequency, rel=1e-6)


def test_node_damage_moves_the_saturated_amplitude_like_a(sensitivities):
    healthy, table = sensitivities
    amplitude = table[:, FEATURES.index("amplitude")] * LEVEL / healthy.amplitude
    a_shift = table[:, FEATURES.index("a")] * LEVEL / healthy.a
    # |f| <= 30 holds the cycle: amplitude ~ 1 / |a_c|, so its relative change is -da/a
    assert amplitude[1] == pytest.approx(-a_shift[1], rel=0.3)
    assert abs(amplitude[0]) < 0.2 * amplitude[1]


def test_noise_model_closed_forms(sensitivities):
    healthy, _ = sensitivities
    noise = feature_noise(healthy, tolerance=1e-3)
    sigma_a = 1e-3 * abs(healthy.a) / (2 * MAX_INTERVAL_Z)  # a 95 % bracket of 0.1 % of |a|
    assert noise.a == pytest.approx(sigma_a)
    reading = max(abs(healthy.sweep_reading - healthy.amplitude),
                  SWEEP_SETTLE_FRACTION / math.sqrt(3) * healthy.amplitude)
    assert noise.amplitude == pytest.approx(math.hypot(reading, healthy.amplitude_slope * sigma_a))
    assert noise.frequency == pytest.approx(
        math.hypot(FIT_FREQUENCY_ERROR, healthy.frequency_slope * sigma_a))
    noisy = feature_noise(healthy, tolerance=1e-3, sensor_noise=0.01)
    assert noisy.amplitude == pytest.approx(math.hypot(noise.amplitude, 0.01))


def test_rule_at_its_threshold():
    assert feature_enters(3.01, 1.0) and feature_enters(-3.01, 1.0)
    assert not feature_enters(2.99, 1.0) and not feature_enters(0.0, 0.0)
    assert feature_enters(1.1, 1.0, k=1.0)
    with pytest.raises(ParameterError, match="k"):
        feature_enters(1.0, 1.0, k=0.0)


def test_table_enters_exactly_where_the_shift_exceeds_k_sigma(sensitivities):
    rows = feature_table(LOCATIONS, baseline=BASELINE, level=LEVEL, loop=CONTINUOUS, k=3.0)
    healthy, table = sensitivities
    noise = feature_noise(healthy)
    slopes = {"a": 0.0, "amplitude": healthy.amplitude_slope,
              "frequency": healthy.frequency_slope}
    for row, sens in zip(rows, table, strict=True):
        for feature, s in zip(FEATURES, sens, strict=True):
            assert row.shift[feature] == pytest.approx(s * LEVEL)
            assert row.sigma[feature] == pytest.approx(noise.value(feature))
            # beyond a: the change a's own shift does not explain, against the noise
            # without a's bracket error (for a, a itself)
            beyond = (s - slopes[feature] * sens[0]) * LEVEL
            assert row.shift_beyond_a[feature] == pytest.approx(beyond)
            assert row.sigma_beyond_a[feature] <= row.sigma[feature]
            assert row.ratio[feature] == pytest.approx(abs(beyond) /
                                                       row.sigma_beyond_a[feature])
            assert row.enters[feature] == (row.ratio[feature] > 3.0)
        # one point's Cramer-Rao bound on the level: sigma / |d feature / d level|
        assert row.level_std["a"] == pytest.approx(row.sigma["a"] / abs(sens[0]))
        entered = [f for f in FEATURES if row.enters[f]]
        assert row.level_std["entered"] == pytest.approx(LEVEL / math.sqrt(sum(
            row.ratio[f] ** 2 for f in entered)))
        assert row.level_std["entered"] <= row.level_std["a"] * (1 + 1e-12)
    assert rows[0].sigma_beyond_a["frequency"] == FIT_FREQUENCY_ERROR
    # on the station's node a is far above its noise; the amplitude's noise is what the
    # sweep's 2 % rule reads during the jump's overshoot, above the rule's band
    assert rows[1].enters["a"]
    assert rows[1].sigma["amplitude"] >= SWEEP_SETTLE_FRACTION / math.sqrt(3) * healthy.amplitude


def test_bad_arguments_name_the_parameter():
    with pytest.raises(ParameterError, match="params"):
        predict_features("panel")
    with pytest.raises(ParameterError, match="location"):
        feature_sensitivities((1.5,), baseline=BASELINE, loop=CONTINUOUS)
