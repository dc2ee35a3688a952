"""FeedbackController: the per-sample decision, counted exactly.

Forces are checked against the law written out by hand, ``f = a w + b w' +
beta w^3 - gamma w^5``, so a test fails if the cut, the saturation, the
kick or the scheduling at ``from_step`` is missing or off by one sample.
"""
import math

import pytest

from bifmorph_nodes.core.loop.controller import FeedbackController, ForceSource
from bifmorph_nodes.core.loop.feedback import FeedbackLaw
from bifmorph_nodes.core.validation import ParameterError

LAW = FeedbackLaw(a=-400.0, b=2.0, beta=-1e4, gamma=1e5, force_limit=3.0)


def by_hand(w, slope, a=-400.0, b=2.0, beta=-1e4, gamma=1e5):
    return a * w + b * slope + beta * w ** 3 - gamma * w ** 5


def test_feedback_is_the_law_below_the_saturation():
    controller = FeedbackController(LAW)
    command = controller.answer(0, 0.004, 0.1)
    assert command.force == pytest.approx(by_hand(0.004, 0.1), rel=1e-14)
    assert command.requested_force == command.force
    assert not command.saturated and command.source is ForceSource.FEEDBACK
    assert command.step == 0 and command.law is LAW and command.gains_sequence == 0


@pytest.mark.parametrize("w", [0.01, -0.01, 0.2])
def test_saturation_clips_to_the_limit_with_the_sign_of_the_request(w):
    command = FeedbackController(LAW).answer(1, w, 0.0)
    requested = by_hand(w, 0.0)
    assert abs(requested) > LAW.force_limit
    assert command.requested_force == pytest.approx(requested, rel=1e-14)
    assert command.force == math.copysign(LAW.force_limit, requested)
    assert command.saturated


def test_hard_displacement_cut_is_zero_force_whatever_the_gains():
    controller = FeedbackController(LAW, displacement_limit=0.5)
    answers = [controller.answer(k, w, 0.0) for k, w in enumerate([0.49, 0.51, -0.6, 0.5])]
    assert [c.source for c in answers] == [ForceSource.FEEDBACK, ForceSource.CUT,
                                          ForceSource.CUT, ForceSource.FEEDBACK]
    assert answers[0].force == -3.0  # saturated: -400 * 0.49 is far beyond the limit
    assert answers[1].force == answers[2].force == 0.0
    assert controller.limit_cuts == 2


@pytest.mark.parametrize("w, slope", [(math.nan, 0.0), (0.0, math.inf), (-math.inf, math.nan)])
def test_non_finite_sample_is_answered_with_zero_force(w, slope):
    controller = FeedbackController(LAW)
    command = controller.answer(3, w, slope)
    assert command.force == 0.0 and command.requested_force == 0.0
    assert command.source is ForceSource.REJECTED_INPUT
    assert controller.rejected_samples == 1
    assert controller.answer(4, 0.001, 0.0).source is ForceSource.FEEDBACK


def test_old_samples_are_not_answered_and_a_repeated_one_gets_the_same_answer():
    controller = FeedbackController(LAW)
    first = controller.answer(5, 0.001, 0.0)
    assert first is not None
    # the plant repeats a sample whose answer it missed: same answer, nothing consumed
    assert controller.answer(5, 0.002, 0.0) is first
    assert controller.answer(2, 0.001, 0.0) is None
    assert controller.answer(4, 0.001, 0.0) is None
    assert controller.stale_samples == 2
    assert controller.answer(6, 0.001, 0.0).step == 6


def test_disabled_feedback_commands_zero_and_the_kick_lasts_exactly_its_samples():
    controller = FeedbackController(LAW, enabled=False)
    assert controller.answer(0, 0.001, 0.0).source is ForceSource.CUT
    law = FeedbackLaw(a=-100.0, force_limit=10.0)
    controller.set_gains(law, enabled=True, sequence=7, kick_force=0.5, kick_samples=3)
    answers = [controller.answer(k, 0.001, 0.0) for k in range(1, 6)]
    assert [c.source for c in answers] == [ForceSource.KICK] * 3 + [ForceSource.FEEDBACK] * 2
    for c in answers[:3]:
        assert c.force == pytest.approx(-0.1 + 0.5, rel=1e-14)
    assert answers[3].force == pytest.approx(-0.1, rel=1e-14)
    assert all(c.gains_sequence == 7 for c in answers)


def test_a_kick_is_saturated_like_the_feedback():
    controller = FeedbackController(FeedbackLaw(a=-100.0, force_limit=1.0))
    controller.set_gains(FeedbackLaw(a=-100.0, force_limit=1.0), enabled=True, sequence=1,
                         kick_force=5.0, kick_samples=1)
    command = controller.answer(0, 0.0, 0.0)
    assert (command.force, command.requested_force, command.saturated) == (1.0, 5.0, True)


def test_gains_switch_exactly_at_from_step_and_late_gains_apply_at_once():
    controller = FeedbackController(FeedbackLaw(a=-1.0))
    controller.answer(0, 1e-3, 0.0)
    controller.set_gains(FeedbackLaw(a=-2.0), enabled=True, sequence=1, from_step=3)
    forces = [controller.answer(k, 1e-3, 0.0).force for k in range(1, 5)]
    assert forces == pytest.approx([-1e-3, -1e-3, -2e-3, -2e-3], rel=1e-14)
    controller.set_gains(FeedbackLaw(a=-3.0), enabled=True, sequence=2, from_step=2)
    assert controller.late_gains == 1
    assert controller.answer(5, 1e-3, 0.0).force == pytest.approx(-3e-3, rel=1e-14)
    assert controller.gains_sequence == 2


