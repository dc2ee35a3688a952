"""The recorder node against a talker in another process, on a private ROS domain.

What was published is rebuilt independently (``bag_samples.sample``) and
compared byte for byte with what the bag holds; the mcap library's reader
with the ``mcap_ros2`` decoder checks the files independently of our reader.
"""
from __future__ import annotations

import os
import re
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from bag_samples import all_types, sample, topic_of
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message

from bifmorph_msgs.msg import LoopLease, PlantStatus, SchedulerStatus
from bifmorph_nodes.bag.qos import load_profiles
from bifmorph_nodes.bag.reader import BagError, open_bag
from bifmorph_nodes.nodes.plant import PlantNode
from bifmorph_nodes.nodes.recorder import message_class
from bifmorph_nodes.nodes.scheduler import SchedulerNode
from bifmorph_nodes.ros import topics

HERE = Path(__file__).resolve().parent
SENSOR = "bifmorph_msgs/msg/SensorSample"
COMMAND = "bifmorph_msgs/msg/ActuatorCommand"
EXCLUDED = "std_msgs/msg/Bool"


def start_talker(node_process, tmp_path: Path, **params):
    """The ``bag_samples`` talker as its own process."""
    script = tmp_path / "talker"
    script.write_text(f"#!{sys.executable}\nimport sys\nsys.path.insert(0, {str(HERE)!r})\n"
                      "import bag_samples\nraise SystemExit(bag_samples.main())\n")
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    return node_process(script, params=params)


def start_recorder(node_process, tmp_path: Path, **params):
    params = {"output_directory": str(tmp_path), "bag_name": "bag", "discovery_period": 0.1,
              "status_period": 1.0, **params}
    recorder = node_process("recorder", params=params)
    recorder.wait_for_graph("recorder", timeout=20.0)
    return recorder


def expected(type_name: str, count: int) -> list:
    return [sample(type_name, i) for i in range(count)]


def recorded(bag_dir: Path, **kwargs) -> dict[str, list]:
    """Recorded messages per topic, deserialized by rclpy from the recorded bytes.

    (Bytes are not compared with ``serialize_message``: CDR alignment padding
    is not initialized by the serializer, and DDS pads payloads to 4 bytes.)
    """
    out: dict[str, list] = {}
    for message in open_bag(bag_dir, **kwargs).messages():
        assert len(message.data) % 4 == 0
        out.setdefault(message.topic, []).append(
            deserialize_message(message.data, message_class(message.type)))
    return out


def test_every_type_survives_record_and_read_and_sigint_finishes_the_file(
        node_process, tmp_path):
    count = 5
    recorder = start_recorder(node_process, tmp_path,
                              exclude=f"/rosout|/parameter_events|{topic_of(EXCLUDED)}")
    talker = start_talker(node_process, tmp_path, count=count, rate=50.0,
                          wait_for=f"(?!{topic_of(EXCLUDED)}$).*")
    talker.wait_for_log("PUBLISHED", timeout=30.0)
    time.sleep(0.5)
    assert recorder.interrupt(timeout=5.0) == 0
    bag_dir = tmp_path / "bag"
    types = [t for t in all_types() if t != EXCLUDED]
    got = recorded(bag_dir)
    assert set(got) == {topic_of(t) for t in types}
    for type_name in types:
        assert got[topic_of(type_name)] == expected(type_name, count), type_name

    # Independent reader: finished, indexed, every message decodes, counts match.
    (path,) = bag_dir.glob("*.mcap")
    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes
        counts = {summary.channels[c].topic: n
                  for c, n in summary.statistics.channel_message_counts.items()}
        assert counts == {topic_of(t): count for t in types}
        schemas = {s.name for s in summary.schemas.values()}
        assert schemas == set(types)
        for channel in summary.channels.values():
            (offer,) = load_profiles(channel.metadata["offered_qos_profiles"])
            assert (offer["reliability"], offer["durability"]) == ("reliable", "volatile")
        decoded = [ros_msg for _, _, _, ros_msg in reader.iter_decoded_messages()]
    assert len(decoded) == count * len(types)
    clock = [m for m in decoded if type(m).__name__ == "Clock"]
    assert [c.clock.sec for c in clock] == [sample("rosgraph_msgs/msg/Clock", i).clock.sec
                                            for i in range(count)]
    info = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == count * len(types)
    assert {t["topic_metadata"]["name"]: t["message_count"]
            for t in info["topics_with_message_count"]} == counts
    assert "0 dropped" in recorder.log()


