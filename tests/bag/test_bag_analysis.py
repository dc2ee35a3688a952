"""``bifmorph bag analyze`` on synthetic records with a known boundary.

Each probe's response is an exact damped (or growing) oscillation whose
growth rate is a known linear function of ``a`` crossing zero at
``A_CRITICAL``, so the re-detected point is known in closed form.
"""
from __future__ import annotations

import json
import math
import subprocess

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from bifmorph_msgs.msg import BoundaryPoint, DamageEstimate, FeedbackGains, SensorSample
from bifmorph_nodes.bag.analysis import (
    AGREEMENT_K,
    EstimateSummary,
    Probe,
    analyze_bag,
    bracket,
    compare_estimates,
    format_analysis,
)
from bifmorph_nodes.bag.reader import open_bag
from bifmorph_nodes.bag.writer import BagWriter
from bifmorph_nodes.ros.conversions import failed_estimate_msg

H = 0.0005                      # control period (tau)
A_CRITICAL = -466.0             # where the synthetic growth rate crosses zero
GROWTH_PER_A = -0.01            # d(sigma)/da (1/tau per unit a): unstable for a < A_CRITICAL
OMEGA = 31.7                    # flutter frequency (rad/tau, NOTES.md)
PROBE_A = (-460.0, -465.0, -468.0)
DWELL = 1.6                     # tau per probe (settle 0.05 + the scheduler's 1.5)
T0 = 1_700_000_000_000_000_000


def sigma(a: float) -> float:
    """Growth rate of the synthetic plant at gain a: zero at A_CRITICAL, > 0 past it."""
    return GROWTH_PER_A * (a - A_CRITICAL)


def write_record(directory, recorded_a: float, interval: float, probe_a=PROBE_A,
                 estimate: DamageEstimate | None = None, **point_fields):
    """Gains + samples of probes at b = 0, one recorded boundary point (``point_fields``
    on top of a confirmed 95 % one) and optionally a recorded estimate."""
    step, ns = 0, T0
    with BagWriter(directory) as writer:
        for topic, type_name in (("/sensor/sample", "bifmorph_msgs/msg/SensorSample"),
                                 ("/controller/gains", "bifmorph_msgs/msg/FeedbackGains"),
                                 ("/boundary/points", "bifmorph_msgs/msg/BoundaryPoint"),
                                 ("/detector/estimate", "bifmorph_msgs/msg/DamageEstimate")):
            writer.add_topic(topic, type_name)
        for sequence, a in enumerate(probe_a, start=1):
            gains = FeedbackGains(sequence=sequence, a=a, b=0.0, enabled=True,
                                  kick_force=0.25, kick_samples=20, apply_from_step=step)
            writer.write("/controller/gains", serialize_message(gains), ns, ns)
            t = np.arange(int(DWELL / H)) * H
            envelope = 1e-4 * np.exp(sigma(a) * t)
            for k, tk in enumerate(t):
                ns += 500_000
                sample = SensorSample(step=step, sim_time=step * H, control_period=H,
                                      displacement=envelope[k] * math.sin(OMEGA * tk),
                                      slope=0.3 * envelope[k] * math.cos(OMEGA * tk))
                writer.write("/sensor/sample", serialize_message(sample), ns, ns)
                step += 1
        point = BoundaryPoint(**{**dict(
            a=recorded_a, b=0.0, a_lower=recorded_a - interval, a_upper=recorded_a + interval,
            confidence_level=0.95, confirmed=True, control_period=H, sensor_location=0.5,
            actuator_location=0.5), **point_fields})
        writer.write("/boundary/points", serialize_message(point), ns, ns)
        if estimate is not None:
            writer.write("/detector/estimate", serialize_message(estimate), ns + 1, ns + 1)


def test_bracket_interpolates_the_zero_crossing():
    probes = [Probe(a, 0.0, sigma(a), 1e-4, OMEGA, 1000) for a in PROBE_A]
    point = bracket(probes)
    assert (point.a_lower, point.a_upper) == (-468.0, -465.0)
    assert point.a == pytest.approx(A_CRITICAL)


