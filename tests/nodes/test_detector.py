"""The detector node as its own process: graph, parameters, a malformed point, SIGINT.

Its estimates (and their recovery after a crash) are tested in
``tests/faults/test_faults.py``.
"""
from __future__ import annotations

import math

from bifmorph_msgs.msg import BoundaryPoint
from bifmorph_nodes.ros import topics

from .node_probe import assert_rejected, assert_start_up_refused


def test_detector_parameters_malformed_point_and_sigint(node_process, probe, tmp_path):
    detector = node_process("detector")
    detector.wait_for_graph("detector", publishers=[topics.ESTIMATE],
                            subscribers=[topics.BOUNDARY])
    missing = tmp_path / "missing.json"
    for name, value, fragments in [
        ("sections", 3, ["sections", "3", "4"]),
        ("mass_ratio", -1.0, ["mass_ratio", "-1.0", "0.0"]),
        ("flow_velocity", -5.0, ["flow_velocity", "-5.0"]),
        ("actuator_location", 0.0, ["x_a (actuator_location) must lie in (0, 1), got 0"]),
        ("sensor_location", 1.0, ["x_s (sensor_location) must lie in (0, 1), got 1"]),
        ("poisson_ratio", 0.5, ["nu (poisson_ratio) must lie in [0, 0.5), got 0.5"]),
        ("inplane_load", math.nan, ["R_x (inplane_load) must be finite, got nan"]),
        ("baseline_file", str(missing), [f"baseline_file {str(missing)!r} cannot be read"]),
        ("min_points", 0, ["min_points", "0", "1"]),
    ]:
        assert_rejected(probe.set_one("detector", name, value), *fragments)
    assert probe.set_one("detector", "min_points", 2).successful

    points = probe.publisher(BoundaryPoint, topics.BOUNDARY, topics.BOUNDARY_QOS)
    probe.wait_for_subscribers(points)
    points.publish(BoundaryPoint(a=math.nan, b=0.0, a_lower=-1.0, a_upper=1.0))
    points.publish(BoundaryPoint(a=-460.0, b=0.0, a_lower=-459.0, a_upper=-461.0))
    assert probe.spin_until(lambda: detector.log().count("ignoring malformed boundary point") == 2)

    assert detector.running
    assert detector.interrupt(timeout=2.0) == 0


def test_detector_refuses_bad_start_up_parameters(ros_domain_id):
    assert_start_up_refused("detector", [
        ({"sensor_location": 0.0}, ["x_s (sensor_location) must lie in (0, 1), got 0"]),
    ], ros_domain_id)


def test_a_failed_estimate_is_published_with_its_reason_and_the_detector_goes_on(
        node_process, probe):
    from bifmorph_msgs.msg import DamageEstimate
    from bifmorph_nodes.nodes.detector import ESTIMATE_QOS

    detector = node_process("detector")
    detector.wait_for_graph("detector", publishers=[topics.ESTIMATE],
                            subscribers=[topics.BOUNDARY])
    estimates = probe.collect(DamageEstimate, topics.ESTIMATE, ESTIMATE_QOS)
    points = probe.publisher(BoundaryPoint, topics.BOUNDARY, topics.BOUNDARY_QOS)
    probe.wait_for_subscribers(points)
    # points the scheduler can publish (confidence exactly 1, unconfirmed, a ramp's NaN),
    # on a loop the detector refuses: control_period 0, the message's default
    for index, (b, confidence, confirmed) in enumerate([(-2.0, 1.0, False),
                                                        (2.0, math.nan, True)]):
        a = -468.0 - 9.0 * b
        points.publish(BoundaryPoint(a=a, b=b, a_lower=a - 0.2, a_upper=a + 0.2,
                                     confidence_level=confidence, confirmed=confirmed,
                                     scenario="refused", index=index))
        assert probe.spin_until(lambda n=index + 1: any(e.points_used == n for e in estimates),
                                timeout=30.0), detector.log()[-2000:]
    assert "ignoring malformed boundary point" not in detector.log()
    assert [e.points_used for e in estimates] == [1, 2]
    for failed in estimates:
        assert failed.status == DamageEstimate.STATUS_FAILED
        assert failed.method == DamageEstimate.METHOD_MODEL_BASED
        assert "period" in failed.reason and "0" in failed.reason, failed.reason
        assert failed.reason in failed.summary and failed.scenario == "refused"
        assert math.isnan(failed.best_level) and not failed.damage_detected
    assert detector.running
    assert detector.interrupt(timeout=2.0) == 0
