"""The detector's damage map (``detector/damage_map``) as its own process.

Points come from the core's boundary model of the panel the detector is given
(m = 8 sections: a boundary solve costs milliseconds; the loop of the points'
control period, as the detector builds it), for three stations: each one's
pitchfork and the Hopf points of the station at 1/2, sigma 0.03 % of |a|
(the sweep's), seeded. What the map must find is the issue's acceptance
(10 % at x = 1/4 within +-0.025 and 0.10 +- 0.02; a healthy panel: no damage),
not what the fit printed.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from bifmorph_msgs.msg import BoundaryPoint, DamageEstimate, DamageMap, SchedulerStatus
from bifmorph_nodes.core.identification.damage_map import synthetic_points
from bifmorph_nodes.core.identification.station_predictions import PanelBoundaryModel
from bifmorph_nodes.core.models.panel import PanelParameters
from bifmorph_nodes.nodes.detector import DAMAGE_MAP_QOS, ESTIMATE_QOS, points_loop
from bifmorph_nodes.ros import topics
from bifmorph_nodes.ros.conversions import BOUNDARY_KINDS

from .node_probe import assert_rejected

SECTIONS = 8
PERIOD = 0.0005
STATIONS = (0.25, 0.5, 0.75)
B_VALUES = (-5.0, 0.0, 5.0)
DESIGN = ([(s, "pitchfork", b) for s in STATIONS for b in B_VALUES]
          + [(0.5, "hopf", b) for b in B_VALUES])
RELATIVE_SIGMA = 3e-4
#: Half-width of a 95 % bracket in sigmas (what the detector reads back as sigma).
Z95 = 1.959964
#: Wall seconds for a map (measured ~5 s for one damage at load 17 on the 2 cores).
MAP_TIMEOUT = 120.0


@pytest.fixture(scope="module")
def model():
    return PanelBoundaryModel(PanelParameters(sections=SECTIONS), points_loop(PERIOD))


def _messages(model, damages, seed, scenario):
    points = synthetic_points(model, DESIGN, damages, relative_sigma=RELATIVE_SIGMA,
                              rng=np.random.default_rng(seed))
    return [BoundaryPoint(kind=BOUNDARY_KINDS[p.kind], a=p.a, b=p.b,
                          a_lower=p.a - Z95 * p.sigma, a_upper=p.a + Z95 * p.sigma,
                          confidence_level=0.95, confirmed=True, scenario=scenario,
                          control_period=PERIOD, index=i, station_position=p.station)
            for i, p in enumerate(points)]


def _start(node_process, probe, **params):
    detector = node_process("detector", params={"sections": SECTIONS, **params})
    detector.wait_for_graph("detector", publishers=[topics.DAMAGE_MAP, topics.ESTIMATE],
                            subscribers=[topics.BOUNDARY, topics.SCHEDULER_STATUS])
    maps = probe.collect(DamageMap, topics.DAMAGE_MAP, DAMAGE_MAP_QOS)
    points = probe.publisher(BoundaryPoint, topics.BOUNDARY, topics.BOUNDARY_QOS)
    probe.wait_for_subscribers(points)
    return detector, maps, points


def _finish_quarter_plan(probe, model, detector, maps, points) -> None:
    """The plan's end, then its points of 10 % at x = 1/4; waits for the map."""
    status = probe.publisher(SchedulerStatus, topics.SCHEDULER_STATUS, topics.LATCHED_QOS)
    probe.wait_for_subscribers(status)
    # the plan's end first: the map waits for the plan's points
    status.publish(SchedulerStatus(phase=SchedulerStatus.PHASE_DONE, points_found=len(DESIGN)))
    for msg in _messages(model, {0.25: 0.10}, seed=2, scenario="quarter"):
        points.publish(msg)
    assert probe.spin_until(lambda: maps, timeout=MAP_TIMEOUT), detector.log()[-3000:]


