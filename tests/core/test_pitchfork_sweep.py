"""The pitchfork sweep and the real-mode fit it rests on, against exact eigenvalues.

A station at x = 1/4 (b = 0, h = 0.0005) has no flutter Hopf point; its loop
diverges at a* = 57.445, where a real eigenvalue of the sampled map crosses
z = 1 (``pitchfork_point``, exact: the static gain). The real-mode fit of a
kicked response must give that eigenvalue's growth rate on both sides, and the
sweep, with the scheduler node's pitchfork settings and driven against the
simulated plant (the plant node's integrator, stretching included), must
bracket a* within its tolerance.
"""
from __future__ import annotations

import numpy as np
import pytest

from bifmorph_nodes.core.analysis.boundary import pitchfork_point
from bifmorph_nodes.core.analysis.onset import estimate_modes
from bifmorph_nodes.core.analysis.pitchfork_criticality import (
    classify_pitchfork,
    subcritical_pitchfork_law,
)
from bifmorph_nodes.core.analysis.stability import SampledLoop, eigenvalues
from bifmorph_nodes.core.interrogation import (
    BoundaryFound,
    GainsCommand,
    Progress,
    SweepConfig,
    run_sweep,
    sampled_sweep_config,
)
from bifmorph_nodes.core.interrogation.pitchfork import PitchforkSweep
from bifmorph_nodes.core.interrogation.plan import (
    PlanRunner,
    StationBoundaryFound,
    leg_config,
    plan_legs,
)
from bifmorph_nodes.core.interrogation.run import run_plan
from bifmorph_nodes.core.loop.feedback import FeedbackLaw
from bifmorph_nodes.core.loop.simulation import SampledLoopSimulation
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters
from bifmorph_nodes.core.models.stations import station_plant
from bifmorph_nodes.core.validation import ParameterError
from bifmorph_nodes.tools.campaign.spec import Damage

H = 0.0005
STATION = 0.25
PANEL = PanelModel(PanelParameters(sensor_location=STATION, actuator_location=STATION))
#: The scheduler node's pitchfork settings (nodes/scheduler.py): linear feedback from
#: a = 20 in steps of 4, kicks of 0.02; the other fields at their defaults.
CONFIG = dict(b_values=(0.0,), a_start=20.0, a_step=4.0, ramp_step=0.466, beta=0.0,
              gamma=0.0, kick_force=0.02)
TOLERANCE = SweepConfig().tolerance
#: The map campaigns' control period.
PLAN_PERIOD = 0.001


def plan_point(damage, station: float, b: float, **plan):
    """Run a pitchfork plan (``plan``: :func:`plan_legs`' lists) at h = 0.001 on the panel
    with ``damage`` (``(x, level)`` pairs, one section each); returns its point at
    ``station`` and ``b`` and that station's exact divergence there."""
    params = PanelParameters(damage=tuple(
        Damage(location=x, width_sections=1, level=level).region(80) for x, level in damage))
    runner = PlanRunner(plan_legs(kinds=["pitchfork"], **plan),
                        lambda leg: leg_config(leg, PLAN_PERIOD))
    simulation = SampledLoopSimulation(PanelModel(params), FeedbackLaw(0.0, 0.0), PLAN_PERIOD,
                                       enabled=False)
    events = run_plan(runner, simulation, max_time=600.0)
    (point,) = [e.point for e in events if isinstance(e, StationBoundaryFound)
                and e.station == station and e.point.b == b]
    exact = pitchfork_point(station_plant(params, station), b,
                            SampledLoop(PLAN_PERIOD, hold="integrator")).a
    return point, exact


@pytest.fixture(scope="module")
def divergence() -> float:
    return pitchfork_point(PANEL, 0.0, SampledLoop(H, hold="zoh")).a