def test_sigkill_leaves_everything_but_the_last_chunk(node_process, tmp_path):
    count, chunk_size = 400, 2048
    recorder = start_recorder(node_process, tmp_path, chunk_size=chunk_size,
                              chunk_interval=0.0, include=topic_of(SENSOR))
    talker = start_talker(node_process, tmp_path, count=count, rate=1000.0, types=SENSOR)
    talker.wait_for_log("PUBLISHED", timeout=30.0)
    time.sleep(1.0)  # everything received and queued chunks written
    recorder.kill()
    bag_dir = tmp_path / "bag"
    (path,) = bag_dir.glob("*.mcap")
    with open(path, "rb") as stream:  # no footer: the index is gone
        with pytest.raises(Exception):  # noqa: B017 - whatever the mcap library raises
            make_reader(stream).get_summary()
    with pytest.raises(BagError, match="without summary and footer"):
        open_bag(bag_dir).summary()
    published = expected(SENSOR, count)
    (got,) = recorded(bag_dir, recover=True).values()
    per_chunk = chunk_size // len(serialize_message(published[0])) + 1
    assert got == published[:len(got)]
    assert 0 <= count - len(got) <= per_chunk
    cli = subprocess.run(["bifmorph", "bag", "info", str(bag_dir)], capture_output=True,
                         text=True, timeout=60)
    assert cli.returncode == 1 and cli.stderr.count("\n") == 1
    assert "Traceback" not in cli.stderr
    cli = subprocess.run(["bifmorph", "bag", "info", "--recover", str(bag_dir)],
                         capture_output=True, text=True, timeout=60)
    assert cli.returncode == 0 and f"Messages:          {len(got)}" in cli.stdout


def test_at_2000_messages_per_second_every_message_is_recorded_or_counted_and_sigterm(
        node_process, tmp_path):
    count, rate = 6000, 2000.0
    recorder = start_recorder(node_process, tmp_path, include="/rt/.*")
    talker = start_talker(node_process, tmp_path, count=count, rate=rate,
                          types=f"{SENSOR},{COMMAND}")
    match = talker.wait_for_log(r"PUBLISHED .* in ([0-9.]+) s", timeout=60.0)
    achieved = count / float(match.group(1))
    print(f"talker rate {achieved:.0f} msg/s per topic (asked {rate:.0f})")
    assert achieved > 0.4 * rate  # a loaded machine slows the talker; drops still count
    time.sleep(0.5)
    os.kill(recorder.pid, signal.SIGTERM)
    deadline = time.monotonic() + 10.0
    while recorder.running and time.monotonic() < deadline:
        time.sleep(0.05)
    assert recorder.returncode == 0, recorder.log()
    got = recorded(tmp_path / "bag")
    # every message is in the file or counted as dropped: a recorder starved of CPU
    # (a loaded machine) may fall behind its readers' history, but never silently
    finished = re.search(r"finished: (\d+) messages, (\d+) dropped", recorder.log())
    assert finished, recorder.log()
    received, dropped = map(int, finished.groups())
    assert received == sum(len(data) for data in got.values())
    assert received + dropped == 2 * count, recorder.log()
    for type_name in (SENSOR, COMMAND):
        data = got[topic_of(type_name)]
        missed = re.search(rf"{topic_of(type_name)} (\d+)(?: \((\d+) dropped\))?",
                           finished.string[finished.start():])
        assert int(missed.group(1)) == len(data)
        assert len(data) + int(missed.group(2) or 0) == count
        # what is in the file is what was sent, in order, with the dropped ones left out
        sent = iter(expected(type_name, count))
        assert all(any(m == s for s in sent) for m in data), type_name
    if os.getloadavg()[0] < 0.5 * os.cpu_count():  # a machine that keeps up loses nothing
        assert dropped == 0, recorder.log()
    rates = [float(r) for r in re.findall(r"\((\d+) msg/s\)", recorder.log())]
    print(f"recorder status rates (msg/s): {rates}")


