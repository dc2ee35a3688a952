"""The session waits for the damage map of a plan, and a failed map is an answer (issue 15).

The map and the points arrive as the session records them (``message_fields`` /
``map_fields`` of each message), without a ROS graph.
"""
from __future__ import annotations

from bifmorph_msgs.msg import BoundaryPoint, DamageMap, FoundDamage
from bifmorph_nodes.ros.conversions import failed_damage_map_msg
from bifmorph_nodes.tools.session import SessionResult, is_plan, map_fields

HOPF, PITCHFORK = BoundaryPoint.KIND_HOPF, BoundaryPoint.KIND_PITCHFORK
REASON = "one damage map needs one loop: points of control periods 0.001 and 0.0005"


def plan_points():
    """A flutter point at the paper's station and two pitchforks elsewhere."""
    return [{"b": 0.0, "kind": HOPF, "station_position": 0.5},
            {"b": 0.0, "kind": PITCHFORK, "station_position": 0.25},
            {"b": 0.0, "kind": PITCHFORK, "station_position": 0.5}]


def test_a_plan_is_a_run_whose_scheduler_names_stations_or_kinds():
    assert is_plan({"scheduler.stations": [0.5, 0.25]})
    assert is_plan({"scheduler.kinds": ["pitchfork"]})
    assert not is_plan({"scheduler.b_values": [-2.0, 2.0]})
    assert not is_plan(None)


def test_the_estimate_answers_only_the_flutter_points_of_its_own_station():
    result = SessionResult(scenario="quarter10", points=plan_points(), map_expected=True)
    assert not result.answered
    # the single-station estimate uses the one flutter point at x = 1/2 ...
    result.estimates["model-based"] = {"points_used": 1, "status": 0}
    assert result.answered
    # ... and an estimator at another station has none of them to answer
    assert SessionResult(scenario="quarter10", points=plan_points(),
                         estimate_station=0.75).answered


def test_a_plan_waits_for_the_map_of_every_point():
    result = SessionResult(scenario="quarter10", points=plan_points(), map_expected=True)
    assert not result.mapped
    partial = DamageMap(points_used=2, damages=[FoundDamage(
        location=0.25, level=0.1, location_std=0.004, level_std=0.001,
        consistent_locations=[0.25])])
    result.damage_map = map_fields(partial)
    assert not result.mapped                 # a map of 2 of the 3 points: keep waiting
    result.damage_map = map_fields(DamageMap(points_used=3))
    assert result.mapped and result.map_failure == ""
    # a run that is no plan never waits for a map
    assert SessionResult(scenario="mid10", points=plan_points()).mapped


def test_a_failed_map_is_an_answer_with_its_reason():
    result = SessionResult(scenario="multiple", points=plan_points(), map_expected=True)
    result.damage_map = map_fields(failed_damage_map_msg(REASON, scenario="multiple",
                                                         points_used=3))
    assert result.mapped                     # a failure answers: stop waiting
    assert result.map_failure == REASON
    assert result.to_dict()["damage_map"]["status"] == DamageMap.STATUS_FAILED


def test_map_fields_are_plain_values_with_the_identifiable_regions():
    fields = map_fields(DamageMap(
        locations=[0.2, 0.25, 0.3, 0.35], identifiable=[False, True, True, False],
        damages=[FoundDamage(location=0.25, level=0.1, consistent_locations=[0.25, 0.3])]))
    assert fields["damages"] == [{"location": 0.25, "location_std": 0.0, "level": 0.1,
                                  "level_std": 0.0, "consistent_locations": [0.25, 0.3],
                                  "split_locations": []}]
    # the run of identifiable candidates reaches half the spacing beyond its ends
    (start, end), = fields["identifiable_regions"]
    assert abs(start - 0.225) < 1e-12 and abs(end - 0.325) < 1e-12
