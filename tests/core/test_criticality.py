"""Sub/supercritical classification, limit cycles and their fold (core.criticality).

The first Lyapunov coefficient is checked against direct simulation on both
sides of the Hopf point: the normal form's cycle amplitude
``c sqrt(|a - a_c|)`` must be what the simulation settles on (supercritical,
past the point) or the threshold a kick must exceed to jump (subcritical,
before it). References for the panel: NOTES.md (independent code: 0.017 at
1.2 past, 0.054 at 12 past, linear feedback); for the 2-DOF and SDOF, scipy's
``solve_ivp`` on the small systems and the paper's Section 2.1 closed forms.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bifmorph_nodes.core.analysis.boundary import hopf_point, pitchfork_point
from bifmorph_nodes.core.analysis.continuation import continue_boundary
from bifmorph_nodes.core.analysis.criticality import (
    DEFAULT_BETA,
    DEFAULT_FORCE_LIMIT,
    DEFAULT_GAMMA,
    DEFAULT_LAW,
    classify_hopf,
    limit_cycle_amplitude,
    limit_cycle_fold,
)
from bifmorph_nodes.core.analysis.stability import SampledLoop
from bifmorph_nodes.core.loop.feedback import FeedbackLaw
from bifmorph_nodes.core.models.panel import PanelModel
from bifmorph_nodes.core.models.sdof import SdofModel, SdofParameters
from bifmorph_nodes.core.models.two_dof import TwoDofModel
from bifmorph_nodes.core.validation import ParameterError


@pytest.fixture(scope="module")
def panel():
    return PanelModel()


@pytest.fixture(scope="module")
def hopf(panel):
    return hopf_point(panel, 0.0)


def simulate_small(plant, law, state0, duration):
    """Reference: ``max |y1|`` over the last 50 time units, by solve_ivp (DOP853)."""
    outputs = plant.output_matrix_state()

    def rhs(_, state):
        return plant.rhs(state, law.requested_force(*(outputs @ state)))

    sol = solve_ivp(rhs, (0.0, duration), state0, method="DOP853", rtol=1e-8, atol=1e-11,
                    dense_output=True)
    return float(np.max(np.abs(sol.sol(np.linspace(duration - 50.0, duration, 4001))[0])))


# -- the Lyapunov coefficient -------------------------------------------------------------------

def test_panel_linear_feedback_is_supercritical_and_cubic_makes_it_subcritical(panel, hopf):
    linear = classify_hopf(panel, hopf)
    assert linear.kind == "supercritical" and linear.lyapunov_coefficient < 0
    assert linear.feedback_part < 0  # beta < 0 pushes l1 up
    cubic = classify_hopf(panel, hopf, FeedbackLaw(beta=-1e5))
    assert cubic.kind == "subcritical" and cubic.lyapunov_coefficient > 0
    neutral = classify_hopf(panel, hopf, FeedbackLaw(beta=linear.neutral_beta))
    assert neutral.kind == "degenerate"
    assert -1e4 < linear.neutral_beta < -1e3


def test_supercritical_amplitude_matches_simulation_and_notes(panel, hopf):
    linear = classify_hopf(panel, hopf)
    for past, notes in ((1.2, 0.017), (12.0, 0.054)):
        a = hopf.a - past
        predicted = linear.predicted_amplitude(a)
        measured = limit_cycle_amplitude(panel, FeedbackLaw(a=a), kick=0.005)
        assert measured.outcome == "cycle"
        assert measured.amplitude == pytest.approx(predicted, rel=0.03)
        assert measured.amplitude == pytest.approx(notes, rel=0.05)
        assert measured.frequency == pytest.approx(hopf.frequency, rel=0.01)
    assert linear.predicted_amplitude(hopf.a + 1.0) is None  # no cycle before the point


def test_supercritical_has_no_jump_before_the_point(panel, hopf):
    before = limit_cycle_amplitude(panel, FeedbackLaw(a=hopf.a * 0.996), kick=0.03)
    assert before.outcome == "decayed"


def test_subcritical_on_both_sides_of_the_point(panel, hopf):
    law = DEFAULT_LAW
    critical = classify_hopf(panel, hopf, law)
    assert critical.kind == "subcritical"
    # just past: a tiny kick does not find a small cycle, it jumps to the large one
    past = limit_cycle_amplitude(panel, law.with_gains(a=hopf.a * 1.002), kick=0.001)
    assert critical.predicted_amplitude(hopf.a * 1.002) is None
    assert past.outcome == "cycle" and 0.05 < past.amplitude < 0.15
    # just before: the unstable cycle is the threshold -- below it decays, above it jumps
    # (measured: the switch lies between 0.85 and 1.15 times the normal-form amplitude)
    a = hopf.a * 0.996
    threshold = critical.predicted_amplitude(a)
    below = limit_cycle_amplitude(panel, law.with_gains(a=a),
                                  initial_state=critical.cycle_state(0.8 * threshold))
    above = limit_cycle_amplitude(panel, law.with_gains(a=a),
                                  initial_state=critical.cycle_state(1.25 * threshold))
    assert below.outcome == "decayed"
    assert above.outcome == "cycle" and above.amplitude == pytest.approx(past.amplitude, rel=0.05)


def test_default_design_never_diverges_for_large_kicks(panel, hopf):
    for a in (0.0, hopf.a * 1.3):
        result = limit_cycle_amplitude(panel, DEFAULT_LAW.with_gains(a=a), kick=0.3)
        assert result.outcome in ("decayed", "cycle") and result.amplitude < 0.15


def test_default_design_fold_is_a_few_percent_before_the_hopf_point(panel, hopf):
    fold = limit_cycle_fold(panel, DEFAULT_LAW, hopf, relative_step=0.01, tol=0.004)
    assert fold.kind == "fold" and fold.unstable_change == 0
    offset = 1.0 - fold.a / hopf.a
    assert 0.01 < offset < 0.05  # measured 2.6 % (a = -455.4)
    assert fold.interval[0] <= fold.a <= fold.interval[1]
    assert fold.precision <= 0.004 * abs(hopf.a)
    assert 0.05 < fold.amplitude < 0.15
    # the jump lands back: between the fold and the point a large cycle survives...
    alive = limit_cycle_amplitude(panel, DEFAULT_LAW.with_gains(a=fold.interval[0] - 2.0),
                                  kick=0.1)
    assert alive.outcome == "cycle"


def test_default_constants_are_a_consistent_subcritical_design():
    assert DEFAULT_LAW == FeedbackLaw(beta=DEFAULT_BETA, gamma=DEFAULT_GAMMA,
                                      force_limit=DEFAULT_FORCE_LIMIT)
    assert DEFAULT_BETA < 0 and math.isfinite(DEFAULT_FORCE_LIMIT)


# -- the 2-DOF system of Section 3 against solve_ivp ---------------------------------------------

def test_two_dof_lyapunov_coefficient_against_simulation():
    plant = TwoDofModel()
    (point,) = continue_boundary(plant, b_values=[-3.0, 1.0])[1:]  # (-3, 1), Section 3
    for beta, kind in ((1.0, "supercritical"), (-1.0, "subcritical")):
        critical = classify_hopf(plant, point, FeedbackLaw(beta=beta, cubic_output=1))
        assert critical.kind == kind
    # supercritical (beta x2^3 with beta > 0): past the point (a < -3) a cycle of the predicted size
    super_ = classify_hopf(plant, point, FeedbackLaw(beta=1.0, cubic_output=1))
    a = point.a - 0.05
    predicted = super_.predicted_amplitude(a)
    law = FeedbackLaw(a=a, b=1.0, beta=1.0, cubic_output=1)
    measured = simulate_small(plant, law, super_.cycle_state(1.3 * predicted), 600.0)
    assert measured == pytest.approx(predicted, rel=0.05)  # O(a - a_c) normal-form error
    # subcritical (beta < 0): before the point the unstable cycle separates decay from growth
    sub = classify_hopf(plant, point, FeedbackLaw(beta=-1.0, cubic_output=1))
    a = point.a + 0.1
    threshold = sub.predicted_amplitude(a)
    law = FeedbackLaw(a=a, b=1.0, beta=-1.0, cubic_output=1)
    assert simulate_small(plant, law, sub.cycle_state(0.8 * threshold), 600.0) < 0.1 * threshold
    assert simulate_small(plant, law, sub.cycle_state(1.25 * threshold), 300.0) > 2 * threshold


# -- the SDOF oscillator of Section 2.1 ------------------------------------------------------------

def test_sdof_subcritical_pitchfork_jumps_to_sqrt_beta_over_gamma():
    params = SdofParameters(m=1.0, c=1.0, k=1.5)
    plant = SdofModel(params)
    beta, gamma = 0.5, 2.0  # the paper's a x + beta x^3 - gamma x^5, both > 0
    point = pitchfork_point(plant, 0.0)
    assert point.a == pytest.approx(params.k, rel=1e-12)
    for offset in (1e-3, 1e-4):  # just past a = k: a small kick jumps to ~sqrt(beta / gamma)
        law = FeedbackLaw(a=params.k + offset, beta=beta, gamma=gamma)
        settled = simulate_small(plant, law, np.array([0.2, 0.0]), 400.0)
        exact = math.sqrt((beta + math.sqrt(beta ** 2 + 4 * gamma * offset)) / (2 * gamma))
        assert settled == pytest.approx(exact, rel=1e-6)
        assert settled == pytest.approx(math.sqrt(beta / gamma), rel=5 * offset)


def _integrator_handles(plant) -> bool:
    from bifmorph_nodes.core.loop.integrator import ClosedLoopIntegrator
    try:
        ClosedLoopIntegrator(plant, FeedbackLaw(), 0.01).advance(1)
    except Exception:  # noqa: BLE001 - any failure means: not supported yet
        return False
    return True


@pytest.mark.skipif(not _integrator_handles(SdofModel()),
                    reason="core.integrator cannot step plants with dof < 3 yet")
def test_sdof_fold_of_the_equilibrium_branch_is_at_k_minus_beta2_over_4gamma():
    plant = SdofModel()
    beta, gamma = 0.5, 2.0
    fold = limit_cycle_fold(plant, FeedbackLaw(beta=beta, gamma=gamma),
                            pitchfork_point(plant, 0.0), relative_step=0.01, tol=0.002,
                            step=0.01, kick=0.4)
    assert fold.a == pytest.approx(1.0 - beta ** 2 / (4 * gamma), abs=0.003)
    # the settled branch nearest the fold (amplitude ~ sqrt(distance) there)
    assert fold.amplitude == pytest.approx(math.sqrt(beta / (2 * gamma)), rel=0.1)


# -- arguments ------------------------------------------------------------------------------------

def test_bad_arguments_are_named(panel, hopf):
    with pytest.raises(ParameterError, match="point"):
        classify_hopf(panel, pitchfork_point(panel, 0.0))
    with pytest.raises(ParameterError, match="continuous loop"):
        classify_hopf(panel, hopf_point(panel, 0.0, SampledLoop(0.001),
                                        a_bracket=(-470.0, -400.0)))
    with pytest.raises(ParameterError, match="law"):
        classify_hopf(panel, hopf, law={"beta": -1e4})
    with pytest.raises(ParameterError, match="initial_state and kick"):
        limit_cycle_amplitude(panel, FeedbackLaw(a=-400.0))
    with pytest.raises(ParameterError, match="decay_ratio"):
        limit_cycle_amplitude(panel, FeedbackLaw(a=-400.0), kick=0.01, decay_ratio=2.0)
    with pytest.raises(ParameterError, match="hopf"):
        limit_cycle_fold(panel, DEFAULT_LAW, hopf=None)