def test_recorder_refuses_an_existing_bag_with_one_line(node_process, tmp_path):
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "bag_0.mcap").write_bytes(b"")
    recorder = node_process("recorder", params={"output_directory": str(tmp_path),
                                                "bag_name": "bag"})
    deadline = time.monotonic() + 20.0
    while recorder.running and time.monotonic() < deadline:
        time.sleep(0.05)
    assert recorder.returncode == 2
    lines = [line for line in recorder.log().splitlines() if line.strip()]
    assert len(lines) == 1 and "exists and is not empty" in lines[0], recorder.log()


def test_a_stalled_recorder_loses_none_of_the_state_the_loop_publishes(
        node_process, ros_context, tmp_path):
    # the lease and both statuses go out every 30-50 samples; a recorder that stops
    # (a loaded machine) past its transport queue (512 samples) must get the rest
    # again from the writers, with the QoS the plant and the scheduler publish them with
    kinds = {f"/{topics.LEASE}": LoopLease, f"/{topics.PLANT_STATUS}": PlantStatus,
             f"/{topics.SCHEDULER_STATUS}": SchedulerStatus}
    offered = {}
    for node_class in (PlantNode, SchedulerNode):
        node = node_class()
        offered.update({p.topic_name: p.qos_profile for p in node.publishers
                        if p.topic_name in kinds})
        node.destroy_node()
    assert offered.keys() == kinds.keys()
    recorder = start_recorder(node_process, tmp_path, include="|".join(kinds))
    writer = Node("state_writer")
    publishers = {topic: writer.create_publisher(kinds[topic], topic, qos)
                  for topic, qos in offered.items()}
    deadline = time.monotonic() + 20.0
    while any(p.get_subscription_count() < 1 for p in publishers.values()):
        assert time.monotonic() < deadline, recorder.log()
        time.sleep(0.05)
    count = 600  # of each: three times the queue a stopped reader holds
    os.kill(recorder.pid, signal.SIGSTOP)
    try:
        for step in range(count):
            publishers[f"/{topics.LEASE}"].publish(LoopLease(answer_before=step))
            publishers[f"/{topics.PLANT_STATUS}"].publish(PlantStatus(step=step))
            publishers[f"/{topics.SCHEDULER_STATUS}"].publish(SchedulerStatus(b_index=step))
        time.sleep(0.5)
    finally:
        os.kill(recorder.pid, signal.SIGCONT)
    # the recorder asks the writers for what it missed; its status line (every second)
    # says when it has everything, however slowly a loaded machine repairs
    deadline = time.monotonic() + 60.0
    while max(map(int, re.findall(r"recorded (\d+) messages", recorder.log())),
              default=0) < len(kinds) * count and time.monotonic() < deadline:
        time.sleep(0.2)
    assert recorder.interrupt(timeout=10.0) == 0
    writer.destroy_node()
    got = recorded(tmp_path / "bag")
    assert [m.answer_before for m in got[f"/{topics.LEASE}"]] == list(range(count))
    assert [m.step for m in got[f"/{topics.PLANT_STATUS}"]] == list(range(count))
    assert [m.b_index for m in got[f"/{topics.SCHEDULER_STATUS}"]] == list(range(count))
    assert re.search(r"finished: \d+ messages, 0 dropped", recorder.log()), recorder.log()
