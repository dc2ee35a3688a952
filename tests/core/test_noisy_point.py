"""The noisy point: a regression zero that says how sure it is, refined until it is (issue 14).

Under sensor noise each probe's growth rate carries an error of ~0.01 per time
unit, which puts one probe's zero ~0.1 % off. The sweep fits a weighted line
through the probes near its bracket, propagates the line's covariance to the
zero, and probes again at the zero until that standard error is a quarter of
the tolerance. These tests check the standard error against the scatter of
zeros over many synthetic noisy probe sets, the stopping rule, and the
campaign scenario whose unresolved decaying fit once closed a bracket 0.45 %
past the onset.
"""
import math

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
from bifmorph_nodes.core.interrogation.config import (
    NOISY_ROOT_ERROR,
    UNRESOLVED_FIT_RATIO,
)
from bifmorph_nodes.core.interrogation.probing import Probe
from bifmorph_nodes.core.loop.feedback import FeedbackLaw
from bifmorph_nodes.core.loop.simulation import SampledLoopSimulation
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters
from bifmorph_nodes.tools.campaign.spec import Damage

#: A synthetic onset and the growth rate's slope there (per unit of a, towards
#: more negative a), as measured on the panel loop at h = 0.001 (~0.026-0.05).
ONSET = -450.0
SLOPE = -0.035
#: One probe's growth-rate error under 0.1 % noise.
ERROR = 0.01


def noisy_scheduler(offsets, rng, *, error=ERROR) -> SweepScheduler:
    """A scheduler in its noisy regime whose bracket [ONSET + 1.1, ONSET - 1.1] holds probes
    at ``ONSET + offsets`` with growth rates from the line plus Gaussian errors."""
    scheduler = SweepScheduler(sampled_sweep_config(0.001, b_values=(0.0,)))
    scheduler._noise = (6.4e-5, 6.4e-5)
    scheduler._long_dwell = True
    probes = []
    for offset in offsets:
        a = ONSET + offset
        rate = SLOPE * offset + rng.normal(0.0, error)
        probes.append(Probe(a, rate, error, 31.0, (), 1e-3, noise_error=error))
    scheduler._probes = probes
    scheduler._lower = Probe(ONSET + 1.1, SLOPE * 1.1, error, 31.0, (), 1e-3)
    scheduler._upper = Probe(ONSET - 1.1, -SLOPE * 1.1, error, 31.0, (), 1e-3)
    return scheduler


def test_the_zero_s_standard_error_matches_the_scatter_of_zeros():
    """Over 600 synthetic probe sets, the zero lies within 1.96 standard errors of the
    true onset at least 95 % of the time (the chi-square scale only ever widens the
    error, so a little more), and the errors' RMS is the zeros' scatter."""
    rng = np.random.default_rng(14)
    offsets = (1.1, -1.1, 0.4, -0.2, 0.0)
    zeros, errors = [], []
    for _ in range(600):
        root, error, probes = noisy_scheduler(offsets, rng)._regression_root()
        assert probes == len(offsets)
        zeros.append(root)
        errors.append(error)
    zeros, errors = np.array(zeros), np.array(errors)
    covered = np.mean(np.abs(zeros - ONSET) <= 1.96 * errors)
    assert 0.93 <= covered <= 0.995, covered
    # the independent number: the weighted least-squares zero's error, ERROR / (|SLOPE| sqrt(n))
    # at the probes' centroid, widened by the centroid's distance from the onset
    n, centroid = len(offsets), np.mean(offsets)
    spread = np.sum((np.array(offsets) - centroid) ** 2)
    expected = ERROR / abs(SLOPE) * math.sqrt(1 / n + centroid ** 2 / spread)
    assert np.std(zeros - ONSET) == pytest.approx(expected, rel=0.1)
    assert np.sqrt(np.mean(errors ** 2)) == pytest.approx(expected, rel=0.25)


