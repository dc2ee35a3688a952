"""Checks of a recorded bag with the mcap libraries (not the project's reader).

Messages are decoded with the definition the bag holds (``mcap_ros2``), so a bag
recorded before a field was added to its type reads as it was written.

* :func:`order_problems`: the equivalent of ``mcap doctor --strict-message-order``:
  messages read in file order have non-decreasing log times, and no two chunks'
  log-time ranges overlap.
* :func:`loop_steps`: the steps of the recorded samples and commands.
* :func:`stamps_off_the_sim_clock`: header stamps that do not lie on the plant's
  simulated clock.
"""
from __future__ import annotations

import bisect
import itertools
import struct
from pathlib import Path

from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

SENSOR = "/sensor/sample"
COMMAND = "/actuator/command"
NANOSECONDS = 1e9
#: Bytes of the CDR encapsulation header before a serialized message's fields.
CDR_ENCAPSULATION = 4
#: A stamp may lead the newest recorded sample by one period (and a rounding's
#: worth: stamps are whole nanoseconds).
LEAD = 1.001


def mcap_files(bag: Path) -> list[Path]:
    return sorted(Path(bag).glob("*.mcap"))


def order_problems(path: Path) -> list[str]:
    """Why ``path`` would fail a strict message-order check (empty: it passes)."""
    problems = []
    latest = None
    with open(path, "rb") as stream:
        for record in StreamReader(stream).records:  # chunks are opened in file order
            log_time = getattr(record, "log_time", None)
            if log_time is None or not hasattr(record, "channel_id"):
                continue
            if latest is not None and log_time < latest:
                problems.append(f"log_time {log_time} is less than the latest {latest}")
            latest = log_time if latest is None else max(latest, log_time)
    with open(path, "rb") as stream:
        chunks = sorted(make_reader(stream).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    for before, after in itertools.pairwise(chunks):
        if after.message_start_time < before.message_end_time:
            problems.append(f"chunk at {after.chunk_start_offset} starts at "
                            f"{after.message_start_time}, before the previous one ends at "
                            f"{before.message_end_time}")
    return problems


def _raw(bag: Path):
    """``(topic, schema, publish_time, data)`` of every message, in file order."""
    for path in mcap_files(bag):
        with open(path, "rb") as stream:
            for schema, channel, message in make_reader(stream).iter_messages(
                    log_time_order=False):
                yield channel.topic, schema, message.publish_time, message.data


_DECODERS: dict = {}  # (type, definition) -> decoder; schema ids differ between files


def _decoded(schema, data: bytes):
    """A message decoded with the definition its bag recorded."""
    key = (schema.name, schema.data)
    if key not in _DECODERS:
        _DECODERS[key] = DecoderFactory().decoder_for("cdr", schema)
    return _DECODERS[key](data)


def _stamp(data: bytes) -> float:
    """The stamp of a CDR message that begins with a ``std_msgs/Header``, in s.

    After the 4-byte encapsulation header: int32 sec, uint32 nanosec.
    """
    sec, nanosec = struct.unpack_from("<iI", data, CDR_ENCAPSULATION)
    return sec + nanosec / NANOSECONDS


def _with_header(schema_data: bytes) -> bool:
    """Whether a ``ros2msg`` definition's first field is ``std_msgs/Header header``."""
    for line in schema_data.decode().splitlines():
        field = line.split("#", 1)[0]
        if field.strip() and "=" not in field:  # not a comment, blank or constant
            return field.split() == ["std_msgs/Header", "header"]
    return False


def loop_steps(bag: Path) -> dict[str, list[int]]:
    """Steps of the recorded samples and commands, in file order."""
    steps = {SENSOR: [], COMMAND: []}
    for topic, schema, _, data in _raw(bag):
        if topic in steps:
            steps[topic].append(_decoded(schema, data).step)
    return steps


def stamps_off_the_sim_clock(bag: Path, lag: int) -> list[str]:
    """Header stamps that do not lie on the plant's sim clock.

    A stamp is compared with the plant's sim time when the message was sent:
    that of the newest sample the plant had sent by the message's publish time
    (both are the senders' system-clock times; 0 before the first sample). It
    may trail it by ``lag`` samples (a node stamps with the last ``/clock`` it
    has, one per ``clock_decimation`` samples, and may work behind the plant)
    and lead it by one sample (a sample's answer carries its stamp). A
    wall-clock stamp (~1.8e9 s) leads it by far.
    """
    with_header = {}
    for path in mcap_files(bag):
        with open(path, "rb") as stream:
            for schema in make_reader(stream).get_summary().schemas.values():
                with_header[schema.name] = _with_header(schema.data)
    sent, sim_times, period, stamped = [], [], 0.0, []
    for topic, schema, publish_time, data in _raw(bag):
        if topic == SENSOR:
            sample = _decoded(schema, data)
            sent.append(publish_time)
            sim_times.append(sample.sim_time)
            period = sample.control_period
        if with_header[schema.name]:
            stamped.append((topic, publish_time, _stamp(data)))
    order = sorted(range(len(sent)), key=sent.__getitem__)
    sent = [sent[i] for i in order]
    sim_times = [sim_times[i] for i in order]
    problems = []
    for topic, publish_time, stamp in stamped:
        newest = bisect.bisect_right(sent, publish_time) - 1
        sim_time = sim_times[newest] if newest >= 0 else 0.0
        if not sim_time - lag * period <= stamp <= sim_time + period * LEAD:
            problems.append(f"{topic}: stamp {stamp:.6f} s, sim time {sim_time:.6f}")
    return problems
