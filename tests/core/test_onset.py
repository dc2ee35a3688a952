"""Onset analysis: modal estimates, envelope growth, flutter margin, jump detector.

Checked against synthetic damped sinusoids with known poles and against the
exact eigenvalues of the sampled closed loop (``stability.eigenvalues``).
"""
import math

import numpy as np
import pytest

from bifmorph_nodes.core.analysis.boundary import hopf_point
from bifmorph_nodes.core.analysis.onset import (
    JumpDetector,
    ModeEstimate,
    estimate_modes,
    flutter_margin_prediction,
    growth_rate,
)
from bifmorph_nodes.core.analysis.stability import ContinuousLoop, SampledLoop, eigenvalues
from bifmorph_nodes.core.loop.feedback import FeedbackLaw
from bifmorph_nodes.core.loop.simulation import SampledLoopSimulation
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters
from bifmorph_nodes.core.validation import ConvergenceError, ParameterError

H = 0.0005


def damped(t, sigma, omega, amplitude=1.0, phase=0.0):
    return amplitude * np.exp(sigma * t) * np.cos(omega * t + phase)


@pytest.fixture(scope="module")
def panel():
    return PanelModel()


@pytest.fixture(scope="module")
def sampled_crossing(panel):
    return hopf_point(panel, 0.0, SampledLoop(H)).a


def pair_at(plant, a, loop):
    """The two closed-loop modes of the coupled-mode flutter (20 < omega < 50) at ``a``."""
    ev = eigenvalues(plant, a, 0.0, loop)
    s = np.log(ev.astype(complex)) / loop.period if loop.sampled else ev
    s = s[(s.imag > 20) & (s.imag < 50)]
    s = s[np.argsort(s.imag)][:2]
    return tuple(ModeEstimate(float(v.imag), float(v.real), (1.0,), 0.5) for v in s)


# -- estimate_modes ------------------------------------------------------------------------


def test_two_channel_pencil_recovers_exact_poles():
    t = np.arange(3000) * H
    # channel w barely sees mode 2 (antisymmetric about mid-panel); w' sees both
    w = damped(t, -0.37, 29.86, 1.0) + damped(t, -0.55, 32.64, 1e-3, 0.4)
    slope = damped(t, -0.37, 29.86, 2.0, 1.0) + damped(t, -0.55, 32.64, 5.0, 2.0)
    modes = estimate_modes(t, np.column_stack([w, slope]), count=2)
    assert len(modes) == 2
    np.testing.assert_allclose([m.frequency for m in modes], [29.86, 32.64], rtol=1e-8)
    np.testing.assert_allclose([m.growth_rate for m in modes], [-0.37, -0.55], atol=1e-8)
    np.testing.assert_allclose(modes[0].amplitudes[0], 1.0, rtol=1e-6)
    np.testing.assert_allclose(modes[1].amplitudes[1], 5.0, rtol=1e-6)
    assert modes[0].residual < 1e-8
    assert all(m.growth_rate_error < 1e-6 for m in modes)


def test_pencil_with_noise_is_accurate_and_its_error_is_honest():
    rng = np.random.default_rng(7)
    t = np.arange(4000) * H
    clean = damped(t, -0.05, 31.4, 1e-3) + damped(t, -0.9, 31.9, 1e-3, 1.0)
    sigmas, z_scores = [], []
    for _ in range(6):
        noisy = clean + 2e-5 * rng.standard_normal(t.size)  # 2 % of the amplitude
        slow = estimate_modes(t, noisy, count=2)[0]
        assert slow.frequency == pytest.approx(31.4, abs=0.1)
        sigmas.append(slow.growth_rate)
        z_scores.append((slow.growth_rate + 0.05) / slow.growth_rate_error)
    assert np.mean(sigmas) == pytest.approx(-0.05, abs=0.015)
    # the bootstrap error is the right size: the standardized errors scatter like N(0, 1)
    assert 0.3 < np.std(z_scores) < 3.0 and np.max(np.abs(z_scores)) < 4.0


