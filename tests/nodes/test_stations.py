"""Stations (issue 15) through the plant and controller nodes, each its own process.

The plant takes a list of collocated sensor/actuator stations and moves to the
one a command names before applying its force: the next sample is read there,
and the panel's response is the core plant's with both at that station. The
controller closes the loop at the station its gains name; a sample from
another station gets zero force and the move (LAW_MOVING).
"""
from __future__ import annotations

from bifmorph_msgs.msg import ActuatorCommand, FeedbackGains, SensorSample
from bifmorph_nodes.core.loop.sampled_plant import SampledPlant
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters
from bifmorph_nodes.ros import topics

from .node_probe import assert_start_up_refused
from .test_plant import start_plant

H = 0.001
#: A force that moves the panel well above round-off in one step (W/h ~4e-4 at x_a).
FORCE = 10.0


def command(step: int, force: float, station: float) -> ActuatorCommand:
    return ActuatorCommand(step=step, force=force, requested_force=force,
                           station_position=station)


def test_the_plant_moves_to_the_station_a_command_names(node_process, probe):
    plant, samples, statuses, commands = start_plant(node_process, probe,
                                                     stations=[0.25, 0.5])
    assert (samples[0].station_position, samples[0].sensor_location) == (0.5, 0.5)
    commands.publish(command(0, FORCE, 0.25))
    assert probe.spin_until(lambda: samples[-1].step == 1)
    moved = samples[-1]
    assert (moved.station_position, moved.sensor_location) == (0.25, 0.25)
    # from rest, the push acted at x = 1/4 and the sensor reads x = 1/4
    at_quarter = SampledPlant(PanelModel(PanelParameters(sensor_location=0.25,
                                                         actuator_location=0.25)), H)
    at_quarter.advance(FORCE)
    assert abs(moved.displacement - at_quarter.read()[0]) <= 1e-9 * abs(moved.displacement)
    # a command naming no station is rejected: zero force, no move
    commands.publish(command(1, FORCE, 0.3))
    assert probe.spin_until(lambda: samples[-1].step == 2)
    assert samples[-1].station_position == 0.25
    assert probe.spin_until(lambda: statuses and statuses[-1].step >= 2)
    assert statuses[-1].rejected_commands == 1
    assert "station x=0.5 -> x=0.25 at sample 0" in plant.log()
    assert plant.interrupt(timeout=2.0) == 0


def test_the_plant_refuses_bad_stations_by_name(ros_domain_id):
    assert_start_up_refused("plant", [
        ({"stations": [0.5, 0.25]}, ["stations must be strictly increasing, got [0.5, 0.25]"]),
        ({"stations": [0.0, 0.5]}, ["stations[0] must lie in (0, 1), got 0"]),
        ({"stations": [0.25]}, ["actuator_location must be one of the stations [0.25]",
                                "got 0.5"]),
    ], ros_domain_id)


def test_the_controller_closes_the_loop_at_the_gains_station(node_process, probe):
    a = -100.0
    controller = node_process("controller", params={"a": a})
    controller.wait_for_graph("controller", publishers=[topics.COMMAND],
                              subscribers=[topics.SENSOR, topics.GAINS])
    commands = probe.collect(ActuatorCommand, topics.COMMAND, topics.LOOP_QOS)
    samples = probe.publisher(SensorSample, topics.SENSOR, topics.LOOP_QOS)
    gains = probe.publisher(FeedbackGains, topics.GAINS, topics.LATCHED_QOS)
    probe.wait_for_subscribers(samples)
    probe.wait_for_subscribers(gains)

    def answer(step: int, station: float) -> ActuatorCommand:
        samples.publish(SensorSample(step=step, displacement=0.01, station_position=station,
                                     sensor_location=station, control_period=H))
        assert probe.spin_until(lambda: commands and commands[-1].step == step)
        return commands[-1]

    first = answer(1, 0.5)  # no station in the gains: the sample's
    assert (first.law, first.station_position, first.force) == (
        ActuatorCommand.LAW_FEEDBACK, 0.5, a * 0.01)
    gains.publish(FeedbackGains(sequence=1, a=a, enabled=True, station_position=0.25))
    steps = iter(range(2, 1000))  # a new sample each time: a repeated one gets its old answer
    assert probe.spin_until(lambda: answer(next(steps), 0.5).law == ActuatorCommand.LAW_MOVING)
    moving = commands[-1]
    assert (moving.force, moving.station_position) == (0.0, 0.25)
    there = answer(moving.step + 1, 0.25)
    assert (there.law, there.station_position, there.force) == (
        ActuatorCommand.LAW_FEEDBACK, 0.25, a * 0.01)
    assert controller.interrupt(timeout=2.0) == 0
