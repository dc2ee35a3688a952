"""SampledPlant: one held-force period against the closed forms of the linear panel.

At amplitudes ~1e-8 the von Karman stretching (cubic in w) is ~1e-24 and the
panel is linear, so one trapezoidal period is exactly the bilinear map
``(I - hA/2)^-1 (I + hA/2)`` and its limit for many substeps is the exact
zero-order hold ``expm([[A, B], [0, 0]] h)``.
"""
import math

import numpy as np
import pytest
import scipy.linalg

from bifmorph_nodes.core.loop.sampled_plant import SampledPlant
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters
from bifmorph_nodes.core.validation import ParameterError

H = 0.001
FORCES = (1e-3, -2e-3, 5e-4)


@pytest.fixture(scope="module")
def panel():
    return PanelModel(PanelParameters(sections=20))


def trapezoid_states(panel, forces, substeps):
    """Closed form of ``substeps`` trapezoidal steps per period, force held."""
    a, b = panel.state_matrix(), panel.input_matrix()
    step = H / substeps
    eye = np.eye(a.shape[0])
    left = eye - step / 2 * a
    transition, gain = np.linalg.solve(left, eye + step / 2 * a), np.linalg.solve(left, step * b)
    x, states = np.zeros(a.shape[0]), []
    for force in forces:
        for _ in range(substeps):
            x = transition @ x + gain * force
        states.append(x)
    return states


def zero_order_hold_states(panel, forces):
    a, b = panel.state_matrix(), panel.input_matrix()
    n = a.shape[0]
    augmented = np.zeros((n + 1, n + 1))
    augmented[:n, :n], augmented[:n, n] = a, b
    exact = scipy.linalg.expm(augmented * H)
    x, states = np.zeros(n), []
    for force in forces:
        x = exact[:n, :n] @ x + exact[:n, n] * force
        states.append(x)
    return states


def run(panel, substeps, forces=FORCES):
    plant = SampledPlant(panel, H, substeps=substeps)
    states = []
    for force in forces:
        plant.advance(force)
        states.append(plant.state)
    return plant, states


@pytest.mark.parametrize("substeps", [1, 4])
def test_each_period_is_the_bilinear_map_of_the_linear_panel(panel, substeps):
    plant, states = run(panel, substeps)
    for got, expected in zip(states, trapezoid_states(panel, FORCES, substeps), strict=True):
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-11 * np.abs(expected).max())
    assert plant.step == len(FORCES)
    assert plant.time == pytest.approx(len(FORCES) * H, rel=1e-15)
    peak = max(np.abs(s[: panel.dof]).max() for s in states)
    assert plant.max_abs_displacement == pytest.approx(peak, rel=1e-12)


def test_substeps_converge_to_the_exact_zero_order_hold_at_second_order(panel):
    c = panel.output_matrix_state()
    exact = c @ zero_order_hold_states(panel, FORCES)[-1]
    errors = {}
    for substeps in (8, 64):
        _, states = run(panel, substeps)
        errors[substeps] = np.abs(c @ states[-1] - exact).max() / np.abs(exact).max()
    assert errors[64] < 1e-3
    assert 40 < errors[8] / errors[64] < 90  # (64 / 8)^2 = 64: second order


def test_read_is_the_sensor_output_and_noise_has_the_asked_deviation(panel):
    plant, states = run(panel, 1)
    np.testing.assert_allclose(plant.read(), panel.outputs(states[-1]), rtol=1e-14)
    noisy = SampledPlant(panel, H, sensor_noise=(0.01, 0.02), seed=3)
    reads = np.array([noisy.read() for _ in range(4000)])  # at rest: pure noise
    np.testing.assert_allclose(reads.std(axis=0), [0.01, 0.02], rtol=0.05)
    np.testing.assert_allclose(reads.mean(axis=0), [0.0, 0.0], atol=3 * 0.02 / math.sqrt(4000))


def test_reset_returns_to_rest_at_sample_zero(panel):
    plant, _ = run(panel, 1)
    plant.reset()
    assert plant.step == 0 and plant.time == 0.0 and plant.max_abs_displacement == 0.0
    assert not plant.state.any()


def test_a_non_finite_force_is_refused_before_it_reaches_the_structure(panel):
    plant = SampledPlant(panel, H)
    with pytest.raises(ParameterError, match="force must be finite, got nan"):
        plant.advance(math.nan)
    assert plant.step == 0 and not plant.state.any()


@pytest.mark.parametrize("kwargs, message", [
    ({"period": 0.0}, "control_period must be > 0, got 0"),
    ({"period": -1e-3}, "control_period must be > 0, got -0.001"),
    ({"period": H, "substeps": 0}, "substeps must be an integer >= 1, got 0"),
    ({"period": H, "substeps": 1.5}, "substeps must be an integer, got 1.5"),
    ({"period": H, "sensor_noise": -0.1}, r"sensor_noise\[0\] must be >= 0, got -0.1"),
    ({"period": H, "sensor_noise": (0.0, math.nan)}, r"sensor_noise\[1\] must be finite"),
])
def test_bad_arguments_name_the_argument_and_the_value(panel, kwargs, message):
    with pytest.raises(ParameterError, match=message):
        SampledPlant(panel, **kwargs)


def test_a_diverging_state_raises_floating_point_error(panel):
    plant = SampledPlant(panel, H)
    plant.state = np.full(2 * panel.dof, 1e200)  # stretching ~ w^3 overflows
    with pytest.raises(FloatingPointError, match="diverged at t = 0.001"):
        plant.advance(0.0)
