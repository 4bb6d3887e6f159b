"""``BagWriter``: a rosbag2 bag directory (metadata.yaml + ``<dir>_0.mcap``, ``<dir>_1.mcap``, …).

The caller's ``write`` only validates and puts a tuple on a queue (~1 µs); a writer thread
owns the file (``mcapfile.McapFile``: a message costs it one pack of the record's head and one
copy into the chunk buffer, a chunk compression, CRC and ``os.writev`` without the GIL), closes a zstd/lz4
chunk every ``chunk_size`` bytes or ``chunk_interval_s`` seconds, whichever comes first, and
writes each chunk straight to the file descriptor (no user-space buffering), so after a kill
-9 only the open chunk is lost.  The thread wakes every few milliseconds and yields the GIL
every few messages so that a real-time caller is not held up.  An I/O error (disk full, file
size limit) stops the recording; it is reported by ``error``, by the next ``write`` and by
``close`` as a ``RecordingError`` — never by an exception in the caller's thread at an
arbitrary time.

Splitting (as rosbag2's SequentialWriter does): before a message is written, the current
file is finished and ``<dir>_<n+1>.mcap`` started when the file holds ``max_file_size``
bytes or more, or the message is more than ``max_file_duration_s`` after the file's first
message.  Every file is a complete MCAP (header, all schemas, channels and metadata
records, summary, indexes and the ``rosbag2`` metadata record); metadata.yaml, written at
close, lists them all.  Splitting is what bounds memory over long recordings: a file keeps
its chunk indexes (packed, ~130 B a chunk) until it is finished.
"""

from __future__ import annotations

import atexit
import os
import queue
import threading
import time
import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

from .bagmeta import (FileSummary, TopicSummary, bag_metadata_dict, metadata_yaml, serialized_metadata,
                      write_metadata_yaml)
from .errors import RecordingError, RecordingInputError
from .mcapfile import McapFile
from .mcapio import Compression
from .qos import QosProfile, dump_qos_yaml, parse_qos
from .schema import definition_text, normalize_type, type_hash

__all__ = ["BagWriter", "Compression", "WriterStats", "mcap_file_name"]

LIBRARY = "muscle_ros.recording (mcap python)"


@dataclass(frozen=True)
class WriterStats:
    messages_queued: int
    messages_written: int
    messages_dropped: int
    log_times_clamped: int
    timed_chunk_flushes: int
    bytes_written: int          # of all files
    files: int = 1              # files started (1 + splits)


def mcap_file_name(bag_dir: Path, index: int = 0) -> str:
    """rosbag2's name of the ``index``-th file of bag directory ``bag_dir``: ``<dir>_<index>.mcap``."""
    return f"{bag_dir.name}_{index}.mcap"


@dataclass
class _File:
    """One file of the bag: its name and what it holds (for metadata.yaml ``files``)."""
    name: str
    start_ns: int = 0
    end_ns: int = 0
    count: int = 0


@dataclass
class _Topic:
    name: str
    msgtype: str
    qos: tuple[QosProfile, ...]
    index: int
    count: int = 0


_MSG, _TOPIC, _META, _CLOSE = 0, 1, 2, 3
_OPEN: "weakref.WeakSet[BagWriter]" = weakref.WeakSet()


@atexit.register
def _close_open_writers() -> None:
    """A normal interpreter exit (also after an uncaught exception) still finishes every bag."""
    for w in list(_OPEN):
        try:
            w.close(timeout_s=10.0)
        except RecordingError:
            pass
_YIELD_EVERY = 16   # messages between GIL yields of the writer thread
_BATCH_S = 0.005    # the writer thread sleeps this long whenever its queue runs empty
# 4 MiB, as rosbag2's zstd_small preset.  A group's tick (~265 kB at 700 muscles) filled a
# 256 kB chunk by itself, so zstd never saw a names block twice: over the messages of a
# 700-muscle bag, 4 MiB chunks compress 107-121x instead of 34-38x in 0.4x the CPU time
# (docs/performance.md, "Recording a whole body").
CHUNK_SIZE = 4 * 1024 * 1024


