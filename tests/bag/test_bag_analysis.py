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

from bifmorph_msgs.msg import BoundaryPoint, FeedbackGains, SensorSample
from bifmorph_nodes.bag.analysis import Probe, analyze_bag, bracket
from bifmorph_nodes.bag.reader import open_bag
from bifmorph_nodes.bag.writer import BagWriter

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


def write_record(directory, recorded_a: float, interval: float, probe_a=PROBE_A):
    """Gains + samples of probes at b = 0, and one recorded boundary point."""
    step, ns = 0, T0
    with BagWriter(directory) as writer:
        for topic, type_name in (("/sensor/sample", "bifmorph_msgs/msg/SensorSample"),
                                 ("/controller/gains", "bifmorph_msgs/msg/FeedbackGains"),
                                 ("/boundary/points", "bifmorph_msgs/msg/BoundaryPoint")):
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
        point = BoundaryPoint(a=recorded_a, b=0.0, a_lower=recorded_a - interval,
                              a_upper=recorded_a + interval, confidence_level=0.95,
                              control_period=H, sensor_location=0.5, actuator_location=0.5)
        writer.write("/boundary/points", serialize_message(point), ns, ns)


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
