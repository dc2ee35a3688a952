"""PanelDamageIdentifier on the loops the nodes run: sensitivities, Hopf solves, failures.

References are independent of the identifier's linearization: finite
differences of its nonlinear model boundary (damaged plant, Hopf solve), the
whole closed-loop spectrum at the solved points, and Brent's method.
"""
import numpy as np
import pytest

from bifmorph_nodes.core.analysis.stability import CONTINUOUS, SampledLoop, critical_eigenvalue
from bifmorph_nodes.core.identification import PanelDamageIdentifier
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters, section_damage
from bifmorph_nodes.core.validation import ConvergenceError

#: Largest control period of the plant's integrator loop whose first instability is
#: flutter at every b in [-4, 4] (measured in this change; see the report).
LARGEST_FLUTTER_PERIOD = 0.0017
#: Loops x b of the sensitivity test (both holds; b spread over [-4, 4]).
LOOP_CASES = [
    (CONTINUOUS, -4.0),
    (SampledLoop(0.0005), 4.0),
    (SampledLoop(0.001, hold="integrator"), -2.0),
    (SampledLoop(LARGEST_FLUTTER_PERIOD, hold="integrator"), 2.0),
]
#: Level step of the (forward) finite difference: it errs by d2a/dlevel2 * step / 2,
#: ~0.002 % at x = 1/2 (10 % there is linear to 0.003 %); the Hopf solve's 1e-8
#: relative on a adds ~1e-3 absolute.
FD_STEP = 0.005
#: The linear sensitivity agrees with the finite difference to 2 %, or to this
#: absolute da/dlevel where it is tiny (ends of the panel: |s| ~ 0.1-1).
FD_ABSOLUTE = 0.02


_IDENTIFIERS = {}


def identifier_for(loop):
    if loop not in _IDENTIFIERS:
        _IDENTIFIERS[loop] = PanelDamageIdentifier(PanelParameters(), loop)
    return _IDENTIFIERS[loop]


@pytest.mark.parametrize("loop,b", LOOP_CASES, ids=[f"{lp.describe()} b={b:g}"
                                                    for lp, b in LOOP_CASES])
def test_linear_sensitivity_matches_finite_difference_of_model_boundary(loop, b):
    ident = identifier_for(loop)
    healthy = ident.healthy_point(b)
    # level 0 by the same tight Newton (the first b's healthy a comes to 1e-7 from the seed)
    undamaged = ident.model_boundary(ident.locations[0], 0.0, [b])[0]
    damaged = np.array([ident.model_boundary(x, FD_STEP, [b])[0] for x in ident.locations])
    fd = (damaged - undamaged) / FD_STEP
    np.testing.assert_allclose(healthy.sensitivity, fd, rtol=0.02, atol=FD_ABSOLUTE)
    # the mid-panel (sensor/actuator) node is the one that matters most: ~459 at h = 0.001
    j = ident.locations.index(0.5)
    assert 400 < healthy.sensitivity[j] < 520


@pytest.mark.parametrize("location", [0.5, 0.3])
def test_hopf_solve_converges_from_the_predictor_up_to_level_half(location):
    """h = 0.001, b = -2, 0, 2: each solved a is a crossing of the whole spectrum."""
    loop = SampledLoop(0.001, hold="integrator")
    ident = identifier_for(loop)
    b_values = (-2.0, 0.0, 2.0)
    for level in (0.01, 0.1, 0.3, 0.5):
        a_values = ident.model_boundary(location, level, b_values)
        plant = PanelModel(PanelParameters(damage=(section_damage(location, level),)))
        for a, b in zip(a_values, b_values, strict=True):
            inside = critical_eigenvalue(plant, a * (1 - 1e-5), b, loop)
            outside = critical_eigenvalue(plant, a * (1 + 1e-5), b, loop)
            assert inside.growth_rate < 0 < outside.growth_rate, (location, level, b, a)
            assert 20 < outside.frequency < 40  # the flutter mode, not another one


def test_bracketed_fallback_gives_the_newton_answer(monkeypatch):
    loop = SampledLoop(0.001, hold="integrator")
    ident = identifier_for(loop)
    newton = ident.model_boundary(0.5, 0.3, [2.0])[0]

    def diverge(*args):
        raise ConvergenceError("forced")

    monkeypatch.setattr(ident, "_hopf_newton", diverge)
    bracketed = ident.model_boundary(0.5, 0.3, [2.0])[0]
    assert bracketed == pytest.approx(newton, rel=1e-7)
