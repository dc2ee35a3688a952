"""The margin sweep finds the first crossing from the stable side whatever one window holds.

Issue 14, item 6. Failures are injected deterministically into the records
the scheduler sees (the controller keeps the clean sensor reading, so the
plant and its boundary stay the eigenvalue analysis's): a spurious mode in
one approach dwell, a flutter-margin prediction far off, an unstable probe of
another mode. Every located point is compared with the core's sampled-loop
Hopf point of the same plant and loop (``hopf_point`` with
``SampledLoop(h, hold='integrator')``, as ``cli/demo.py: predicted_points``).
"""
import functools
import math

import numpy as np
import pytest

from bifmorph_nodes.core.analysis.boundary import hopf_point
from bifmorph_nodes.core.analysis.onset import MarginPrediction
from bifmorph_nodes.core.analysis.stability import SampledLoop
from bifmorph_nodes.core.interrogation import (
    BoundaryFound,
    GainsCommand,
    Progress,
    SweepConfig,
    SweepScheduler,
    approach,
    run_sweep,
)
from bifmorph_nodes.core.interrogation.safeguards import (
    illinois_root,
    mode_mismatch,
    pair_discontinuity,
)
from bifmorph_nodes.core.loop.feedback import FeedbackLaw
from bifmorph_nodes.core.loop.simulation import SampledLoopSimulation
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters, section_damage
from bifmorph_nodes.core.validation import ParameterError

H = 0.0005
#: The issue-14 scenario: 20 % loss over one section at x = 0.45, b = +2.
DAMAGE = (0.45, 0.2)
B = 2.0
#: The modes a corrupted window adds (issue 14: the pencil fitted 88.4 rad/tau
#: in one approach dwell, and bisection chased a mode at ~103 rad/tau).
SPURIOUS_FREQUENCY = 88.4
OTHER_MODE_FREQUENCY = 103.0
#: Amplitude of the injected modes: ~3x the kicked response at the sensor (~8e-4),
#: so the pencil ranks them among the two most energetic modes.
INJECTED_AMPLITUDE = 2.5e-3
#: Growth rate of the injected unstable mode (per time unit): as sure as a real
#: probe 1 % past the onset.
INJECTED_GROWTH = 0.3
#: The injected modes last one default dwell after the gains command (settle + dwell).
INJECTED_DURATION = SweepConfig().settle + SweepConfig().dwell


@functools.cache
def panel(location: float, level: float) -> PanelModel:
    return PanelModel(PanelParameters(damage=(section_damage(location, level),)))


@functools.cache
def predicted(location: float, level: float, b: float) -> float:
    point = hopf_point(panel(location, level), b, SampledLoop(H, hold="integrator"))
    assert point.status == "converged", point
    return point.a


class CorruptedRecords:
    """A :class:`SampledLoopSimulation` whose readings, as the scheduler sees them,
    get ``corrupt(dwell, a, t)`` added to both channels: ``dwell`` counts the kicked gains commands
    (1 = the first dwell), ``t`` is the time since that command. The controller
    answers the clean reading."""

    def __init__(self, simulation: SampledLoopSimulation, corrupt):
        self.simulation, self.corrupt = simulation, corrupt
        self.dwell, self.a, self.since = 0, math.nan, 0.0
        self._clean = (0.0, 0.0)

    @property
    def step_count(self):
        return self.simulation.step_count

    @property
    def time(self):
        return self.simulation.time

    def set_gains(self, law, **kwargs):
        if kwargs.get("kick_samples", 0) > 0:
            self.dwell, self.a, self.since = self.dwell + 1, law.a, self.simulation.time
        self.simulation.set_gains(law, **kwargs)

    def read(self):
        self._clean = self.simulation.read()
        extra = self.corrupt(self.dwell, self.a, self.simulation.time - self.since)
        # in both channels: the pencil weights each by its own noise level
        return self._clean[0] + extra, self._clean[1] + extra

    def advance(self, y1, y2):
        return self.simulation.advance(*self._clean)


def mode(frequency: float, growth: float, t: float, amplitude=INJECTED_AMPLITUDE) -> float:
    """The injected mode, over one dwell (settle + dwell) after its gains command."""
    if t > INJECTED_DURATION:
        return 0.0
    return amplitude * math.exp(growth * t) * math.sin(frequency * t)


