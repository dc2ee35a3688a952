"""Reading bags: a bag directory (with or without ``metadata.yaml``) or one ``.mcap``.

Finished files are summarized from their index (like ``ros2 bag info``).
Messages are read sequentially with the mcap library's stream reader (the
one its ``NonSeekingReader`` uses), which needs no index, so a file whose
writer was killed (no summary, no footer) still yields every message of
every complete chunk: with
``recover=True`` reading stops cleanly at the damage and records it in
:attr:`Bag.problems`; without it the damage is a :class:`BagError`. Every
failure is one line naming the file and what is wrong.

Decoded messages follow the installed definitions: a message recorded before
fields were added to its type (the stations of issue 15) reads with those
fields at their definition's default, which is what such a message meant
(``station_position 0.5``: the paper's single station at x = 1/2).
"""
from __future__ import annotations

import copy
import os
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import EndOfFile, InvalidMagic, McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Header, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import MCAP0_MAGIC

from ..core.validation import BifmorphError, ParameterError
from .qos import load_profiles
from .schema import SchemaError, full_definition
from .writer import METADATA_FILE


class BagError(BifmorphError):
    """A bag is missing, truncated, corrupt or not in the expected format."""


class BagNotFoundError(BagError, ParameterError):
    """The path given as a bag does not exist or holds no bag (bad input)."""


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: serialized bytes and the two time stamps (ns since epoch).

    ``decoded`` is set when read with ``decode=True`` (an mcap_ros2 dynamic message).
    """

    topic: str
    type: str
    log_time: int
    publish_time: int
    sequence: int
    data: bytes
    decoded: Any = None


@dataclass(frozen=True)
class TopicSummary:
    name: str
    type: str
    message_count: int
    offered_qos_profiles: tuple = ()
    type_description_hash: str = ""


@dataclass(frozen=True)
class FileSummary:
    """One MCAP file of a bag; ``finished`` is False for a file without summary."""

    path: Path
    size: int
    finished: bool
    message_count: int
    start: int
    end: int
    chunk_count: int
    compression: tuple = ()
    profile: str = ""
    problem: str = ""


@dataclass(frozen=True)
class BagSummary:
    """What ``bifmorph bag info`` shows. Times in ns since the epoch."""

    path: Path
    files: tuple
    topics: tuple
    message_count: int
    start: int
    end: int
    problems: tuple = ()

    @property
    def duration(self) -> int:
        return self.end - self.start

    @property
    def compression(self) -> tuple:
        return tuple(sorted({c for f in self.files for c in f.compression}))

    @property
    def recovered(self) -> bool:
        return any(not f.finished for f in self.files)


def _file_order(path: Path) -> tuple:
    match = re.search(r"_(\d+)\.mcap$", path.name)
    return (int(match.group(1)) if match else -1, path.name)


class Bag:
    """An opened bag.

    Parameters
    ----------
    path : path
        A bag directory or a single ``.mcap`` file.
    recover : bool
        Read unfinished or damaged files up to the damage instead of failing.

    Raises
    ------
    BagNotFoundError
        If ``path`` does not exist or holds no ``.mcap`` file.
    BagError
        If ``metadata.yaml`` is unreadable or names a missing file.
    """

    def __init__(self, path: str | os.PathLike, *, recover: bool = False):
        self.path = Path(path)
        self.recover = recover
        self.problems: list[str] = []
        self.metadata: dict | None = None
        if self.path.is_dir():
            self.files = self._directory_files()
        elif self.path.is_file():
            self.files = [self.path]
        else:
            raise BagNotFoundError(f"bag {self.path} does not exist")
        self._forms: dict = {}
        self._summaries: dict = {}

    def _directory_files(self) -> list[Path]:
        metadata_path = self.path / METADATA_FILE
        if metadata_path.is_file():
            try:
                loaded = yaml.safe_load(metadata_path.read_text(encoding="utf-8"))
                info = loaded["rosbag2_bagfile_information"]
                names = list(info["relative_file_paths"])
            except (yaml.YAMLError, KeyError, TypeError, UnicodeDecodeError) as error:
                raise BagError(f"{metadata_path}: not a rosbag2 metadata file "
                               f"({type(error).__name__}: {error})".replace("\n", " ")) from None
            self.metadata = info
            files = [self.path / name for name in names]
            missing = [str(f) for f in files if not f.is_file()]
            if missing:
                raise BagError(f"{metadata_path} names files that do not exist: "
                               f"{', '.join(missing)}")
            # A file the recorder started after the last metadata update (killed).
            extra = sorted(set(self.path.glob("*.mcap")) - set(files), key=_file_order)
            return files + extra
        files = sorted(self.path.glob("*.mcap"), key=_file_order)
        if not files:
            raise BagNotFoundError(f"bag directory {self.path} holds no .mcap file")
        return files

    # -- problems -------------------------------------------------------------------

    def _damage(self, path: Path, position: int, error: Exception) -> None:
        """Record (recover) or raise the damage found at ``position`` in ``path``."""
        size = path.stat().st_size
        if isinstance(error, InvalidMagic):
            problem = f"{path}: not an MCAP file (bad magic bytes at the start or end)"
            raise BagError(problem)
        if isinstance(error, EndOfFile) or position >= size:
            what = (f"ends at byte {size} without summary and footer (truncated, or its "
                    f"writer did not finish it, e.g. it was killed)")
        else:
            detail = str(error).replace("\n", " ") or type(error).__name__
            what = f"is corrupt near byte {position} of {size} ({detail})"
        if not self.recover:
            raise BagError(f"{path} {what}; use --recover (recover=True) to read the "
                           f"messages of its complete chunks")
        self.problems.append(f"{path} {what}; read up to the damage")

    # -- summary --------------------------------------------------------------------

    def summary(self) -> BagSummary:
        """Summary of every file; unfinished files are scanned (``recover=True``) or fail."""
        files = [self._file_summary(path) for path in self.files]
        topics: dict[str, dict] = {}
        for path in self.files:
            for name, entry in self._topics_of(path).items():
                merged = topics.setdefault(name, {**entry, "message_count": 0})
                merged["message_count"] += entry["message_count"]
        starts = [f.start for f in files if f.message_count]
        ends = [f.end for f in files if f.message_count]
        return BagSummary(
            path=self.path, files=tuple(files),
            topics=tuple(TopicSummary(**entry) for entry in topics.values()),
            message_count=sum(f.message_count for f in files),
            start=min(starts) if starts else 0, end=max(ends) if ends else 0,
            problems=tuple(dict.fromkeys(self.problems)))

    def _indexed_summary(self, path: Path):
        """``(summary, profile)`` from the file's index; summary None if it has none.

        Raises :class:`BagError` if the file does not start like an MCAP file.
        """
        if path not in self._summaries:
            with open(path, "rb") as stream:
                if stream.read(len(MCAP0_MAGIC)) != MCAP0_MAGIC:
                    self._damage(path, 0, InvalidMagic(b""))
                stream.seek(0)
                try:
                    reader = SeekingReader(stream, record_size_limit=path.stat().st_size)
                    profile = reader.get_header().profile
                    self._summaries[path] = (reader.get_summary(), profile)
                except Exception:  # noqa: BLE001 - no usable index: scan the file instead
                    self._summaries[path] = (None, "")
        return self._summaries[path]

    def _file_summary(self, path: Path) -> FileSummary:
        summary, profile = self._indexed_summary(path)
        size = path.stat().st_size
        if summary is not None and summary.statistics is not None:
            stats = summary.statistics
            return FileSummary(
                path=path, size=size, finished=True, message_count=stats.message_count,
                start=stats.message_start_time, end=stats.message_end_time,
                chunk_count=stats.chunk_count,
                compression=tuple(sorted({c.compression or "none"
                                          for c in summary.chunk_indexes})),
                profile=profile)
        count, start, end, chunks, codecs, profile = 0, None, None, 0, set(), ""
        problems_before = len(self.problems)
        for kind, record in self._records(path):
            if kind == "header":
                profile = record.profile
            elif kind == "chunk":
                chunks += 1
                codecs.add(record.compression or "none")
            elif kind == "message":
                count += 1
                start = record.log_time if start is None else min(start, record.log_time)
                end = record.log_time if end is None else max(end, record.log_time)
        problem = self.problems[-1] if len(self.problems) > problems_before else ""
        return FileSummary(path=path, size=size, finished=False, message_count=count,
                           start=start or 0, end=end or 0, chunk_count=chunks,
                           compression=tuple(sorted(codecs)), profile=profile,
                           problem=problem)

    def _topics_of(self, path: Path) -> dict[str, dict]:
        summary, _ = self._indexed_summary(path)
        channels, schemas, counts = {}, {}, {}
        if summary is not None and summary.statistics is not None:
            channels, schemas = summary.channels, summary.schemas
            counts = dict(summary.statistics.channel_message_counts)
        else:
            for kind, record in self._records(path):
                if kind == "channel":
                    channels[record.id] = record
                elif kind == "schema":
                    schemas[record.id] = record
                elif kind == "message":
                    counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
        topics = {}
        for channel_id, channel in channels.items():
            schema = schemas.get(channel.schema_id)
            topics[channel.topic] = {
                "name": channel.topic,
                "type": schema.name if schema is not None else "",
                "message_count": counts.get(channel_id, 0),
                "offered_qos_profiles": tuple(load_profiles(
                    channel.metadata.get("offered_qos_profiles", ""))),
                "type_description_hash": channel.metadata.get("topic_type_hash", "")}
        return topics

    # -- sequential reading ---------------------------------------------------------

    def _records(self, path: Path) -> Iterator[tuple[str, Any]]:
        """``(kind, record)`` of schemas, channels, chunks and messages in file order.

        Uses the non-seeking reader (no index needed); stops at damage
        (recover) or raises :class:`BagError`.
        """
        kinds = {Header: "header", Schema: "schema", Channel: "channel", Message: "message"}
        with open(path, "rb") as stream:
            reader = StreamReader(stream, emit_chunks=True, validate_crcs=True,
                                  record_size_limit=path.stat().st_size)
            try:
                for record in reader.records:
                    if isinstance(record, Chunk):
                        # Break up before yielding anything: a damaged chunk yields nothing.
                        inner = breakup_chunk(record, validate_crc=True)
                        yield "chunk", record
                        for item in inner:
                            kind = kinds.get(type(item))
                            if kind is not None:
                                yield kind, item
                    else:
                        kind = kinds.get(type(record))
                        if kind is not None:
                            yield kind, record
            except Exception as error:  # noqa: BLE001 - every damage becomes one BagError line
                self._damage(path, stream.tell(), error)

    def messages(self, topics: Iterable[str] | None = None, *,
                 decode: bool = False, upgrade: bool = False) -> Iterator[BagMessage]:
        """Every message of every file in file order (= receive order for our recorder).

        Parameters
        ----------
        topics : iterable of str, optional
            Only these topics.
        decode : bool
            Also decode each message with ``mcap_ros2`` (``BagMessage.decoded``), in
            the installed definition of its type (see the module notes).
        upgrade : bool
            ``BagMessage.data`` in the installed definition too: a message recorded
            before fields were added to its type is serialized again with them at
            their defaults (what ``replay`` publishes: a subscriber of the installed
            type cannot take the shorter recorded bytes).
        """
        wanted = None if topics is None else set(topics)
        for path in self.files:
            schemas, channels = {}, {}
            for kind, record in self._records(path):
                if kind == "schema":
                    schemas[record.id] = record
                elif kind == "channel":
                    channels[record.id] = record
                elif kind == "message":
                    channel = channels.get(record.channel_id)
                    if channel is None:
                        self._damage(path, 0, McapError(
                            f"message on unknown channel {record.channel_id}"))
                        return
                    if wanted is not None and channel.topic not in wanted:
                        continue
                    schema = schemas.get(channel.schema_id)
                    data = record.data
                    if upgrade and schema is not None:
                        data = self._form(schema, channel).serialized(data)
                    decoded = self._form(schema, channel).decode(data) if decode else None
                    yield BagMessage(channel.topic, schema.name if schema else "",
                                     record.log_time, record.publish_time, record.sequence,
                                     data, decoded)

    def _form(self, schema, channel) -> _Checked:
        """How messages of ``schema`` on ``channel`` read in the installed definition."""
        if schema is None:
            raise BagError(f"{self.path}: topic {channel.topic} has no schema to decode with")
        key = (schema.name, schema.data)
        form = self._forms.get(key)
        if form is None:
            if channel.message_encoding != "cdr" or schema.encoding != "ros2msg":
                raise BagError(f"{self.path}: topic {channel.topic} is not ros2msg/cdr "
                               f"({schema.encoding}/{channel.message_encoding})")
            try:
                form = _InstalledForm(schema)
            except Exception as error:  # noqa: BLE001 - a bad schema is one BagError line
                raise BagError(f"{self.path}: cannot parse the schema of {schema.name}: "
                               f"{error}") from None
            form = self._forms[key] = _Checked(form, self.path, schema.name, channel.topic)
        return form


def _fields_only(definition: str) -> list[list[str]]:
    """The declarations of a ``ros2msg`` schema text, each split in words (comments dropped)."""
    return [line for line in (raw.split("#", 1)[0].split() for raw in definition.splitlines())
            if line]


class _InstalledForm:
    """Messages of one recorded schema, decoded and serialized in the installed definition.

    A field the installed type has and the recorded schema lacks takes its installed
    default (``float64 station_position 0.5``): the value a message from before it
    meant. The recorded fields keep their values. A type that is not installed, or
    whose declarations did not change, reads as recorded.
    """

    def __init__(self, schema: Schema):
        from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

        self._recorded = generate_dynamic(schema.name, schema.data.decode())[schema.name]
        self._encode = None  # None: the recorded bytes are the installed form
        try:
            installed = full_definition(schema.name)
        except SchemaError:
            return
        if _fields_only(installed) == _fields_only(schema.data.decode()):
            return
        self._encode = serialize_dynamic(schema.name, installed)[schema.name]
        decode_installed = generate_dynamic(schema.name, installed)[schema.name]
        # a message of the installed type with every field at its default
        template = decode_installed(self._encode({}))
        self._installed_type = type(template)
        self._defaults = {name: getattr(template, name) for name in template.__slots__}

    def decode(self, data: bytes):
        """The message in the installed definition, from recorded bytes."""
        recorded = self._recorded(data)
        if self._encode is None:
            return recorded
        message = self._installed_type()
        for name, value in self._defaults.items():
            # a default is copied: no list shared between messages
            setattr(message, name, getattr(recorded, name) if hasattr(recorded, name)
                    else copy.deepcopy(value))
        return message

    def serialized(self, data: bytes) -> bytes:
        """The recorded bytes serialized in the installed definition."""
        return data if self._encode is None else self._encode(self.decode(data))


@dataclass(frozen=True)
class _Checked:
    """An :class:`_InstalledForm` whose failures are one :class:`BagError` line."""

    form: _InstalledForm
    path: Path
    type_name: str
    topic: str

    def decode(self, data: bytes):
        try:
            return self.form.decode(data)
        except Exception as error:  # noqa: BLE001
            raise BagError(f"{self.path}: cannot decode a {self.type_name} message on "
                           f"{self.topic}: {error}") from None

    def serialized(self, data: bytes) -> bytes:
        try:
            return self.form.serialized(data)
        except Exception as error:  # noqa: BLE001
            raise BagError(f"{self.path}: cannot convert a {self.type_name} message on "
                           f"{self.topic} to the installed definition: {error}") from None


def open_bag(path: str | os.PathLike, *, recover: bool = False) -> Bag:
    """Open a bag directory or ``.mcap`` file (see :class:`Bag`)."""
    return Bag(path, recover=recover)


__all__ = ["Bag", "BagError", "BagMessage", "BagNotFoundError", "BagSummary", "FileSummary",
           "TopicSummary", "open_bag"]
