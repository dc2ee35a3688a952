"""The controller node as its own process: graph, parameters, bad messages, limits, SIGINT.

Forces are checked against ``f = a w`` computed here; the safety answers
(zero force with LAW_CUT / LAW_REJECTED_INPUT, no answer to an old sample,
saturation at the limit) are exact values only the protections produce.
"""
from __future__ import annotations

import math

from rclpy.serialization import serialize_message

from bifmorph_msgs.msg import ActuatorCommand, FeedbackGains, LoopLease, SensorSample
from bifmorph_nodes.ros import topics

from .node_probe import assert_rejected, assert_start_up_refused

A = -100.0
FORCE_LIMIT = 1.5


def sample(step: int, w: float, slope: float = 0.0) -> SensorSample:
    return SensorSample(step=step, sim_time=step * 1e-3, displacement=w, slope=slope,
                        sensor_location=0.5, control_period=1e-3)


def test_controller_parameters_messages_limits_and_sigint(node_process, probe):
    controller = node_process("controller", params={"a": A, "force_limit": FORCE_LIMIT})
    controller.wait_for_graph("controller", publishers=[topics.COMMAND],
                              subscribers=[topics.SENSOR, topics.GAINS])
    commands = probe.collect(ActuatorCommand, topics.COMMAND, topics.LOOP_QOS)
    samples = probe.publisher(SensorSample, topics.SENSOR, topics.LOOP_QOS)
    gains = probe.publisher(FeedbackGains, topics.GAINS, topics.LATCHED_QOS)
    probe.wait_for_subscribers(samples)

    def answer(msg: SensorSample) -> ActuatorCommand:
        count = len(commands)
        samples.publish(msg)

        def answers():
            return [c for c in commands[count:] if c.step == msg.step]
        assert probe.spin_until(answers), f"no answer to step {msg.step}"
        return answers()[0]

    # run-time parameters: refused with the parameter, the value and what is allowed
    assert_rejected(probe.set_one("controller", "a", math.nan), "a must be finite, got nan")
    assert_rejected(probe.set_one("controller", "b", math.inf), "b must be finite, got inf")
    assert_rejected(probe.set_one("controller", "force_limit", -1.0),
                    "force_limit must be > 0 (inf for no limit), got -1.0")
    assert_rejected(probe.set_one("controller", "displacement_limit", 0.0),
                    "displacement_limit must lie in (0, inf], got 0")
    assert_rejected(probe.set_one("controller", "displacement_limit", math.nan),
                    "displacement_limit", "nan")
    assert_rejected(probe.set_one("controller", "cubic_output", 2), "cubic_output", "2")
    assert_rejected(probe.set_one("controller", "beta", "large"),
                    "beta must be of type float, got 'large'")
    # ... and the node kept its gains: f = a w
    first = answer(sample(1, 0.01))
    assert (first.step, first.force, first.law) == (1, A * 0.01, ActuatorCommand.LAW_FEEDBACK)
    assert not first.saturated and first.a == A
    assert probe.set_one("controller", "b", 0.0).successful  # a valid change still succeeds

    # saturation at force_limit and the hard |w| cut at displacement_limit (0.5)
    saturated = answer(sample(2, 0.1))
    assert (saturated.force, saturated.requested_force, saturated.saturated) == (
        -FORCE_LIMIT, A * 0.1, True)
    cut = answer(sample(3, 0.6))
    assert (cut.force, cut.law) == (0.0, ActuatorCommand.LAW_CUT)

    # non-finite samples never reach the actuator
    for step, w, slope in ((4, math.nan, 0.0), (5, 0.01, math.inf), (6, -math.inf, 0.0)):
        rejected = answer(sample(step, w, slope))
        assert (rejected.step, rejected.force, rejected.law) == (
            step, 0.0, ActuatorCommand.LAW_REJECTED_INPUT)

    # bytes too short for a SensorSample (the controller takes the topic serialized) are
    # counted, not answered
    samples.publish(serialize_message(sample(7, 0.01))[:40])

    # an old or repeated sample is not answered (it would be f = a w, LAW_FEEDBACK)
    samples.publish(sample(3, 0.01))
    samples.publish(sample(6, 0.01))
    after = answer(sample(7, 0.01))
    assert after.force == A * 0.01
    assert not [c for c in commands
                if c.step in (3, 6) and c.law == ActuatorCommand.LAW_FEEDBACK]

    # bad gains are rejected and the previous gains kept; good ones switch
    gains.publish(FeedbackGains(sequence=5, a=math.nan, enabled=True))
    assert probe.spin_until(lambda: "gains #5 rejected, keeping the previous gains: "
                            "a must be finite, got nan" in controller.log())
    kept = answer(sample(8, 0.01))
    assert (kept.force, kept.a, kept.gains_sequence) == (A * 0.01, A, 0)
    gains.publish(FeedbackGains(sequence=6, a=-20.0, force_limit=0.0, enabled=True))
    step = 9
    while (switched := answer(sample(step, 0.01))).gains_sequence != 6:  # gains in transit
        assert switched.force == A * 0.01 and step < 100
        step += 1
    assert switched.force == -20.0 * 0.01 and switched.a == -20.0

    assert controller.running
    assert controller.interrupt(timeout=2.0) == 0
    assert "controller stopping: 1 malformed and 3 non-finite samples" in controller.log()