def run(location=DAMAGE[0], level=DAMAGE[1], b=B, corrupt=None, **config):
    simulation = SampledLoopSimulation(panel(location, level), FeedbackLaw(), H)
    source = simulation if corrupt is None else CorruptedRecords(simulation, corrupt)
    scheduler = SweepScheduler(SweepConfig(b_values=(b,), **config))
    events = run_sweep(scheduler, source, max_time=300.0)
    points = [e.point for e in events if isinstance(e, BoundaryFound)]
    messages = [e.message for e in events if isinstance(e, Progress)]
    probes = [e.a for e in events if isinstance(e, GainsCommand) and e.kick_samples]
    return scheduler, points, messages, probes


def assert_brackets_the_first_crossing(point, a_true):
    tolerance = SweepConfig().tolerance
    assert point.a_lower <= a_true <= point.a_upper, (point, a_true)
    assert point.a_upper - point.a_lower <= tolerance * abs(point.a)
    assert abs(point.a / a_true - 1) < tolerance
    assert point.frequency == pytest.approx(31.5, abs=2.0)  # the flutter pair, not 88 or 103


def test_clean_run_of_the_issue_scenario():
    """20 % at x = 0.45, b = +2: within 0.1 % of the prediction, no safeguard fired."""
    _, (point,), messages, _ = run()
    assert_brackets_the_first_crossing(point, predicted(*DAMAGE, B))
    assert not any("rejected" in m or "falling back" in m for m in messages)


@pytest.mark.parametrize("seed", [3, 11])
def test_random_scenarios_within_a_tenth_of_a_percent(seed):
    rng = np.random.default_rng(seed)
    location, level, b = rng.uniform(0.05, 0.95), rng.uniform(0.0, 0.3), rng.uniform(-4, 4)
    _, (point,), _, _ = run(location, level, b)
    assert_brackets_the_first_crossing(point, predicted(location, level, b))


def test_a_spurious_mode_in_one_approach_dwell_is_measured_again():
    """The third approach dwell holds an 88.4 rad/tau mode: its pair is refitted."""
    def corrupt(dwell, a, t):
        return mode(SPURIOUS_FREQUENCY, 0.0, t) if dwell == 3 else 0.0

    _, (point,), messages, probes = run(corrupt=corrupt)
    assert_brackets_the_first_crossing(point, predicted(*DAMAGE, B))
    assert any("rejected" in m and "88." in m for m in messages)
    assert probes[2] == probes[3]  # the fresh dwell at the same a
    assert not any("falling back" in m for m in messages)


@pytest.mark.parametrize("factor", [0.91, 3.4])
def test_a_wrong_prediction_is_not_followed_past_the_trust_region(monkeypatch, factor):
    """The margin always predicts 9 % short (the issue's -440) or 3.4x beyond (-1650)."""
    a_true = predicted(*DAMAGE, B)

    def wrong(a_values, pairs, **kwargs):
        return MarginPrediction(factor * a_true, "zimmerman", (), 2)

    monkeypatch.setattr(approach, "flutter_margin_prediction", wrong)
    scheduler, (point,), messages, probes = run()
    assert_brackets_the_first_crossing(point, a_true)
    config = scheduler.config
    # no probe further past the crossing than one bounded step (+ the confirmation)
    step = max(abs(config.a_step), config.trust_region * abs(a_true))
    assert max(abs(a) for a in probes) <= abs(a_true) + step + config.confirm_offset * abs(a_true)
    if factor < 1:
        (why,) = [m for m in messages if "falling back" in m]
        assert "prediction was not confirmed" in why


def test_an_unstable_probe_of_another_mode_is_measured_again():
    """The first bisection probe (dwell 5) shows a growing 103 rad/tau mode."""
    def corrupt(dwell, a, t):
        return mode(OTHER_MODE_FREQUENCY, INJECTED_GROWTH, t) if dwell == 5 else 0.0

    _, (point,), messages, _ = run(corrupt=corrupt)
    assert_brackets_the_first_crossing(point, predicted(*DAMAGE, B))
    assert any("rejected" in m and "103." in m for m in messages)


def test_a_point_from_probes_of_different_modes_is_never_published():
    """Past a = 0.98 a_c every record shows a growing 103 rad/tau mode, past a_c the
    flutter mode grows too: no bracket of one mode exists, so no point, and the log
    says why; the fallback ramp that was tried says why too."""
    a_true = predicted(*DAMAGE, B)

    def corrupt(dwell, a, t):
        if a < 0.98 * a_true:  # four times stronger: it dominates every fit, not just one
            return mode(OTHER_MODE_FREQUENCY, INJECTED_GROWTH, t, 4 * INJECTED_AMPLITUDE)
        return 0.0

    scheduler, points, messages, probes = run(corrupt=corrupt)
    assert points == [] and scheduler.points == []
    assert any("falling back" in m for m in messages)
    assert any("no boundary point" in m and "103." in m for m in messages)
    assert scheduler.phase == "done"


