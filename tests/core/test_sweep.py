"""The sweep scheduler run on the ROS-free sampled loop.

Every located point is checked against the sampled-loop Hopf point of the
same plant and period from the eigenvalue analysis (``boundary.hopf_point``
with ``SampledLoop(h)``), and the simulated time it took is asserted.
"""
import functools
import math

import pytest

from bifmorph_nodes.core.analysis.boundary import hopf_point
from bifmorph_nodes.core.analysis.stability import SampledLoop
from bifmorph_nodes.core.interrogation import (
    BoundaryFound,
    GainsCommand,
    PhaseChange,
    SweepConfig,
    SweepScheduler,
    run_sweep,
)
from bifmorph_nodes.core.loop.feedback import FeedbackLaw
from bifmorph_nodes.core.loop.simulation import SampledLoopSimulation
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters
from bifmorph_nodes.core.validation import ParameterError

H = 0.0005
#: A stronger cubic with a tighter saturation, whose large cycle folds between
#: 3 % and 10 % short of the onset (m = 40, 'zoh'; measured by simulation from
#: the cycle: it persists 0.5 % and 3 % short, decays 10 % and 20 % short).
#: The other tests use the default design (criticality.DEFAULT_*), which the
#: saturation bounds even without the structure's stretching (the 'zoh' loop).
FOLD_DESIGN = {"beta": -1e5, "gamma": 0.0, "force_limit": 10.0}


@pytest.fixture(scope="module")
def panel80():
    return PanelModel()


@pytest.fixture(scope="module")
def panel40():
    return PanelModel(PanelParameters(sections=40))


@functools.cache
def predicted_a(sections: int, b: float) -> float:
    """The sampled-loop Hopf point (zero-order hold, period H) of the healthy panel."""
    return hopf_point(PanelModel(PanelParameters(sections=sections)), b, SampledLoop(H)).a


def sweep(plant, config, *, hold="zoh", max_time=400.0):
    sim = SampledLoopSimulation(plant, FeedbackLaw(), H, hold=hold)
    scheduler = SweepScheduler(config)
    events = run_sweep(scheduler, sim, max_time=max_time)
    points = [e.point for e in events if isinstance(e, BoundaryFound)]
    return scheduler, sim, events, points


def phases(events):
    return [e.phase for e in events if isinstance(e, PhaseChange)]


@pytest.mark.parametrize("hold", ["integrator", "zoh"])
def test_margin_sweep_finds_the_b0_hopf_point_of_the_default_panel(panel80, hold):
    """m = 80, h = 0.0005, b = 0: within 0.1 % of the sampled-loop prediction, in < 25 tau."""
    predicted = predicted_a(80, 0.0)
    config = SweepConfig(b_values=(0.0,))
    scheduler, sim, events, points = sweep(panel80, config, hold=hold)
    assert scheduler.phase == "done"
    (point,) = points
    assert abs(point.a / predicted - 1) < 2e-4  # 0.02 %, ten times inside the tolerance
    assert point.a_lower <= predicted <= point.a_upper
    assert point.a_upper - point.a_lower <= config.tolerance * abs(point.a)
    assert point.confidence_level >= config.confidence_level
    assert point.subcritical and point.confirmed
    assert point.amplitude > config.jump_amplitude
    assert point.frequency == pytest.approx(31.4, abs=0.1)
    # work: three approach points, two straddling probes, the jump; then back to rest
    assert point.probes <= 6
    assert point.sim_time < 25.0
    assert sim.time < 40.0
    assert phases(events) == ["approaching", "bisecting", "confirming", "recovering", "done"]
    assert max(abs(v) for v in sim.state[: panel80.dof]) < config.rest_amplitude * 2


def test_linear_design_is_confirmed_by_the_growth_rate(panel40):
    predicted = predicted_a(40, 0.0)
    config = SweepConfig(b_values=(0.0,), beta=0.0, gamma=0.0)
    scheduler, sim, events, points = sweep(panel40, config)
    (point,) = points
    assert abs(point.a / predicted - 1) < 2e-4
    assert point.a_lower <= predicted <= point.a_upper
    assert point.confirmed and not point.subcritical
    assert point.sim_time < 15.0  # no jump to wait for
    _, _, again, _ = sweep(panel40, config)
    assert again == events  # driven by sample times only: the same run, the same events


