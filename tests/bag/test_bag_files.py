"""Bag files without a ROS graph: schema text, QoS text, writer -> reader, damage, CLI.

The independent check is the mcap library's own reader with the
``mcap_ros2`` decoder (and rclpy's deserializer for the bytes); damaged
files are made by cutting or overwriting bytes of a real bag.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from bag_checks import order_problems
from bag_samples import all_types, sample, topic_of
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message, serialize_message

from bifmorph_nodes.bag.accounting import TopicCounter
from bifmorph_nodes.bag.qos import dump_profiles, load_profiles
from bifmorph_nodes.bag.reader import BagError, BagNotFoundError, open_bag
from bifmorph_nodes.bag.schema import SEPARATOR, definition_text, full_definition
from bifmorph_nodes.bag.selection import TopicSelection
from bifmorph_nodes.bag.writer import BagWriteError, BagWriter, LogTimeOrder, WriterOptions
from bifmorph_nodes.core.validation import ParameterError
from bifmorph_nodes.nodes.recorder import message_class

RELIABLE = {"history": "keep_last", "depth": 10, "reliability": "reliable",
            "durability": "volatile", "deadline": {"sec": 9223372036, "nsec": 854775807},
            "lifespan": {"sec": 9223372036, "nsec": 854775807}, "liveliness": "automatic",
            "liveliness_lease_duration": {"sec": 9223372036, "nsec": 854775807},
            "avoid_ros_namespace_conventions": False}
T0 = 1_700_000_000_000_000_000  # ns since the epoch
MS = 1_000_000


def write_bag(directory: Path, count: int = 40, types=None, **options) -> dict:
    """A bag with ``count`` samples of each type, 1 ms apart; returns {topic: [bytes]}."""
    written = {}
    with BagWriter(directory, WriterOptions(**options)) as writer:
        types = types or all_types()
        for type_name in types:
            writer.add_topic(topic_of(type_name), type_name, offered_qos_profiles=[RELIABLE])
        for i in range(count):
            for k, type_name in enumerate(types):
                data = serialize_message(sample(type_name, i))
                topic = topic_of(type_name)
                written.setdefault(topic, []).append(data)
                time = T0 + (i * len(types) + k) * MS
                writer.write(topic, data, time, time - 1000, i + 1)
    return written


# -- schema and QoS text ----------------------------------------------------------------

def test_schema_is_root_text_then_each_dependency_once():
    text = full_definition("bifmorph_msgs/msg/DamageEstimate")
    parts = text.split(f"\n{SEPARATOR}\nMSG: ")
    assert parts[0] == definition_text("bifmorph_msgs/msg/DamageEstimate")
    names = [part.split("\n", 1)[0] for part in parts[1:]]
    assert names == ["std_msgs/Header", "builtin_interfaces/Time"]
    assert parts[1].split("\n", 1)[1] == definition_text("std_msgs/msg/Header")


def test_qos_profiles_round_trip_and_humble_integers():
    text = dump_profiles([RELIABLE])
    assert text.startswith("- history: keep_last\n  depth: 10\n  reliability: reliable\n")
    assert load_profiles(text) == [RELIABLE]
    humble = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n"
    assert load_profiles(humble)[0]["durability"] == "volatile"
    assert load_profiles("") == []


def test_topic_selection_full_match_and_bad_regex():
    default = TopicSelection()
    assert default.matches("/sensor/sample")
    assert not default.matches("/rosout") and not default.matches("/parameter_events")
    only = TopicSelection(include=r"/sensor/.*", exclude="")
    assert only.matches("/sensor/sample") and not only.matches("/x/sensor/sample")
    with pytest.raises(ParameterError, match=r"include must be a valid regular expression"):
        TopicSelection(include="(")


def test_counter_counts_gaps_of_one_publisher_only():
    counter = TopicCounter()
    for sequence in (5, 6, 9, 10, 1, 2):  # baseline 5; 7, 8 lost; restart at 1
        counter.observe(sequence)
    assert (counter.received, counter.dropped) == (6, 2)
    several = TopicCounter(single_publisher=False)
    for sequence in (1, 7, 2, 8):
        several.observe(sequence)
    assert several.dropped == 0
    several.lost(3)  # with several publishers only the middleware's events count
    assert several.dropped == 3


def test_losses_before_the_first_message_are_not_the_recordings_on_a_latched_topic():
    # a latched writer of depth 1 replaces its sample while a new subscription
    # matches: the middleware reports it lost before anything was received
    counter = TopicCounter()
    counter.lost(1)
    counter.observe(30)
    counter.observe(31)
    assert counter.dropped == 0
    counter.lost(2)
    assert counter.dropped == 2


def test_a_volatile_topic_counts_what_it_missed_from_the_publishers_first_message():
    late = TopicCounter(from_start=True)  # subscribed after 29 messages had gone out
    for sequence in (30, 31, 33):
        late.observe(sequence)
    assert (late.received, late.dropped) == (3, 29 + 1)
    in_time = TopicCounter(from_start=True)
    for sequence in (1, 2, 3):
        in_time.observe(sequence)
    assert in_time.dropped == 0


# -- writer -> readers ------------------------------------------------------------------

def test_every_type_survives_write_and_read_by_both_readers(tmp_path):
    written = write_bag(tmp_path / "b", count=25, chunk_size=4096)
    bag = open_bag(tmp_path / "b")
    read = {}
    for message in bag.messages(decode=True):
        read.setdefault(message.topic, []).append(message)
    assert {t: [m.data for m in ms] for t, ms in read.items()} == written
    for type_name in all_types():
        first = read[topic_of(type_name)][0]
        assert first.type == type_name
        assert deserialize_message(first.data, message_class(type_name)) == sample(type_name, 0)
    # The mcap library's reader with the ROS 2 decoder, independently of ours.
    path = tmp_path / "b" / "b_0.mcap"
    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        counts = {summary.channels[c].topic: n
                  for c, n in summary.statistics.channel_message_counts.items()}
        assert counts == {topic: len(items) for topic, items in written.items()}
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        assert {ci.compression for ci in summary.chunk_indexes} == {"zstd"}
        channel = next(iter(summary.channels.values()))
        assert load_profiles(channel.metadata["offered_qos_profiles"]) == [RELIABLE]
        assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
        decoded = 0
        for schema, _, message, ros_msg in reader.iter_decoded_messages():
            assert message.publish_time == message.log_time - 1000
            if schema.name == "bifmorph_msgs/msg/SensorSample":
                assert ros_msg.step == sample(schema.name, message.sequence - 1).step
            decoded += 1
        assert decoded == sum(map(len, written.values()))


def test_metadata_yaml_as_rosbag2_jazzy_writes_it(tmp_path):
    write_bag(tmp_path / "b", count=10, types=("bifmorph_msgs/msg/SensorSample",))
    info = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())
    info = info["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["b_0.mcap"]
    assert info["message_count"] == 10
    assert info["starting_time"] == {"nanoseconds_since_epoch": T0}
    assert info["duration"] == {"nanoseconds": 9 * MS}
    (topic,) = info["topics_with_message_count"]
    assert topic["message_count"] == 10
    assert topic["topic_metadata"]["offered_qos_profiles"] == [RELIABLE]
    assert topic["topic_metadata"]["serialization_format"] == "cdr"
    assert topic["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    assert info["files"][0]["message_count"] == 10


@pytest.mark.parametrize("options", [{"split_size": 3000, "chunk_size": 1024},
                                     {"split_duration": 0.02}])
def test_split_files_read_back_in_order(tmp_path, options):
    written = write_bag(tmp_path / "b", count=30, types=("bifmorph_msgs/msg/SensorSample",
                                                         "std_msgs/msg/String"), **options)
    bag = open_bag(tmp_path / "b")
    assert len(bag.files) > 1
    summary = bag.summary()
    assert summary.message_count == 60
    assert {t.name: t.message_count for t in summary.topics} == {t: 30 for t in written}
    times = [m.log_time for m in bag.messages()]
    assert times == sorted(times) and len(times) == 60
    if "split_duration" in options:
        for file in summary.files:
            assert file.end - file.start < 0.02e9


def test_log_time_order_puts_batches_of_two_topics_back_in_receive_order():
    order = LogTimeOrder(window=0.5)
    # one subscription's batch, then the other's: interleaved in receive time
    for item in [("/a", b"", T0 + i * 2 * MS, 0, i) for i in range(5)] + \
            [("/b", b"", T0 + (i * 2 + 1) * MS, 0, i) for i in range(5)]:
        order.push(item)
    assert order.ready(T0 + 499 * MS) == []  # nothing is older than the window yet
    first = order.ready(T0 + 503 * MS)  # received up to T0 + 3 ms
    assert [item[2] - T0 for item in first] == [0, MS, 2 * MS, 3 * MS]
    rest = order.drain()
    assert [item[2] - T0 for item in rest] == [i * MS for i in range(4, 10)]
    assert len(order) == 0


def test_log_times_never_decrease_in_a_file_and_chunks_do_not_overlap(tmp_path):
    """A message that comes in below the latest log time is raised to it."""
    type_name = "bifmorph_msgs/msg/SensorSample"
    data = serialize_message(sample(type_name, 0))
    with BagWriter(tmp_path / "b", WriterOptions(chunk_size=1024)) as writer:
        writer.add_topic("/s", type_name, offered_qos_profiles=[RELIABLE])
        writer.add_topic("/c", type_name, offered_qos_profiles=[RELIABLE])
        for batch in range(20):  # 10 of /s, then the 10 of /c received in between
            for topic, offset in (("/s", 0), ("/c", 1)):
                for i in range(10):
                    time = T0 + (batch * 20 + 2 * i + offset) * MS
                    writer.write(topic, data, time, time - 1000, i + 1)
    assert writer.raised_log_times == 20 * 9  # every /c message but each batch's last
    (path,) = writer.files
    assert order_problems(path) == []
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        assert len(reader.get_summary().chunk_indexes) > 2
        messages = [m for _, _, m in reader.iter_messages(log_time_order=False)]
    times = [m.log_time for m in messages]
    assert times == sorted(times) and len(times) == 400
    publish_times = [m.publish_time for m in messages]
    assert publish_times != sorted(publish_times)  # the send times are kept as they were


def test_writer_refuses_a_non_empty_directory(tmp_path):
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "x").write_text("")
    with pytest.raises(BagWriteError, match="exists and is not empty"):
        BagWriter(tmp_path / "b")


# -- damage -----------------------------------------------------------------------------

def chunk_ends(path: Path) -> list[int]:
    """End offsets of the chunks of a finished file (from its index)."""
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    return [c.chunk_start_offset + c.chunk_length for c in summary.chunk_indexes]


def test_file_cut_after_a_chunk_yields_every_complete_chunk(tmp_path):
    (written,) = write_bag(tmp_path / "b", count=60, types=("bifmorph_msgs/msg/SensorSample",),
                           chunk_size=1024).values()
    path = tmp_path / "b" / "b_0.mcap"
    ends = chunk_ends(path)
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        per_chunk = [len(list(make_reader(open(path, "rb")).iter_messages(
            starting_at=c.message_start_time, ending_at=c.message_end_time)))
            for c in reader.get_summary().chunk_indexes]
    for keep in (3, len(ends) - 1):
        for cut in (ends[keep - 1], ends[keep - 1] + 37):  # at a record boundary / inside
            damaged = tmp_path / f"cut{keep}_{cut}.mcap"
            damaged.write_bytes(path.read_bytes()[:cut])
            with pytest.raises(BagError) as raised:
                list(open_bag(damaged).messages())
            assert str(damaged) in str(raised.value) and "\n" not in str(raised.value)
            bag = open_bag(damaged, recover=True)
            recovered = [m.data for m in bag.messages()]
            assert recovered == written[:sum(per_chunk[:keep])]
            assert len(bag.problems) == 1
            summary = open_bag(damaged, recover=True).summary()
            assert summary.recovered and summary.message_count == len(recovered)


def test_garbage_and_corrupt_chunks_are_one_line_errors(tmp_path):
    write_bag(tmp_path / "b", count=60, types=("bifmorph_msgs/msg/SensorSample",),
              chunk_size=1024)
    path = tmp_path / "b" / "b_0.mcap"
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(os.urandom(2000))
    with pytest.raises(BagError, match="not an MCAP file"):
        open_bag(garbage).summary()
    corrupt = tmp_path / "corrupt.mcap"
    data = bytearray(path.read_bytes())
    middle = chunk_ends(path)[1] - 40  # inside the compressed data of chunk 2
    data[middle:middle + 8] = b"\xff" * 8
    corrupt.write_bytes(bytes(data))
    with pytest.raises(BagError, match=r"corrupt.mcap is corrupt near byte"):
        list(open_bag(corrupt).messages())
    with pytest.raises(BagNotFoundError, match="does not exist"):
        open_bag(tmp_path / "nothing")


# -- the CLI ----------------------------------------------------------------------------

def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["bifmorph", "bag", *args], capture_output=True, text=True,
                          timeout=60)


def test_cli_info_json_and_errors(tmp_path):
    write_bag(tmp_path / "b", count=5, types=("bifmorph_msgs/msg/SensorSample",))
    done = run_cli("info", str(tmp_path / "b"), "--json")
    assert done.returncode == 0, done.stderr
    info = json.loads(done.stdout)
    assert info["message_count"] == 5
    assert info["topics"][0]["type"] == "bifmorph_msgs/msg/SensorSample"
    assert info["topics"][0]["offered_qos_profiles"] == [RELIABLE]
    assert info["duration_s"] == pytest.approx(4e-3)
    text = run_cli("info", str(tmp_path / "b"))
    assert text.returncode == 0 and "/rt/bifmorph_msgs/sensorsample" in text.stdout

    path = tmp_path / "b" / "b_0.mcap"
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[:path.stat().st_size // 2])
    for bad, code in ((cut, 1), (tmp_path / "missing", 2)):
        done = run_cli("info", str(bad))
        assert done.returncode == code
        assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
        assert done.stderr.startswith("bifmorph bag: ") and str(bad) in done.stderr


def test_bag_tools_do_not_import_rclpy(tmp_path):
    write_bag(tmp_path / "b", count=3, types=("bifmorph_msgs/msg/SensorSample",))
    code = ("import sys\n"
            "from bifmorph_nodes.cli import main\n"
            f"assert main(['bag', 'info', {str(tmp_path / 'b')!r}, '--json']) == 0\n"
            "import bifmorph_nodes.bag.analysis\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'rosidl_runtime_py', 'bifmorph_msgs', 'std_msgs')))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "[]"
