"""The plant's real-time mode and its damage-scenario service.

Real time: samples follow the wall clock at ``real_time_factor / h`` per
second whether or not the controller keeps up; a sample whose command has not
arrived by the next tick is counted late (the newest command is held).
The service swaps the panel's damage (and sensor/actuator positions) on a
running plant, validated like the parameters.
"""
from __future__ import annotations

import math
import time

from bifmorph_msgs.msg import ActuatorCommand, DamageRegion, PlantStatus, SensorSample
from bifmorph_msgs.srv import SetDamageScenario
from bifmorph_nodes.ros import topics

H = 0.001
#: 0.05 tau per wall second at h = 0.001: 50 samples per second.
REAL_TIME = {"mode": "real_time", "real_time_factor": 0.05, "control_period": H,
             "status_period": 0.01}
RATE = REAL_TIME["real_time_factor"] / H


def test_real_time_mode_paces_by_the_wall_clock_and_counts_late_commands(node_process, probe):
    plant = node_process("plant", params=REAL_TIME)
    plant.wait_for_graph("plant", publishers=[topics.SENSOR], subscribers=[topics.COMMAND])
    samples = probe.collect(SensorSample, topics.SENSOR, topics.LOOP_QOS)
    statuses = probe.collect(PlantStatus, topics.PLANT_STATUS, topics.LATCHED_QOS)
    commands = probe.publisher(ActuatorCommand, topics.COMMAND, topics.LOOP_QOS)
    probe.wait_for_subscribers(commands)
    assert probe.spin_until(lambda: samples)
    # nobody answers: the plant keeps its pace, every sample counts late
    start, first = time.monotonic(), samples[-1].step
    probe.spin_for(3.0)
    rate = (samples[-1].step - first) / (time.monotonic() - start)
    assert 0.6 * RATE < rate < 1.3 * RATE, rate
    late = statuses[-1].late_commands
    assert late >= 0.9 * (statuses[-1].step - 1)
    assert statuses[-1].mode == PlantStatus.MODE_REAL_TIME
    # answering each sample as it comes: the late count almost stops growing
    answered = set()

    def answer_all() -> bool:
        for sample in samples[-5:]:
            if sample.step not in answered:
                answered.add(sample.step)
                commands.publish(ActuatorCommand(step=sample.step, force=0.0))
        return False

    before, steps_before = statuses[-1].late_commands, statuses[-1].step
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:
        answer_all()
        probe.spin_for(0.005)
    steps = statuses[-1].step - steps_before
    assert steps > 0.5 * 3.0 * RATE
    assert statuses[-1].late_commands - before < 0.5 * steps
    assert plant.interrupt() == 0


def test_damage_scenario_service_swaps_the_panel_and_rejects_bad_regions(node_process, probe):
    plant = node_process("plant", params={"control_period": H, "status_period": H})
    plant.wait_for_graph("plant", services=[topics.SET_DAMAGE_SCENARIO], timeout=60.0)
    statuses = probe.collect(PlantStatus, topics.PLANT_STATUS, topics.LATCHED_QOS)
    request = SetDamageScenario.Request(
        scenario="mid10", regions=[DamageRegion(location=0.5, width=0.0125, level=0.1)],
        sensor_location=math.nan, actuator_location=math.nan)
    response = probe.call(SetDamageScenario, topics.SET_DAMAGE_SCENARIO, request)
    assert response.success, response.message
    assert "10% at x=0.5" in response.message
    assert probe.spin_until(lambda: statuses and statuses[-1].scenario == "mid10")
    bad = SetDamageScenario.Request(
        scenario="bad", regions=[DamageRegion(location=0.5, width=0.0125, level=1.5)],
        sensor_location=math.nan, actuator_location=math.nan)
    response = probe.call(SetDamageScenario, topics.SET_DAMAGE_SCENARIO, bad)
    assert not response.success
    assert "damage level must lie in [0, 1), got 1.5" in response.message
    moved = SetDamageScenario.Request(scenario="moved", regions=[], sensor_location=1.2,
                                      actuator_location=math.nan)
    response = probe.call(SetDamageScenario, topics.SET_DAMAGE_SCENARIO, moved)
    assert not response.success and "x_s (sensor_location) must lie in (0, 1), got 1.2" in \
        response.message
    # the fields a request leaves unset keep their values (x_s, x_a stay 0.5)
    healthy = SetDamageScenario.Request(scenario="healthy")
    response = probe.call(SetDamageScenario, topics.SET_DAMAGE_SCENARIO, healthy)
    assert response.success, response.message
    assert response.message == "scenario 'healthy': damage none"
    assert probe.spin_until(lambda: statuses[-1].scenario == "healthy")
    assert plant.interrupt(timeout=10.0) == 0