def test_safeguard_rules_on_fitted_pairs():
    from bifmorph_nodes.core.analysis.onset import ModeEstimate

    def pair(*modes):
        return tuple(ModeEstimate(w, s, (1.0,), 0.5) for w, s in modes)

    clean = pair((28.95, -0.40), (33.02, -0.52))
    assert pair_discontinuity(pair((28.29, -0.41), (33.14, -0.52)), clean) is None
    assert "88.40" in pair_discontinuity(clean, pair((29.6, -0.39), (88.4, -0.05)))
    assert "growth rate" in pair_discontinuity(clean, pair((29.6, -0.39), (32.8, +1.5)))
    assert "found 1 modes" in pair_discontinuity(clean, pair((29.6, -0.39)))
    assert mode_mismatch(clean, 31.5) is None
    assert "103.00" in mode_mismatch(clean, 103.0)


@pytest.mark.parametrize("field, value, message", [
    ("trust_region", 0.02, "trust_region must lie in"),  # not past approach_margin
    ("fallback_step", 0.5e-3, "fallback_step must lie in"),  # below the tolerance
    ("fallback_step", 0.1, "fallback_step must lie in"),  # past the trust region
    ("max_fallback_probes", 0, "max_fallback_probes must be an integer >= 1"),
    ("max_remeasurements", 0, "max_remeasurements must be an integer >= 1"),
    ("mode_tolerance", 1.0, "mode_tolerance must lie in"),
])
def test_bad_safeguard_config_names_the_field(field, value, message):
    with pytest.raises(ParameterError, match=message):
        SweepConfig(**{field: value})


def test_trust_region_defaults_to_twice_the_approach_margin():
    assert SweepConfig(approach_margin=0.05).trust_region == pytest.approx(0.1)


def test_a_sweep_that_starts_past_the_onset_steps_back_to_it():
    """30 % at x = 1/2 (the station), b = -3: the onset (~-330) lies short of the default
    a_start (-400). Past the onset the flutter mode's partner decays fast and the pencil's
    second mode is the kicked ~89 rad/tau mode, so the unstable probes of the step back fit
    (32-33, 88-90) and the first ones near the onset (~28-31, ~31): the critical mode
    continues, and the point is found (seed-1217 campaign: four such points were lost)."""
    location, level, b = 0.5, 0.3, -3.0
    a_true = predicted(location, level, b)
    assert a_true > SweepConfig().a_start  # the sweep starts past the onset
    _, (point,), messages, _ = run(location, level, b)
    assert any("already unstable" in m for m in messages)
    assert_brackets_the_first_crossing(point, a_true)


def test_an_unstable_end_refuted_by_no_jump_is_ramped_past(monkeypatch):
    """The prediction 3 % short and its first bisection probe (dwell 5) showing a growing
    mode at the flutter frequency (as a noisy long dwell far short of the onset can read):
    the bracket closes 3 % short, the confirmation 1 % past it sees no jump, and the sweep
    ramps from the last stable a to the real onset instead of publishing that bracket."""
    a_true = predicted(*DAMAGE, B)

    def short(a_values, pairs, **kwargs):
        return MarginPrediction(0.97 * a_true, "zimmerman", (), 2)

    def corrupt(dwell, a, t):
        return mode(31.0, INJECTED_GROWTH, t) if dwell == 5 else 0.0

    monkeypatch.setattr(approach, "flutter_margin_prediction", short)
    _, (point,), messages, _ = run(corrupt=corrupt)
    assert_brackets_the_first_crossing(point, a_true)
    assert point.confirmed and point.subcritical
    assert any("was refuted: no jump" in m for m in messages)


def test_illinois_root_is_the_secant_until_an_end_is_kept_twice():
    """Ends (10, -1) and (12, +3): the secant's zero is 10.5; with the stable end replaced
    twice (kept_side 2) the unstable end counts at +1.5, so 10 + 2/2.5 = 10.8; with the
    unstable end replaced three times (-3) the stable one counts at -0.25: 10 + 0.5/3.25."""
    assert illinois_root(10.0, -1.0, 12.0, 3.0, 0) == pytest.approx(10.5)
    assert illinois_root(10.0, -1.0, 12.0, 3.0, 1) == pytest.approx(10.5)
    assert illinois_root(10.0, -1.0, 12.0, 3.0, 2) == pytest.approx(10.8)
    assert illinois_root(10.0, -1.0, 12.0, 3.0, -3) == pytest.approx(10.0 + 0.5 / 3.25)
