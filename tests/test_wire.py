"""wire: the loop's messages packed by hand are the bytes rclpy serializes, both ways.

Every check goes through ``rclpy.serialization`` (Fast CDR), independent of
the ``struct`` layouts under test; frame ids of 0-9 characters cover every
padding between the header and the 8-aligned body.
"""
from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message

from bifmorph_msgs.msg import ActuatorCommand, DeflectionShape, SensorSample
from bifmorph_nodes.ros.wire import COMMAND, SAMPLE, HeaderedFormat

FRAME_IDS = ["", "p", "ab", "abc", "abcd", "panel", "sensor", "x_s=0.5", "actuator", "abcdefghi"]


def random_sample(rng, frame_id: str) -> SensorSample:
    msg = SensorSample(step=int(rng.integers(0, 2 ** 63)) * 2 + 1,
                       **dict(zip(("sim_time", "displacement", "slope", "sensor_location",
                                   "control_period", "station_position"),
                                  rng.normal(size=6).tolist(), strict=True)))
    msg.header.stamp.sec, msg.header.stamp.nanosec = -7, 999_999_999
    msg.header.frame_id = frame_id
    return msg


def random_command(rng, frame_id: str) -> ActuatorCommand:
    a, b, beta, gamma, force, requested, station = rng.normal(size=7).tolist()
    msg = ActuatorCommand(step=2 ** 64 - 1, force=force, requested_force=requested,
                          saturated=True, a=a, b=b, beta=beta, gamma=gamma,
                          gains_sequence=2 ** 32 - 1, law=ActuatorCommand.LAW_KICK,
                          station_position=station)
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345
    msg.header.frame_id = frame_id
    return msg


def body_of(msg, wire: HeaderedFormat) -> tuple:
    return tuple(getattr(msg, name) for name in wire.Body._fields)


@pytest.mark.parametrize("frame_id", FRAME_IDS)
@pytest.mark.parametrize(("wire", "make"), [(SAMPLE, random_sample), (COMMAND, random_command)])
def test_rclpy_bytes_decode_and_encoded_bytes_deserialize(wire, make, frame_id):
    rng = np.random.default_rng(len(frame_id))
    msg = make(rng, frame_id)
    data = serialize_message(msg)
    header, body = wire.decode(data)
    assert body == body_of(msg, wire)
    ours = wire.encode(wire.header(msg.header.stamp.sec, msg.header.stamp.nanosec, frame_id),
                       *body)
    assert len(ours) == len(data)
    meaningful = 16 + len(frame_id) + 1  # up to the NUL; rclpy leaves padding unwritten
    assert ours[:meaningful] == header[:meaningful] == data[:meaningful]
    assert deserialize_message(ours, wire.msg_type) == msg
    assert wire.stamp_seconds(header) == msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


@pytest.mark.parametrize("frame_id", ["", "abc", "panel"])
def test_an_answer_built_on_a_samples_header_carries_its_stamp_and_frame(frame_id):
    sample = random_sample(np.random.default_rng(1), frame_id)
    header, body = SAMPLE.decode(serialize_message(sample))
    answer = deserialize_message(
        COMMAND.encode(header, body.step, 0.5, 0.75, False, -400.0, 0.0, 0.0, 0.0, 3, 0,
                       body.station_position), ActuatorCommand)
    assert answer.header == sample.header
    assert (answer.step, answer.force, answer.requested_force, answer.a,
            answer.gains_sequence, answer.station_position) == (
                body.step, 0.5, 0.75, -400.0, 3, sample.station_position)


def test_special_floats_survive_the_round_trip():
    values = (math.inf, -0.0, 5e-324, 1.7976931348623157e308)
    msg = deserialize_message(SAMPLE.encode(SAMPLE.header(0, 0), 0, *values, math.nan, 0.25),
                              SensorSample)
    assert (msg.sim_time, msg.displacement, msg.slope, msg.sensor_location) == values
    assert math.copysign(1.0, msg.displacement) == -1.0
    assert math.isnan(msg.control_period)


def test_short_or_big_endian_bytes_raise_struct_error():
    data = serialize_message(SensorSample())
    for cut in (0, 8, 15, len(data) - 1):
        with pytest.raises(struct.error):
            SAMPLE.decode(data[:cut])
    with pytest.raises(struct.error, match="not little-endian CDR: encapsulation 0000"):
        SAMPLE.decode(b"\x00\x00" + data[2:])  # CDR_BE: every number would be misread


@pytest.mark.parametrize(("msg_type", "message"), [
    (Time, "Time does not start with a std_msgs/Header"),
    (DeflectionShape, r"DeflectionShape.x is sequence<double>, not a fixed-size primitive"),
])
def test_types_without_a_fixed_layout_are_refused(msg_type, message):
    with pytest.raises(TypeError, match=message):
        HeaderedFormat(msg_type)
