"""Message, opcode, enum and flag descriptors loaded once from ``spec.toml``.

Every message becomes a frozen :class:`MessageDesc` with precompiled :mod:`struct` formats, so
encoding and decoding never parse the spec at run time::

    from protocol_spec.messages import MESSAGES_BY_NAME, MESSAGES_BY_ID, OPCODES_BY_NAME
    imu = MESSAGES_BY_NAME["imu_raw"]; imu.payload_struct.size   # 18
    pack_args("set_rate", {"stream": 1, "rate_hz": 50})           # b'\\x01\\x32\\x00'
    unpack_args(0x05, b"\\x01\\x32\\x00")                          # {'stream': 1, 'rate_hz': 50}
    to_si("imu_raw", frame.fields)                                # raw * scale + offset

Layout rules (spec.toml header comment): little-endian; integer types u8..i32, f32; at most one
``bytes`` field, always last, taking the rest of the payload.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Mapping

from protocol_spec import load_spec

#: struct format character, size in bytes, minimum, maximum of each scalar wire type.
_TYPES: dict[str, tuple[str, int, float, float]] = {
    "u8": ("B", 1, 0, 0xFF),
    "i8": ("b", 1, -0x80, 0x7F),
    "u16": ("H", 2, 0, 0xFFFF),
    "i16": ("h", 2, -0x8000, 0x7FFF),
    "u32": ("I", 4, 0, 0xFFFFFFFF),
    "i32": ("i", 4, -0x80000000, 0x7FFFFFFF),
    "f32": ("f", 4, -3.4028234663852886e38, 3.4028234663852886e38),
}

_SPEC = load_spec()
PROTOCOL_VERSION: int = int(_SPEC["protocol"]["version"])
MAX_CONTENT_BYTES: int = int(_SPEC["framing"]["max_content_bytes"])
MAX_PAYLOAD_BYTES: int = int(_SPEC["framing"]["max_payload_bytes"])
CRC_BYTES = 2

#: The 8-byte header ``version, msg_id, seq, t_us`` (spec [header]).
HEADER_STRUCT = struct.Struct("<BBHI")
HEADER_BYTES: int = HEADER_STRUCT.size
#: Content bytes of a frame with an empty payload (header + CRC).
MIN_CONTENT_BYTES: int = HEADER_BYTES + CRC_BYTES

assert MAX_PAYLOAD_BYTES == MAX_CONTENT_BYTES - HEADER_BYTES - CRC_BYTES, "spec framing sizes"


class SpecError(ValueError):
    """spec.toml breaks a layout rule (raised at import, i.e. by the first test)."""


@dataclass(frozen=True, slots=True)
class FieldDesc:
    """One field of a message payload, command args or result."""

    name: str
    type: str                   # u8 i8 u16 i16 u32 i32 f32 bytes
    unit: str | None = None
    scale: float | None = None
    offset: float | None = None
    enum: str | None = None
    flags: str | None = None
    doc: str = ""
    appended: bool = False      # appended within this protocol version ([versioning])

    @property
    def is_bytes(self) -> bool:
        return self.type == "bytes"

    @property
    def fmt(self) -> str:
        """struct format character ('' for bytes)."""
        return "" if self.is_bytes else _TYPES[self.type][0]

    @property
    def size(self) -> int:
        """Wire size in bytes (0 for the variable-length bytes field)."""
        return 0 if self.is_bytes else _TYPES[self.type][1]

    @property
    def min_value(self) -> float:
        return _TYPES[self.type][2]

    @property
    def max_value(self) -> float:
        return _TYPES[self.type][3]

    def to_si(self, raw: Any) -> Any:
        """Physical value ``raw * scale + offset`` (spec header comment); raw when unscaled."""
        if self.scale is None:
            return raw
        return raw * self.scale + (self.offset or 0.0)


def _field(d: Mapping[str, Any]) -> FieldDesc:
    if d.get("type") not in _TYPES and d.get("type") != "bytes":
        raise SpecError(f"field {d.get('name')!r}: unknown type {d.get('type')!r}")
    scale = d.get("scale")
    offset = d.get("offset")
    return FieldDesc(name=str(d["name"]), type=str(d["type"]), unit=d.get("unit"),
                     scale=None if scale is None else float(scale),
                     offset=None if offset is None else float(offset),
                     enum=d.get("enum"), flags=d.get("flags"), doc=str(d.get("doc", "")),
                     appended=bool(d.get("appended", False)))


def _layout(owner: str, fields: tuple[FieldDesc, ...]) -> tuple[tuple[FieldDesc, ...], FieldDesc | None]:
    """Split into fixed fields and the optional trailing bytes field; check the rules."""
    names = [f.name for f in fields]
    if len(set(names)) != len(names):
        raise SpecError(f"{owner}: duplicate field names")
    tail = None
    fixed = fields
    if fields and fields[-1].is_bytes:
        tail, fixed = fields[-1], fields[:-1]
    if any(f.is_bytes for f in fixed):
        raise SpecError(f"{owner}: a bytes field must be the last one")
    flags = [f.appended for f in fixed]
    if any(flags) and (tail is not None or flags != sorted(flags)):
        raise SpecError(f"{owner}: appended fields must come last, after every original field, "
                        "in a message without a bytes field")
    return fixed, tail


@dataclass(frozen=True, slots=True)
class MessageDesc:
    """A message: its id, fields and precompiled formats.

    ``payload_struct`` packs the fixed fields; ``frame_struct`` packs header + fixed fields in
    one call (the encoder/decoder fast path). ``bytes_field`` (or None) takes the payload's rest.
    """

    name: str
    id: int
    direction: str
    doc: str
    fields: tuple[FieldDesc, ...]
    fixed_fields: tuple[FieldDesc, ...]
    bytes_field: FieldDesc | None
    names: tuple[str, ...]            # names of the fixed fields, in wire order
    payload_struct: struct.Struct
    frame_struct: struct.Struct

    @property
    def fixed_size(self) -> int:
        return self.payload_struct.size

    @property
    def short_sizes(self) -> tuple[int, ...]:
        """Shorter payload sizes that still decode: each boundary before an appended field (a
        sender of the same version from before the field was appended); the missing fields
        decode as 0."""
        sizes, n = [], 0
        for f in self.fixed_fields:
            if f.appended:
                sizes.append(n)
            n += f.size
        return tuple(sizes)

    @property
    def max_bytes(self) -> int:
        """Most bytes the trailing bytes field can carry (0 when there is none)."""
        return MAX_PAYLOAD_BYTES - self.fixed_size if self.bytes_field else 0

    def field(self, name: str) -> FieldDesc:
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(f"message {self.name!r} has no field {name!r}")


@dataclass(frozen=True, slots=True)
class OpcodeDesc:
    """A command opcode: its ``args`` (in the command) and ``result`` (in the ack) layouts."""

    name: str
    code: int
    doc: str
    args: tuple[FieldDesc, ...]
    result: tuple[FieldDesc, ...]
    args_struct: struct.Struct
    result_struct: struct.Struct


def _message(d: Mapping[str, Any]) -> MessageDesc:
    fields = tuple(_field(f) for f in d.get("fields", []))
    fixed, tail = _layout(f"message {d['name']}", fields)
    fmt = "".join(f.fmt for f in fixed)
    m = MessageDesc(name=str(d["name"]), id=int(d["id"]), direction=str(d["direction"]),
                    doc=str(d.get("doc", "")), fields=fields, fixed_fields=fixed,
                    bytes_field=tail, names=tuple(f.name for f in fixed),
                    payload_struct=struct.Struct("<" + fmt),
                    frame_struct=struct.Struct(HEADER_STRUCT.format + fmt))
    if m.fixed_size > MAX_PAYLOAD_BYTES:
        raise SpecError(f"message {m.name}: payload exceeds {MAX_PAYLOAD_BYTES} bytes")
    if not 0 <= m.id <= 0xFF:
        raise SpecError(f"message {m.name}: id out of range")
    return m


def _opcode(d: Mapping[str, Any]) -> OpcodeDesc:
    args = tuple(_field(f) for f in d.get("args", []))
    result = tuple(_field(f) for f in d.get("result", []))
    for what, fs in (("args", args), ("result", result)):
        if any(f.is_bytes for f in fs):
            raise SpecError(f"opcode {d['name']}: {what} must be fixed-size")
        _layout(f"opcode {d['name']} {what}", fs)
    return OpcodeDesc(name=str(d["name"]), code=int(d["code"]), doc=str(d.get("doc", "")),
                      args=args, result=result,
                      args_struct=struct.Struct("<" + "".join(f.fmt for f in args)),
                      result_struct=struct.Struct("<" + "".join(f.fmt for f in result)))


def _index(items, key: str, what: str) -> dict:
    out: dict = {}
    for it in items:
        k = getattr(it, key)
        if k in out:
            raise SpecError(f"duplicate {what} {k!r}")
        out[k] = it
    return out


_messages = [_message(d) for d in _SPEC.get("message", [])]
_opcodes = [_opcode(d) for d in _SPEC.get("opcode", [])]

MESSAGES_BY_NAME: Mapping[str, MessageDesc] = MappingProxyType(_index(_messages, "name", "message name"))
MESSAGES_BY_ID: Mapping[int, MessageDesc] = MappingProxyType(_index(_messages, "id", "message id"))
OPCODES_BY_NAME: Mapping[str, OpcodeDesc] = MappingProxyType(_index(_opcodes, "name", "opcode name"))
OPCODES_BY_CODE: Mapping[int, OpcodeDesc] = MappingProxyType(_index(_opcodes, "code", "opcode"))

#: Enumerations (name -> {member: value}) and flag sets (name -> {flag: bit number}).
ENUMS: Mapping[str, Mapping[str, int]] = MappingProxyType(
    {k: MappingProxyType(dict(v)) for k, v in _SPEC.get("enums", {}).items()})
FLAGS: Mapping[str, Mapping[str, int]] = MappingProxyType(
    {k: MappingProxyType(dict(v)) for k, v in _SPEC.get("flags", {}).items()})
#: Opcodes as an enum too, so ``enum = "opcode"`` fields resolve like the others.
OPCODE_CODES: Mapping[str, int] = MappingProxyType({o.name: o.code for o in _opcodes})
#: NACK error codes (spec [enums.error]).
ERROR_CODES: Mapping[str, int] = ENUMS["error"]


def enum_values(enum: str) -> Mapping[str, int]:
    """Members of an enum by name ('opcode' included)."""
    return OPCODE_CODES if enum == "opcode" else ENUMS[enum]


def enum_name(enum: str, value: int) -> str | None:
    """The member name of ``value`` in ``enum``, or None when it has none."""
    for k, v in enum_values(enum).items():
        if v == value:
            return k
    return None


def flag_names(flags: str, value: int) -> list[str]:
    """Names of the bits set in ``value`` (unnamed bits are left out)."""
    return [k for k, bit in FLAGS[flags].items() if value >> bit & 1]


def flag_mask(flags: str, names: list[str] | tuple[str, ...]) -> int:
    """The integer with the named bits of flag set ``flags`` set."""
    return sum(1 << FLAGS[flags][n] for n in names)


def message(name_or_id: str | int) -> MessageDesc:
    """Look a message up by name or id (KeyError with a clear message)."""
    table = MESSAGES_BY_NAME if isinstance(name_or_id, str) else MESSAGES_BY_ID
    try:
        return table[name_or_id]  # type: ignore[index]
    except KeyError:
        raise KeyError(f"unknown message {name_or_id!r}") from None


def opcode(name_or_code: str | int) -> OpcodeDesc:
    """Look an opcode up by name or code (KeyError with a clear message)."""
    table = OPCODES_BY_NAME if isinstance(name_or_code, str) else OPCODES_BY_CODE
    try:
        return table[name_or_code]  # type: ignore[index]
    except KeyError:
        raise KeyError(f"unknown opcode {name_or_code!r}") from None


def _values(owner: str, fields: tuple[FieldDesc, ...], given: Mapping[str, Any]) -> list[Any]:
    missing = [f.name for f in fields if f.name not in given and not f.appended]
    if missing:
        raise ValueError(f"{owner}: missing field(s) {', '.join(missing)}")
    extra = set(given) - {f.name for f in fields}
    if extra:
        raise ValueError(f"{owner}: unknown field(s) {', '.join(sorted(extra))}")
    return [given.get(f.name, 0) for f in fields]      # appended fields default to 0


def _pack(owner: str, st: struct.Struct, fields: tuple[FieldDesc, ...], given: Mapping[str, Any]) -> bytes:
    values = _values(owner, fields, given)
    try:
        return st.pack(*values)
    except struct.error as exc:
        raise ValueError(f"{owner}: {exc}") from None


def pack_payload(name_or_id: str | int, fields: Mapping[str, Any]) -> bytes:
    """A message payload (no header, no CRC) from a field dict; ValueError on bad values."""
    m = message(name_or_id)
    head = _pack(f"message {m.name}", m.payload_struct, m.fixed_fields,
                 {k: v for k, v in fields.items() if m.bytes_field is None or k != m.bytes_field.name})
    if m.bytes_field is None:
        return head
    tail = fields.get(m.bytes_field.name)
    if not isinstance(tail, (bytes, bytearray, memoryview)):
        raise ValueError(f"message {m.name}: field {m.bytes_field.name} must be bytes")
    if len(tail) > m.max_bytes:
        raise ValueError(f"message {m.name}: {m.bytes_field.name} longer than {m.max_bytes} bytes")
    return head + bytes(tail)


def unpack_payload(name_or_id: str | int, payload: bytes) -> dict[str, Any] | None:
    """Fields of a payload (extra tail bytes ignored per [versioning]); None if too short."""
    m = message(name_or_id)
    if len(payload) < m.fixed_size:
        if len(payload) not in m.short_sizes:
            return None
        payload = bytes(payload) + bytes(m.fixed_size - len(payload))   # appended fields: 0
    out = dict(zip(m.names, m.payload_struct.unpack_from(payload, 0)))
    if m.bytes_field is not None:
        out[m.bytes_field.name] = bytes(payload[m.fixed_size:])
    return out


def pack_args(opcode_name: str | int, fields: Mapping[str, Any] | None = None) -> bytes:
    """The ``args`` bytes of a command; KeyError for an unknown opcode, ValueError on bad values."""
    o = opcode(opcode_name)
    return _pack(f"opcode {o.name} args", o.args_struct, o.args, fields or {})


def pack_result(opcode_name: str | int, fields: Mapping[str, Any] | None = None) -> bytes:
    """The ``result`` bytes of an ack; KeyError for an unknown opcode, ValueError on bad values."""
    o = opcode(opcode_name)
    return _pack(f"opcode {o.name} result", o.result_struct, o.result, fields or {})


def unpack_args(opcode_code: int | str, data: bytes) -> dict[str, Any] | None:
    """Command args as a dict; None on a wrong length or an unknown opcode (never raises).

    Lengths are exact: a command with extra or missing arg bytes is NACKed ``bad_length`` with
    ``detail`` = ``OPCODES_BY_CODE[code].args_struct.size``.
    """
    o = OPCODES_BY_CODE.get(opcode_code) if isinstance(opcode_code, int) else OPCODES_BY_NAME.get(opcode_code)
    if o is None or len(data) != o.args_struct.size:
        return None
    return dict(zip((f.name for f in o.args), o.args_struct.unpack(data)))


def unpack_result(opcode_code: int | str, data: bytes) -> dict[str, Any] | None:
    """Ack result as a dict; None on a wrong length or an unknown opcode (never raises)."""
    o = OPCODES_BY_CODE.get(opcode_code) if isinstance(opcode_code, int) else OPCODES_BY_NAME.get(opcode_code)
    if o is None or len(data) != o.result_struct.size:
        return None
    return dict(zip((f.name for f in o.result), o.result_struct.unpack(data)))


def to_si(name_or_id: str | int, fields: Mapping[str, Any]) -> dict[str, Any]:
    """Fields with their physical value ``raw * scale + offset`` (in the field's ``unit``);
    unscaled fields (counters, flags, bytes) are passed through unchanged."""
    m = message(name_or_id)
    out = dict(fields)
    for f in m.fields:
        if f.scale is not None and f.name in out:
            out[f.name] = f.to_si(out[f.name])
    return out


def units(name_or_id: str | int) -> dict[str, str | None]:
    """Field name -> unit of a message."""
    return {f.name: f.unit for f in message(name_or_id).fields}
