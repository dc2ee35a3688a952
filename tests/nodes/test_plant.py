"""The plant node as its own process: graph, parameters, bad commands, the trip, SIGINT.

The test answers the plant's samples itself (lockstep), so it knows exactly
which commands were stale or non-finite and checks the counts and states
the plant reports on ``plant/status``.
"""
from __future__ import annotations

import math

import numpy as np
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message

from bifmorph_msgs.msg import ActuatorCommand, PlantStatus, SensorSample
from bifmorph_nodes.core.loop.sampled_plant import SampledPlant
from bifmorph_nodes.core.models.panel import PanelModel
from bifmorph_nodes.ros import topics

from .node_probe import assert_rejected, assert_start_up_refused

#: h where the physics does not matter (the tests only count and trip).
H = 0.001
#: Samples the trip test follows after the trip.
STEPS = 40
FAST = {"control_period": H, "status_period": H, "command_timeout": 60.0}


def command(step: int, force: float) -> ActuatorCommand:
    return ActuatorCommand(step=step, force=force, requested_force=force)


def start_plant(node_process, probe, **params):
    plant = node_process("plant", params={**FAST, **params})
    plant.wait_for_graph(
        "plant", publishers=[topics.SENSOR, topics.CLOCK, topics.PLANT_STATUS, topics.SHAPE],
        subscribers=[topics.COMMAND], services=[topics.SET_DAMAGE_SCENARIO])
    samples = probe.collect(SensorSample, topics.SENSOR, topics.LOOP_QOS)
    statuses = probe.collect(PlantStatus, topics.PLANT_STATUS, topics.LATCHED_QOS)
    commands = probe.publisher(ActuatorCommand, topics.COMMAND, topics.LOOP_QOS)
    probe.wait_for_subscribers(commands)
    assert probe.spin_until(lambda: samples), "the plant published no first sample"
    assert samples[0].step == 0
    return plant, samples, statuses, commands


def test_plant_parameters_stale_and_non_finite_commands_and_sigint(node_process, probe):
    plant, samples, statuses, commands = start_plant(node_process, probe)

    # run-time parameters: refused with the parameter, the value and what is allowed
    for name, value, fragments in [
        ("flow_velocity", -1.0, ["flow_velocity", "-1.0", "0.0"]),
        ("mass_ratio", -0.01, ["mass_ratio", "-0.01", "0.0"]),
        # (0, 1) is open at both ends: no ROS range, the core's message
        ("sensor_location", 1.5, ["x_s (sensor_location) must lie in (0, 1), got 1.5"]),
        ("actuator_location", 0.0, ["x_a (actuator_location) must lie in (0, 1), got 0"]),
        ("sensor_location", 1.0, ["x_s (sensor_location) must lie in (0, 1), got 1"]),
        ("hard_displacement_limit", 0.0, ["hard_displacement_limit must lie in (0,", "got 0"]),
        ("hard_displacement_limit", -1.0,
         ["hard_displacement_limit must lie in (0, inf], got -1"]),
        ("command_timeout", 0.0, ["command_timeout must lie in (0,", "got 0"]),
        ("damage_levels", [0.1], ["damage_locations[0] = 0, damage_widths[0] = 0.0125, "
                                  "damage_levels[0] = 0.1): damage location must lie in "
                                  "(0, 1), got 0"]),
        ("sections", 40, ["sections", "read-only"]),
        ("control_period", 0.002, ["control_period", "read-only"]),
        ("model", "beam", ["model", "read-only"]),
    ]:
        assert_rejected(probe.set_one("plant", name, value), *fragments)
    # damage level outside [0, 1) and regions outside the panel, set together
    bad_level = probe.set_atomically("plant", Parameter("damage_locations", value=[0.5]),
                                     Parameter("damage_levels", value=[1.2]))
    bad_region = probe.set_atomically("plant", Parameter("damage_locations", value=[0.995]),
                                      Parameter("damage_levels", value=[0.1]))
    assert_rejected(bad_level, "damage_levels[0] = 1.2",
                    "damage level must lie in [0, 1), got 1.2")
    assert_rejected(bad_region, "damage region 0", "must lie inside the panel [0, 1]")
    assert_rejected(probe.set_atomically("plant", Parameter("damage_locations", value=[0.3, 0.6])),
                    "damage_locations, damage_widths and damage_levels must have the same "
                    "length, got 2, 1, 1")
    damaged = probe.set_atomically("plant", Parameter("damage_locations", value=[0.5]),
                                   Parameter("damage_levels", value=[0.1]))
    assert damaged.successful  # a valid change still succeeds
    assert probe.spin_until(lambda: "plant model changed: damage=10% at x=0.5" in plant.log())

    def answered(cmd: ActuatorCommand) -> SensorSample:
        commands.publish(cmd)
        assert probe.spin_until(lambda: samples[-1].step > cmd.step), f"no sample after {cmd}"
        return samples[-1]

    # a command answering the wrong step is discarded (no new sample) and counted, and so
    # are bytes too short for an ActuatorCommand (the plant takes the topic serialized)
    commands.publish(command(7, 5.0))
    commands.publish(serialize_message(command(0, 5.0))[:30])
    commands.publish(command(0, math.nan))  # the right step, but not finite: zero force
    assert probe.spin_until(lambda: samples[-1].step >= 1)
    by_step = {s.step: s for s in samples}
    assert sorted(by_step) == [0, 1]
    assert by_step[1].displacement == 0.0 and by_step[1].slope == 0.0  # zero force from rest
    answered(command(1, 0.0))
    assert probe.spin_until(lambda: statuses and statuses[-1].step >= 2)
    status = statuses[-1]
    assert (status.stale_commands, status.rejected_commands) == (1, 2)
    assert status.state == PlantStatus.STATE_RUNNING and status.fault == ""
    assert status.mode == PlantStatus.MODE_LOCKSTEP

    assert plant.running
    assert plant.interrupt(timeout=2.0) == 0