def test_pencil_band_and_validation():
    t = np.arange(2000) * H
    y = damped(t, -0.1, 30.0) + damped(t, -0.2, 90.0)
    (mode,) = estimate_modes(t, y, count=1, band=(50.0, 200.0))
    assert mode.frequency == pytest.approx(90.0, rel=1e-8)
    assert estimate_modes(t, np.zeros_like(t)) == ()
    with pytest.raises(ParameterError, match="uniformly"):
        estimate_modes(np.r_[t[:-1], t[-1] + H], y)
    with pytest.raises(ParameterError, match="count"):
        estimate_modes(t, y, count=0)
    with pytest.raises(ParameterError, match="channels must have shape"):
        estimate_modes(t, y[:-3])


def test_kicked_panel_record_gives_the_closed_loop_pair(panel):
    """A kick's free response at the sensor yields the sampled-loop eigenvalues."""
    a = -435.0
    sim = SampledLoopSimulation(panel, FeedbackLaw(a=a), H, hold="zoh")
    sim.set_gains(FeedbackLaw(a=a), kick_force=0.25, kick_samples=20)
    record = sim.run(3100)[100:]
    t = (np.arange(record.shape[0]) + 100) * H
    modes = estimate_modes(t, record[:, :2], count=2)
    truth = pair_at(panel, a, SampledLoop(H))
    for est, exact in zip(modes, truth, strict=True):
        assert est.frequency == pytest.approx(exact.frequency, abs=1e-3)
        assert est.growth_rate == pytest.approx(exact.growth_rate, abs=1e-3)


# -- growth_rate -----------------------------------------------------------------------------


@pytest.mark.parametrize("sigma", [-0.4, -0.02, 0.0, 0.03, 0.3])
def test_envelope_growth_rate_exact_and_with_noise(sigma):
    t = np.arange(6000) * H
    y = damped(t, sigma, 31.4, 1e-3)
    est = growth_rate(t, y)
    assert est.rate == pytest.approx(sigma, abs=2e-3)
    assert est.amplitude == pytest.approx(1e-3, rel=0.02)
    rng = np.random.default_rng(3)
    noisy = growth_rate(t, y + 5e-5 * rng.standard_normal(t.size))
    assert noisy.lower - 0.01 <= sigma <= noisy.upper + 0.01
    assert noisy.rate == pytest.approx(sigma, abs=0.03)


def test_growth_rate_ignores_a_noise_burst():
    t = np.arange(6000) * H
    y = damped(t, -0.2, 31.4, 1e-3)
    y[3000:3040] += 5e-3  # one spike much larger than the signal
    assert growth_rate(t, y).rate == pytest.approx(-0.2, abs=0.02)
    with pytest.raises(ParameterError, match="confidence"):
        growth_rate(t, y, confidence=1.5)


# -- flutter margin ----------------------------------------------------------------------------


def test_coupled_mode_flutter_mode_one_climbs_to_mode_two(panel):
    """Continuous Jacobian: the restoring a < 0 stiffens mode 1 up to mode 2 (coalescence)."""
    a_values = [-300.0, -400.0, -450.0, -460.0]
    pairs = [pair_at(panel, a, ContinuousLoop()) for a in a_values]
    low = [p[0].frequency for p in pairs]
    high = [p[1].frequency for p in pairs]
    assert np.all(np.diff(low) > 0) and np.all(np.diff(high) < 0)
    assert np.all(np.diff(np.subtract(high, low)) < 0)
    # proportional damping: both decay at sqrt(mu lambda / M) / 2 until they coalesce
    np.testing.assert_allclose([m.growth_rate for p in pairs for m in p], -0.5, atol=1e-6)


def test_zimmerman_margin_extrapolates_best(panel, sampled_crossing):
    """From dwell points 3.3-10 % short, the Z-W margin lands within 0.05 % (exact modes)."""
    loop = SampledLoop(H)
    a_values = [sampled_crossing * (1 - f) for f in (0.10, 0.067, 0.033)]
    pairs = [pair_at(panel, a, loop) for a in a_values]
    errors = {}
    for method in ("zimmerman", "gap_squared", "frequency_gap"):
        pred = flutter_margin_prediction(a_values, pairs, method=method)
        errors[method] = abs(pred.a / sampled_crossing - 1)
        assert pred.degree == 2 and len(pred.margins) == 3
    assert errors["zimmerman"] < 5e-4
    assert errors["zimmerman"] < errors["gap_squared"] < errors["frequency_gap"]
    assert errors["frequency_gap"] < 0.05


