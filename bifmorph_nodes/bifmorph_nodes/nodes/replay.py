"""replay: republishes a bag's topics with the original timing.

Messages are published as the recorded serialized bytes (rclpy's
``Publisher.publish`` accepts ``bytes``; a message recorded before fields were
added to its type is serialized again in the installed definition, the new
fields at their defaults: ``bag.reader``), at ``delay + (t_log - t_0) / rate``
wall seconds after start, where ``t_0`` is the bag's first receive time plus
``start_offset``. Each topic is offered with the reliability and durability
its recorded publishers offered (``offered_qos_profiles``). ``/clock``: the
recorded ``/clock`` messages (the plant's simulated time) are replayed like
any other topic, so nodes with ``use_sim_time`` follow the bag; nothing is
synthesized, and the replay warns if another node already publishes
``/clock`` (replay into a graph without a live plant). A replay thread does
the timing, after ``wait_for_subscribers`` subscribers have matched each
topic and ``delay`` seconds; the node exits when the bag is done unless
``loop`` is set, once every reliable subscriber has acknowledged what it was
sent (at most ``ACK_TIMEOUT``): a process that exits right after its last
publish loses the messages its subscribers had not matched yet.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path

from rclpy.duration import Duration
from rclpy.node import Node

from ..bag.reader import BagError, open_bag
from ..bag.ros_qos import offer_from_recorded
from ..bag.selection import TopicSelection
from ..core.validation import ParameterError, require_positive
from ..ros import topics
from ..ros.node_main import exit_after
from ..ros.parameters import ParameterSpec, ParameterTable
from .recorder import message_class

#: Seconds between looks at the publishers' subscription counts before starting.
SUBSCRIBER_POLL_INTERVAL = 0.01
#: Wall seconds the finished replay waits for its reliable subscribers' acknowledgements.
ACK_TIMEOUT = 5.0

PARAMETERS = (
    ParameterSpec("bag", "", "bag directory or .mcap file to replay", read_only=True),
    ParameterSpec("rate", 1.0, "playback speed factor (2: twice as fast)", low=0.0,
                  read_only=True),
    ParameterSpec("start_offset", 0.0, "skip this much of the bag's start (s of receive time)",
                  low=0.0, read_only=True),
    ParameterSpec("delay", 1.0, "wall seconds to wait before the first message, so that "
                  "subscribers are matched (s)", low=0.0, read_only=True),
    ParameterSpec("wait_for_subscribers", 0, "before starting, wait until every replayed "
                  "topic has at least this many subscribers (count)", low=0, read_only=True),
    ParameterSpec("loop", False, "start over at the end instead of exiting", read_only=True),
    ParameterSpec("include", ".*", "regex (full match) of the topics to replay; empty: all",
                  read_only=True),
    ParameterSpec("exclude", "", "regex (full match) of topics not to replay; empty: none",
                  read_only=True),
    ParameterSpec("queue_depth", 1000, "history depth of each publisher (messages)", low=1,
                  read_only=True),
    ParameterSpec("recover", False, "replay the complete chunks of an unfinished (killed) "
                  "bag", read_only=True),
)


@dataclass(frozen=True)
class ReplayConfig:
    """The replay's validated parameters."""

    bag: Path
    rate: float
    start_offset: float
    delay: float
    wait_for_subscribers: int
    loop: bool
    selection: TopicSelection
    queue_depth: int
    recover: bool


def _config(values: dict) -> ReplayConfig:
    if not values["bag"]:
        raise ParameterError("bag must name a bag directory or .mcap file, got ''")
    return ReplayConfig(
        bag=Path(values["bag"]), rate=require_positive("rate", values["rate"]),
        start_offset=require_positive("start_offset", values["start_offset"], allow_zero=True),
        delay=require_positive("delay", values["delay"], allow_zero=True),
        wait_for_subscribers=int(require_positive(
            "wait_for_subscribers", values["wait_for_subscribers"], allow_zero=True)),
        loop=values["loop"], selection=TopicSelection(values["include"], values["exclude"]),
        queue_depth=int(require_positive("queue_depth", values["queue_depth"])),
        recover=values["recover"])


class ReplayNode(Node):
    """Republishes a bag; see the module docstring."""

    def __init__(self):
        super().__init__("replay")
        config = ParameterTable(self, PARAMETERS, _config).config
        self._config = config
        try:
            self._bag = open_bag(config.bag, recover=config.recover)
            summary = self._bag.summary()
        except BagError as error:
            raise ParameterError(f"bag {str(config.bag)!r} cannot be replayed: {error}") from None
        self._start = summary.start + int(config.start_offset * 1e9)
        self._topic_publishers = {}
        for topic in summary.topics:
            if not config.selection.matches(topic.name):
                continue
            if topic.name == topics.CLOCK and self.count_publishers(topics.CLOCK):
                self.get_logger().warning(
                    "another node publishes /clock: the replayed /clock will be published "
                    "too (stop the plant before replaying)")
            try:
                msg_class = message_class(topic.type)
            except (ImportError, AttributeError, ValueError) as error:
                self.get_logger().error(f"not replaying {topic.name}: type {topic.type!r} is "
                                        f"not available here ({error})")
                continue
            qos = offer_from_recorded(list(topic.offered_qos_profiles), config.queue_depth)
            self._topic_publishers[topic.name] = self.create_publisher(msg_class, topic.name, qos)
        self.published = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="replay", daemon=True)
        self.get_logger().info(
            f"replaying {len(self._topic_publishers)} topics of {config.bag} "
            f"({summary.duration / 1e9:.3f} s, {summary.message_count} messages) at rate "
            f"{config.rate:g} from offset {config.start_offset:g} s")
        self._thread.start()

    def _run(self) -> None:
        config = self._config
        self._wait_for_subscribers(config.wait_for_subscribers)
        origin = time.monotonic() + config.delay
        try:
            while not self._stop.is_set():
                started = time.monotonic()
                self._play_once(origin)
                self.get_logger().info(f"replayed {self.published} messages in "
                                       f"{time.monotonic() - started:.3f} s")
                if not config.loop:
                    break
                origin = time.monotonic()
        except BagError as error:
            self.get_logger().error(f"replay stopped: {error}")
        finally:
            if not self._stop.is_set():
                self._wait_for_acknowledgements()
                self.context.try_shutdown()  # ends the spin: the node exits

    def _wait_for_acknowledgements(self) -> None:
        for name, publisher in self._topic_publishers.items():
            if not publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT)):
                self.get_logger().warning(f"{name}: not every subscriber acknowledged the "
                                          f"replayed messages within {ACK_TIMEOUT:g} s")

    def _wait_for_subscribers(self, count: int) -> None:
        waiting = list(self._topic_publishers.values())
        while count and not self._stop.is_set():
            waiting = [p for p in waiting if p.get_subscription_count() < count]
            if not waiting:
                return
            self._stop.wait(SUBSCRIBER_POLL_INTERVAL)

    def _play_once(self, origin: float) -> None:
        rate, start, publishers = self._config.rate, self._start, self._topic_publishers
        for message in self._bag.messages(topics=publishers, upgrade=True):
            if message.log_time < start:
                continue
            wait = origin + (message.log_time - start) / 1e9 / rate - time.monotonic()
            if wait > 0 and self._stop.wait(wait):
                return
            if self._stop.is_set():
                return
            publishers[message.topic].publish(message.data)
            self.published += 1

    def destroy_node(self):
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        return super().destroy_node()


def main(args=None):
    """Console script ``replay``."""
    exit_after(ReplayNode, args)


if __name__ == "__main__":
    main()
