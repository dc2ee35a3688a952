"""A plan of two (station, b) entries through the loop's three nodes, each its own process.

The plant has two collocated stations, x = 1/2 and x = 1/4; the scheduler's
plan sweeps b = 0 at each: the flutter (Hopf) point at x = 1/2 (a = -461.6 on
the sampled loop, h = 0.001) and the divergence (pitchfork) at x = 1/4
(a = +57.45; there is no flutter point), with the plant moved in between.
Every point must say its station and its kind and lie at its own station's
prediction (exact eigenvalues) within the plan's tolerance: a point measured
at the wrong station or of the wrong kind misses it by far.
"""
from __future__ import annotations

import pytest

from bifmorph_msgs.msg import BoundaryPoint, SchedulerStatus
from bifmorph_nodes.core.analysis.boundary import hopf_point, pitchfork_point
from bifmorph_nodes.core.analysis.stability import SampledLoop
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters
from bifmorph_nodes.ros import topics
from bifmorph_nodes.tools.launcher import config_path

PERIOD = 0.001
STATIONS = [0.5, 0.25]
KINDS = ["hopf", "pitchfork"]
#: Relative bracket width asked of each point: five times the default (a short run; the
#: flutter sweep's fallback ramp step, 1 %, must stay larger).
TOLERANCE = 5e-3
#: The plant's SAFE state after its command timeout is the answer to a loop that stalls
#: in wall time; a loaded machine stalls now and then (tests/e2e/test_determinism.py).
COMMAND_TIMEOUT = 30.0

pytestmark = [pytest.mark.timeout(400), pytest.mark.slow]


def predicted(station: float, kind: str) -> float:
    panel = PanelModel(PanelParameters(sensor_location=station, actuator_location=station))
    loop = SampledLoop(PERIOD, hold="integrator")
    return (hopf_point(panel, 0.0, loop) if kind == "hopf"
            else pitchfork_point(panel, 0.0, loop)).a


def test_a_two_station_plan_gives_points_tagged_with_their_station(node_process, probe):
    points = probe.collect(BoundaryPoint, topics.BOUNDARY, topics.BOUNDARY_QOS)
    statuses = probe.collect(SchedulerStatus, topics.SCHEDULER_STATUS, topics.LATCHED_QOS)
    defaults = config_path("bifmorph.yaml")
    scheduler = node_process("scheduler", params_file=defaults, params={
        "scheduler:b_values": [0.0, 0.0], "scheduler:stations": STATIONS,
        "scheduler:kinds": KINDS, "scheduler:tolerance": TOLERANCE})
    node_process("controller", params_file=defaults,
                 params={"controller:wait_for_lease": True})
    plant = node_process("plant", params_file=defaults, params={
        "plant:control_period": PERIOD, "plant:command_timeout": COMMAND_TIMEOUT,
        "plant:stations": sorted(STATIONS)})
    assert probe.spin_until(lambda: len(points) == len(STATIONS) or not scheduler.running or any(
        s.phase == SchedulerStatus.PHASE_ABORTED for s in statuses), timeout=360.0), \
        scheduler.log()[-3000:]
    assert [p.station_position for p in points] == STATIONS, scheduler.log()[-3000:]
    assert [p.kind for p in points] == [BoundaryPoint.KIND_HOPF, BoundaryPoint.KIND_PITCHFORK]
    for point, station, kind in zip(points, STATIONS, KINDS, strict=True):
        assert point.sensor_location == point.actuator_location == station
        expected = predicted(station, kind)
        assert abs(point.a - expected) <= 2 * TOLERANCE * abs(expected), (station, point.a)
    assert "station x=0.5 -> x=0.25" in plant.log()
    assert any(s.station_position == STATIONS[1] and s.b_index == 1 for s in statuses)
