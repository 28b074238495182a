"""Frame-level mutations: drop, duplicate, reorder (swap with the next), replay an older frame
(its original bytes, so an old seq and t_us with a valid CRC), splice two frames (the head of
one with the tail of another)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from insboard.fuzz.mutation import Mutation, Piece, register
from insboard.fuzz.stream import Rec

S = "frame"
OPS = ("drop", "duplicate", "reorder", "replay", "splice")


def generate(rng: np.random.Generator, recs: Sequence[Rec]) -> Mutation:
    op = OPS[int(rng.integers(len(OPS)))]
    n = len(recs)
    i = int(rng.integers(n))
    if op == "replay":
        return Mutation(S, op, i, (int(rng.integers(1, min(n, 200) + 1)),))   # how far back
    if op == "splice":
        return Mutation(S, op, i, (int(rng.integers(n)), int(rng.integers(1, 1000))))
    return Mutation(S, op, i)


@register(S, "drop", "slot")
def _drop(slots: list[list[Piece]], _orig: list[bytes], m: Mutation) -> None:
    slots[m.frame] = []


@register(S, "duplicate", "slot")
def _duplicate(slots: list[list[Piece]], _orig: list[bytes], m: Mutation) -> None:
    slots[m.frame] = slots[m.frame] * 2


@register(S, "reorder", "slot")
def _reorder(slots: list[list[Piece]], _orig: list[bytes], m: Mutation) -> None:
    i = m.frame
    if i + 1 < len(slots):
        slots[i], slots[i + 1] = slots[i + 1], slots[i]


@register(S, "replay", "slot")
def _replay(slots: list[list[Piece]], orig: list[bytes], m: Mutation) -> None:
    j = m.frame - m.args[0]
    if j >= 0:
        slots[m.frame] = [orig[j], *slots[m.frame]]


@register(S, "splice", "slot")
def _splice(slots: list[list[Piece]], orig: list[bytes], m: Mutation) -> None:
    j, per_mille = m.args
    a, b = orig[m.frame], orig[j % len(orig)]
    cut_a, cut_b = max(1, len(a) * per_mille // 1000), max(1, len(b) * per_mille // 1000)
    slots[m.frame] = [a[:cut_a] + b[cut_b:]]