def test_the_sweep_probes_again_at_the_zero_until_it_is_within_a_quarter_tolerance():
    rng = np.random.default_rng(3)
    few = noisy_scheduler((1.1, -1.1, 0.3), rng)
    assert few._refinement() is not None  # three probes: their chi-square says little
    root, error, _ = few._regression_root()
    assert few._refinement() == pytest.approx(root)
    many = noisy_scheduler((1.1, -1.1) + (0.0,) * 30, rng, error=ERROR / 4)
    root, error, _ = many._regression_root()
    assert error <= NOISY_ROOT_ERROR * many.config.tolerance * abs(root)
    assert many._refinement() is None
    noise_free = noisy_scheduler((1.1, -1.1, 0.3), rng)
    noise_free._noise = None
    assert noise_free._refinement() is None
    too_noisy = noisy_scheduler((1.1, -1.1, 0.3), rng)  # 1 % noise: no long dwells
    too_noisy._long_dwell = False
    assert too_noisy._refinement() is None


def test_probes_that_contradict_an_end_stop_the_refinement():
    """Validation seed 4243, scenario 17 (h = 0.001, b = 1.5): the unstable end read +0.05 +-
    0.024 0.3 % short of the onset; 40 probes at the bracket's middle all decayed, and the
    refinement spent the whole budget there. A line without a zero near the bracket ends it."""
    rng = np.random.default_rng(17)
    scheduler = noisy_scheduler((), rng)
    lower, upper = scheduler._lower, scheduler._upper
    lower.growth_rate, upper.growth_rate, upper.error = -0.03, 0.05, 0.024  # as measured
    middle = [Probe(ONSET, -0.06 + rng.normal(0.0, ERROR), ERROR, 31.0, (), 1e-3)
              for _ in range(10)]
    scheduler._probes = [lower, *middle, upper]
    assert scheduler._regression_root() is None
    assert scheduler._refinement() is None


def test_a_decaying_fit_that_does_not_resolve_its_pair_is_flagged():
    resolved = Probe(-500.0, -0.05, 0.012, 31.6, (), 1e-3, fit_error=0.005, noise_error=0.01)
    split = Probe(-503.3, -0.72, 0.35, 31.6, (), 1e-3, fit_error=0.35, noise_error=0.01)
    assert resolved.resolved
    assert not split.resolved
    assert 0.35 / 0.01 > UNRESOLVED_FIT_RATIO > 7.0  # the measured split, the worst resolved fit


def test_the_campaign_scenario_whose_split_fit_closed_a_bracket_past_the_onset():
    """Seed-4242 acceptance campaign, scenario 80 (h = 0.0005, 0.1 % noise, 20 % over 4
    sections at x = 0.64, b = 2.5 then 3.5). At b = 3.5 a probe 0.45 % past the onset fitted
    the flutter mode as two, both at -0.72 +- 0.35: a 'sure' stable end. The ramp that
    followed closed [-503.58, -503.28] and published -503.54 for an onset at -501.08."""
    damage = Damage(location=0.6397378233746419, width_sections=4, level=0.20152297616810227)
    model = PanelModel(PanelParameters(damage=(damage.region(80),)))
    sim = SampledLoopSimulation(model, FeedbackLaw(0.0, 0.0), 0.0005, sensor_noise=6.4e-5,
                                seed=1902391228, enabled=False)
    scheduler = SweepScheduler(sampled_sweep_config(0.0005, b_values=(2.5, 3.5)))
    events = run_sweep(scheduler, sim, max_time=3000.0)
    points = [e.point for e in events if isinstance(e, BoundaryFound)]
    assert [p.b for p in points] == [2.5, 3.5]
    for point in points:
        predicted = hopf_point(model, point.b, SampledLoop(0.0005, hold="integrator")).a
        assert abs(point.a / predicted - 1) <= 1e-3, (point, predicted)
        assert point.a_lower <= predicted <= point.a_upper, (point, predicted)


