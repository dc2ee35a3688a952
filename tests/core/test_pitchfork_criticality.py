"""Pitchfork criticality and its designs (core.analysis.pitchfork_criticality).

Independent references: the SDOF oscillator of Section 2.1 in closed form
(equilibria ``x^2 = (a - k) / beta_p``, the subcritical jump ``sqrt(beta / gamma)``),
and direct simulation of the panel's continuous closed loop near the station-1/4
divergence (a = +57.45, issue 15): a supercritical branch growing like
``sqrt(a - a*)``, and the designed subcritical jump with its hysteresis.
"""
from __future__ import annotations

import math
from dataclasses import replace

import pytest

from bifmorph_nodes.core.analysis.boundary import pitchfork_point
from bifmorph_nodes.core.analysis.criticality import DEFAULT_LAW, limit_cycle_amplitude
from bifmorph_nodes.core.analysis.pitchfork_criticality import (
    PITCHFORK_JUMP,
    classify_pitchfork,
    recommended_law,
    subcritical_pitchfork_law,
)
from bifmorph_nodes.core.analysis.stability import CONTINUOUS
from bifmorph_nodes.core.loop.feedback import FeedbackLaw
from bifmorph_nodes.core.models.panel import PanelParameters
from bifmorph_nodes.core.models.sdof import SdofModel, SdofParameters
from bifmorph_nodes.core.models.stations import station_plant
from bifmorph_nodes.core.validation import ParameterError

#: Measurement window of the static runs (the real mode's time constant is ~1 tau at
#: 2 % past the point: d lambda / d a = 1.23).
WINDOW = 5.0


@pytest.fixture(scope="module")
def quarter():
    plant = station_plant(PanelParameters(), 0.25)
    return plant, pitchfork_point(plant, 0.0, CONTINUOUS)


def settle(plant, law, a, state):
    return limit_cycle_amplitude(plant, law.with_gains(a=a), initial_state=state,
                                 window=WINDOW, max_time=80.0)


def test_sdof_matches_section_2_1():
    params = SdofParameters(m=2.0, c=0.5, k=3.0)
    plant = SdofModel(params)
    point = pitchfork_point(plant, 0.0, CONTINUOUS)
    assert point.a == pytest.approx(3.0)
    sup = classify_pitchfork(plant, point, FeedbackLaw(beta=-4.0))
    assert sup.kind == "supercritical"
    assert sup.cubic_coefficient == pytest.approx(-4.0 / 0.5)        # beta / c
    assert sup.growth_slope == pytest.approx(1.0 / 0.5)              # 1 / c
    # x^2 = (a - k) / beta_p
    assert sup.predicted_amplitude(3.2) == pytest.approx(math.sqrt(0.2 / 4.0))
    assert sup.predicted_amplitude(2.8) is None
    sub = classify_pitchfork(plant, point, FeedbackLaw(beta=4.0, gamma=100.0))
    assert sub.kind == "subcritical"
    assert sub.jump_amplitude == pytest.approx(math.sqrt(4.0 / 100.0))  # sqrt(beta / gamma)
    # the outer equilibria of (a - k) x + beta x^3 - gamma x^5 = 0, and their fold at
    # a - k = -beta^2 / (4 gamma) (the jump's hysteresis)
    for a in (2.97, 3.0, 3.2):
        outer = (4.0 + math.sqrt(16.0 + 400.0 * (a - 3.0))) / 200.0
        assert sub.outer_amplitude(a) == pytest.approx(math.sqrt(outer))
    assert sub.fold_a == pytest.approx(3.0 - 16.0 / 400.0)
    assert sub.outer_amplitude(2.95) is None
    assert sup.fold_a is None and sup.outer_amplitude(3.2) is None


def test_linear_feedback_gives_a_supercritical_branch_like_sqrt(quarter):
    plant, point = quarter
    crit = classify_pitchfork(plant, point)
    assert crit.kind == "supercritical" and crit.structural_part < 0  # stretching stiffens
    amplitudes = []
    for offset in (0.02, 0.08):
        a = point.a * (1 + offset)
        predicted = crit.predicted_amplitude(a)
        run = settle(plant, FeedbackLaw(), a, crit.branch_state(0.5 * predicted))
        assert run.outcome == "cycle"  # settled (here: a static equilibrium)
        assert run.amplitude == pytest.approx(predicted, rel=0.05)
        amplitudes.append(run.amplitude)
    assert amplitudes[1] / amplitudes[0] == pytest.approx(2.0, rel=0.05)  # sqrt(0.08 / 0.02)


def test_the_hopf_design_is_supercritical_at_the_divergence(quarter):
    plant, point = quarter
    assert recommended_law("pitchfork") is DEFAULT_LAW is recommended_law("hopf")
    crit = classify_pitchfork(plant, point, DEFAULT_LAW)
    assert crit.kind == "supercritical"
    linear = classify_pitchfork(plant, point)
    assert crit.cubic_coefficient == pytest.approx(
        linear.structural_part + DEFAULT_LAW.beta * linear.feedback_part)
    a = point.a * 1.02
    run = settle(plant, DEFAULT_LAW, a, crit.branch_state(0.5 * crit.predicted_amplitude(a)))
    assert run.amplitude == pytest.approx(crit.predicted_amplitude(a), rel=0.03)


def test_the_subcritical_design_jumps_and_has_hysteresis(quarter):
    plant, point = quarter
    law = recommended_law("pitchfork", plant, point, subcritical=True)
    assert law == subcritical_pitchfork_law(plant, point)
    assert law.beta > 0 and law.gamma > 0   # destabilizing cubic, bounding quintic
    crit = classify_pitchfork(plant, point, law)
    assert crit.kind == "subcritical"
    assert crit.jump_amplitude == pytest.approx(PITCHFORK_JUMP)
    kick = crit.branch_state(0.002)
    past = settle(plant, law, point.a * 1.005, kick)
    assert past.outcome == "cycle"
    assert past.amplitude == pytest.approx(PITCHFORK_JUMP, rel=0.25)   # the jump
    assert past.amplitude > 1.5 * classify_pitchfork(plant, point).predicted_amplitude(
        point.a * 1.005)                                               # beyond the linear law's
    before = point.a * 0.995
    assert settle(plant, law, before, kick).outcome == "decayed"
    threshold = crit.predicted_amplitude(before)                       # the unstable equilibria
    assert settle(plant, law, before, crit.branch_state(2 * threshold)).amplitude == \
        pytest.approx(PITCHFORK_JUMP, rel=0.3)                         # a big kick still jumps


def test_classify_pitchfork_validation(quarter):
    plant, point = quarter
    with pytest.raises(ParameterError, match="pitchfork BoundaryPoint"):
        classify_pitchfork(plant, replace(point, kind="hopf"))
    with pytest.raises(ParameterError, match="kind must be one of"):
        recommended_law("fold")
    with pytest.raises(ParameterError, match="needs the plant and the point"):
        recommended_law("pitchfork", subcritical=True)