def exact_real_growth_rate(a: float) -> float:
    s = np.log(eigenvalues(PANEL, a, 0.0, SampledLoop(H, hold="zoh")).astype(complex)) / H
    return float(max(v.real for v in s if abs(v.imag) < 1e-9))


@pytest.mark.parametrize("fraction", [0.999, 1.001])
def test_the_real_mode_fit_gives_the_exact_growth_rate_across_the_divergence(
        divergence, fraction):
    a = divergence * fraction
    simulation = SampledLoopSimulation(PANEL, FeedbackLaw(a=a), H, hold="zoh")
    simulation.set_gains(FeedbackLaw(a=a), kick_force=0.1, kick_samples=20)
    record = simulation.run(round(5.0 / H))[round(1.0 / H):]
    t = np.arange(record.shape[0]) * H
    (top, *_) = estimate_modes(t, record[:, :2], count=2, real=True, bootstrap=0)
    exact = exact_real_growth_rate(a)
    assert abs(exact) > 0.05  # -0.075 and +0.065: the sign is what the sweep needs
    assert top.frequency == 0.0
    assert abs(top.growth_rate - exact) < 2e-3, (top.growth_rate, exact)


def test_the_sweep_brackets_the_divergence_within_its_tolerance(divergence):
    sweep = PitchforkSweep(sampled_sweep_config(H, **CONFIG))
    simulation = SampledLoopSimulation(PANEL, FeedbackLaw(a=0.0), H, hold="integrator",
                                       enabled=False)
    events = run_sweep(sweep, simulation, max_time=300.0)
    (point,) = [e.point for e in events if isinstance(e, BoundaryFound)]
    assert sweep.phase == "done"
    assert point.a_lower <= divergence <= point.a_upper
    assert point.a_upper - point.a_lower <= TOLERANCE * point.a_upper
    assert abs(point.a - divergence) <= TOLERANCE * divergence
    assert point.frequency == 0.0 and not point.subcritical and point.confirmed


#: The subcritical sweep visits two b (the second starts from the first's recovery).
SUBCRITICAL_B = (0.0, 2.0)


@pytest.fixture(scope="module")
def subcritical_run():
    """The subcritical design of the b = 0 point (beta = 3x the neutral gain, jump 0.03)."""
    law = subcritical_pitchfork_law(PANEL, pitchfork_point(PANEL, 0.0, SampledLoop(H, hold="zoh")))
    sweep = PitchforkSweep(sampled_sweep_config(
        H, **{**CONFIG, "b_values": SUBCRITICAL_B, "beta": law.beta, "gamma": law.gamma,
              "recovery": "fold"}))
    simulation = SampledLoopSimulation(PANEL, FeedbackLaw(a=0.0), H, hold="integrator",
                                       enabled=False)
    return law, sweep, run_sweep(sweep, simulation, max_time=600.0)


def test_the_subcritical_sweep_jumps_to_the_normal_forms_equilibrium(subcritical_run):
    """Each b: the bracket holds a* (the exact static gain), the jump is confirmed with its
    hysteresis, and the panel's |w| settled short of the onset is the outer equilibrium
    of the normal form there (c3, c5 of the law: it leaves out the cubic's fifth-order
    terms through the centre manifold; measured 0.2 % off at b = 0, where the law was
    designed, and 1.5 % at b = 2)."""
    law, sweep, events = subcritical_run
    points = [e.point for e in events if isinstance(e, BoundaryFound)]
    assert sweep.subcritical and sweep.phase == "done" and len(points) == len(SUBCRITICAL_B)
    for point, b in zip(points, SUBCRITICAL_B, strict=True):
        exact = pitchfork_point(PANEL, b, SampledLoop(H, hold="zoh"))
        assert point.b == b and point.a_lower <= exact.a <= point.a_upper
        assert abs(point.a - exact.a) <= TOLERANCE * exact.a
        assert point.subcritical and point.confirmed and point.frequency == 0.0
        criticality = classify_pitchfork(PANEL, exact, law)
        assert criticality.kind == "subcritical"
        # measured at the bracket's stable end, short of the onset, far outside the
        # unstable small equilibria there: the jumped branch (the hysteresis)
        assert point.amplitude > 5 * criticality.predicted_amplitude(point.a_lower)
        assert point.amplitude == pytest.approx(criticality.outer_amplitude(point.a_lower),
                                                rel=0.03)