def test_redetection_matches_the_synthetic_boundary(tmp_path):
    write_record(tmp_path / "bag", recorded_a=-466.2, interval=0.5)
    result = analyze_bag(open_bag(tmp_path / "bag"))
    assert [p.a for p in result.probes] == list(PROBE_A)
    for probe in result.probes:
        assert probe.growth_rate == pytest.approx(sigma(probe.a), abs=2e-3)
        assert probe.frequency == pytest.approx(OMEGA, rel=1e-3)
    (point,) = result.points
    assert point.redetected.a == pytest.approx(A_CRITICAL, abs=0.3)
    assert point.agree and result.consistent


def test_cli_analyze_exits_3_when_recorded_and_redetected_points_disagree(tmp_path):
    write_record(tmp_path / "bag", recorded_a=-450.0, interval=0.5, probe_a=PROBE_A[1:])
    done = subprocess.run(["bifmorph", "bag", "analyze", str(tmp_path / "bag"), "--json"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 3, done.stderr
    report = json.loads(done.stdout)
    assert report["consistent"] is False and report["points"][0]["agree"] is False
    assert report["points"][0]["recorded"]["a"] == -450.0
    assert report["points"][0]["redetected"]["a"] == pytest.approx(A_CRITICAL, abs=0.3)


def test_analyze_takes_every_point_a_sweep_publishes_and_names_a_failed_estimate(
        tmp_path, monkeypatch):
    from bifmorph_nodes.core import identification

    fits = []

    def recording_fit(observations, params, loop):
        """Stands in for the panel fit (its own tests; minutes here): keeps its input."""
        fits.append((observations, loop))
        return identification.DamageEstimateResult(
            method="model-based", locations=(0.5,), levels=(0.0,), level_std=(0.01,),
            identifiable=(True,), best_location=0.5, best_location_std=0.1, best_level=0.0,
            best_level_std=0.01, identifiable_set=(0.5,), damage_detected=False,
            low_confidence=False, residual=0.0, points_used=1, boundary_shift=0.0,
            summary="no damage detected")

    monkeypatch.setattr(identification, "identify_panel_damage", recording_fit)
    # a recorded point with confidence exactly 1, unconfirmed, not subcritical; the
    # detector's recorded answer was a failure
    failed = failed_estimate_msg("model-based", "the Hopf solve diverged at b = 0",
                                 scenario="mid10", points_used=1)
    write_record(tmp_path / "bag", recorded_a=-466.2, interval=0.5, estimate=failed,
                 confidence_level=1.0, confirmed=False, subcritical=False)
    result = analyze_bag(open_bag(tmp_path / "bag"))
    ((observations, loop),) = fits
    assert loop.period == H and [o.confirmed for o in observations] == [False]
    (point,) = result.points
    assert point.agree and point.recorded.confidence_level == 1.0
    assert not point.recorded.confirmed and not point.redetected.confirmed
    assert any("unconfirmed" in note for note in result.notes)
    # the re-detected point went through the same rule as the detector's: flagged
    redetected = result.redetected_estimate
    assert redetected is not None and not redetected.failed, result.notes
    assert redetected.low_confidence and "1 unconfirmed" in redetected.summary
    assert result.recorded_estimate.failed
    assert result.estimate_agreement.differences == (
        "recorded estimate failed: the Hopf solve diverged at b = 0",)
    assert not result.consistent
    text = format_analysis(result)
    assert "differs: recorded estimate failed: the Hopf solve diverged" in text
    assert "unconfirmed" in text


# -- estimate agreement (issue 14, item 4): hand-built estimates -------------------------

#: Candidate locations of the m = 80 panel near mid-span (every second node).
NEAR_MID = (0.45, 0.475, 0.5, 0.525, 0.55, 0.575)


def estimate(best_location=0.5, best_level=0.10, level_std=0.005, location_std=0.01,
             identifiable_set=(0.5,), levels=None, detected=True, **fields):
    """A model-based estimate whose per-location levels are ``levels`` (default: the best
    level everywhere)."""
    levels = levels or {x: best_level for x in NEAR_MID}
    return EstimateSummary(
        method="model-based", damage_detected=detected, best_location=best_location,
        best_location_std=location_std, best_level=best_level, best_level_std=level_std,
        identifiable_set=tuple(identifiable_set), locations=tuple(levels),
        levels=tuple(levels.values()), level_std=(level_std,) * len(levels), **fields)


def test_identical_estimates_agree():
    assert compare_estimates(estimate(), estimate()).agree


@pytest.mark.parametrize("sigmas, agree", [(2.9, True), (3.1, False)])
def test_levels_agree_within_k_combined_sigmas(sigmas, agree):
    # two level sigmas of 0.005: the combined sigma is 0.005 * sqrt(2)
    shifted = 0.10 + sigmas * 0.005 * math.sqrt(2)
    result = compare_estimates(estimate(), estimate(best_level=shifted))
    assert AGREEMENT_K == 3.0 and result.agree is agree
    if not agree:
        (difference,) = result.differences
        assert difference.startswith("level at x = 0.5000") and "3.1 combined sigmas" in difference


def test_levels_of_an_unresolved_location_are_compared_at_the_same_location():
    # the issue's bag: "recorded: level 0.1286 at x = 0.575; re-detected: level 0.0534 at
    # x = 0.5; estimates agree: yes". Neither resolves the location (both sets hold both);
    # the recorded fit's level at x = 0.5 is 0.0900, not the re-detected 0.0534.
    unresolved = NEAR_MID
    recorded = estimate(best_location=0.575, best_level=0.1286, identifiable_set=unresolved,
                        levels={**{x: 0.12 for x in NEAR_MID}, 0.5: 0.0900, 0.575: 0.1286})
    redetected = estimate(best_location=0.5, best_level=0.0534, identifiable_set=unresolved,
                          levels={**{x: 0.12 for x in NEAR_MID}, 0.5: 0.0534, 0.575: 0.1290})
    result = compare_estimates(recorded, redetected)
    assert not result.agree
    (difference,) = result.differences  # at x = 0.575 the two fits agree (0.1286, 0.1290)
    assert difference.startswith("level at x = 0.5000: recorded 0.0900 +- 0.0050, "
                                 "re-detected 0.0534 +- 0.0050")
    # the same fits with consistent levels everywhere: the location is simply unresolved
    consistent = estimate(best_location=0.5, best_level=0.0900, identifiable_set=unresolved,
                          levels={**{x: 0.12 for x in NEAR_MID}, 0.5: 0.0900, 0.575: 0.1286})
    assert compare_estimates(recorded, consistent).agree


def test_resolved_locations_that_differ_are_named():
    here = estimate(best_location=0.5, identifiable_set=(0.5,))
    there = estimate(best_location=0.575, identifiable_set=(0.575,))
    (difference,) = compare_estimates(here, there).differences
    assert difference.startswith("best location: recorded x = 0.5000 +- 0.0100, "
                                 "re-detected x = 0.5750 +- 0.0100")
    # 0.075 apart is within 3 combined location sigmas of 0.03 each (0.127) ...
    assert compare_estimates(estimate(location_std=0.03),
                             estimate(best_location=0.575, location_std=0.03,
                                      identifiable_set=(0.575,))).agree
    # ... and each inside the other's identifiable set is consistent too
    assert compare_estimates(estimate(identifiable_set=(0.5, 0.575)),
                             estimate(best_location=0.575, identifiable_set=(0.5, 0.575))).agree


def test_a_different_verdict_and_a_failure_are_named():
    (verdict,) = compare_estimates(estimate(), estimate(detected=False)).differences
    assert verdict == "damage verdict: recorded damage detected, re-detected no damage"
    failed = estimate(failed=True, reason="the Hopf solve diverged at b = -2")
    (failure,) = compare_estimates(estimate(), failed).differences
    assert failure == "re-detected estimate failed: the Hopf solve diverged at b = -2"
