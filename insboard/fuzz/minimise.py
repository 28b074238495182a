"""Delta debugging (Zeller & Hildebrandt, "Simplifying and Isolating Failure-Inducing Input",
IEEE TSE 2002): the ddmin algorithm over any list, with a bound on the number of tests.

``ddmin(items, fails)`` returns a sub-list for which ``fails`` still holds and from which no
single chunk at the final granularity can be removed (1-minimal when the budget allows); the
result keeps the items' order. ``fails`` is called on candidate sub-lists only, never on the
full input (which the caller has already seen fail).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TypeVar

T = TypeVar("T")


class Budget:
    """Counts tests; ``left`` is False once ``max_tests`` have run or ``deadline`` passed."""

    def __init__(self, max_tests: int, deadline: Callable[[], bool] = lambda: False) -> None:
        self.max_tests = max_tests
        self.tests = 0
        self._deadline = deadline

    @property
    def left(self) -> bool:
        return self.tests < self.max_tests and not self._deadline()


def ddmin(items: Sequence[T], fails: Callable[[list[T]], bool], budget: Budget | None = None) -> list[T]:
    budget = budget or Budget(10_000)
    items = list(items)
    cur = list(range(len(items)))             # work on positions: items may repeat
    n = 2
    cache: dict[tuple[int, ...], bool] = {}

    def test(sub: list[int]) -> bool:
        key = tuple(sub)
        if key not in cache:
            if not budget.left:
                return False
            budget.tests += 1
            cache[key] = fails([items[k] for k in sub])
        return cache[key]

    while len(cur) >= 2 and budget.left:
        size = len(cur) / n
        chunks = [cur[round(k * size):round((k + 1) * size)] for k in range(n)]
        reduced = False
        for c in chunks:                       # a chunk alone fails?
            if c and test(c):
                cur, n, reduced = c, 2, True
                break
        if not reduced:
            for k in range(n):                 # everything but one chunk fails?
                rest = [x for j, ch in enumerate(chunks) if j != k for x in ch]
                if rest and len(rest) < len(cur) and test(rest):
                    cur, n, reduced = rest, max(n - 1, 2), True
                    break
        if not reduced:
            if n >= len(cur):
                break
            n = min(len(cur), 2 * n)
    if len(cur) == 1 and budget.left and test([]):
        return []
    return [items[k] for k in cur]
