"""Killed nodes (SIGKILL, no goodbye): the plant goes safe, the detector recovers.

The recorder killed mid-recording is covered by
``tests/bag/test_bag_recorder.py::test_sigkill_leaves_everything_but_the_last_chunk``
(``bifmorph bag info --recover`` reads every complete chunk).
"""
from __future__ import annotations

import time

from bifmorph_msgs.msg import BoundaryPoint, DamageEstimate, PlantStatus
from bifmorph_nodes.cli.demo import predicted_points
from bifmorph_nodes.nodes.detector import ESTIMATE_QOS
from bifmorph_nodes.ros import topics

H = 0.001
COMMAND_TIMEOUT = 1.0
#: Wall time allowed beyond the timeout: the watchdog looks every 0.05 s, and the
#: status crosses DDS on a loaded 2-core machine.
SAFE_MARGIN = 1.5
#: Wall seconds for a restarted node to reach the graph (the default wait is 15 s).
RESTART_DISCOVERY_TIMEOUT = 45.0


def test_killed_controller_makes_the_plant_safe_and_a_restart_resumes(node_process, probe):
    statuses = probe.collect(PlantStatus, topics.PLANT_STATUS, topics.LATCHED_QOS)
    points = probe.collect(BoundaryPoint, topics.BOUNDARY, topics.BOUNDARY_QOS)
    plant = node_process("plant", params={"control_period": H,
                                          "command_timeout": COMMAND_TIMEOUT})
    scheduler = node_process("scheduler", params={"b_values": [0.0]})
    controller = node_process("controller")
    plant.wait_for_graph("plant", publishers=[topics.SENSOR, topics.PLANT_STATUS],
                         subscribers=[topics.COMMAND])
    scheduler.wait_for_graph("scheduler", publishers=[topics.GAINS],
                             subscribers=[topics.SENSOR, topics.PLANT_STATUS])
    controller.wait_for_graph("controller", publishers=[topics.COMMAND],
                              subscribers=[topics.SENSOR, topics.GAINS])
    assert probe.spin_until(lambda: statuses and statuses[-1].step >= 300, timeout=60.0), \
        "the loop did not run"
    assert all(s.state == PlantStatus.STATE_RUNNING for s in statuses)

    assert controller.kill() == -9
    killed = time.monotonic()
    assert not points, "the sweep ended before the controller was killed"
    assert probe.spin_until(lambda: statuses[-1].state == PlantStatus.STATE_SAFE,
                            timeout=COMMAND_TIMEOUT + 10.0), "the plant never went safe"
    went_safe = time.monotonic() - killed
    assert went_safe < COMMAND_TIMEOUT + SAFE_MARGIN, went_safe
    safe = statuses[-1]
    assert f"no actuator command for sample {safe.step}" in safe.fault
    assert f"(timeout {COMMAND_TIMEOUT:g} s): SAFE, zero force" in safe.fault

    # a restart after SIGKILL can take longer to reach the graph than a first start:
    # measured once in a full suite run, the new controller had logged "ready" and was
    # still not on the graph after 15 s (alone: under 5 s, 3 of 3)
    node_process("controller").wait_for_graph("controller", publishers=[topics.COMMAND],
                                              timeout=RESTART_DISCOVERY_TIMEOUT)
    assert probe.spin_until(lambda: statuses[-1].state == PlantStatus.STATE_RUNNING,
                            timeout=30.0), "the plant did not resume"
    assert statuses[-1].fault == "" and statuses[-1].step > safe.step
    restarted_b = ("plant running again: restarting the current b",
                   "[recovering] b=0: restarting after a plant fault")
    assert probe.spin_until(lambda: all(line in scheduler.log() for line in restarted_b),
                            timeout=20.0), scheduler.log()
    # the restarted b ends in its boundary point, where the same sampled loop predicts it
    assert probe.spin_until(lambda: points, timeout=120.0), scheduler.log()[-3000:]
    predicted = predicted_points((), [0.0], H)[0]
    assert points[0].b == 0.0 and points[0].confirmed
    assert abs(points[0].a - predicted) / abs(predicted) < 0.005, (points[0].a, predicted)
    assert plant.interrupt() == 0 and scheduler.interrupt() == 0


def point(index: int, b: float, a: float) -> BoundaryPoint:
    return BoundaryPoint(kind=BoundaryPoint.KIND_HOPF, a=a, b=b, a_lower=a - 1.0,
                         a_upper=a + 1.0, confidence_level=0.95, frequency=31.0,
                         amplitude=0.06, subcritical=True, scenario="mid10",
                         control_period=H, sensor_location=0.5, actuator_location=0.5,
                         index=index)


def test_killed_detector_recovers_every_point_and_publishes_the_same_estimate(
        node_process, probe):
    points = probe.publisher(BoundaryPoint, topics.BOUNDARY, topics.BOUNDARY_QOS)
    for msg in (point(0, -2.0, -418.0), point(1, 2.0, -425.0)):
        points.publish(msg)  # transient local: kept for every detector that joins
    estimates = probe.collect(DamageEstimate, topics.ESTIMATE, ESTIMATE_QOS)

    def model_based_estimate(start: int) -> DamageEstimate:
        """The first model-based estimate from both points received after ``start``."""
        def found():
            return [e for e in estimates[start:] if e.points_used == 2
                    and e.method == DamageEstimate.METHOD_MODEL_BASED]
        assert probe.spin_until(found, timeout=60.0), "no estimate from both points"
        return found()[0]

    detector = node_process("detector")
    detector.wait_for_graph("detector", subscribers=[topics.BOUNDARY])
    before = model_based_estimate(0)
    assert detector.kill() == -9
    received = len(estimates)
    restarted = node_process("detector")
    restarted.wait_for_graph("detector", subscribers=[topics.BOUNDARY],
                             timeout=RESTART_DISCOVERY_TIMEOUT)
    after = model_based_estimate(received)
    assert "point 2: b = 2, a = -425.000" in restarted.log()
    for field in ("method", "scenario", "locations", "levels", "level_std", "identifiable",
                  "best_location", "best_location_std", "best_level", "best_level_std",
                  "identifiable_set", "damage_detected", "low_confidence", "residual",
                  "points_used", "summary"):
        assert getattr(after, field) == getattr(before, field), field
    assert after.scenario == "mid10" and after.damage_detected
    assert restarted.interrupt() == 0
