"""Checks of a recorded bag made with the mcap library alone (not the project's reader).

* :func:`order_problems`: the equivalent of ``mcap doctor --strict-message-order``:
  messages read in file order have non-decreasing log times, and no two chunks'
  log-time ranges overlap.
* :func:`loop_steps`: the steps of the recorded samples and commands.
* :func:`stamps_off_the_sim_clock`: header stamps that do not lie on the plant's
  simulated clock.
"""
from __future__ import annotations

import itertools
from pathlib import Path

from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

SENSOR = "/sensor/sample"
COMMAND = "/actuator/command"
NANOSECONDS = 1e9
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


def decoded(bag: Path):
    """``(topic, log_time, message)`` of every message, in file order."""
    for path in mcap_files(bag):
        with open(path, "rb") as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            for _, channel, message, ros_msg in reader.iter_decoded_messages(
                    log_time_order=False):
                yield channel.topic, message.log_time, ros_msg


def loop_steps(bag: Path) -> dict[str, list[int]]:
    """Steps of the recorded samples and commands, in file order."""
    steps = {SENSOR: [], COMMAND: []}
    for topic, _, msg in decoded(bag):
        if topic in steps:
            steps[topic].append(msg.step)
    return steps


def stamps_off_the_sim_clock(bag: Path, lag: float) -> list[str]:
    """Header stamps that do not lie on the plant's sim clock.

    A stamp is compared with the sim time of the newest sample recorded before
    the message (0 before the first): it may trail it by ``lag`` s (a node that
    stamps with the last ``/clock`` it has, or works behind the recorder) and
    lead it by one sample period (the answer to a sample recorded after it).
    A wall-clock stamp (~1.8e9 s) leads it by far.
    """
    problems = []
    sim_time, period = 0.0, 0.0
    for topic, _, msg in decoded(bag):
        if topic == SENSOR:
            sim_time, period = msg.sim_time, msg.control_period
        header = getattr(msg, "header", None)
        if header is None:
            continue
        stamp = header.stamp.sec + header.stamp.nanosec / NANOSECONDS
        if not sim_time - lag <= stamp <= sim_time + period * LEAD:
            problems.append(f"{topic}: stamp {stamp:.6f} s, sim time {sim_time:.6f}")
    return problems
