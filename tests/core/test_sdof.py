"""The SDOF oscillator of Eq. (1): pitchfork at a = k, fixed points and the subcritical jump."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bifmorph_nodes.core.analysis.stability import eigenvalues
from bifmorph_nodes.core.models.sdof import (
    SdofModel,
    SdofParameters,
    equilibria,
    pitchfork_gain,
    subcritical_jump,
    subcritical_law,
    supercritical_fixed_points,
    supercritical_law,
)
from bifmorph_nodes.core.validation import ParameterError

PARAMS = SdofParameters(m=1.5, c=0.4, k=2.0)


def settle(law, x0, t_end):
    model = SdofModel(PARAMS)

    def rhs(_, state):
        return model.rhs(state, law.requested_force(*model.outputs(state)))

    sol = solve_ivp(rhs, (0.0, t_end), [x0, 0.0], rtol=1e-9, atol=1e-12)
    assert sol.success
    return sol.y[0, -1]


def test_outputs_are_position_and_velocity():
    model = SdofModel(PARAMS)
    assert np.allclose(model.outputs(np.array([0.3, -1.2])), [0.3, -1.2])
    assert np.allclose(model.output_matrix_state(), np.eye(2))


def test_pitchfork_at_a_equals_k_by_eigenvalues():
    model = SdofModel(PARAMS)
    k = pitchfork_gain(PARAMS)
    assert k == PARAMS.k
    assert np.min(np.abs(eigenvalues(model, k, 0.0))) < 1e-12
    assert np.max(eigenvalues(model, k - 1e-3, 0.0).real) < 0
    assert np.max(eigenvalues(model, k + 1e-3, 0.0).real) > 0


def test_supercritical_fixed_points_closed_form_and_simulation():
    a, beta = PARAMS.k + 0.1, 2.0
    lo, hi = supercritical_fixed_points(a, PARAMS, beta)
    assert hi == pytest.approx(math.sqrt(0.1 / beta)) and lo == -hi
    assert np.allclose(equilibria(PARAMS, supercritical_law(a, beta)), [lo, 0.0, hi])
    assert settle(supercritical_law(a, beta), 0.01, 400.0) == pytest.approx(hi, rel=1e-4)
    assert abs(settle(supercritical_law(PARAMS.k - 0.1, beta), 0.2, 400.0)) < 1e-6


def test_subcritical_jump_is_sqrt_beta_over_gamma():
    beta, gamma = 1.0, 4.0
    jump = subcritical_jump(beta, gamma)
    assert jump == pytest.approx(0.5)
    at_k = equilibria(PARAMS, subcritical_law(PARAMS.k, beta, gamma))
    assert np.allclose(at_k, [-jump, 0.0, jump])
    # the same kick: just past a = k it jumps to ~sqrt(beta/gamma); 1 % before a = k it decays
    after = settle(subcritical_law(PARAMS.k * (1 + 1e-4), beta, gamma), 0.05, 300.0)
    assert after == pytest.approx(jump, rel=1e-3)
    before = settle(subcritical_law(PARAMS.k * (1 - 1e-2), beta, gamma), 0.05, 300.0)
    assert abs(before) < 1e-4


def test_bad_inputs_name_the_argument():
    with pytest.raises(ParameterError, match="m"):
        SdofParameters(m=-1.0)
    with pytest.raises(ParameterError, match="beta"):
        subcritical_jump(0.0, 1.0)
    with pytest.raises(ParameterError, match="gamma"):
        subcritical_law(1.0, 1.0, -2.0)
    with pytest.raises(ParameterError, match="a must exceed k"):
        supercritical_fixed_points(PARAMS.k, PARAMS, 1.0)
