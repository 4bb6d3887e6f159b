"""Exact CDR bytes for rclpy messages (rclpy's serialize_message pads them) and a CDR walker.

What is wrong with ``rclpy.serialization.serialize_message`` in this build
(rmw_fastrtps_cpp ``rmw_serialize``): the returned length is the *estimated* size from
the type support, not the number of bytes Fast CDR wrote, and the buffer is not zeroed.
The estimate aligns for every sequence, also an empty one, while the serializer only
aligns before the first element; every empty ``float64[]`` therefore adds up to 4 bytes
of over-estimate, and the alignment of what follows adds more (JointState with empty
velocity and effort: 8 bytes too long).  The payload bytes themselves are right; the
alignment padding bytes inside the message and the tail are uninitialised memory.

``fix_cdr`` walks the buffer with a layout compiled per type from the .msg definitions
(schema.py) into straight-line Python: it finds the true end of the message, zeroes
every padding byte (so the output is byte-identical to rosbags' serializer), and
returns the exact bytes.  ``serialize_cdr`` = rclpy serialize + fix_cdr; rclpy is
imported lazily inside it (this package never imports rclpy at module level).
"""

from __future__ import annotations

import re
import struct
from typing import Any, Callable

from .errors import CdrError, SchemaError
from .schema import PRIMITIVE_SIZES, Field, normalize_type, parse_fields

__all__ = ["fix_cdr", "cdr_fixer", "serialize_cdr", "prepare_cdr", "msgtype_of"]

_CDR_LE_HEADER = b"\x00\x01\x00\x00"
_ZEROS = bytes(8)


