"""Bags recorded before the stations (issue 15) read as the paper's single station x = 1/2,
and damage maps from before split locations as having none.

A bag holds each type's definition as it was recorded. The old definitions
are the installed ones without the ``station_position`` declaration; messages
serialized with them must decode (``decode=True``) with every recorded field
as it was and the station at 1/2, and re-serialize (``upgrade=True``, what
``replay`` publishes) into bytes a subscriber of the installed type takes.
A message recorded with the installed definition keeps its bytes and its station.
"""
from __future__ import annotations

from pathlib import Path

import pytest
from mcap.writer import Writer
from mcap_ros2._dynamic import serialize_dynamic
from rclpy.serialization import deserialize_message

from bifmorph_msgs.msg import BoundaryPoint, DamageMap, SensorSample
from bifmorph_nodes.bag.reader import open_bag
from bifmorph_nodes.bag.schema import full_definition
from bifmorph_nodes.ros.conversions import damage_map_from_msg

SAMPLE_TYPE = "bifmorph_msgs/msg/SensorSample"
POINT_TYPE = "bifmorph_msgs/msg/BoundaryPoint"
#: What a message without a station meant: the paper's sensor/actuator at x = 1/2.
PAPER_STATION = 0.5
#: Recorded fields of the old messages (non-default values, so a lost field shows).
OLD_SAMPLE = {"header": {"stamp": {"sec": 3, "nanosec": 250}, "frame_id": ""}, "step": 7,
              "sim_time": 0.0035, "displacement": 1e-3, "slope": -2e-3,
              "sensor_location": 0.5, "control_period": 0.0005}
OLD_POINT = {"header": {"stamp": {"sec": 9, "nanosec": 0}, "frame_id": ""},
             "kind": BoundaryPoint.KIND_HOPF, "a": -466.1, "b": 2.0, "a_lower": -466.3,
             "a_upper": -465.9, "confidence_level": 0.95, "frequency": 31.7, "amplitude": 0.065,
             "subcritical": True, "confirmed": True, "scenario": "mid10",
             "control_period": 0.0005, "sensor_location": 0.5, "actuator_location": 0.5,
             "index": 3}


def before_stations(type_name: str) -> str:
    """The installed definition of ``type_name`` without its ``station_position`` field."""
    text = full_definition(type_name)
    kept = [line for line in text.split("\n") if not line.startswith("float64 station_position")]
    assert len(kept) == text.count("\n"), f"{type_name} has no station_position to remove"
    return "\n".join(kept)


def write_bag(path: Path, messages) -> None:
    """One .mcap: ``messages`` is a list of (topic, type, schema text, serialized bytes)."""
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="test")
        channels = {}
        for i, (topic, type_name, text, data) in enumerate(messages):
            if topic not in channels:
                schema = writer.register_schema(type_name, "ros2msg", text.encode())
                channels[topic] = writer.register_channel(topic, "cdr", schema)
            writer.add_message(channels[topic], log_time=i, data=data, publish_time=i)
        writer.finish()


def encoded(type_name: str, text: str, fields: dict) -> bytes:
    return serialize_dynamic(type_name, text)[type_name](fields)


@pytest.fixture
def old_bag(tmp_path) -> Path:
    path = tmp_path / "old.mcap"
    sample_text, point_text = before_stations(SAMPLE_TYPE), before_stations(POINT_TYPE)
    write_bag(path, [
        ("/sensor/sample", SAMPLE_TYPE, sample_text, encoded(SAMPLE_TYPE, sample_text,
                                                             OLD_SAMPLE)),
        ("/boundary/points", POINT_TYPE, point_text, encoded(POINT_TYPE, point_text,
                                                             OLD_POINT))])
    return path


def test_old_messages_decode_at_the_papers_station_with_their_fields(old_bag):
    sample, point = (m.decoded for m in open_bag(old_bag).messages(decode=True))
    assert sample.station_position == point.station_position == PAPER_STATION
    for message, fields in ((sample, OLD_SAMPLE), (point, OLD_POINT)):
        assert {name: getattr(message, name) for name in fields if name != "header"} == {
            name: value for name, value in fields.items() if name != "header"}
    assert (sample.header.stamp.sec, sample.header.stamp.nanosec) == (3, 250)


def test_old_messages_upgrade_to_bytes_of_the_installed_type(old_bag):
    data = {m.type: m.data for m in open_bag(old_bag).messages(upgrade=True)}
    sample = deserialize_message(data[SAMPLE_TYPE], SensorSample)
    point = deserialize_message(data[POINT_TYPE], BoundaryPoint)
    assert sample.station_position == point.station_position == PAPER_STATION
    assert (sample.step, sample.slope, point.a, point.index, point.scenario) == (
        7, -2e-3, -466.1, 3, "mid10")


def test_a_message_recorded_with_the_installed_definition_keeps_its_station(tmp_path):
    path = tmp_path / "new.mcap"
    text = full_definition(SAMPLE_TYPE)
    data = encoded(SAMPLE_TYPE, text, {**OLD_SAMPLE, "station_position": 0.25})
    write_bag(path, [("/sensor/sample", SAMPLE_TYPE, text, data)])
    (message,) = open_bag(path).messages(decode=True, upgrade=True)
    assert message.data == data
    assert message.decoded.station_position == 0.25


def test_a_damage_map_from_before_split_locations_reads_and_upgrades(tmp_path):
    map_type = "bifmorph_msgs/msg/DamageMap"
    text = full_definition(map_type)
    old = "\n".join(line for line in text.split("\n")
                    if not line.startswith("float64[] split_locations"))
    assert old.count("\n") == text.count("\n") - 1, "FoundDamage has no split_locations"
    damage = {"location": 0.5, "location_std": 0.01, "level": 0.2, "level_std": 0.003,
              "consistent_locations": [0.4875, 0.5]}
    fields = {"header": {"stamp": {"sec": 4, "nanosec": 0}, "frame_id": ""}, "status": 0,
              "scenario": "multiple", "locations": [0.25, 0.5], "levels": [0.0, 0.2],
              "level_std": [0.01, 0.003], "identifiable": [True, True], "chi2": 1.5, "dof": 5,
              "damages": [damage], "damage_detected": True, "reason": "", "summary": "1 damage"}
    path = tmp_path / "old_map.mcap"
    write_bag(path, [("/detector/damage_map", map_type, old, encoded(map_type, old, fields))])
    (message,) = open_bag(path).messages(decode=True, upgrade=True)
    for msg in (message.decoded, deserialize_message(message.data, DamageMap)):
        (found,) = damage_map_from_msg(msg).damages
        assert (found.location, found.level, found.consistent_locations) == (0.5, 0.2,
                                                                              (0.4875, 0.5))
        assert found.split_locations == ()
