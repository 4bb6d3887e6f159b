"""A DiagnosticArray written straight to its CDR bytes, from plain tuples.

A group's diagnostics carry one status per muscle with ~45 key/value pairs each: 23 000
``KeyValue`` objects at 500 muscles.  Building them and handing the array to rclpy cost
~155 ms per report on the test machine, most of it in two C calls (``serialize_message`` for
the bag and ``publish``'s conversion) of ~60 ms each that hold the GIL, so the tick loop
waited a whole 60 ms twice a second.  Written here in Python, the same bytes take less CPU
and the interpreter hands the GIL to the loop every switch interval while it works; the
node publishes and records these bytes.

Layout (XCDR1 little endian, alignment from the body's start, i.e. after the 4-byte
encapsulation header): ``header.stamp`` (int32 sec, uint32 nanosec), ``header.frame_id``
(string = uint32 length incl. NUL, bytes, NUL; the length aligned to 4), ``status``
(uint32 count; each: ``level`` byte, ``name``, ``message``, ``hardware_id`` strings,
``values`` = uint32 count of (``key``, ``value``) strings).
"""

from __future__ import annotations

import itertools
import struct
from collections.abc import Sequence
from typing import NamedTuple

from ..runtime.background import Steps, drain

__all__ = ["CACHE_LIMIT", "ROWS_PER_STEP", "ColumnStatuses", "RawStatus", "diagnostic_array_cdr",
           "diagnostic_array_cdr_steps"]

ROWS_PER_STEP = 8          # column rows written between two yields (~0.1 ms at 45 keys a row here)

_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_PAD = (b"", b"\x00", b"\x00\x00", b"\x00\x00\x00")


class ColumnStatuses(NamedTuple):
    """Many statuses of one shape by columns (a group's per-muscle statuses): row i has ``levels[i]``,
    ``names[i]``, ``messages[i]``, ``hardware_ids[i]`` and, for every key k, the value
    ``columns[k][i]`` (None: that row has no such key, e.g. the joint keys of a muscle without a
    joint).  Written without a Python object per key/value pair."""

    levels: Sequence[bytes]
    names: Sequence[str]
    messages: Sequence[str]
    hardware_ids: Sequence[str]
    keys: Sequence[str]
    columns: Sequence[Sequence[str | None]]

    def rows(self) -> list[RawStatus]:
        """The same statuses row by row."""
        out = []
        for i in range(len(self.names)):
            values = [(k, v) for k, col in zip(self.keys, self.columns, strict=True) if (v := col[i]) is not None]
            out.append(RawStatus(self.levels[i], self.names[i], self.messages[i], self.hardware_ids[i], values))
        return out


class RawStatus(NamedTuple):
    """A diagnostic_msgs/DiagnosticStatus as plain values (``values``: (key, value) strings)."""

    level: bytes             # one byte, as DiagnosticStatus.OK / WARN / ERROR / STALE
    name: str
    message: str
    hardware_id: str
    values: Sequence[tuple[str, str]]


def _aligned(cache: dict[str, bytes], s: str) -> bytes:
    """A string's CDR bytes from an aligned start, padded to the next multiple of 4."""
    enc = cache.get(s)
    if enc is None:
        b = s.encode("utf-8")
        enc = cache[s] = _U32.pack(len(b) + 1) + b + b"\x00" + _PAD[-(len(b) + 1) % 4]
    return enc


CACHE_LIMIT = 50_000        # encoded strings kept between reports (names, forms, ... repeat; counters churn)


