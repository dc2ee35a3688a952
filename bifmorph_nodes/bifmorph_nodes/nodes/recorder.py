"""recorder: records every topic of the node set into a rosbag2-format MCAP bag.

Topics are discovered at run time (the graph is polled every
``discovery_period`` s) and selected with ``include``/``exclude`` regexes;
each is subscribed raw (no decoding) with a QoS that matches its
publishers' offers, which are stored in the bag. The subscription callback
only appends ``(topic, bytes, receive time, send time, sequence)`` to a
queue; a writer thread puts them back into receive order (a
subscription's messages are taken in batches, topic after topic), then
compresses chunks and writes the files (:mod:`bag.writer`): log times never
decrease in a file, as in rosbag2's. So the executor keeps up with the closed loop and a
Ctrl-C/SIGTERM arriving in the main thread can never interrupt a write
half-way. ``destroy_node`` drains the queue and finishes (indexes) the file.
Drops are counted from publisher sequence numbers and middleware events
(:mod:`bag.accounting`), on a volatile topic from its first message on, and
reported in the periodic status line. Log and publish times are the
middleware's receive and send times (system clock); the recorded headers
carry the plant's sim time (``use_sim_time``). The recorder's timers run on
the steady clock, so discovery goes on before the first ``/clock``; a plant
with this node in ``wait_for_recorders`` holds sample 0 until it subscribed.
"""
from __future__ import annotations

import collections
import importlib
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy

from ..bag.accounting import TopicCounter
from ..bag.ros_qos import profile_to_dict, request_for_offers
from ..bag.schema import SchemaError, full_definition
from ..bag.selection import DEFAULT_EXCLUDE, TopicSelection
from ..bag.writer import (
    DEFAULT_CHUNK_SIZE,
    BagWriteError,
    BagWriter,
    LogTimeOrder,
    WriterOptions,
    default_bag_name,
)
from ..core.validation import ParameterError, require_positive
from ..ros.node_main import exit_after
from ..ros.parameters import ParameterSpec, ParameterTable

#: Seconds the writer thread sleeps when its queue is empty: at ~3000 msg/s
#: that is ~30 messages per wake-up, cheap for both threads.
WRITER_POLL_INTERVAL = 0.01

#: Most messages one callback takes from its subscription after the one it
#: was called with (bounded so one busy topic cannot starve the timers).
DRAIN_BATCH = 200

#: Bytes per megabyte for ``split_size``.
MEGABYTE = 1_000_000

PARAMETERS = (
    ParameterSpec("output_directory", "out/bags", "directory the bag directory is created in",
                  read_only=True),
    ParameterSpec("bag_name", "", "name of the bag directory, or an absolute path; empty: "
                  "bifmorph_YYYY_MM_DD-HH_MM_SS", read_only=True),
    ParameterSpec("include", ".*", "regex (full match) of the topics to record; empty: all"),
    ParameterSpec("exclude", DEFAULT_EXCLUDE, "regex (full match) of topics not to record; "
                  "empty: none"),
    ParameterSpec("compression", "zstd", "chunk compression", constraints="zstd, lz4 or none",
                  read_only=True),
    ParameterSpec("chunk_size", DEFAULT_CHUNK_SIZE, "uncompressed bytes per chunk",
                  low=1024, read_only=True),
    ParameterSpec("chunk_interval", 1.0, "close the chunk in progress after this many seconds "
                  "(bounds what a SIGKILL loses; s); 0: only by size", low=0.0),
    ParameterSpec("split_size", 0.0, "start a new file at this size (MB); 0: never", low=0.0,
                  read_only=True),
    ParameterSpec("split_duration", 0.0, "start a new file after this long (s); 0: never",
                  low=0.0, read_only=True),
    ParameterSpec("queue_depth", 10000, "history depth of each subscription (messages): deep "
                  "enough that a busy executor never overwrites one (5 s at 2000 msg/s)",
                  low=1, read_only=True),
    ParameterSpec("discovery_period", 0.5, "seconds between looks for new topics (s)",
                  low=0.01, read_only=True),
    ParameterSpec("status_period", 5.0, "seconds between status log lines (s); 0: none",
                  low=0.0, read_only=True),
)


@dataclass(frozen=True)
class RecorderConfig:
    """The recorder's validated parameters."""

    bag_directory: Path
    selection: TopicSelection
    writer: WriterOptions
    chunk_interval: float
    queue_depth: int
    discovery_period: float
    status_period: float


