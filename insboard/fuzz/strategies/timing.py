"""Timing mutations: a stall before a frame (nothing arrives, then the held bytes come in one
burst), frames delivered one byte per write (reassembly across many reads), and the link
closing in the middle of a frame (the rest of the case is not sent).

Between directives the fuzzer writes as fast as the target reads, far above the board's
115200 Bd, so every case is also a burst."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from insboard.fuzz.mutation import Close, Mutation, Piece, Stall, Trickle, register
from insboard.fuzz.stream import Rec

S = "timing"
OPS = ("stall", "trickle", "close")
_WEIGHTS = np.array([0.30, 0.69, 0.01])     # a close ends the target run: keep it rare


def generate(rng: np.random.Generator, recs: Sequence[Rec]) -> Mutation:
    op = OPS[int(rng.choice(len(OPS), p=_WEIGHTS))]
    i = int(rng.integers(len(recs)))
    if op == "stall":
        return Mutation(S, op, i, (int(round(2 * 50 ** rng.random())),))   # 2..100 ms, log-uniform
    if op == "trickle":
        return Mutation(S, op, i, (int(rng.integers(1, 3)),))          # frames
    return Mutation(S, op, i, (int(rng.integers(1, 1000)),))           # per mille of the frame sent


@register(S, "stall", "timing")
def _stall(slots: list[list[Piece]], m: Mutation) -> None:
    slots[m.frame].insert(0, Stall(m.args[0] / 1000.0))


@register(S, "trickle", "timing")
def _trickle(slots: list[list[Piece]], m: Mutation) -> None:
    for s in slots[m.frame:m.frame + m.args[0]]:
        s[:] = [Trickle(p) if isinstance(p, bytes) else p for p in s]


@register(S, "close", "timing")
def _close(slots: list[list[Piece]], m: Mutation) -> None:
    s = slots[m.frame]
    k = next((k for k, p in enumerate(s) if isinstance(p, bytes) and p), None)
    if k is not None:
        b = s[k]
        s[k:] = [b[:max(1, len(b) * m.args[0] // 1000)], Close()]  # type: ignore[index]
    else:
        s.append(Close())
    for later in slots[m.frame + 1:]:
        later.clear()
