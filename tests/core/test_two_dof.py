"""The 2-DOF system of Section 2.2 against eigenvalues and the paper's numbers."""
import numpy as np
import pytest

from bifmorph_nodes.core.loop.feedback import FeedbackLaw
from bifmorph_nodes.core.models.two_dof import (
    TwoDofModel,
    TwoDofParameters,
    closed_loop_jacobian,
    hopf_boundary_a,
    hopf_points,
    hopf_sensitivity,
    pitchfork_boundary_a,
    pitchfork_sensitivity,
)
from bifmorph_nodes.core.validation import ParameterError


def random_cases(count, seed=7):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        p = rng.uniform(0.2, 3.0, 6)
        yield TwoDofParameters(*p), float(rng.uniform(-5, 5))


def test_state_matrix_is_the_papers_a_plus_bg():
    # Section 3: A + BG for m = k = c = 1, a = -3, b = 1
    expected = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [-2, 1, -2, 1], [-3 + 1, 1 - 1, 1, -1]])
    assert np.allclose(closed_loop_jacobian(TwoDofParameters(), -3.0, 1.0), expected)
    model = TwoDofModel()
    assert np.allclose(model.input_matrix(), [0, 0, 0, 1])
    assert np.allclose(model.outputs(np.array([0.3, -0.2, 1.0, 2.0])), [0.3, -0.2])


def test_rhs_with_cubic_feedback_on_x2_matches_section_3():
    model = TwoDofModel()
    law = FeedbackLaw(a=-3.0, b=1.0, beta=2.5, cubic_output=1)
    state = np.array([0.1, -0.2, 0.3, 0.05])
    x1, x2, y1, y2 = state
    force = law.requested_force(*model.outputs(state))
    expected = [y1, y2, -2 * x1 + x2 - 2 * y1 + y2, x1 - x2 + y1 - y2 - 3 * x1 + x2 + 2.5 * x2 ** 3]
    assert np.allclose(model.rhs(state, force), expected)


def test_paper_point_minus3_1_is_on_the_healthy_hopf_boundary():
    assert hopf_boundary_a(1.0) == pytest.approx(-3.0, abs=1e-12)
    (point,) = hopf_points(1.0)
    assert point.frequency == pytest.approx(1.0, abs=1e-12)
    assert point.bounds_stable_region
    ev = np.linalg.eigvals(closed_loop_jacobian(TwoDofParameters(), -3.0, 1.0))
    assert np.min(np.abs(ev - 1j)) < 1e-12


def test_eq7_hopf_points_are_eigenvalues_on_the_imaginary_axis():
    checked = 0
    for params, b in random_cases(200):
        for point in hopf_points(b, params):
            ev = np.linalg.eigvals(closed_loop_jacobian(params, point.a, b))
            nearest = ev[np.argmin(np.abs(ev - 1j * point.frequency))]
            assert abs(nearest.real) < 1e-9 and abs(nearest.imag - point.frequency) < 1e-9
            others = ev[np.argsort(np.abs(ev - 1j * point.frequency))[1:]]
            others = others[np.abs(others + 1j * point.frequency) > 1e-9]
            assert point.bounds_stable_region == bool(np.all(others.real < 0))
            checked += 1
    assert checked > 150


def test_primary_branch_is_a_hopf_point_wherever_defined():
    for params, b in random_cases(100, seed=3):
        a = hopf_boundary_a(b, params)
        if np.isnan(a):
            continue
        assert any(abs(p.a - a) < 1e-9 * max(1, abs(a)) for p in hopf_points(b, params))


def test_eq6_pitchfork_has_a_zero_eigenvalue():
    for params, b in random_cases(100, seed=5):
        a = pitchfork_boundary_a(b, params)
        ev = np.linalg.eigvals(closed_loop_jacobian(params, a, b))
        assert np.min(np.abs(ev)) < 1e-9
    assert pitchfork_boundary_a(0.0) == pytest.approx(1.0)  # healthy: a = k1 at b = 0


@pytest.mark.parametrize("k1, k2", [(1.0, 1.0), (0.9, 0.8), (1.3, 0.7)])
def test_sensitivities_match_finite_differences(k1, k2):
    b = np.linspace(-4, 4, 17)
    h = 1e-6
    params = TwoDofParameters(k1=k1, k2=k2)
    for boundary, sensitivity in ((hopf_boundary_a, hopf_sensitivity),
                                  (pitchfork_boundary_a, pitchfork_sensitivity)):
        d1, d2 = sensitivity(b, params)
        fd1 = (boundary(b, TwoDofParameters(k1=k1 + h, k2=k2))
               - boundary(b, TwoDofParameters(k1=k1 - h, k2=k2))) / (2 * h)
        fd2 = (boundary(b, TwoDofParameters(k1=k1, k2=k2 + h))
               - boundary(b, TwoDofParameters(k1=k1, k2=k2 - h))) / (2 * h)
        assert np.allclose(d1, fd1, atol=1e-7) and np.allclose(d2, fd2, atol=1e-7)


def test_sensitivity_shapes_are_linearly_independent():
    # Figs. 6-7: dg/dk1 and dg/dk2 are not proportional along the boundary
    d1, d2 = hopf_sensitivity(np.linspace(-2, 4, 9))
    assert np.linalg.matrix_rank(np.stack([d1, d2]), tol=1e-3) == 2


def test_bad_inputs_name_the_argument():
    with pytest.raises(ParameterError, match="k1"):
        TwoDofParameters(k1=0.0)
    with pytest.raises(ParameterError, match="c2"):
        TwoDofParameters(c2=-1.0)
    with pytest.raises(ParameterError, match="b"):
        hopf_boundary_a(float("nan"))
    with pytest.raises(ParameterError, match="b"):
        hopf_points("x")
