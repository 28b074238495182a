"""Byte-level mutations of a frame's wire bytes: bit flips, byte insert/delete, delimiter
injection and removal, truncation, garbage bursts. None of them keeps the CRC valid: they test
resynchronisation (spec [framing] resync) and the corruption paths."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from insboard.fuzz.mutation import Mutation, Piece, register
from insboard.fuzz.stream import Rec

S = "byte"
OPS = ("bitflip", "insert", "delete", "delimiter_inject", "delimiter_remove", "truncate", "garbage")


def generate(rng: np.random.Generator, recs: Sequence[Rec]) -> Mutation:
    op = OPS[int(rng.integers(len(OPS)))]
    i = int(rng.integers(len(recs)))
    off = int(rng.integers(1, 64))
    if op == "bitflip":
        return Mutation(S, op, i, (off, int(rng.integers(8))))
    if op == "insert":
        return Mutation(S, op, i, (off, int(rng.integers(1, 256))))
    if op in ("delete", "delimiter_inject"):
        return Mutation(S, op, i, (off,))
    if op == "truncate":
        return Mutation(S, op, i, (int(rng.integers(1, 1000)),))       # per mille kept
    if op == "garbage":
        return Mutation(S, op, i, (rng.bytes(int(rng.integers(1, 300))),))
    return Mutation(S, op, i)


def _first(slot: list[Piece]) -> int | None:
    return next((k for k, p in enumerate(slot) if isinstance(p, bytes) and p), None)


def _edit(slots: list[list[Piece]], i: int, fn) -> None:
    k = _first(slots[i])
    if k is not None:
        slots[i][k] = fn(bytearray(slots[i][k]))  # type: ignore[arg-type]


@register(S, "bitflip", "slot")
def _bitflip(slots: list[list[Piece]], _orig: list[bytes], m: Mutation) -> None:
    off, bit = m.args

    def fn(b: bytearray) -> bytes:
        b[off % len(b)] ^= 1 << bit
        return bytes(b)
    _edit(slots, m.frame, fn)


@register(S, "insert", "slot")
def _insert(slots: list[list[Piece]], _orig: list[bytes], m: Mutation) -> None:
    off, value = m.args
    _edit(slots, m.frame, lambda b: bytes(b[:off % len(b)] + bytes([value]) + b[off % len(b):]))


@register(S, "delete", "slot")
def _delete(slots: list[list[Piece]], _orig: list[bytes], m: Mutation) -> None:
    (off,) = m.args
    _edit(slots, m.frame, lambda b: bytes(b[:off % len(b)] + b[off % len(b) + 1:]))


@register(S, "delimiter_inject", "slot")
def _delim_inject(slots: list[list[Piece]], _orig: list[bytes], m: Mutation) -> None:
    (off,) = m.args
    _edit(slots, m.frame, lambda b: bytes(b[:off % len(b)] + b"\x00" + b[off % len(b):]))


@register(S, "delimiter_remove", "slot")
def _delim_remove(slots: list[list[Piece]], _orig: list[bytes], m: Mutation) -> None:
    """Remove the delimiters between this frame and the next, so the two run together."""
    _edit(slots, m.frame, lambda b: bytes(b[:-1]) if b.endswith(b"\x00") else bytes(b))
    if m.frame + 1 < len(slots):
        _edit(slots, m.frame + 1, lambda b: bytes(b[1:]) if b.startswith(b"\x00") else bytes(b))


@register(S, "truncate", "slot")
def _truncate(slots: list[list[Piece]], _orig: list[bytes], m: Mutation) -> None:
    (per_mille,) = m.args
    _edit(slots, m.frame, lambda b: bytes(b[:max(1, len(b) * per_mille // 1000)]))


@register(S, "garbage", "slot")
def _garbage(slots: list[list[Piece]], _orig: list[bytes], m: Mutation) -> None:
    slots[m.frame].append(bytes(m.args[0]))