class BagWriter:
    def __init__(self, path: "str | os.PathLike[str]", compression: "str | Compression" = "zstd", *,
                 chunk_size: int = CHUNK_SIZE, chunk_interval_s: float = 0.25,
                 max_pending: int = 200_000, max_file_duration_s: float = 0.0,
                 max_file_size: int = 0) -> None:
        """``chunk_size``: uncompressed bytes after which a chunk is closed (for a node the time
        limit ``chunk_interval_s`` comes first: its full stream is ~0.7 MB/s; a 700-muscle group's
        ~265 MB/s fills a ``CHUNK_SIZE`` chunk every ~16 ms).
        ``max_file_duration_s`` / ``max_file_size`` (bytes): split limits, 0 = no limit."""
        self.compression = Compression.parse(compression)
        if not isinstance(chunk_size, int) or chunk_size < 1024:
            raise RecordingInputError("chunk_size", chunk_size, "an integer >= 1024 bytes")
        if not chunk_interval_s > 0:
            raise RecordingInputError("chunk_interval_s", chunk_interval_s, "a number > 0 seconds")
        if isinstance(max_file_duration_s, bool) or not isinstance(max_file_duration_s, (int, float)) \
                or not 0 <= max_file_duration_s < float("inf"):
            raise RecordingInputError("max_file_duration_s", max_file_duration_s,
                                      "a number of seconds >= 0 (0 = no split by duration)")
        if isinstance(max_file_size, bool) or not isinstance(max_file_size, int) or \
                not (max_file_size == 0 or max_file_size >= 64 * 1024):
            raise RecordingInputError("max_file_size", max_file_size,
                                      "an integer number of bytes >= 65536, or 0 (no split by size)")
        self.path = Path(path)
        self._chunk_size = chunk_size
        self._max_file_ns = int(max_file_duration_s * 1e9)
        self._max_file_size = max_file_size
        self._files: list[_File] = []
        self._bytes_before = 0   # bytes of the files already finished
        self._fd = -1
        self._mcap: McapFile
        self._open_dir()
        self._open_file()  # file 0 in the caller: a start-up error raises here
        self._chunk_interval = float(chunk_interval_s)
        self._max_pending = max_pending
        self._topics: dict[str, _Topic] = {}
        self._queue: "queue.SimpleQueue[tuple[Any, ...]]" = queue.SimpleQueue()
        self._error: RecordingError | None = None
        self._closed = False
        self._close_lock = threading.Lock()
        # Counters: each written by one thread only.
        self._put = 0
        self._dropped_caller = 0
        self._got = 0
        self._written = 0
        self._dropped_writer = 0
        self._clamped = 0
        self._chunks = 0
        self._start_ns = 0
        self._end_ns = 0
        self._custom: dict[str, str] = {}
        self._thread = threading.Thread(target=self._run, name=f"bag-writer:{self.path.name}", daemon=True)
        self._thread.start()
        _OPEN.add(self)

    # ---------------------------------------------------------------- files
    @property
    def mcap_path(self) -> Path:
        """The file being written (the last one after close)."""
        return self.path / self._files[-1].name

    @property
    def mcap_paths(self) -> list[Path]:
        """Every file of the bag so far, in order."""
        return [self.path / f.name for f in self._files]

    def _open_file(self) -> None:
        """Create ``<dir>_<n>.mcap`` and start its McapFile (raises RecordingError)."""
        name = mcap_file_name(self.path, len(self._files))
        path = self.path / name
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except OSError as exc:
            raise RecordingError(f"cannot create bag file {path}: {exc.strerror or exc}") from None
        try:
            mcap = McapFile(fd, self.compression.mcap_name(), self._chunk_size, profile="ros2", library=LIBRARY)
        except OSError as exc:
            os.close(fd)
            raise RecordingError(f"cannot write bag file {path}: {exc.strerror or exc}") from None
        if self._files:
            self._bytes_before += self._mcap.pos
        self._fd, self._mcap = fd, mcap
        self._files.append(_File(name))

    # ---------------------------------------------------------------- caller side
    def _open_dir(self) -> None:
        p = self.path
        try:
            if p.exists():
                if not p.is_dir():
                    raise RecordingError(f"bag path {p} exists and is not a directory; not overwriting")
                if any(p.iterdir()):
                    raise RecordingError(f"bag directory {p} exists and is not empty; not overwriting")
            else:
                p.mkdir(parents=True)
        except OSError as exc:
            raise RecordingError(f"cannot create bag directory {p}: {exc.strerror or exc}") from None
        if not os.access(p, os.W_OK | os.X_OK):
            raise RecordingError(f"bag directory {p} is not writable")

    @property
    def error(self) -> RecordingError | None:
        """The I/O error that stopped the recording, if any."""
        return self._error

    @property
    def topics(self) -> dict[str, str]:
        return {t.name: t.msgtype for t in self._topics.values()}

    def add_topic(self, name: str, msgtype: str,
                  qos: "str | Sequence[QosProfile] | QosProfile | None" = None) -> None:
        """Declare a topic (and its schema) before writing to it.  Idempotent for the same type."""
        if not isinstance(name, str) or not name:
            raise RecordingInputError("topic", name, "a non-empty topic name")
        if not isinstance(msgtype, str):
            raise RecordingInputError("msgtype", msgtype, "a type name pkg/msg/Type")
        msgtype = normalize_type(msgtype)
        existing = self._topics.get(name)
        if existing is not None:
            if existing.msgtype != msgtype:
                raise RecordingInputError(f"type of topic {name}", msgtype, f"{existing.msgtype} (as first added)")
            return
        self._check_open()
        text = definition_text(msgtype)  # SchemaError now, in the caller, if unknown
        profiles = parse_qos(qos)
        topic = _Topic(name, msgtype, profiles, len(self._topics))
        self._topics[name] = topic
        self._queue.put((_TOPIC, topic, text))

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """Queue one CDR message.  Cheap; raises RecordingError if the recording has failed."""
        if self._error is not None:
            raise self._error
        if self._closed:
            raise RecordingError(f"bag {self.path} is closed")
        t = self._topics.get(topic)
        if t is None:
            raise RecordingInputError("topic", topic, "a topic declared with add_topic: " + ", ".join(self._topics))
        if type(log_time_ns) is not int or log_time_ns <= 0:
            raise RecordingInputError("log_time_ns", log_time_ns, "an integer > 0 (receive time in ns)")
        if type(publish_time_ns) is not int or publish_time_ns < 0:
            raise RecordingInputError("publish_time_ns", publish_time_ns, "an integer >= 0 (send time in ns)")
        if type(data) is not bytes:
            if not isinstance(data, (bytearray, memoryview)):
                raise RecordingInputError("data", type(data).__name__, "bytes (CDR)")
            data = bytes(data)
        if self._put - self._got >= self._max_pending:
            self._dropped_caller += 1
            return
        self._put += 1
        self._queue.put((_MSG, t.index, data, log_time_ns, publish_time_ns))

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """An MCAP metadata record (written at once, outside chunks, so it survives a crash)."""
        if not isinstance(name, str) or not name or name == "rosbag2":
            raise RecordingInputError("metadata name", name, "a non-empty name other than 'rosbag2'")
        if not isinstance(data, Mapping):
            raise RecordingInputError("metadata", type(data).__name__, "a mapping str -> str")
        for k, v in data.items():
            if not isinstance(k, str) or not isinstance(v, str):
                raise RecordingInputError(f"metadata {name}[{k!r}]", v, "str keys and str values")
        self._check_open()
        self._queue.put((_META, name, dict(data)))

    def set_custom_data(self, data: Mapping[str, str]) -> None:
        """``custom_data`` of metadata.yaml (written at close)."""
        for k, v in data.items():
            if not isinstance(k, str) or not isinstance(v, str):
                raise RecordingInputError(f"custom_data[{k!r}]", v, "str keys and str values")
        self._custom.update(data)

    def stats(self) -> WriterStats:
        return WriterStats(self._put, self._written, self._dropped_caller + self._dropped_writer,
                           self._clamped, self._chunks, self._bytes_before + self._mcap.pos, len(self._files))

    def _check_open(self) -> None:
        if self._error is not None:
            raise self._error
        if self._closed:
            raise RecordingError(f"bag {self.path} is closed")

    def close(self, timeout_s: float | None = None) -> None:
        """Finish the file (summary, indexes, footer) and write metadata.yaml.  Idempotent.
        Raises RecordingError if the recording failed (the file is then recoverable)."""
        with self._close_lock:
            if self._closed:
                return
            self._closed = True
        self._queue.put((_CLOSE,))
        self._thread.join(timeout_s)
        if self._thread.is_alive():
            raise RecordingError(f"bag writer for {self.path} did not finish within {timeout_s} s")
        if self._error is not None:
            raise self._error

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---------------------------------------------------------------- writer thread
    def _fail(self, what: str, exc: BaseException) -> None:
        reason = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
        self._error = RecordingError(f"recording to {self.mcap_path} stopped: {what}: {reason}")

    def _run(self) -> None:
        try:
            self._loop()
        except BaseException as exc:  # a bug must not leave close() waiting or the error unreported
            self._fail("writer thread failed", exc)
            self._close_fd()
        finally:
            _OPEN.discard(self)

    def _loop(self) -> None:
        schemas: dict[str, int] = {}
        by_index: dict[int, _Topic] = {}
        texts: dict[int, str] = {}                       # topic index -> schema text
        metas: list[tuple[str, dict[str, str]]] = []     # metadata records, repeated in every file
        mcap = self._mcap
        q = self._queue
        last_log = 0
        unflushed = 0
        last_flush = time.monotonic()
        interval = self._chunk_interval
        processed = 0
        while True:
            try:
                item = q.get_nowait()
            except queue.Empty:
                # Idle: sleep a batch period instead of waking for every message (a
                # real-time caller pays for each wake-up in GIL hand-overs).
                time.sleep(_BATCH_S)
                timeout = max(0.0, last_flush + interval - time.monotonic()) if unflushed else None
                try:
                    item = q.get(timeout=timeout)
                except queue.Empty:
                    item = None
            if item is not None:
                kind = item[0]
                if kind == _MSG:
                    self._got += 1
                    if self._error is not None:
                        self._dropped_writer += 1
                        continue
                    _, index, data, log, pub = item
                    if log < last_log:
                        log = last_log
                        self._clamped += 1
                    last_log = log
                    file = self._files[-1]
                    if file.count and self._split_due(file, log):
                        if not self._split(by_index, texts, metas):
                            self._dropped_writer += 1
                            continue
                        mcap, schemas = self._mcap, {}
                        for topic in sorted(by_index.values(), key=lambda t: t.index):
                            self._register(mcap, topic, texts[topic.index], schemas)
                        file = self._files[-1]
                        unflushed = 0
                    try:
                        mcap.add_message(index + 1, by_index[index].count, log, pub, data)
                    except OSError as exc:
                        self._fail("write failed", exc)
                        continue
                    by_index[index].count += 1
                    self._written += 1
                    if self._start_ns == 0:
                        self._start_ns = log
                    self._end_ns = log
                    if file.count == 0:
                        file.start_ns = log
                    file.end_ns = log
                    file.count += 1
                    unflushed += 1
                    processed += 1
                    if processed % _YIELD_EVERY == 0:
                        time.sleep(0)  # let a real-time caller take the GIL
                elif kind == _TOPIC:
                    _, topic, text = item
                    by_index[topic.index] = topic
                    texts[topic.index] = text
                    if self._error is None:
                        self._register(mcap, topic, text, schemas)
                elif kind == _META:
                    metas.append((item[1], item[2]))
                    if self._error is None:
                        try:
                            mcap.add_metadata(item[1], item[2])
                        except OSError as exc:
                            self._fail("write failed", exc)
                elif kind == _CLOSE:
                    self._finish(by_index)
                    return
            if unflushed and self._error is None and time.monotonic() - last_flush >= interval:
                try:
                    mcap.flush()
                except OSError as exc:
                    self._fail("write failed", exc)
                unflushed = 0
                last_flush = time.monotonic()
                self._chunks += 1
            elif not unflushed:
                last_flush = time.monotonic()

    def _register(self, mcap: McapFile, topic: _Topic, text: str, schemas: dict[str, int]) -> None:
        """Schema (once per type) and channel of ``topic`` in the current file (channel id:
        the topic's index + 1 in every file)."""
        try:
            sid = schemas.get(topic.msgtype)
            if sid is None:
                sid = schemas[topic.msgtype] = len(schemas) + 1
                mcap.add_schema(sid, topic.msgtype, "ros2msg", text.encode("utf-8"))
            mcap.add_channel(topic.index + 1, sid, topic.name, "cdr",
                             {"offered_qos_profiles": dump_qos_yaml(topic.qos),
                              "topic_type_hash": type_hash(topic.msgtype)})
        except OSError as exc:
            self._fail("write failed", exc)

    def _split_due(self, file: _File, log_ns: int) -> bool:
        """rosbag2's rule (SequentialWriter::should_split_bagfile), checked before each message."""
        return bool((self._max_file_size and self._mcap.pos >= self._max_file_size)
                    or (self._max_file_ns and log_ns - file.start_ns > self._max_file_ns))

    def _split(self, by_index: dict[int, _Topic], texts: dict[int, str],
               metas: list[tuple[str, dict[str, str]]]) -> bool:
        """Finish the current file and start the next one with every schema, channel and
        metadata record (the caller registers the topics).  False if that failed."""
        if not self._finish_file(by_index):
            return False
        try:
            self._open_file()
        except RecordingError as exc:
            self._error = exc
            return False
        for name, data in metas:
            try:
                self._mcap.add_metadata(name, data)
            except OSError as exc:
                self._fail("write failed", exc)
                return False
        return True

    def _bag_metadata(self, by_index: dict[int, _Topic]) -> dict[str, Any]:
        topics = [TopicSummary(t.name, t.msgtype, t.qos, t.count)
                  for t in sorted(by_index.values(), key=lambda t: t.index)]
        files = [FileSummary(f.name, f.start_ns, max(0, f.end_ns - f.start_ns), f.count) for f in self._files]
        return bag_metadata_dict(self.mcap_path.name, topics, self._start_ns, self._end_ns,
                                 self._custom, files=files)

    def _finish_file(self, by_index: dict[int, _Topic]) -> bool:
        """The rosbag2 record (the bag so far, as rosbag2 writes it), summary and footer of the
        current file, fsync and close.  False (and ``error`` set) if that failed."""
        try:
            if self._error is not None:
                return False
            meta = self._bag_metadata(by_index)
            try:
                # bare BagMetadata, only this key: as rosbag2_storage_mcap's update_metadata writes it
                self._mcap.add_metadata("rosbag2", {"serialized_metadata": serialized_metadata(meta)})
                self._mcap.finish()
                os.fsync(self._fd)
            except OSError as exc:
                self._fail("finishing the file failed", exc)
                return False
            return True
        finally:
            self._close_fd()

    def _close_fd(self) -> None:
        fd, self._fd = self._fd, -1
        if fd >= 0:
            try:
                os.close(fd)
            except OSError:
                pass

    def _finish(self, by_index: dict[int, _Topic]) -> None:
        if self._finish_file(by_index):
            try:
                write_metadata_yaml(self.path, metadata_yaml(self._bag_metadata(by_index)))
            except RecordingError as exc:
                self._error = exc
