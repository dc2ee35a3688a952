"""Writing a bag: a directory of rosbag2-format MCAP files plus ``metadata.yaml``.

Each file has profile ``ros2``, one ``ros2msg`` schema per type (full
definition, :mod:`.schema`), one ``cdr`` channel per topic with the
``offered_qos_profiles`` and ``topic_type_hash`` metadata rosbag2 writes,
chunks compressed with zstd (or lz4, or none), message log time = receive
time and publish time = send time. Log times are non-decreasing in every
file, as rosbag2 writes them (it stamps each message as its one callback
thread takes it): a recorder hands messages over in :class:`LogTimeOrder`'s
order, and :meth:`BagWriter.write` raises a log time that still comes in
below the file's latest to that latest (counted in ``raised_log_times``), so
``mcap doctor --strict-message-order`` passes and chunks never overlap in
time. Finished files carry the summary and
indexes and a ``rosbag2`` metadata record; ``metadata.yaml`` is rewritten on
every split and on close.

Crash safety: the file is written unbuffered, so every chunk is on disk as
soon as it is complete; a writer killed with SIGKILL loses only the chunk in
progress (``flush_chunk`` bounds how much that is), and :mod:`.reader`
recovers the rest.
"""
from __future__ import annotations

import heapq
import itertools
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

from ..core.validation import BifmorphError, require_choice, require_positive
from . import schema
from .qos import dump_profiles

#: rosbag2 metadata.yaml version written by Jazzy (rosbag2 0.26).
METADATA_VERSION = 9

#: ``ros_distro`` field of metadata.yaml.
ROS_DISTRO = "jazzy"

#: Name of the metadata file of a bag directory.
METADATA_FILE = "metadata.yaml"

#: Compression name -> (mcap writer setting, metadata.yaml ``compression_format``).
#: Chunk compression lives inside MCAP, so rosbag2 reports no file compression.
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}

#: Default uncompressed chunk size (bytes); rosbag2's MCAP default is 768 KiB.
DEFAULT_CHUNK_SIZE = 768 * 1024

#: MCAP header ``library`` field (free text naming the writer).
LIBRARY = "bifmorph recorder (rosbag2 mcap format)"


#: Wall seconds a recorder holds messages back to put them in receive order:
#: each subscription is taken in batches (up to 200 messages, ~60 ms of a
#: 3500 steps/s loop) one topic after the other, and a busy executor takes them
#: later still; 1 s covers that with a margin, and costs ~8000 messages of memory.
REORDER_WINDOW = 1.0

#: Nanoseconds per second.
NANOSECONDS = 1_000_000_000


class BagWriteError(BifmorphError, OSError):
    """The bag could not be created or written."""


class _UnbufferedFile:
    """A write-only file whose every ``write`` goes straight to the OS.

    The mcap writer writes whole records (a chunk, then its message indexes),
    so after each write the file ends at a record boundary that the recovery
    reader can stop at. (A ``RawIOBase`` would be re-wrapped in a buffer by
    the mcap writer, hence this small class.)
    """

    def __init__(self, path: Path):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._position = 0

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
        self._position += len(data)
        return len(data)

    def tell(self) -> int:
        return self._position

    def flush(self) -> None:
        """Nothing is buffered."""

    def close(self) -> None:
        os.close(self._fd)


@dataclass
class TopicInfo:
    """A recorded topic: its type, offered QoS, type hash and message count."""

    name: str
    type: str
    offered_qos_profiles: list = field(default_factory=list)
    type_description_hash: str = ""
    message_count: int = 0

    def metadata_entry(self) -> dict:
        """This topic's entry of ``topics_with_message_count`` in metadata.yaml."""
        return {"topic_metadata": {
            "name": self.name, "type": self.type, "serialization_format": "cdr",
            "offered_qos_profiles": list(self.offered_qos_profiles),
            "type_description_hash": self.type_description_hash},
            "message_count": self.message_count}


@dataclass
class _FileInfo:
    path: Path
    start: int | None = None
    end: int | None = None
    message_count: int = 0

    def metadata_entry(self) -> dict:
        """This file's entry of ``files`` in metadata.yaml."""
        start = self.start or 0
        return {"path": self.path.name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": (self.end or start) - start},
                "message_count": self.message_count}