def test_an_approach_probe_is_no_bracket_end_under_noise():
    """Seed-5151 acceptance scenarios 130 (h = 0.001) and 426 (h = 0.0005): an approach
    probe (short dwell, no bootstrap) 0.35-0.55 % past the onset read a sure decay and stayed
    the stable end; the points lay 0.45-0.55 % past the onset. A closed bracket drops such an
    end and measures its side again, with the bisection's long, bootstrapped dwell."""
    rng = np.random.default_rng(5)
    scheduler = noisy_scheduler((1.1, -1.1, 0.3), rng)
    scheduler.phase, scheduler._b = "bisecting", 0.0
    approach, upper = scheduler._lower, scheduler._upper
    approach.bootstrapped = False
    scheduler._probes.append(approach)
    assert scheduler._regression_root() is not None
    # its error misses the fit's scatter: no point of the line
    assert approach not in scheduler._bracket_neighbourhood()[2]
    events = []
    scheduler._bisect(events)
    assert scheduler._lower is None and scheduler._upper is upper
    assert any("no bracket end" in getattr(e, "message", "") for e in events)
    dwell = scheduler._dwell
    assert upper.a < dwell.a < approach.a  # the stable side of the unstable end
    assert dwell.duration == pytest.approx(scheduler._noisy_dwell())

    noise_free = noisy_scheduler((1.1, -1.1, 0.3), rng)  # without noise it is an end
    noise_free._noise = None
    noise_free._lower.bootstrapped = False
    assert not noise_free._drop_unbootstrapped_ends([])
    assert noise_free._lower is not None


def test_the_campaign_scenario_whose_approach_probe_closed_a_bracket_past_the_onset():
    """Seed-5151 scenario 426 (h = 0.0005, 0.1 % noise, 26.8 % over 4 sections at x = 0.68
    and 8.2 % over 2 at 0.5, b = -3.5): the approach probe at a = -400 read -0.166 +- 0.059
    0.48 % past the onset (-398.08); the point came out at -400.29 in [-401.80, -400]."""
    damage = (Damage(location=0.6807920310983075, width_sections=4, level=0.26785703582120785),
              Damage(location=0.5, width_sections=2, level=0.08187525287646498))
    model = PanelModel(PanelParameters(damage=tuple(d.region(80) for d in damage)))
    sim = SampledLoopSimulation(model, FeedbackLaw(0.0, 0.0), 0.0005, sensor_noise=6.4e-5,
                                seed=391233315, enabled=False)
    scheduler = SweepScheduler(sampled_sweep_config(0.0005, b_values=(-3.5,)))
    events = run_sweep(scheduler, sim, max_time=3000.0)
    (point,) = [e.point for e in events if isinstance(e, BoundaryFound)]
    predicted = hopf_point(model, point.b, SampledLoop(0.0005, hold="integrator")).a
    assert abs(point.a / predicted - 1) <= 1e-3, (point, predicted)
    assert point.a_lower <= predicted <= point.a_upper, (point, predicted)


def test_a_dropped_unstable_approach_end_refuted_by_the_long_dwell_starts_the_ramp():
    """Validation seed 7373, scenario 15 (h = 0.001, b = 4): the approach probe at a = -460
    read +0.18 +- 0.03, 7 % short of the onset (-496.0). Dropped from the closed bracket and
    measured again (stable), it left the bisection stepping 0.45 % at a time; the budget ran
    out at -476.6 and the point was lost. A refuted approach end starts the fallback ramp."""
    rng = np.random.default_rng(7)
    scheduler = noisy_scheduler((1.1, -1.1, 0.3), rng)
    scheduler.phase, scheduler._b = "bisecting", 4.0
    approach = scheduler._upper
    approach.bootstrapped = False
    scheduler._bisect([])
    assert scheduler._upper is None and scheduler._dropped_upper is approach
    assert scheduler._fallback is None
    # the long dwell at (just past) the dropped end: stable, and sure of it
    scheduler._lower = Probe(approach.a - 0.02, -0.26, ERROR, 31.0, (), 1e-3)
    events = []
    scheduler._bisect(events)
    assert scheduler._fallback is not None and "refuted" in scheduler._fallback
    assert any("falling back to a ramp" in getattr(e, "message", "") for e in events)