def test_margin_prediction_from_simulated_kicks(panel, sampled_crossing):
    """The whole chain: kicked records 6-14 % short -> pencil -> margin, within 0.2 %."""
    a_values = [-400.0, -420.0, -440.0]
    pairs = []
    for a in a_values:
        sim = SampledLoopSimulation(panel, FeedbackLaw(a=a), H, hold="zoh")
        sim.set_gains(FeedbackLaw(a=a), kick_force=0.25, kick_samples=20)
        record = sim.run(3100)[100:]
        pairs.append(estimate_modes(np.arange(record.shape[0]) * H, record[:, :2], count=2))
    pred = flutter_margin_prediction(a_values, pairs)
    assert pred.a == pytest.approx(sampled_crossing, rel=2e-3)


def test_margin_prediction_validation():
    pair = (ModeEstimate(30.0, -0.4, (1.0,), 0.5), ModeEstimate(33.0, -0.5, (1.0,), 0.5))
    with pytest.raises(ParameterError, match="same length"):
        flutter_margin_prediction([1.0, 2.0], [pair])
    with pytest.raises(ParameterError, match=">= 2 dwell points"):
        flutter_margin_prediction([1.0], [pair])
    with pytest.raises(ParameterError, match="two modes"):
        flutter_margin_prediction([1.0, 2.0], [pair, pair[:1]])
    with pytest.raises(ParameterError, match="method"):
        flutter_margin_prediction([1.0, 2.0], [pair, pair], method="guess")
    diverging = (ModeEstimate(28.0, -0.4, (1.0,), 0.5), ModeEstimate(33.0, -0.5, (1.0,), 0.5))
    with pytest.raises(ConvergenceError, match="no zero beyond"):
        # the gap widens as a moves on: no crossing ahead
        flutter_margin_prediction([-1.0, -2.0], [pair, diverging], method="frequency_gap")


# -- jump detector -------------------------------------------------------------------------------


def feed(detector, samples):
    return next((i for i, w in enumerate(samples) if detector.update(w)), None)


def test_jump_fires_on_synthetic_jump_not_on_decay_or_slow_growth():
    t = np.arange(40000) * H
    block = round(2 * math.pi / 31.4 / H)
    envelope = 1e-3 * np.minimum(np.exp(0.8 * t), 100.0)  # kick 1e-3 -> cycle 0.1
    jump = JumpDetector(block, min_amplitude=0.01)
    fired = feed(jump, envelope * np.cos(31.4 * t))
    assert fired is not None
    # fired once three blocks sat above 10x the kick (t = ln 10 / 0.8 = 2.9) and 0.01
    assert 2.9 < t[fired] < 2.9 + 5 * block * H
    assert jump.reference == pytest.approx(1e-3, rel=0.2)  # the first block's peak
    decaying = JumpDetector(block, min_amplitude=0.01)
    assert feed(decaying, damped(t, -0.4, 31.4, 1e-3)) is None
    slow = JumpDetector(block, min_amplitude=0.01)  # sigma = 0.05 over 20 tau: x e^1
    assert feed(slow, damped(t, 0.05, 31.4, 1e-3)) is None


def test_jump_detector_on_the_subcritical_panel():
    """beta < 0: a kick 1 % past the onset jumps (to ~0.023); 3 % short of it, it decays."""
    panel = PanelModel(PanelParameters(sections=40))
    a_c = hopf_point(panel, 0.0, SampledLoop(H)).a
    block = round(2 * math.pi / 31.4 / H)
    outcomes = {}
    for label, a in (("past", 1.01 * a_c), ("short", 0.97 * a_c)):
        law = FeedbackLaw(a=a, beta=-1e5, force_limit=10.0)  # saturation bounds the jump
        sim = SampledLoopSimulation(panel, law, H, hold="zoh")
        sim.set_gains(law, kick_force=1.0, kick_samples=20)  # |w| ~ 8e-4
        detector = JumpDetector(block, min_amplitude=0.01)
        outcomes[label] = feed(detector, sim.run(40000)[20:, 0])
    assert outcomes["past"] is not None and outcomes["short"] is None


def test_jump_detector_validation():
    with pytest.raises(ParameterError, match="block_samples"):
        JumpDetector(0)
    with pytest.raises(ParameterError, match="ratio"):
        JumpDetector(10, ratio=1.0)
    with pytest.raises(ParameterError, match="reference"):
        JumpDetector(10, reference=0.0)
