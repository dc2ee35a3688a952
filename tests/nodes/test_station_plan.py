"""A plan of two (station, b) entries through the loop's three nodes, each its own process.

The plant has two collocated stations, x = 1/2 and the next node x = 0.5125;
the scheduler's plan sweeps b = 0 at each. Their sampled-loop Hopf points
(h = 0.001) lie 4.7 % apart, so a point measured at the wrong station, or
tagged with the wrong one, misses its station's prediction by far more than
the plan's tolerance. Every point must say its station and its kind, and the
plant must have moved between the two legs.
"""
from __future__ import annotations

import pytest

from bifmorph_msgs.msg import BoundaryPoint, SchedulerStatus
from bifmorph_nodes.core.analysis.boundary import hopf_point
from bifmorph_nodes.core.analysis.stability import SampledLoop
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters
from bifmorph_nodes.ros import topics
from bifmorph_nodes.tools.launcher import config_path

PERIOD = 0.001
STATIONS = [0.5, 0.5125]
#: Relative bracket width asked of each point: five times the default (a short run; the
#: sweep's fallback ramp step, 1 %, must stay larger).
TOLERANCE = 5e-3
#: The plant's SAFE state after its command timeout is the answer to a loop that stalls
#: in wall time; a loaded machine stalls now and then (tests/e2e/test_determinism.py).
COMMAND_TIMEOUT = 30.0

pytestmark = [pytest.mark.timeout(400), pytest.mark.slow]


def predicted_hopf(station: float) -> float:
    panel = PanelModel(PanelParameters(sensor_location=station, actuator_location=station))
    return hopf_point(panel, 0.0, SampledLoop(PERIOD, hold="integrator")).a


def test_a_two_station_plan_gives_points_tagged_with_their_station(node_process, probe):
    points = probe.collect(BoundaryPoint, topics.BOUNDARY, topics.BOUNDARY_QOS)
    statuses = probe.collect(SchedulerStatus, topics.SCHEDULER_STATUS, topics.LATCHED_QOS)
    defaults = config_path("bifmorph.yaml")
    scheduler = node_process("scheduler", params_file=defaults, params={
        "scheduler:b_values": [0.0, 0.0], "scheduler:stations": STATIONS,
        "scheduler:tolerance": TOLERANCE})
    node_process("controller", params_file=defaults,
                 params={"controller:wait_for_lease": True})
    plant = node_process("plant", params_file=defaults, params={
        "plant:control_period": PERIOD, "plant:command_timeout": COMMAND_TIMEOUT,
        "plant:stations": STATIONS})
    assert probe.spin_until(lambda: len(points) == len(STATIONS) or not scheduler.running or any(
        s.phase == SchedulerStatus.PHASE_ABORTED for s in statuses), timeout=360.0), \
        scheduler.log()[-3000:]
    assert [p.station_position for p in points] == STATIONS, scheduler.log()[-3000:]
    for point, station in zip(points, STATIONS, strict=True):
        assert point.kind == BoundaryPoint.KIND_HOPF
        assert point.sensor_location == point.actuator_location == station
        predicted = predicted_hopf(station)
        assert abs(point.a - predicted) <= 2 * TOLERANCE * abs(predicted), (station, point.a)
    assert "station x=0.5 -> x=0.5125" in plant.log()
    assert any(s.station_position == STATIONS[1] and s.b_index == 1 for s in statuses)
