"""SensorNoise: the block draws are the per-sample draws, scaled, and nothing is drawn at zero."""
import numpy as np
import pytest

from bifmorph_nodes.core.loop.sensor_noise import BLOCK, SensorNoise
from bifmorph_nodes.core.validation import ParameterError


def test_the_sequence_is_two_normals_per_sample_from_the_seeded_generator():
    noise = SensorNoise((0.01, 0.03), seed=7)
    reference = np.random.default_rng(7)
    samples = 2 * BLOCK + 5  # across two block boundaries
    drawn = np.array([noise.sample() for _ in range(samples)])
    expected = np.array([(0.01, 0.03) * reference.standard_normal(2) for _ in range(samples)])
    np.testing.assert_array_equal(drawn, expected)


def test_zero_noise_is_exactly_zero_and_draws_nothing():
    noise = SensorNoise(0.0, seed=7)
    assert [noise.sample() for _ in range(3)] == [(0.0, 0.0)] * 3
    assert noise._rng.bit_generator.state == np.random.default_rng(7).bit_generator.state


def test_one_number_applies_to_both_outputs():
    assert SensorNoise(0.2).std == (0.2, 0.2)


@pytest.mark.parametrize(("std", "message"), [
    (-0.1, r"sensor_noise\[0\] must be >= 0, got -0.1"),
    ((0.1, float("inf")), r"sensor_noise\[1\] must be finite"),
    ((0.1, 0.2, 0.3), r"sensor_noise must be one or two numbers >= 0"),
    ("loud", r"sensor_noise must be one or two numbers >= 0, got 'loud'"),
])
def test_bad_deviations_are_refused_by_name(std, message):
    with pytest.raises(ParameterError, match=message):
        SensorNoise(std)
