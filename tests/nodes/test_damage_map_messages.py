"""DamageMap messages and the damage map's reading of BoundaryPoint messages (ros/conversions).

Round trips go through the wire (rclpy serialization), so a field the message
lacks or truncates fails here.
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import pytest
from rclpy.serialization import deserialize_message, serialize_message

from bifmorph_msgs.msg import BoundaryPoint, DamageMap
from bifmorph_nodes.core.identification import as_observations
from bifmorph_nodes.core.identification.map_result import DamageMapResult, FoundDamage
from bifmorph_nodes.core.validation import ParameterError
from bifmorph_nodes.ros.conversions import (
    damage_map_from_msg,
    damage_map_to_msg,
    failed_damage_map_msg,
    station_observation_from_msg,
)

#: A map with two damages (values chosen to be distinct in every field).
RESULT = DamageMapResult(
    locations=(0.25, 0.5, 0.75), levels=(0.1, 0.2, 0.003), level_std=(0.004, 0.002, 0.03),
    identifiable=(True, True, False), identifiable_level_std=0.01,
    damages=(FoundDamage(0.25, 0.036, 0.1, 0.004, (0.25,)),
             FoundDamage(0.5, 0.05, 0.2, 0.002, (0.375, 0.5), (0.4375, 0.5625))),
    damage_detected=True, stations=(0.25, 0.5), points_used=12, chi2=7.5, dof=8,
    fit_probability=0.48, selection=((0, 900.0), (1, 40.0), (2, 7.5)), low_confidence=True,
    residual=0.012, summary="2 damage(s) detected")


def _wire(msg):
    return deserialize_message(serialize_message(msg), type(msg))


def test_a_map_survives_the_wire_field_by_field():
    msg = _wire(damage_map_to_msg(RESULT, scenario="two"))
    assert msg.status == DamageMap.STATUS_OK and msg.reason == "" and msg.scenario == "two"
    assert damage_map_from_msg(msg) == RESULT


def test_a_damage_from_before_split_locations_reads_as_having_none():
    # what a bag of the old FoundDamage definition decodes to: no split_locations field
    msg = _wire(damage_map_to_msg(RESULT, scenario="two"))
    msg.damages = [SimpleNamespace(location=d.location, location_std=d.location_std,
                                   level=d.level, level_std=d.level_std,
                                   consistent_locations=d.consistent_locations)
                   for d in msg.damages]
    damages = damage_map_from_msg(msg).damages
    assert [d.split_locations for d in damages] == [(), ()]
    assert [d.consistent_locations for d in damages] == [(0.25,), (0.375, 0.5)]


def test_a_healthy_map_has_no_damages_and_round_trips():
    healthy = DamageMapResult(**{**RESULT.__dict__, "damages": (), "damage_detected": False,
                                 "selection": ((0, 8.1),)})
    msg = _wire(damage_map_to_msg(healthy, scenario=""))
    assert list(msg.damages) == [] and not msg.damage_detected
    assert damage_map_from_msg(msg) == healthy


def test_a_failed_map_says_why_and_carries_no_result():
    msg = _wire(failed_damage_map_msg("no Hopf point", scenario="s", points_used=3))
    assert msg.status == DamageMap.STATUS_FAILED and msg.reason == "no Hopf point"
    assert "no Hopf point" in msg.summary and msg.points_used == 3
    assert math.isnan(msg.chi2) and list(msg.levels) == [] and msg.low_confidence
    with pytest.raises(ParameterError, match="STATUS_OK"):
        damage_map_from_msg(msg)


def test_points_read_station_kind_and_the_cores_sigma():
    old = BoundaryPoint(a=-460.0, b=1.0, a_lower=-460.4, a_upper=-459.6, confidence_level=0.95)
    observation = station_observation_from_msg(old)
    # a message from before stations: the paper's Hopf point at x = 1/2
    assert (observation.station, observation.kind) == (0.5, "hopf")
    assert observation.sigma == pytest.approx(as_observations([old])[0].sigma, rel=1e-12)
    assert observation.sigma == pytest.approx(0.8 / (2 * 1.959964), rel=1e-5)
    pitchfork = BoundaryPoint(kind=BoundaryPoint.KIND_PITCHFORK, a=57.4, b=0.0, a_lower=57.39,
                              a_upper=57.41, confidence_level=0.95, station_position=0.25)
    observation = station_observation_from_msg(pitchfork)
    assert (observation.station, observation.kind, observation.a) == (0.25, "pitchfork", 57.4)


@pytest.mark.parametrize("changes,fragments", [
    ({"kind": BoundaryPoint.KIND_FOLD}, ["kind", "fold"]),
    ({"kind": 7}, ["kind 7", "KIND_HOPF = 0", "KIND_PITCHFORK = 1"]),
    ({"station_position": 1.0}, ["station", "1"]),
    ({"a": math.nan}, ["a", "nan"]),
])
def test_points_the_map_cannot_use_are_refused_by_name(changes, fragments):
    fields = dict(a=-460.0, b=0.0, a_lower=-460.4, a_upper=-459.6, confidence_level=0.95)
    with pytest.raises(ParameterError) as error:
        station_observation_from_msg(BoundaryPoint(**{**fields, **changes}))
    for fragment in fragments:
        assert fragment in str(error.value), str(error.value)
