"""The detector node as its own process: graph, parameters, a malformed point, SIGINT.

Its estimates (and their recovery after a crash) are tested in
``tests/faults/test_faults.py``.
"""
from __future__ import annotations

import math

from bifmorph_msgs.msg import BoundaryPoint
from bifmorph_nodes import topics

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