def test_gains_waiting_for_their_steps_each_take_over_at_their_own_step():
    # two decisions closer together than the lead: both wait, neither is lost
    controller = FeedbackController(FeedbackLaw(a=-1.0))
    controller.answer(0, 1e-3, 0.0)
    controller.set_gains(FeedbackLaw(a=-2.0), enabled=True, sequence=1, from_step=3)
    controller.set_gains(FeedbackLaw(a=-3.0), enabled=True, sequence=2, from_step=5)
    gains = [controller.answer(k, 1.0, 0.0).law.a for k in range(1, 7)]
    assert gains == [-1.0, -1.0, -2.0, -2.0, -3.0, -3.0]
    # newer gains from an earlier step supersede the ones still waiting
    controller.set_gains(FeedbackLaw(a=-4.0), enabled=True, sequence=3, from_step=9)
    controller.set_gains(FeedbackLaw(a=-5.0), enabled=True, sequence=4, from_step=8)
    assert [controller.answer(k, 1.0, 0.0).law.a for k in range(7, 11)] == [
        -3.0, -5.0, -5.0, -5.0]


def test_the_lease_bounds_the_samples_answered_until_its_gains_arrived():
    controller = FeedbackController(FeedbackLaw(a=-1.0))
    assert controller.may_answer(10 ** 9) and not controller.leased  # no lease: every sample
    controller.grant(0, 0)  # a scheduler that has analysed nothing yet
    assert not controller.may_answer(0)
    controller.grant(3, 1)  # through step 2, once gains 1 are here
    assert not controller.may_answer(0)  # the lease overtook its gains
    controller.set_gains(FeedbackLaw(a=-2.0), enabled=True, sequence=1, from_step=3)
    assert [controller.may_answer(k) for k in range(5)] == [True, True, True, False, False]
    controller.end_lease()
    assert controller.may_answer(10 ** 9) and not controller.leased
    with pytest.raises(ParameterError, match="answer_before must be an integer >= 0, got -1"):
        controller.grant(-1, 0)


def test_bad_gains_are_refused_and_the_previous_gains_kept():
    controller = FeedbackController(LAW)
    with pytest.raises(ParameterError, match="a must be finite, got nan"):
        controller.set_gains(FeedbackLaw(a=math.nan), enabled=True, sequence=1)
    with pytest.raises(ParameterError, match="kick_force must be finite, got inf"):
        controller.set_gains(LAW.with_gains(a=-1.0), enabled=True, sequence=1,
                             kick_force=math.inf, kick_samples=1)
    assert controller.law is LAW and controller.gains_sequence == 0
    assert controller.answer(0, 0.004, 0.0).force == pytest.approx(by_hand(0.004, 0.0))


@pytest.mark.parametrize("limit, message", [
    (0.0, r"displacement_limit must lie in \(0, inf\], got 0"),
    (-1.0, r"displacement_limit must lie in \(0, inf\], got -1"),
    (math.nan, r"displacement_limit must lie in \(0, inf\], got nan"),
])
def test_displacement_limit_must_be_positive(limit, message):
    with pytest.raises(ParameterError, match=message):
        FeedbackController(LAW, displacement_limit=limit)


# -- stations (issue 15) -------------------------------------------------------------

def test_gains_without_a_station_close_the_loop_at_each_samples_station():
    controller = FeedbackController(LAW)
    for step, station in enumerate((0.5, 0.25, 0.75)):
        command = controller.answer(step, 0.004, 0.1, station=station)
        assert command.station == station and command.source is ForceSource.FEEDBACK
        assert command.force == pytest.approx(by_hand(0.004, 0.1), rel=1e-14)


def test_a_sample_from_another_station_than_the_gains_gets_zero_force_and_the_move():
    controller = FeedbackController(LAW)
    controller.answer(0, 0.004, 0.0, station=0.5)
    controller.set_gains(LAW, enabled=True, sequence=1, from_step=2, station=0.25)
    assert controller.answer(1, 0.004, 0.0, station=0.5).station == 0.5  # old gains still
    moving = controller.answer(2, 0.004, 0.0, station=0.5)
    assert (moving.force, moving.requested_force, moving.source, moving.station) == (
        0.0, 0.0, ForceSource.MOVING, 0.25)
    # the first sample read at the new station gets the law, at that station
    there = controller.answer(3, 0.004, 0.1, station=0.25)
    assert there.source is ForceSource.FEEDBACK and there.station == 0.25
    assert there.force == pytest.approx(by_hand(0.004, 0.1), rel=1e-14)


@pytest.mark.parametrize("station", [1.0, -0.25, math.nan])
def test_a_station_outside_the_panel_is_refused_by_name(station):
    with pytest.raises(ParameterError, match=r"station must (lie in \(0, 1\)|be finite)"):
        FeedbackController(LAW).set_gains(LAW, enabled=True, sequence=1, station=station)