def test_ten_percent_at_the_quarter_point_is_mapped_when_the_plan_is_done(
        node_process, probe, model):
    detector, maps, points = _start(node_process, probe, map_every=0)
    estimates = probe.collect(DamageEstimate, topics.ESTIMATE, ESTIMATE_QOS)
    _finish_quarter_plan(probe, model, detector, maps, points)
    probe.spin_for(0.5)
    # map_every 0: one map, of all the plan's points, none on the way
    assert [m.points_used for m in maps] == [len(DESIGN)]
    (found,) = maps
    assert found.status == DamageMap.STATUS_OK and found.scenario == "quarter"
    assert found.damage_detected and len(found.damages) == 1
    damage = found.damages[0]
    assert abs(damage.location - 0.25) <= 0.025
    assert damage.level == pytest.approx(0.10, abs=0.02)
    assert 0.25 in damage.consistent_locations
    assert list(found.stations) == list(STATIONS)
    assert list(found.locations) == [k / SECTIONS for k in range(1, SECTIONS)]
    assert found.header.stamp.sec > 0 or found.header.stamp.nanosec > 0
    # the single-station estimate models the flutter points of its own station (x = 1/2)
    # only: the other stations' pitchforks are not its data
    hopf_at_half = sum(1 for x, kind, _ in DESIGN if (x, kind) == (0.5, "hopf"))
    assert estimates and {e.points_used for e in estimates} <= set(range(1, hopf_at_half + 1))
    assert detector.interrupt(timeout=5.0) == 0


def test_a_healthy_panel_maps_no_damage_every_n_points_and_bad_points_do_not_kill_it(
        node_process, probe, model):
    detector, maps, points = _start(node_process, probe, map_every=6)
    assert_rejected(probe.set_one("detector", "map_every", -1), "map_every", "-1", "0")
    assert_rejected(probe.set_one("detector", "map_max_damages", 9), "map_max_damages", "9",
                    "5")
    for name in ("model_error", "map_model_error"):
        assert_rejected(probe.set_one("detector", name, -1e-4), name, "-0.0001", "0")
    healthy = _messages(model, {}, seed=1, scenario="healthy")
    # a NaN point (refused by the core), a fold (not a kind the map fits), an off-panel station
    points.publish(BoundaryPoint(a=math.nan, b=0.0, a_lower=-1.0, a_upper=1.0))
    fold = BoundaryPoint(kind=BoundaryPoint.KIND_FOLD, a=-450.0, b=0.0, a_lower=-451.0,
                         a_upper=-449.0, confidence_level=0.95, control_period=PERIOD)
    points.publish(fold)
    off_panel = BoundaryPoint(a=-450.0, b=1.0, a_lower=-451.0, a_upper=-449.0,
                              confidence_level=0.95, control_period=PERIOD,
                              station_position=1.5)
    points.publish(off_panel)
    for msg in healthy:
        points.publish(msg)
    assert probe.spin_until(lambda: len(maps) >= 2, timeout=2 * MAP_TIMEOUT), \
        detector.log()[-3000:]
    log = detector.log()
    assert "ignoring malformed boundary point" in log
    assert log.count("point not used by the damage map") == 2
    assert [m.points_used for m in maps] == [6, 12]
    for healthy_map in maps:
        assert healthy_map.status == DamageMap.STATUS_OK, healthy_map.reason
        assert not healthy_map.damage_detected and list(healthy_map.damages) == []
    assert all(maps[-1].identifiable)

    # points from another loop: a map of mixed loops fails, says why, and the node goes on
    for index in range(6):  # 18 map points: the third map
        a = -460.0 - index
        points.publish(BoundaryPoint(a=a, b=0.0, a_lower=a - 0.2, a_upper=a + 0.2,
                                     confidence_level=0.95, control_period=0.001,
                                     index=100 + index))
    assert probe.spin_until(lambda: len(maps) >= 3, timeout=MAP_TIMEOUT), detector.log()[-3000:]
    failed = maps[2]
    assert failed.status == DamageMap.STATUS_FAILED and failed.points_used == 18
    assert "control periods [0.0005, 0.001]: one damage map needs one loop" in failed.reason
    assert failed.reason in failed.summary
    assert detector.running
    assert detector.interrupt(timeout=5.0) == 0


def test_the_map_model_error_reaches_the_map(node_process, probe, model):
    """The same 10 % at x = 1/4 under a model error of 50 % of |a|: a shift of ~9 % is
    then no evidence of damage (with the default 1e-4 the first test finds it)."""
    detector, maps, points = _start(node_process, probe, map_every=0, map_model_error=0.5)
    _finish_quarter_plan(probe, model, detector, maps, points)
    (unsure,) = maps
    assert unsure.status == DamageMap.STATUS_OK
    assert not unsure.damage_detected and not unsure.damages
    assert detector.interrupt(timeout=5.0) == 0