@dataclass(frozen=True)
class WriterOptions:
    """How a bag is written.

    Parameters
    ----------
    compression : str
        Chunk compression: ``"zstd"``, ``"lz4"`` or ``"none"``.
    chunk_size : int
        Uncompressed chunk size in bytes before a chunk is closed.
    split_size : int
        Start a new file when the current one reaches this many bytes; 0: never.
    split_duration : float
        Start a new file after this many seconds of log time; 0: never.
    """

    compression: str = "zstd"
    chunk_size: int = DEFAULT_CHUNK_SIZE
    split_size: int = 0
    split_duration: float = 0.0

    def __post_init__(self):
        require_choice("compression", self.compression, tuple(COMPRESSIONS))
        require_positive("chunk_size", self.chunk_size)
        require_positive("split_size", self.split_size, allow_zero=True)
        require_positive("split_duration", self.split_duration, allow_zero=True)


def default_bag_name(now: float | None = None) -> str:
    """``bifmorph_YYYY_MM_DD-HH_MM_SS`` (rosbag2 names bags ``rosbag2_<same>``)."""
    return time.strftime("bifmorph_%Y_%m_%d-%H_%M_%S", time.localtime(now))


class LogTimeOrder:
    """Puts messages taken from several subscriptions back into receive order.

    Items are tuples whose third element is the log (receive) time in
    nanoseconds, e.g. ``(topic, data, log_time, publish_time, sequence)``.
    :meth:`ready` hands back, sorted by log time (ties in arrival order),
    those received more than ``window`` seconds before ``now``; a message that
    arrives later than that may still be out of order and is raised by the
    writer. :meth:`drain` hands back everything.

    Parameters
    ----------
    window : float
        Seconds a message is held back (>= 0).
    """

    def __init__(self, window: float = REORDER_WINDOW):
        self._window = int(require_positive("window", window, allow_zero=True) * NANOSECONDS)
        self._heap: list = []
        self._arrival = itertools.count()

    def __len__(self) -> int:
        return len(self._heap)

    def push(self, item: tuple) -> None:
        """Hold one message."""
        heapq.heappush(self._heap, (item[2], next(self._arrival), item))

    def ready(self, now: int) -> list[tuple]:
        """Messages received before ``now - window`` (ns since the epoch), oldest first."""
        heap, due = self._heap, now - self._window
        out = []
        while heap and heap[0][0] <= due:
            out.append(heapq.heappop(heap)[2])
        return out

    def drain(self) -> list[tuple]:
        """Every held message, oldest first."""
        return [heapq.heappop(self._heap)[2] for _ in range(len(self._heap))]