def _config(values: dict) -> RecorderConfig:
    name = values["bag_name"] or default_bag_name()
    return RecorderConfig(
        bag_directory=Path(values["output_directory"]) / name,
        selection=TopicSelection(values["include"], values["exclude"]),
        writer=WriterOptions(compression=values["compression"],
                             chunk_size=int(require_positive("chunk_size",
                                                             values["chunk_size"])),
                             split_size=int(require_positive("split_size", values["split_size"],
                                                             allow_zero=True) * MEGABYTE),
                             split_duration=values["split_duration"]),
        chunk_interval=require_positive("chunk_interval", values["chunk_interval"],
                                        allow_zero=True),
        queue_depth=int(require_positive("queue_depth", values["queue_depth"])),
        discovery_period=require_positive("discovery_period", values["discovery_period"]),
        status_period=require_positive("status_period", values["status_period"],
                                       allow_zero=True))


def message_class(type_name: str):
    """The generated class of ``pkg/msg/Type`` (raises ImportError/AttributeError)."""
    package, namespace, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{namespace}"), name)


class _WriterThread(threading.Thread):
    """Drains the callback queue into the bag; closes the chunk every ``chunk_interval``."""

    def __init__(self, writer: BagWriter, queue: collections.deque, chunk_interval: float):
        super().__init__(name="bag-writer", daemon=True)
        self.writer = writer
        #: Held while the writer is used: the node adds topics from the executor thread.
        self.lock = threading.Lock()
        self.queue = queue
        self.chunk_interval = chunk_interval
        self.max_backlog = 0
        self.error: BaseException | None = None
        self._stop_requested = threading.Event()

    def run(self) -> None:
        queue, write, order = self.queue, self.writer.write, LogTimeOrder()
        last_flush = time.monotonic()
        try:
            while True:
                stopping = self._stop_requested.is_set()
                self.max_backlog = max(self.max_backlog, len(queue))
                with self.lock:
                    while queue:
                        order.push(queue.popleft())
                    # log times are the middleware's receive times: system clock ns
                    for item in order.drain() if stopping else order.ready(time.time_ns()):
                        write(*item)
                    now = time.monotonic()
                    if self.chunk_interval and now - last_flush >= self.chunk_interval:
                        self.writer.flush_chunk()
                        last_flush = now
                if stopping:
                    return
                self._stop_requested.wait(WRITER_POLL_INTERVAL)
        except BaseException as error:  # noqa: BLE001 - reported by the node, file closed
            self.error = error
        finally:
            with self.lock:
                self.writer.close()

    def stop(self) -> None:
        """Write what is queued, finish the file and return."""
        self._stop_requested.set()
        self.join()