def test_the_subcritical_sweep_recovers_past_the_fold(subcritical_run):
    """After each point a moves recovery_margin short of the onset, past the fold (normal
    form), with the loop closed; the next b starts from rest there."""
    law, sweep, events = subcritical_run
    found = [i for i, e in enumerate(events) if isinstance(e, BoundaryFound)]
    for i in found:
        point = events[i].point
        (recovery, *_) = [e for e in events[i:] if isinstance(e, GainsCommand)]
        assert recovery.enabled and recovery.kick_force == 0.0
        assert recovery.a == pytest.approx(point.a * (1 - sweep.config.recovery_margin))
        exact = pitchfork_point(PANEL, point.b, SampledLoop(H, hold="zoh"))
        fold = classify_pitchfork(PANEL, exact, law).fold_a
        assert recovery.a < fold < point.a_lower
    rests = [e for e in events if isinstance(e, Progress) and e.message.startswith("at rest")]
    assert len(rests) >= len(found)
    assert not any("feedback cut" in e.message for e in events if isinstance(e, Progress))


@pytest.mark.parametrize("gains,message", [
    ({"beta": -1e4}, "beta must be 0 .* or of the sign of a_step"),
    ({"beta": 2000.0}, "gamma must be > 0 with the subcritical pitchfork design"),
    ({"beta": 2000.0, "gamma": -1.0}, "gamma must be > 0"),
    ({"gamma": 1e6}, "beta must be 0 .* or of the sign of a_step")])
def test_a_design_that_is_neither_is_refused_by_name(gains, message):
    with pytest.raises(ParameterError, match=message):
        PitchforkSweep(SweepConfig(**{**CONFIG, **gains}))



def test_status_reports_phase_gains_bracket_and_points(subcritical_run):
    sweep = PitchforkSweep(SweepConfig(**CONFIG))
    idle = sweep.status()
    assert (idle.phase, idle.a, idle.b, idle.sim_time, idle.points) == ("idle", None, None,
                                                                        None, 0)
    sweep.start()
    status = sweep.status()
    assert (status.phase, status.a, status.b) == ("approaching", CONFIG["a_start"], 0.0)
    assert status.bracket == (None, None) and status.predicted_a is None
    assert status.frequencies == () and status.probes == 0 and status.growth_rate is None
    _, finished, _ = subcritical_run
    done = finished.status()
    last = finished.points[-1]
    assert (done.phase, done.points, done.b) == ("done", len(SUBCRITICAL_B), SUBCRITICAL_B[-1])
    assert done.bracket[0] <= last.a <= done.bracket[1] and done.probes >= last.probes


def test_a_sweep_started_past_the_divergence_steps_back_to_it(divergence):
    """Seed-1515 map campaign: >= 18 % on a station's node moved its divergence below the
    planned start (0.6 a*), and the point was lost ("unstable already at a_start"). From
    7 past the divergence the sweep steps back by a_step after a recovery, then brackets it."""
    start = divergence + 7.0
    sweep = PitchforkSweep(sampled_sweep_config(H, **{**CONFIG, "a_start": start}))
    simulation = SampledLoopSimulation(PANEL, FeedbackLaw(a=0.0), H, hold="integrator",
                                       enabled=False)
    events = run_sweep(sweep, simulation, max_time=400.0)
    (point,) = [e.point for e in events if isinstance(e, BoundaryFound)]
    backs = [e for e in events if isinstance(e, Progress) and "stepping back" in e.message]
    assert len(backs) == 2  # unstable at divergence + 7 and + 3, stable at - 1
    assert sweep.phase == "done"
    assert point.a_lower <= divergence <= point.a_upper
    assert abs(point.a - divergence) <= TOLERANCE * divergence