def _columns_cdr(out: list[bytes], pos: int, cols: ColumnStatuses, cache: dict[str, bytes]) -> Steps[int]:
    """Append the rows of ``cols`` (a step per column encoded, then every ``ROWS_PER_STEP`` rows);
    returns the new body offset.  Inside a status everything after the level byte's padding starts
    aligned, so each string is written padded to 4 -- encoded once per distinct value of a column
    (most values repeat; ``cache`` keeps the encodings, also from one report to the next) -- except
    the status's last, which the next status's level byte follows: its padding is cut."""
    if len(cache) > CACHE_LIMIT:
        cache.clear()

    def encoded(col: Sequence[str | None]) -> list[bytes | None]:
        d: dict[str | None, bytes | None] = {v: None if v is None else _aligned(cache, v) for v in set(col)}
        return [d[v] for v in col]

    keys = [_aligned(cache, k) for k in cols.keys]
    enc = []
    first = len(cols.columns)        # the columns before the first with a missing value are in every row
    for j, c in enumerate(cols.columns):
        enc.append(encoded(c))
        if first == len(cols.columns) and None in c:
            first = j
        yield
    base_keys, opt_keys = keys[:first], keys[first:]
    n = len(cols.names)
    base = zip(*enc[:first], strict=True) if first else iter([()] * n)
    opt = zip(*enc[first:], strict=True) if first < len(enc) else iter([()] * n)
    chain = itertools.chain.from_iterable
    per_row = []
    for col in (cols.names, cols.messages, cols.hardware_ids):
        per_row.append(encoded(col))
        yield
    rows = zip(cols.levels, *per_row, base, opt, strict=True)
    for r, (level, name, msg, hw, brow, orow) in enumerate(rows):
        if r % ROWS_PER_STEP == ROWS_PER_STEP - 1:
            yield
        if len(level) != 1:
            raise ValueError(f"a status's level {level!r} is not one byte")
        extra = [x for kv in zip(opt_keys, orow, strict=True) if kv[1] is not None for x in kv] if orow else []
        count = len(brow) + len(extra) // 2
        last = extra[-1] if extra else (brow[-1] if brow else None)
        body = b"".join((level, _PAD[-(pos + 1) % 4], name, msg, hw, _U32.pack(count),
                         *chain(zip(base_keys, brow, strict=True)), *extra))
        if last is not None:                              # the last value string ends unpadded
            tail = -_U32.unpack_from(last)[0] % 4
            if tail:
                body = body[:-tail]
        out.append(body)
        pos += len(body)
    return pos


def diagnostic_array_cdr(sec: int, nanosec: int, frame_id: str, statuses: Sequence[RawStatus],
                         columns: ColumnStatuses | None = None) -> bytes:
    """The exact CDR bytes rclpy's serializer gives for this DiagnosticArray (no trailing padding):
    ``statuses`` first, then the rows of ``columns``."""
    return drain(diagnostic_array_cdr_steps(sec, nanosec, frame_id, statuses, columns))


def diagnostic_array_cdr_steps(sec: int, nanosec: int, frame_id: str, statuses: Sequence[RawStatus],
                               columns: ColumnStatuses | None = None,
                               column_cache: dict[str, bytes] | None = None) -> Steps[bytes]:
    """``diagnostic_array_cdr`` in steps (see ``Steps``): the columns' rows a few at a time;
    ``column_cache``: the columns' encoded strings, kept by the caller from one report to the next."""
    out: list[bytes] = [b"\x00\x01\x00\x00", _STAMP.pack(sec, nanosec)]
    pos = 8                                   # body offset (after the encapsulation header)
    cache: dict[str, bytes] = {}
    pack = _U32.pack

    def string(s: str) -> None:
        nonlocal pos
        enc = cache.get(s)
        if enc is None:
            b = s.encode("utf-8")
            enc = cache[s] = pack(len(b) + 1) + b + b"\x00"
        pad = -pos % 4
        if pad:
            out.append(_PAD[pad])
        out.append(enc)
        pos += pad + len(enc)

    def count(n: int) -> None:
        nonlocal pos
        pad = -pos % 4
        out.append(_PAD[pad] + pack(n))
        pos += pad + 4

    string(frame_id)
    count(len(statuses) + (len(columns.names) if columns is not None else 0))
    for st in statuses:
        if len(st.level) != 1:
            raise ValueError(f"{st.name}: level {st.level!r} is not one byte")
        out.append(st.level)
        pos += 1
        string(st.name)
        string(st.message)
        string(st.hardware_id)
        count(len(st.values))
        for k, v in st.values:
            string(k)
            string(v)
    if columns is not None and columns.names:
        pos = yield from _columns_cdr(out, pos, columns, {} if column_cache is None else column_cache)
        yield
    return b"".join(out)