def test_controller_answers_only_inside_the_lease_and_without_it_once_its_writer_left(
        node_process, probe):
    controller = node_process("controller", params={"a": A, "wait_for_lease": True})
    controller.wait_for_graph("controller", publishers=[topics.COMMAND],
                              subscribers=[topics.SENSOR, topics.GAINS, topics.LEASE],
                              timeout=60.0)
    commands = probe.collect(ActuatorCommand, topics.COMMAND, topics.LOOP_QOS)
    samples = probe.publisher(SensorSample, topics.SENSOR, topics.LOOP_QOS)
    leases = probe.publisher(LoopLease, topics.LEASE, topics.LATCHED_QOS)
    gains = probe.publisher(FeedbackGains, topics.GAINS, topics.LATCHED_QOS)
    probe.wait_for_subscribers(samples)
    probe.wait_for_subscribers(leases)

    samples.publish(sample(0, 0.01))
    probe.spin_for(0.5)
    assert not commands  # waits for the first lease
    leases.publish(LoopLease(answer_before=2, gains_sequence=0))
    assert probe.spin_until(lambda: [c.step for c in commands] == [0])
    samples.publish(sample(1, 0.01))
    samples.publish(sample(2, 0.01))  # past the bound: held
    assert probe.spin_until(lambda: len(commands) == 2)
    probe.spin_for(0.5)
    assert [c.step for c in commands] == [0, 1]
    # the bound moves, but the gains it names are not here yet
    leases.publish(LoopLease(answer_before=10, gains_sequence=1))
    probe.spin_for(0.5)
    assert len(commands) == 2
    gains.publish(FeedbackGains(sequence=1, a=-20.0, enabled=True, apply_from_step=2))
    assert probe.spin_until(lambda: len(commands) == 3)
    assert (commands[2].step, commands[2].force, commands[2].gains_sequence) == (
        2, -20.0 * 0.01, 1)
    # the lease's writer is gone (a scheduler that died): every sample is answered
    samples.publish(sample(10, 0.01))
    probe.spin_for(0.5)
    assert len(commands) == 3
    probe.node.destroy_publisher(leases)
    assert probe.spin_until(lambda: len(commands) == 4)
    assert commands[3].step == 10
    assert probe.spin_until(lambda: "the scheduler's lease writer left the graph: answering "
                            "every sample with the last gains" in controller.log())
    assert controller.interrupt(timeout=10.0) == 0


def test_controller_refuses_bad_start_up_parameters(ros_domain_id):
    assert_start_up_refused("controller", [
        ({"a": math.nan}, ["a must be finite, got nan"]),
        ({"displacement_limit": 0.0}, ["displacement_limit must lie in (0, inf], got 0"]),
    ], ros_domain_id)