def test_a_sweep_never_steps_back_past_a_zero(divergence):
    """A step that would cross a = 0 (the open loop) ends the b with the reason instead."""
    start = divergence + 8.0
    sweep = PitchforkSweep(sampled_sweep_config(
        H, **{**CONFIG, "a_start": start, "a_step": 1.5 * start}))
    simulation = SampledLoopSimulation(PANEL, FeedbackLaw(a=0.0), H, hold="integrator",
                                       enabled=False)
    events = run_sweep(sweep, simulation, max_time=200.0)
    assert not [e for e in events if isinstance(e, BoundaryFound)]
    messages = [e.message for e in events if isinstance(e, Progress)]
    assert any(f"unstable already at a = {start:g}" in m for m in messages), messages
    assert not any("stepping back" in m for m in messages)


def test_a_b10_leg_closes_its_bracket_within_the_plan_s_probe_budget():
    """Seed-1515 map campaign, scenario 47 (h = 0.001; 19.4 % at x = 0.251 and 16.6 % at
    0.752, one section each): the station-0.3, b = 10 leg (tolerance 2.5e-4) crept from one
    side and ended "bracket still 0.00876 wide after 32 probes". Illinois closes it."""
    # the plan's first three entries: the 0.3 leg starts where the 0.1 legs left the panel
    point, exact = plan_point(
        ((0.2510702596137466, 0.19361614030392027), (0.7516805875858051, 0.1659449312127491)),
        0.3, 10.0, stations=[0.1, 0.1, 0.3], b_values=[-10.0, 10.0, 10.0],
        tolerances=[0.001, 0.0005, 2.5e-4],
        expected_a=[363.0856073929038, 170.82382721691542, 12.416699335737935])
    # within the leg's tolerance of the sampled loop's divergence (its bracket lies
    # 1.2e-4 of a* past it: pitchfork brackets that miss the prediction are still open)
    assert abs(point.a / exact - 1) <= 2.5e-4
    assert point.probes <= leg_config(plan_legs(
        stations=[0.3], b_values=[10.0], kinds=["pitchfork"], tolerances=[2.5e-4],
        expected_a=[12.416699335737935])[0], PLAN_PERIOD).max_probes


def _kick_after_a_stable_probe(slow: tuple[float, float], fast: float = 0.0) -> float:
    """The kick of the probe after a sweep's first, when the first records a slow real
    mode ``slow = (amplitude, growth rate)`` plus a fast one (amplitude ``fast``, -3)."""
    sweep = PitchforkSweep(sampled_sweep_config(H, **CONFIG))
    (first,) = [e for e in sweep.start() if isinstance(e, GainsCommand)]
    assert first.kick_force == CONFIG["kick_force"]
    (amplitude, rate), step = slow, 0
    while True:
        t = step * H
        w = amplitude * np.exp(rate * t) + fast * np.exp(-3.0 * t)
        slope = rate * amplitude * np.exp(rate * t) - 3.0 * fast * np.exp(-3.0 * t)
        commands = [e for e in sweep.on_sample(step, t, w, slope)
                    if isinstance(e, GainsCommand)]
        if commands:
            return commands[-1].kick_force
        step += 1


def test_a_probe_after_a_stable_one_starts_from_its_residual_or_kicks_its_way():
    """Past the split of the pair the critical mode barely decays: while the panel keeps
    half the last kick's peak of it, the next probe runs on it unkicked; below that the
    kick goes the residual's way (a kick against it could cancel it); before the split
    (the pair's damping, ~-0.5, leaves less than half) the plain kick."""
    kick = CONFIG["kick_force"]
    assert _kick_after_a_stable_probe((1e-3, -0.01)) == 0.0
    assert _kick_after_a_stable_probe((-2e-4, -0.01), fast=1e-3) == -kick
    assert _kick_after_a_stable_probe((-1e-3, -0.5)) == kick


