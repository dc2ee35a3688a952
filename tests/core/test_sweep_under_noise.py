"""A sweep under sensor noise of 0.1 % of the cycle amplitude (issue 14, item 9).

ROS-free, the loop the nodes run (exact zero-order hold, m = 40 for speed): the
point must lie within 0.1 % of the sampled loop's Hopf point from its
eigenvalues, and its interval must contain that point, at the default h = 0.0005
and at h = 0.001 (the demo's), where each sample feeds twice the noise power back
per time unit.
"""
import functools

import numpy as np
import pytest

from bifmorph_nodes.core.analysis.boundary import hopf_point
from bifmorph_nodes.core.analysis.stability import SampledLoop
from bifmorph_nodes.core.interrogation import (
    BoundaryFound,
    SweepScheduler,
    run_sweep,
    sampled_sweep_config,
)
from bifmorph_nodes.core.loop.feedback import FeedbackLaw
from bifmorph_nodes.core.loop.simulation import SampledLoopSimulation
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters

#: The control periods the campaign runs (README, Campaigns).
PERIODS = (0.0005, 0.001)
#: 0.1 % of the default design's limit-cycle amplitude (~0.064, README), on w and w'.
NOISE = 6.4e-5
#: Item 9: within 0.1 % of the prediction.
AGREEMENT = 1e-3


@functools.cache
def panel() -> PanelModel:
    return PanelModel(PanelParameters(sections=40))


@pytest.fixture(scope="module", params=PERIODS, ids=lambda h: f"h={h:g}")
def sweep(request):
    period = request.param
    sim = SampledLoopSimulation(panel(), FeedbackLaw(), period, sensor_noise=NOISE, seed=7,
                                hold="zoh", enabled=False)
    scheduler = SweepScheduler(sampled_sweep_config(period, b_values=(0.0,)))
    events = run_sweep(scheduler, sim, max_time=600.0)
    return scheduler, [e.point for e in events if isinstance(e, BoundaryFound)]


def test_the_noisy_point_agrees_with_the_sampled_loop_and_its_interval_covers_it(sweep):
    scheduler, points = sweep
    predicted = hopf_point(panel(), 0.0, SampledLoop(scheduler._period)).a
    assert scheduler.phase == "done"
    (point,) = points
    assert abs(point.a / predicted - 1) <= AGREEMENT, (point, predicted)
    assert point.a_lower <= predicted <= point.a_upper, (point, predicted)
    assert point.confidence_level >= 0.95
    # the confirmation saw the jump (its threshold is JUMP_RATIO x the kicked responses,
    # not the peaks an unstable end grew to over its long window)
    assert point.confirmed and point.subcritical, point


def test_the_sweep_knew_it_was_noisy(sweep):
    scheduler, _ = sweep
    noise_w, noise_slope = scheduler._noise
    assert noise_w == pytest.approx(NOISE, rel=0.1)
    assert noise_slope == pytest.approx(NOISE, rel=0.1)
    assert scheduler._kick_scale > 1.0


def test_a_noisy_point_on_the_campaign_panel_at_h_0_001_is_confirmed_by_its_jump():
    """The campaign's panel (m = 80) at h = 0.001, b = 0: the unstable end of the bracket
    grew ~2.3x over its 18-unit dwell; JUMP_RATIO x its peak (~0.07) lay above the limit
    cycle (~0.064) and the point went out unconfirmed ('no jump within 30 time units')."""
    period = 0.001
    model = PanelModel(PanelParameters())
    sim = SampledLoopSimulation(model, FeedbackLaw(), period, sensor_noise=NOISE, seed=1002,
                                enabled=False)
    scheduler = SweepScheduler(sampled_sweep_config(period, b_values=(0.0,)))
    events = run_sweep(scheduler, sim, max_time=600.0)
    (point,) = [e.point for e in events if isinstance(e, BoundaryFound)]
    predicted = hopf_point(model, 0.0, SampledLoop(period, hold="integrator")).a
    assert abs(point.a / predicted - 1) <= AGREEMENT, (point, predicted)
    assert point.a_lower <= predicted <= point.a_upper, (point, predicted)
    assert point.confirmed and point.subcritical, point


def test_a_window_without_any_kicked_response_takes_the_hardest_kick():
    """A window whose start is exactly at rest (the kick reached the panel late, as when
    the controller ran ahead of the gains before the lease) tells nothing of the kick's
    size: the sweep goes on with the noisy regime's hardest kick (NOISY_KICK_SCALE)
    instead of dividing by the zero response."""
    from bifmorph_nodes.core.interrogation import GainsCommand
    from bifmorph_nodes.core.interrogation.config import NOISY_KICK_SCALE

    period = 0.001
    scheduler = SweepScheduler(sampled_sweep_config(period, b_values=(0.0,)))
    first = [e for e in scheduler.start() if isinstance(e, GainsCommand)][-1]
    kicks = []
    for step in range(1, round(30.0 / period)):
        t = step * period
        late = max(t - 0.8, 0.0)  # at rest until the late kick, then a decaying ring
        w = 1e-3 * np.exp(-0.1 * late) * np.sin(30.0 * late)
        events = scheduler.on_sample(step, t, w, 30.0e-3 * np.cos(30.0 * late) * (late > 0))
        kicks += [e.kick_force for e in events if isinstance(e, GainsCommand) and e.kick_force]
        if kicks:
            break
    assert kicks and kicks[0] == pytest.approx(NOISY_KICK_SCALE * first.kick_force)
