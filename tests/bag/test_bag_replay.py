"""The replay node: timing (rate, offset), topic filter, QoS from the bag, identical bytes.

A bag with known receive times is written with the bag writer; a subscriber
in the test process records what the replay process publishes and when.
"""
from __future__ import annotations

import threading
import time

import pytest
from bag_samples import sample
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message

from bifmorph_nodes.bag.writer import BagWriter
from bifmorph_nodes.nodes.recorder import message_class

T0 = 1_700_000_000_000_000_000
SENSOR_TOPIC, SENSOR = "/rt/sensor", "bifmorph_msgs/msg/SensorSample"
GAINS_TOPIC, GAINS = "/rt/gains", "bifmorph_msgs/msg/FeedbackGains"
CLOCK = "rosgraph_msgs/msg/Clock"
SAMPLES, SAMPLE_SPACING = 200, 10_000_000  # 2 s of receive time
CLOCK_SPACING = 100_000_000


def offer(durability: str) -> dict:
    return {"history": "keep_last", "depth": 10, "reliability": "reliable",
            "durability": durability}


def padded(message) -> bytes:
    """Serialized as DDS delivers it: zero padding to 4 bytes (and zeroed alignment gaps
    are not needed: these bytes are only compared with themselves)."""
    data = serialize_message(message)
    return data + b"\0" * (-len(data) % 4)


@pytest.fixture
def bag(tmp_path):
    """The bag directory and {topic: [(log_time, bytes)]} written to it."""
    written = {SENSOR_TOPIC: [], "/clock": [], GAINS_TOPIC: []}
    with BagWriter(tmp_path / "bag") as writer:
        writer.add_topic(SENSOR_TOPIC, SENSOR, offered_qos_profiles=[offer("volatile")])
        writer.add_topic("/clock", CLOCK, offered_qos_profiles=[offer("volatile")])
        writer.add_topic(GAINS_TOPIC, GAINS, offered_qos_profiles=[offer("transient_local")])
        events = [(T0, GAINS_TOPIC, padded(sample(GAINS, 0)))]
        events += [(T0 + i * SAMPLE_SPACING, SENSOR_TOPIC, padded(sample(SENSOR, i)))
                   for i in range(SAMPLES)]
        events += [(T0 + i * CLOCK_SPACING, "/clock", padded(sample(CLOCK, i)))
                   for i in range(SAMPLES * SAMPLE_SPACING // CLOCK_SPACING)]
        for log_time, topic, data in sorted(events, key=lambda e: e[0]):
            writer.write(topic, data, log_time, log_time)
            written[topic].append((log_time, data))
    return tmp_path / "bag", written


class Listener:
    """Raw subscriptions in this process, spun in a thread; arrival times per topic."""

    def __init__(self, topics: dict[str, tuple[str, DurabilityPolicy]]):
        import rclpy

        self.node = rclpy.create_node("replay_listener")
        self.received = {topic: [] for topic in topics}
        for topic, (type_name, durability) in topics.items():
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                             reliability=ReliabilityPolicy.RELIABLE, durability=durability)
            self.node.create_subscription(
                message_class(type_name), topic,
                lambda data, t=topic: self.received[t].append((time.monotonic(), data)),
                qos, raw=True)
        self._executor = rclpy.executors.SingleThreadedExecutor()
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._executor.spin, daemon=True)
        self._thread.start()

    def offered(self, topic: str, timeout: float = 10.0) -> QoSProfile:
        """The QoS offered by the one publisher of ``topic``, once this node sees it."""
        deadline = time.monotonic() + timeout
        while not (infos := self.node.get_publishers_info_by_topic(topic)):
            assert time.monotonic() < deadline, f"no publisher of {topic} seen"
            time.sleep(0.02)
        (info,) = infos
        return info.qos_profile

    def close(self):
        self._executor.shutdown()
        self._thread.join(timeout=5.0)
        self.node.destroy_node()


def wait_until_exited(process, timeout: float) -> int:
    deadline = time.monotonic() + timeout
    while process.running and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not process.running, process.log()
    return process.returncode


def test_replay_keeps_timing_at_rate_2_with_identical_bytes_and_recorded_qos(
        bag, node_process, ros_context):
    bag_dir, written = bag
    listener = Listener({SENSOR_TOPIC: (SENSOR, DurabilityPolicy.VOLATILE),
                         "/clock": (CLOCK, DurabilityPolicy.VOLATILE),
                         GAINS_TOPIC: (GAINS, DurabilityPolicy.TRANSIENT_LOCAL)})
    try:
        replay = node_process("replay", params={"bag": str(bag_dir), "rate": 2.0,
                                                "wait_for_subscribers": 1, "delay": 0.5})
        assert listener.offered(GAINS_TOPIC).durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert listener.offered(SENSOR_TOPIC).durability == DurabilityPolicy.VOLATILE
        assert wait_until_exited(replay, timeout=20.0) == 0
        time.sleep(0.2)
    finally:
        listener.close()
    for topic, items in written.items():
        assert [data for _, data in listener.received[topic]] == [data for _, data in items]
    arrivals = [t for t, _ in listener.received[SENSOR_TOPIC]]
    span = arrivals[-1] - arrivals[0]
    expected_span = (SAMPLES - 1) * SAMPLE_SPACING / 1e9 / 2.0
    assert span == pytest.approx(expected_span, rel=0.15)
    # evenly spread, not bursts: the middle sample arrives half way
    assert arrivals[SAMPLES // 2] - arrivals[0] == pytest.approx(span / 2, rel=0.15)
    assert "replayed" in replay.log()


def test_replay_start_offset_and_topic_filter(bag, node_process, ros_context):
    bag_dir, written = bag
    listener = Listener({SENSOR_TOPIC: (SENSOR, DurabilityPolicy.VOLATILE),
                         "/clock": (CLOCK, DurabilityPolicy.VOLATILE)})
    try:
        replay = node_process("replay", params={"bag": str(bag_dir), "rate": 4.0,
                                                "start_offset": 1.0, "include": "/rt/.*",
                                                "exclude": GAINS_TOPIC, "delay": 0.2,
                                                "wait_for_subscribers": 1})
        assert wait_until_exited(replay, timeout=20.0) == 0
        time.sleep(0.2)
    finally:
        listener.close()
    assert listener.received["/clock"] == []
    late = [data for log_time, data in written[SENSOR_TOPIC] if log_time >= T0 + 10**9]
    assert [data for _, data in listener.received[SENSOR_TOPIC]] == late
    arrivals = [t for t, _ in listener.received[SENSOR_TOPIC]]
    assert arrivals[-1] - arrivals[0] == pytest.approx((len(late) - 1) * 0.01 / 4, rel=0.2)


def test_replay_of_a_missing_bag_is_a_one_line_parameter_error(node_process, tmp_path):
    replay = node_process("replay", params={"bag": str(tmp_path / "none")})
    assert wait_until_exited(replay, timeout=20.0) == 2
    lines = [line for line in replay.log().splitlines() if line.strip()]
    assert len(lines) == 1 and "does not exist" in lines[0], replay.log()