def test_an_unanswered_sample_is_said_again_until_its_answer_comes(node_process, probe):
    """A lost sample or answer costs one repeat (~0.2 s), not a fault.

    Reliable DDS would repair the loss only at its next heartbeat, after the
    command timeout; the controller answers a repeated step with the same command.
    """
    plant, samples, statuses, commands = start_plant(node_process, probe, command_timeout=5.0)
    for step in range(3):
        assert probe.spin_until(lambda step=step: samples[-1].step == step)
        commands.publish(command(step, 0.1))
    assert probe.spin_until(lambda: samples[-1].step == 3)
    seen = len(samples)
    # sample 3 goes unanswered, as if it or its command were lost on the way
    assert probe.spin_until(lambda: len(samples) >= seen + 2, timeout=3.0), "no repeat"
    original = samples[seen - 1]
    for repeat in samples[seen:]:
        assert (repeat.step, repeat.displacement, repeat.slope) == \
            (3, original.displacement, original.slope)
    assert probe.spin_until(lambda: "no answer to sample 3" in plant.log())
    commands.publish(command(3, 0.1))
    assert probe.spin_until(lambda: samples[-1].step == 4)
    assert probe.spin_until(lambda: statuses[-1].step >= 4)
    assert statuses[-1].state == PlantStatus.STATE_RUNNING and statuses[-1].fault == ""
    assert statuses[-1].stale_commands == 0
    assert plant.interrupt(timeout=2.0) == 0


def test_plant_trips_above_the_hard_displacement_limit(node_process, probe):
    limit = 1e-5  # one step of force 10 at x_a moves the panel ~4e-4 there
    plant, samples, statuses, commands = start_plant(
        node_process, probe, hard_displacement_limit=limit)
    commands.publish(command(0, 10.0))
    assert probe.spin_until(lambda: any(s.state == PlantStatus.STATE_TRIPPED for s in statuses))
    tripped = next(s for s in statuses if s.state == PlantStatus.STATE_TRIPPED)
    assert tripped.step == 1 and tripped.max_abs_displacement > limit
    assert "exceeded the hard limit 1e-05" in tripped.fault
    assert all(s.state == PlantStatus.STATE_RUNNING for s in statuses[:statuses.index(tripped)])
    # tripped for good: further forces are cut, the panel rings down on its own,
    # sample for sample as the core plant does after one push and zero force
    for step in range(1, STEPS):
        assert probe.spin_until(lambda step=step: samples[-1].step == step)
        commands.publish(command(step, 10.0))
    # the status and the last sample travel on two topics: either may arrive first
    assert probe.spin_until(lambda: statuses[-1].step >= STEPS and samples[-1].step >= STEPS)
    assert statuses[-1].state == PlantStatus.STATE_TRIPPED
    ring_down = SampledPlant(PanelModel(), H)
    expected = []
    for force in [10.0] + [0.0] * (STEPS - 1):
        ring_down.advance(force)
        expected.append(ring_down.read()[0])
    by_step = {s.step: s.displacement for s in samples}
    got = [by_step[k] for k in range(1, STEPS + 1)]
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-15)
    assert statuses[-1].max_abs_displacement == ring_down.max_abs_displacement
    assert "TRIPPED" in plant.log()
    assert plant.interrupt(timeout=2.0) == 0


def test_plant_refuses_bad_start_up_parameters(ros_domain_id):
    assert_start_up_refused("plant", [
        ({"sections": 3}, ["sections", "3", "Min: 4"]),
        ({"sections": 4.5}, ["sections must be of type int, got 4.5"]),
        ({"model": "beam"}, ["model must be one of panel; got 'beam'"]),
    ], ros_domain_id)


def test_plant_accepts_two_damage_regions_given_at_start_up(node_process, probe):
    """The three damage lists are only consistent together: checked once all are declared."""
    plant = node_process("plant", params={
        **FAST, "damage_locations": [0.3, 0.6], "damage_widths": [0.0125, 0.025],
        "damage_levels": [0.1, 0.2]})
    plant.wait_for_graph("plant", publishers=[topics.SENSOR])
    ready = "damage=10% at x=0.3 (width 0.0125), 20% at x=0.6 (width 0.025)"
    assert probe.spin_until(lambda: ready in plant.log()), plant.log()
    assert plant.interrupt(timeout=2.0) == 0