class BagWriter:
    """Writes one bag directory ``directory`` (created; must not exist or be empty).

    Parameters
    ----------
    directory : path
        The bag directory; files are ``<name>_<i>.mcap`` with ``name`` its basename.
    options : WriterOptions
        Compression, chunk size, splitting.

    Raises
    ------
    BagWriteError
        If the directory exists and is not empty, or cannot be created.
    """

    def __init__(self, directory: str | os.PathLike, options: WriterOptions = WriterOptions()):
        self.directory = Path(directory)
        self.options = options
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            if any(self.directory.iterdir()):
                raise BagWriteError(f"bag directory {self.directory} exists and is not empty")
        except OSError as error:
            if isinstance(error, BagWriteError):
                raise
            raise BagWriteError(f"cannot create bag directory {self.directory}: {error}") from None
        self.topics: dict[str, TopicInfo] = {}
        self._files: list[_FileInfo] = []
        self._stream: _UnbufferedFile | None = None
        self._writer: Writer | None = None
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._definitions: dict[str, str] = {}
        self._closed = False
        self._latest_log_time = 0
        #: Messages whose log time came in below the latest written and was raised to it.
        self.raised_log_times = 0
        self._open_file()

    # -- files ------------------------------------------------------------------

    @property
    def files(self) -> list[Path]:
        """Paths of the files written so far (the last one is open until ``close``)."""
        return [info.path for info in self._files]

    @property
    def message_count(self) -> int:
        return sum(info.message_count for info in self._files)

    @property
    def bytes_written(self) -> int:
        """Bytes on disk in the current file (complete chunks only)."""
        return self._stream.tell() if self._stream is not None else 0

    def _open_file(self) -> None:
        path = self.directory / f"{self.directory.name}_{len(self._files)}.mcap"
        try:
            self._stream = _UnbufferedFile(path)
        except OSError as error:
            raise BagWriteError(f"cannot create {path}: {error}") from None
        self._writer = Writer(self._stream, chunk_size=self.options.chunk_size,
                              compression=COMPRESSIONS[self.options.compression])
        self._writer.start(profile="ros2", library=LIBRARY)
        self._files.append(_FileInfo(path))
        self._channels = {}
        self._schemas = {}
        for topic in self.topics.values():
            self._register(topic)

    def _finish_file(self) -> None:
        self._writer.add_metadata("rosbag2", {
            "serialized_metadata": yaml.safe_dump(self._metadata(), sort_keys=False),
            "ROS_DISTRO": ROS_DISTRO})
        self._writer.finish()
        self._stream.close()
        self._writer = None
        self._stream = None

    def split(self) -> None:
        """Finish the current file and continue in a new one."""
        self._finish_file()
        self._open_file()
        self.write_metadata()

    # -- topics and messages ----------------------------------------------------

    def add_topic(self, name: str, type_name: str, *, offered_qos_profiles=(),
                  type_description_hash: str | None = None,
                  definition: str | None = None) -> None:
        """Declare a topic before its first message (again: updates nothing).

        ``definition`` is the full ``ros2msg`` text and ``type_description_hash``
        the RIHS01 hash; by default both come from the installed interface
        files (:mod:`.schema`).
        """
        if name in self.topics:
            return
        if type_description_hash is None:
            type_description_hash = schema.type_description_hash(type_name)
        topic = TopicInfo(name, type_name, [dict(p) for p in offered_qos_profiles],
                          type_description_hash)
        self._definitions[type_name] = (definition if definition is not None
                                        else schema.full_definition(type_name))
        self.topics[name] = topic
        self._register(topic)

    def _register(self, topic: TopicInfo) -> None:
        schema_id = self._schemas.get(topic.type)
        if schema_id is None:
            schema_id = self._writer.register_schema(
                topic.type, "ros2msg", self._definitions[topic.type].encode("utf-8"))
            self._schemas[topic.type] = schema_id
        self._channels[topic.name] = self._writer.register_channel(
            topic.name, "cdr", schema_id,
            {"offered_qos_profiles": dump_profiles(topic.offered_qos_profiles),
             "topic_type_hash": topic.type_description_hash})

    def write(self, topic: str, data: bytes, log_time: int, publish_time: int,
              sequence: int = 0) -> None:
        """Append one serialized message (times in nanoseconds since the epoch).

        Splits first when the current file is past ``split_size`` or
        ``split_duration``. A log time below the latest one written is raised
        to it (and counted in ``raised_log_times``): log times never decrease.
        """
        if log_time < self._latest_log_time:
            log_time = self._latest_log_time
            self.raised_log_times += 1
        self._latest_log_time = log_time
        current = self._files[-1]
        if current.message_count and self._split_due(current, log_time):
            self.split()
            current = self._files[-1]
        self._writer.add_message(self._channels[topic], log_time, data, publish_time,
                                 sequence & 0xFFFFFFFF)
        if current.start is None:
            current.start = log_time
        current.end = log_time
        current.message_count += 1
        self.topics[topic].message_count += 1

    def _split_due(self, current: _FileInfo, log_time: int) -> bool:
        options = self.options
        if options.split_size and self._stream.tell() >= options.split_size:
            return True
        return bool(options.split_duration
                    and log_time - current.start >= options.split_duration * 1e9)

    def flush_chunk(self) -> None:
        """Close the chunk in progress now, so it survives a crash (smaller chunks)."""
        if self._writer is not None:
            self._writer.flush()

    # -- metadata ---------------------------------------------------------------

    def _metadata(self) -> dict:
        starts = [f.start for f in self._files if f.start is not None]
        ends = [f.end for f in self._files if f.end is not None]
        start = min(starts) if starts else 0
        end = max(ends) if ends else start
        compression = self.options.compression
        return {"rosbag2_bagfile_information": {
            "version": METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": end - start},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self.message_count,
            "topics_with_message_count": [
                topic.metadata_entry() for topic in self.topics.values()],
            # Chunk compression is internal to MCAP: rosbag2 would report the
            # file as uncompressed; the chunk codec is named in custom_data.
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [f.path.name for f in self._files],
            "files": [f.metadata_entry() for f in self._files],
            "custom_data": {"mcap_chunk_compression": compression},
            "ros_distro": ROS_DISTRO,
        }}

    def write_metadata(self) -> None:
        """(Re)write ``metadata.yaml`` atomically."""
        path = self.directory / METADATA_FILE
        partial = path.with_suffix(".yaml.partial")
        partial.write_text(yaml.safe_dump(self._metadata(), sort_keys=False))
        partial.replace(path)

    # -- closing ----------------------------------------------------------------

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        """Finish the last file (summary, indexes) and write ``metadata.yaml``. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self._finish_file()
        self.write_metadata()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()
