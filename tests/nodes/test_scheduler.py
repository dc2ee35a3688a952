"""The scheduler node as its own process: graph, parameters, the amplitude cut, SIGINT.

The sweep is driven with hand-built ``sensor/sample`` messages, so the test
knows the first sample over ``amplitude_limit`` and checks that the
feedback is cut (FeedbackGains ``enabled=false``) exactly after it, that
the lease clears the controller up to the step a decision on the newest
sample could change, and that the services say what they did.
"""
from __future__ import annotations

import math

from rclpy.parameter import Parameter

from bifmorph_msgs.msg import FeedbackGains, LoopLease, SchedulerStatus, SensorSample
from bifmorph_msgs.srv import StartSweep, StopSweep
from bifmorph_nodes.ros import topics

from .node_probe import assert_rejected, assert_start_up_refused

H = 0.001
LIMIT = 0.3
#: Wall seconds for the scheduler to come up: its imports took 27-40 s on two
#: cores at load 25.
STARTUP_TIMEOUT = 60.0


def sample(step: int, w: float) -> SensorSample:
    return SensorSample(step=step, sim_time=step * H, displacement=w, slope=0.0,
                        sensor_location=0.5, control_period=H)


def test_scheduler_parameters_amplitude_cut_and_sigint(node_process, probe):
    scheduler = node_process("scheduler", params={
        "b_values": [0.0], "amplitude_limit": LIMIT, "on_limit": "abort", "gains_lead": 0})
    scheduler.wait_for_graph(
        "scheduler", publishers=[topics.GAINS, topics.BOUNDARY, topics.SCHEDULER_STATUS],
        subscribers=[topics.SENSOR, topics.PLANT_STATUS],
        services=[topics.START_SWEEP, topics.STOP_SWEEP, topics.RESET_SWEEP],
        timeout=STARTUP_TIMEOUT)
    gains = probe.collect(FeedbackGains, topics.GAINS, topics.LATCHED_QOS)
    statuses = probe.collect(SchedulerStatus, topics.SCHEDULER_STATUS, topics.LATCHED_QOS)
    samples = probe.publisher(SensorSample, topics.SENSOR, topics.LOOP_QOS)
    leases = probe.collect(LoopLease, topics.LEASE, topics.LATCHED_QOS)
    # stop with no sweep running says so (the .srv: true only when one was stopped)
    stopped = probe.call(StopSweep, topics.STOP_SWEEP, StopSweep.Request())
    assert not stopped.success
    assert stopped.message == "no sweep is running (phase idle): nothing to stop"

    empty = Parameter("b_values", Parameter.Type.DOUBLE_ARRAY, [])
    assert_rejected(probe.set_parameters("scheduler", empty)[0], "b_values must not be empty")
    assert_rejected(probe.set_one("scheduler", "b_values", [1.0, 0.0]),
                    "b_values must be strictly increasing, got [1.0, 0.0] (0 after 1)")
    assert_rejected(probe.set_one("scheduler", "b_values", [0.0, math.nan]),
                    "b_values[1] must be finite, got nan")
    assert_rejected(probe.set_one("scheduler", "strategy", "blind"),
                    "strategy must be one of margin, ramp; got 'blind'")
    assert_rejected(probe.set_one("scheduler", "a_start", math.inf), "a_start must be finite")
    assert_rejected(probe.set_one("scheduler", "amplitude_limit", -1.0),
                    "amplitude_limit must be > 0, got -1")
    assert_rejected(probe.set_one("scheduler", "beta", math.nan), "beta must be finite, got nan")
    assert_rejected(probe.set_one("scheduler", "gains_lead", -1), "gains_lead", "-1")
    assert probe.set_one("scheduler", "b_values", [0.0, 1.0]).successful
    assert probe.set_one("scheduler", "b_values", [0.0]).successful

    probe.wait_for_subscribers(samples)
    samples.publish(sample(0, 1e-4))  # autostart: the first probe's gains
    assert probe.spin_until(lambda: gains)
    assert gains[0].enabled and gains[0].b == 0.0 and gains[0].kick_samples > 0
    assert gains[0].apply_from_step == 1  # decided on sample 0 (gains_lead 0)
    # gains_lead 0: every sample the scheduler has analysed clears exactly the next one
    assert probe.spin_until(lambda: leases and leases[-1].answer_before == 1)
    assert leases[0].answer_before == 1  # the first lease: with the first sample
    assert leases[-1].gains_sequence == gains[0].sequence
    # a start during the sweep is refused, and says how to stop it
    refused = probe.call(StartSweep, topics.START_SWEEP, StartSweep.Request())
    assert not refused.success
    assert refused.message.startswith("a sweep is running (")
    assert f"call {topics.STOP_SWEEP} first" in refused.message
    for step, w in enumerate([1e-4, -0.2, 0.29, -0.299], start=1):
        samples.publish(sample(step, w))
    over = 5
    samples.publish(sample(over, -0.31))  # the first sample over the limit
    samples.publish(sample(over + 1, 0.35))
    assert probe.spin_until(lambda: any(s.phase == SchedulerStatus.PHASE_ABORTED
                                        for s in statuses))
    probe.spin_for(0.3)
    assert [g.enabled for g in gains] == [True, False]  # one cut, and only after the limit
    assert gains[1].apply_from_step == over + 1  # answers the next sample (gains_lead 0)
    assert gains[1].sequence == gains[0].sequence + 1
    assert probe.spin_until(
        lambda: "|w| = 0.31 reached the limit 0.3: feedback cut" in scheduler.log())
    assert probe.spin_until(lambda: leases[-1].answer_before == over + 2)
    assert leases[-1].gains_sequence == gains[1].sequence
    stopped = probe.call(StopSweep, topics.STOP_SWEEP, StopSweep.Request())
    assert (stopped.success, stopped.message) == (
        False, "no sweep is running (phase aborted): nothing to stop")
    # a finished sweep may be started again
    started = probe.call(StartSweep, topics.START_SWEEP, StartSweep.Request())
    assert started.success and started.message == "sweep started over b = [0.0]"
    stopped = probe.call(StopSweep, topics.STOP_SWEEP, StopSweep.Request())
    assert stopped.success and stopped.message.startswith("sweep stopped in phase ")

    assert scheduler.running
    assert scheduler.interrupt(timeout=10.0) == 0


def test_scheduler_refuses_bad_start_up_parameters(ros_domain_id):
    assert_start_up_refused("scheduler", [
        ({"b_values": [2.0, 1.0]}, ["b_values must be strictly increasing, got [2.0, 1.0]"]),
        ({"strategy": "blind"}, ["strategy must be one of margin, ramp; got 'blind'"]),
    ], ros_domain_id)