class _Gen:
    """Emits the walker source.  ``p`` is the offset inside the payload (after the
    4-byte encapsulation header); ``known`` is the alignment (modulus) up to which
    ``p`` is statically known, and ``res`` the residue ``p % known``."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.tmp = 0
        self.known = 8
        self.res = 0

    def emit(self, indent: int, text: str) -> None:
        self.lines.append("    " * indent + text)

    def var(self) -> str:
        self.tmp += 1
        return f"n{self.tmp}"

    def unknown(self) -> None:
        self.known, self.res = 1, 0

    def align(self, indent: int, size: int) -> None:
        if size <= 1:
            return
        if self.known >= size:
            pad = (-self.res) % size
            if pad:
                self.emit(indent, f"buf[p+4:p+{4 + pad}] = Z[:{pad}]")
                self.emit(indent, f"p += {pad}")
                self.res = (self.res + pad) % self.known
        else:
            self.emit(indent, f"r = p & {size - 1}")
            self.emit(indent, "if r:")
            self.emit(indent + 1, f"buf[p+4:p+{4 + size}-r] = Z[:{size}-r]")
            self.emit(indent + 1, f"p += {size} - r")
            self.known, self.res = size, 0

    def advance(self, indent: int, nbytes: int) -> None:
        if nbytes:
            self.emit(indent, f"p += {nbytes}")
            self.res = (self.res + nbytes) % self.known

    def read_count(self, indent: int) -> str:
        self.align(indent, 4)
        name = self.var()
        self.emit(indent, f"{name}, = U32(buf, p+4)")
        self.advance(indent, 4)
        return name

    def string(self, indent: int, wide: bool) -> None:
        n = self.read_count(indent)
        self.emit(indent, f"p += {n}" + (" * 4" if wide else ""))
        self.unknown()

    def message(self, indent: int, msgtype: str, depth: int = 0) -> None:
        if depth > 40:
            raise SchemaError(f"message type nesting too deep at {msgtype}")
        fields = parse_fields(msgtype)
        if not fields:
            # An empty ROS 2 message carries one dummy uint8 (rosidl "structure_needs_at_least_one_member").
            self.advance(indent, 1)
            return
        for f in fields:
            self.field(indent, f, depth)

    def element(self, indent: int, f: Field, depth: int) -> None:
        if f.is_primitive:
            size = PRIMITIVE_SIZES[f.type]
            self.align(indent, size)
            self.advance(indent, size)
        elif f.is_string:
            self.string(indent, f.type == "wstring")
        else:
            self.message(indent, f.type, depth + 1)

    def field(self, indent: int, f: Field, depth: int) -> None:
        if not f.is_array:
            self.element(indent, f, depth)
            return
        if f.is_primitive:
            size = PRIMITIVE_SIZES[f.type]
            if f.fixed_len is not None:
                if f.fixed_len:
                    self.align(indent, size)
                    self.advance(indent, size * f.fixed_len)
                return
            n = self.read_count(indent)
            self.emit(indent, f"if {n}:")
            self.align(indent + 1, size)
            self.emit(indent + 1, f"p += {n} * {size}")
            # The count left p = 0 (mod 4); elements of size s keep p = 0 (mod min(s, 4))
            # whether or not any were present (size-1 elements lose all knowledge).
            self.known, self.res = (min(size, 4), 0) if size > 1 else (1, 0)
            return
        if f.fixed_len is not None:
            count = str(f.fixed_len)
        else:
            count = self.read_count(indent)
        loop = self.var()
        self.emit(indent, f"for {loop} in range({count}):")
        self.unknown()
        start = len(self.lines)
        self.element(indent + 1, f, depth)
        if len(self.lines) == start:
            self.emit(indent + 1, "pass")
        self.unknown()


def _peephole(lines: list[str]) -> list[str]:
    """Merge runs of constant ``p += k`` at the same indentation."""
    out: list[str] = []
    const = re.compile(r"^(\s*)p \+= (\d+)$")
    for line in lines:
        m = const.match(line)
        prev = const.match(out[-1]) if out else None
        if m and prev and m.group(1) == prev.group(1):
            out[-1] = f"{m.group(1)}p += {int(prev.group(2)) + int(m.group(2))}"
        else:
            out.append(line)
    return out


def _compile(msgtype: str) -> Callable[[bytes], bytes]:
    gen = _Gen()
    gen.message(2, msgtype)
    lines = _peephole(gen.lines)
    static = all(re.match(r"^\s*p \+= \d+$", line) for line in lines)
    if static:
        # Fixed layout without padding (e.g. std_msgs/Float64): a length check and a slice.
        size = 4 + sum(int(line.split("+=")[1]) for line in lines)
        src = (
            "def fix(data):\n"
            "    if data[:4] != H:\n"
            "        raise CdrError(f'{T}: expected a little-endian CDR header 00 01 00 00, '\n"
            "                       f'got {bytes(data[:4]).hex()}')\n"
            f"    if len(data) < {size}:\n"
            f"        raise CdrError(f'{{T}}: CDR buffer of {{len(data)}} bytes is truncated (needs {size})')\n"
            f"    return bytes(data[:{size}])\n"
        )
    else:
        src = (
            "def fix(data):\n"
            "    if data[:4] != H:\n"
            "        raise CdrError(f'{T}: expected a little-endian CDR header 00 01 00 00, '\n"
            "                       f'got {bytes(data[:4]).hex()}')\n"
            "    buf = bytearray(data)\n"
            "    p = 0\n"
            "    try:\n"
            + "\n".join(lines) + "\n"
            "    except struct.error:\n"
            "        raise CdrError(f'{T}: CDR buffer of {len(data)} bytes is truncated') from None\n"
            "    end = p + 4\n"
            "    if end > len(buf):\n"
            "        raise CdrError(f'{T}: CDR buffer of {len(data)} bytes is truncated (needs {end})')\n"
            "    del buf[end:]\n"
            "    return bytes(buf)\n"
        )
    namespace: dict[str, Any] = {
        "U32": struct.Struct("<I").unpack_from, "Z": _ZEROS, "H": _CDR_LE_HEADER,
        "T": msgtype, "CdrError": CdrError, "struct": struct,
    }
    exec(compile(src, f"<cdr fixer {msgtype}>", "exec"), namespace)
    fix: Callable[[bytes], bytes] = namespace["fix"]
    fix.__doc__ = src
    return fix


_FIXERS: dict[str, Callable[[bytes], bytes]] = {}


def cdr_fixer(msgtype: str) -> Callable[[bytes], bytes]:
    """The compiled fixer for ``msgtype`` (``pkg/msg/Type``), cached."""
    fixer = _FIXERS.get(msgtype)
    if fixer is None:
        fixer = _compile(normalize_type(msgtype))
        _FIXERS[msgtype] = fixer
    return fixer


def fix_cdr(data: bytes, msgtype: str) -> bytes:
    """Exact CDR of one message: truncated to its true length, padding zeroed."""
    return cdr_fixer(msgtype)(data)


_CLASS_TYPES: dict[type, tuple[str, Callable[[bytes], bytes]]] = {}
_serialize: Callable[[Any], bytes] | None = None


def msgtype_of(msg_class: type) -> str:
    """``pkg/msg/Type`` of a rosidl-generated Python message class."""
    module = getattr(msg_class, "__module__", "")
    parts = module.split(".")
    if len(parts) < 2 or parts[1] != "msg":
        raise SchemaError(f"{msg_class!r} is not a rosidl message class (module {module!r})")
    return f"{parts[0]}/msg/{msg_class.__name__}"


def serialize_cdr(msg: Any) -> bytes:
    """Exact CDR bytes of an rclpy message object (what a raw subscription would receive)."""
    global _serialize
    entry = _CLASS_TYPES.get(type(msg))
    if entry is None:
        msgtype = msgtype_of(type(msg))
        entry = (msgtype, cdr_fixer(msgtype))
        _CLASS_TYPES[type(msg)] = entry
    if _serialize is None:
        from rclpy.serialization import serialize_message  # lazy: recording never imports rclpy eagerly

        _serialize = serialize_message
    return entry[1](_serialize(msg))


def prepare_cdr(*msg_classes: type) -> None:
    """Do the one-time work of ``serialize_cdr`` for these classes now (rclpy import, type
    support load, fixer compilation: tens of ms) rather than in the first real-time tick."""
    for cls in msg_classes:
        serialize_cdr(cls())