def test_several_b_values_each_recovered_before_the_next(panel40):
    b_values = (-5.0, 5.0)  # boundary at -426.6 and -509.1: 6 % and 21 % beyond a_start
    _, sim, events, points = sweep(panel40, SweepConfig(b_values=b_values), max_time=600.0)
    assert [p.b for p in points] == list(b_values)
    for point in points:
        predicted = predicted_a(40, point.b)
        assert abs(point.a / predicted - 1) < 5e-4, point
        assert point.a_lower <= predicted <= point.a_upper
    assert phases(events).count("recovering") == 2
    assert sim.time < 2 * 45.0


def test_ramp_reports_a_late_onset_and_costs_more(panel40):
    """The paper's ramp at 0.1 % increments: onset past the true point (slow passage)."""
    predicted = predicted_a(40, 0.0)
    config = SweepConfig(b_values=(0.0,), strategy="ramp", a_start=0.98 * predicted,
                         ramp_step=-0.001 * abs(predicted), ramp_dwell=5.0)
    _, _, events, points = sweep(panel40, config, max_time=400.0)
    (point,) = points
    assert point.strategy == "ramp" and math.isnan(point.confidence_level)
    assert point.a < predicted  # past the onset (a < 0 destabilizes)
    assert point.a / predicted - 1 > 0.001  # biased by more than the resolution
    assert point.sim_time > 20 * 5.0  # 20 levels below the onset alone


def drive(plant, config, samples):
    """Run sample by sample; returns the records ``(step, |w|, events)``."""
    sim = SampledLoopSimulation(plant, FeedbackLaw(), H, hold="zoh")
    scheduler = SweepScheduler(config)
    pending = scheduler.start()
    records = []
    for _ in range(samples):
        y1, y2 = sim.read()
        events = scheduler.on_sample(sim.step_count, sim.time, y1, y2)
        for event in pending:
            if isinstance(event, GainsCommand):
                sim.set_gains(event.law(), enabled=event.enabled, kick_force=event.kick_force,
                              kick_samples=event.kick_samples)
        pending = events
        records.append((sim.step_count, abs(y1), events))
        sim.advance(y1, y2)
    return scheduler, sim, records


@pytest.mark.parametrize("on_limit", ["abort", "recover"])
def test_safety_cuts_the_feedback_on_the_first_sample_over_the_limit(panel40, on_limit):
    limit = 1e-4  # below the kick's own response (~8e-4)
    config = SweepConfig(b_values=(0.0, 1.0), amplitude_limit=limit, jump_amplitude=5e-5,
                         rest_amplitude=2e-5, on_limit=on_limit)
    scheduler, sim, records = drive(panel40, config, 40000)
    first = next(i for i, (_, w, _) in enumerate(records) if w >= limit)
    cuts = [i for i, (_, _, events) in enumerate(records)
            if any(isinstance(e, GainsCommand) and not e.enabled for e in events)]
    assert cuts[0] == first
    assert all(w < limit for _, w, _ in records[:first])
    assert not any(isinstance(e, BoundaryFound) for _, _, events in records for e in events)
    if on_limit == "abort":
        assert scheduler.phase == "aborted" and not sim.controller.enabled
        assert len(cuts) == 1
    else:  # recovered, tried the next b, tripped again, and finished without points
        assert scheduler.phase == "done" and len(cuts) == 2