@pytest.mark.parametrize("damage", [
    ((0.9593896554630288, 0.2032637459651343),),
    ((0.6958627745395167, 0.12115626657293994), (0.8979847892896552, 0.1931539429449357))],
    ids=["scenario-3", "scenario-68"])
def test_a_critical_mode_with_little_of_the_energy_is_judged_or_measured_again(damage):
    """Seed-1616 map campaign, the plan's first two entries (station 0.1, b = -10, 10;
    h = 0.001): a kick on the panel's residual left the critical mode 0.06 % of a probe's
    energy in scenario 3 (-0.016 +- 0.027: unsure) and 0.3 % in scenario 68 (+0.39 +-
    0.004; the residual was a probe's before the split). Judged by its fast partner
    (-1.05, -1.43) the probe was stable past a*, and the b = 10 point fell 0.06 % and
    1.1 % off. Now an unsure probe is measured again with the kick reversed, a sure weak
    growing mode is judged, and a probe before the split gets the plain kick."""
    point, exact = plan_point(damage, 0.1, 10.0, stations=[0.1, 0.1], b_values=[-10.0, 10.0],
                              tolerances=[0.001, 0.0005],
                              expected_a=[363.0856073929038, 170.82382721691542])
    assert abs(point.a / exact - 1) <= 2.5e-4  # measured 1.3e-6 and 2.5e-6


def test_a_probe_just_past_the_divergence_reads_the_critical_mode_not_its_partner():
    """Seed-1616 map campaign, scenario 3 (h = 0.001, 20.3 % at x = 0.959): in the
    station-0.35, b = 10 leg, a kick on the residual of a stable probe cancelled the
    critical mode (+0.016 at 0.1 % past a*) to 0.27 % of the energy; the probe read its
    partner (-1.05), stable, and the point fell 0.13 % past a* (the leg's tolerance 0.1 %)."""
    point, exact = plan_point(((0.9593896554630288, 0.2032637459651343),), 0.35, 10.0,
                              stations=[0.35], b_values=[10.0], tolerances=[0.001],
                              expected_a=[10.417065842630604])
    # the interpolated zero, well inside the leg's tolerance (measured 7e-6)
    assert abs(point.a / exact - 1) <= 2.5e-4


@pytest.mark.parametrize("damage,station,b,tolerance,expected_a", [
    (((0.3535094761074229, 0.2765749628156017),), 0.35, 10.0, 0.001, 10.417065842630604),
    (((0.19245886849956176, 0.0889815243753669), (0.2997738791173999, 0.2244646764054683)),
     0.3, 10.0, 2.5e-4, 12.416699335737935)], ids=["scenario-87", "scenario-83"])
def test_a_soft_station_s_point_is_not_biased_by_the_residual_at_rest(
        damage, station, b, tolerance, expected_a):
    """Seed-1616 map campaign (h = 0.001): a damage on or next to the station brought its
    divergence down to a* = 0.955 and 3.485 (planned 10.4 and 12.4). Near a* the critical
    mode barely decays, so what the panel still carried at "rest" (|w| < 1e-3) was every
    probe's amplitude, ~2-3e-3; on the stiffening branch that puts the growth rate's zero
    (|w| / k)^2 past a* (k ~ 0.05): 0.26 % and 0.037 % high. A pitchfork leg's rest is
    now |w| < 3e-4 (``PITCHFORK_REST_AMPLITUDE``)."""
    point, exact = plan_point(damage, station, b, stations=[station], b_values=[b],
                              tolerances=[tolerance], expected_a=[expected_a])
    assert abs(point.a / exact - 1) <= 2.5e-4  # measured 1.0e-4 and 4.3e-5