class RecorderNode(Node):
    """Records the selected topics; see the module docstring."""

    #: it takes messages from its subscriptions itself: see node_main.EXECUTOR_ENV
    events_executor = False

    def __init__(self):
        super().__init__("recorder")
        self._parameter_table = ParameterTable(self, PARAMETERS, _config)
        config = self._parameter_table.config
        try:
            self._writer = BagWriter(config.bag_directory, config.writer)
        except BagWriteError as error:  # e.g. the bag exists: bad bag_name, exit code 2
            raise ParameterError(f"bag_name/output_directory: {error}") from None
        self._queue: collections.deque = collections.deque()
        self._thread = _WriterThread(self._writer, self._queue, config.chunk_interval)
        self._thread.start()
        self._counters: dict[str, TopicCounter] = {}
        #: topic -> (its raw subscription, the function that takes what it holds)
        self._raw_subscriptions: dict[str, tuple] = {}
        self._skipped: set[str] = set()
        self._started = time.monotonic()
        self._last_status = (self._started, 0)
        self._closed = False
        # on the system clock: with use_sim_time, ROS time stands still until the
        # plant's first /clock, and the plant's sample 0 waits for this discovery
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(config.discovery_period, self._discover, clock=wall)
        if config.status_period:
            self.create_timer(config.status_period, self._report, clock=wall)
        self.get_logger().info(f"recording to {config.bag_directory} "
                               f"({config.writer.compression} chunks)")
        self._discover()

    # -- discovery ------------------------------------------------------------------

    def _discover(self) -> None:
        selection = self._parameter_table.config.selection
        for topic, types in self.get_topic_names_and_types():
            counter = self._counters.get(topic)
            if counter is not None:
                counter.single_publisher = self.count_publishers(topic) <= 1
                continue
            if topic in self._skipped or not selection.matches(topic):
                continue
            offers = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
            if offers:
                self._subscribe(topic, types, offers)

    def _subscribe(self, topic: str, types: list[str], offers: list) -> None:
        type_name = types[0]
        if len(types) > 1:
            self.get_logger().warning(f"{topic} has several types {types}: recording {type_name}")
        try:
            msg_class = message_class(type_name)
            definition = full_definition(type_name)
        except (ImportError, AttributeError, ValueError, SchemaError) as error:
            self.get_logger().error(f"not recording {topic}: type {type_name} is not "
                                    f"available here ({error})")
            self._skipped.add(topic)
            return
        with self._thread.lock:
            self._writer.add_topic(topic, type_name,
                                   offered_qos_profiles=[profile_to_dict(o) for o in offers],
                                   definition=definition)
        counter = TopicCounter(single_publisher=len(offers) == 1, from_start=all(
            offer.durability == DurabilityPolicy.VOLATILE for offer in offers))
        self._counters[topic] = counter
        append = self._queue.append
        observe = counter.observe

        def record(data: bytes, info: dict) -> None:
            sequence = info.get("publication_sequence_number") or 0
            append((topic, data, info["received_timestamp"], info["source_timestamp"],
                    sequence))
            observe(sequence)

        def take_waiting(limit: int | None) -> None:
            """Record what the reader holds already (at most ``limit`` messages)."""
            handle = subscription.handle
            with handle:
                while limit is None or limit > 0:
                    taken = handle.take_message(msg_class, True)
                    if taken is None:
                        break
                    record(*taken)
                    limit = None if limit is None else limit - 1

        def on_message(data: bytes, info: dict) -> None:
            record(data, info)
            # Take what else is waiting now: one executor round per message
            # would cost a wait-set rebuild per message.
            take_waiting(DRAIN_BATCH)

        events = SubscriptionEventCallbacks(message_lost=lambda event: counter.lost(
            event.total_count_change))
        depth = self._parameter_table.config.queue_depth
        subscription = self.create_subscription(
            msg_class, topic, on_message, request_for_offers(offers, depth), raw=True,
            event_callbacks=events)
        self._raw_subscriptions[topic] = (subscription, take_waiting)
        self.get_logger().info(f"recording {topic} ({type_name})")

    # -- status ---------------------------------------------------------------------

    def _totals(self) -> tuple[int, int]:
        counters = self._counters.values()
        return sum(c.received for c in counters), sum(c.dropped for c in counters)

    def _report(self) -> None:
        received, dropped = self._totals()
        now = time.monotonic()
        then, received_then = self._last_status
        self._last_status = (now, received)
        rate = (received - received_then) / max(now - then, 1e-9)
        self.get_logger().info(
            f"recorded {received} messages on {len(self._counters)} topics "
            f"({rate:.0f} msg/s), {dropped} dropped, writer backlog max "
            f"{self._thread.max_backlog}, {self._writer.raised_log_times} log times raised "
            f"to keep order, {len(self._writer.files)} file(s)")
        if self._thread.error is not None:
            self.get_logger().error(f"bag writer failed: {self._thread.error}")

    def destroy_node(self):
        if not self._closed:
            self._closed = True
            # what arrived before the stop but was not taken yet goes in the file too
            for topic, (subscription, take_waiting) in self._raw_subscriptions.items():
                try:
                    take_waiting(None)
                except Exception as error:  # noqa: BLE001 - the file is finished regardless
                    self.get_logger().warning(f"{topic}: last messages not taken: {error}")
                self.destroy_subscription(subscription)
            self._thread.stop()
            received, dropped = self._totals()
            per_topic = ", ".join(f"{t} {c.received}" + (f" ({c.dropped} dropped)"
                                                         if c.dropped else "")
                                  for t, c in sorted(self._counters.items()))
            message = (f"bag {self._writer.directory} finished: {received} messages, "
                       f"{dropped} dropped, {len(self._writer.files)} file(s); {per_topic}")
            if self._thread.error is not None:
                self.get_logger().error(f"bag writer failed: {self._thread.error}; {message}")
            else:
                self.get_logger().info(message)
        return super().destroy_node()


def main(args=None):
    """Console script ``recorder``."""
    exit_after(RecorderNode, args)


if __name__ == "__main__":
    main()