def test_fold_recovery_moves_a_past_the_fold_or_cuts(panel40):
    """Past the fold (20 % short) the cycle dies; short of it (3 %) it survives: cut."""
    past = SweepConfig(b_values=(0.0,), recovery="fold", recovery_margin=0.2, **FOLD_DESIGN)
    _, sim, events, (point,) = sweep(panel40, past)
    recovery = [e for e in events if isinstance(e, GainsCommand)][-1]
    assert recovery.enabled and recovery.kick_samples == 0
    assert recovery.a == pytest.approx(0.8 * point.a)
    assert phases(events)[-1] == "done"
    short = SweepConfig(b_values=(0.0,), recovery="fold", recovery_margin=0.03,
                        recovery_timeout=10.0, **FOLD_DESIGN)
    _, sim, events, _ = sweep(panel40, short)
    commands = [e for e in events if isinstance(e, GainsCommand)]
    assert commands[-2].enabled and commands[-2].a == pytest.approx(0.97 * point.a, rel=1e-3)
    assert not commands[-1].enabled  # the cycle survived: cut after the timeout
    assert phases(events)[-1] == "done"


def test_start_stop_status():
    scheduler = SweepScheduler(SweepConfig(b_values=(0.0,), a_start=-300.0))
    assert scheduler.status().phase == "idle"
    assert scheduler.on_sample(0, 0.0, 0.0, 0.0) == []
    (phase, command) = scheduler.start()
    assert phase.phase == "approaching"
    assert command.a == -300.0 and command.enabled and command.kick_samples > 0
    status = scheduler.status()
    assert (status.phase, status.a, status.b) == ("approaching", -300.0, 0.0)
    assert status.bracket == (None, None) and status.predicted_a is None
    cut, aborted = scheduler.stop()
    assert not cut.enabled and aborted.phase == "aborted"
    assert scheduler.on_sample(1, H, 0.0, 0.0) == []


@pytest.mark.parametrize("field, value, message", [
    ("b_values", (), "b_values must not be empty"),
    ("b_values", (1.0, 0.0), "b_values must be strictly increasing"),
    ("strategy", "blind", "strategy must be one of margin, ramp"),
    ("a_step", 0.0, "a_step must be non-zero"),
    ("ramp_step", 0.5, "ramp_step must point the same way as a_step"),
    ("tolerance", 0.0, "tolerance must lie in"),
    ("dwell", -1.0, "dwell must be > 0"),
    ("kick_samples", 0, "kick_samples must be an integer >= 1"),
    ("amplitude_limit", 0.001, "amplitude_limit must be > jump_amplitude"),
    ("on_limit", "ignore", "on_limit must be one of abort, recover"),
    ("recovery", "wait", "recovery must be one of cut, fold"),
    ("recovery_margin", 1.5, "recovery_margin must lie in"),
    ("confidence_level", 1.0, "confidence_level must lie in"),
    ("beta", math.inf, "beta must be finite"),
    ("force_limit", 0.0, "force_limit must be > 0"),
    ("mode_band", (50.0, 10.0), "mode_band must be"),
    ("a_start", math.nan, "a_start must be finite"),
])
def test_bad_config_names_the_field(field, value, message):
    with pytest.raises(ParameterError, match=message):
        SweepConfig(**{field: value})


def test_gains_that_take_effect_late_still_give_full_windows(panel40):
    """Gains confirmed 2 tau after they were sent, the samples before withheld.

    What the scheduler node does while the controller has not answered with
    the new gains yet; each analysis window must still span a whole dwell.
    """
    delay = round(2.0 / H)  # longer than settle + dwell
    config = SweepConfig(b_values=(0.0,))
    sim = SampledLoopSimulation(panel40, FeedbackLaw(), H, hold="zoh")
    scheduler = SweepScheduler(config)
    waiting, due = None, None
    events = scheduler.start()
    while scheduler.phase not in ("done", "aborted") and sim.time < 300.0:
        for event in events:
            if isinstance(event, GainsCommand):
                waiting, due = event, sim.step_count + delay
        events = []
        y1, y2 = sim.read()
        if waiting is not None and sim.step_count >= due:
            sim.set_gains(waiting.law(), enabled=waiting.enabled,
                          kick_force=waiting.kick_force, kick_samples=waiting.kick_samples)
            waiting = None
        if waiting is None:  # answered with the gains last sent: the scheduler sees it
            events = scheduler.on_sample(sim.step_count, sim.time, y1, y2)
        sim.advance(y1, y2)
    assert scheduler.phase == "done"
    (point,) = scheduler.points
    assert abs(point.a / predicted_a(40, 0.0) - 1) < 5e-4
