"""Virtual time: a deterministic discrete-event scheduler on integer nanoseconds.

Events are kept in a ``heapq`` of ``(t_ns, seq, event)`` tuples (compared in C, never reaching the
event); ``seq`` grows with every insertion, so events due at the same nanosecond run in the order
they were scheduled and a run is a pure function of its inputs. ``run_until`` may be re-entered from inside an event (a blocking HAL
call advances the CPU's time and lets the hardware events due meanwhile run); virtual time never
goes backwards.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable
from typing import Any

NS_PER_US = 1_000
NS_PER_MS = 1_000_000
NS_PER_S = 1_000_000_000

_heappush = heapq.heappush
_heappop = heapq.heappop


class Event:
    """A scheduled call; keep it to ``cancel`` it. Comparable by (t_ns, seq)."""

    __slots__ = ("t_ns", "seq", "fn", "args")

    def __init__(self, t_ns: int, seq: int, fn: Callable[..., Any] | None, args: tuple) -> None:
        self.t_ns = t_ns
        self.seq = seq
        self.fn = fn
        self.args = args

    def __lt__(self, other: Event) -> bool:
        return (self.t_ns, self.seq) < (other.t_ns, other.seq)

    @property
    def cancelled(self) -> bool:
        return self.fn is None


_new_event = object.__new__


class Scheduler:
    """Integer-nanosecond event scheduler (ties in insertion order)."""

    __slots__ = ("now_ns", "_heap", "_seq", "events_run", "limit_ns")

    def __init__(self, start_ns: int = 0) -> None:
        self.now_ns: int = int(start_ns)
        self._heap: list[tuple[int, int, Event]] = []
        self._seq = 0
        self.events_run = 0
        #: the bound of the innermost ``run_until`` running now (-1 outside one): an event
        #: source may run its own next occurrence inline when it falls before the next event
        #: in the heap and within this bound (``quiet_until``), exactly as if scheduled
        self.limit_ns = -1

    def call_at(self, t_ns: int, fn: Callable[..., Any], *args: Any) -> Event:
        """Run ``fn(*args)`` at virtual time ``t_ns`` (clamped to now: the past is gone)."""
        if t_ns.__class__ is not int:
            t_ns = int(t_ns)
        if t_ns < self.now_ns:
            t_ns = self.now_ns
        seq = self._seq = self._seq + 1
        ev = _new_event(Event)             # Event(t_ns, seq, fn, args) without the __init__ call
        ev.t_ns = t_ns
        ev.seq = seq
        ev.fn = fn
        ev.args = args
        _heappush(self._heap, (t_ns, seq, ev))
        return ev

    def call_after(self, delay_ns: int, fn: Callable[..., Any], *args: Any) -> Event:
        """Run ``fn(*args)`` ``delay_ns`` (>= 0) after now."""
        if delay_ns < 0:
            raise ValueError(f"negative delay {delay_ns} ns")
        return self.call_at(self.now_ns + int(delay_ns), fn, *args)

    @staticmethod
    def cancel(event: Event | None) -> None:
        """Cancel a pending event (no-op if it already ran or was cancelled)."""
        if event is not None:
            event.fn = None
            event.args = ()

    def next_event_ns(self) -> int | None:
        """Time of the next live event, or None when nothing is scheduled."""
        heap = self._heap
        while heap and heap[0][2].fn is None:
            heapq.heappop(heap)
        return heap[0][0] if heap else None

    def run_next(self) -> bool:
        """Run the next live event (advancing time to it); False when none is left."""
        heap = self._heap
        while heap:
            ev = heapq.heappop(heap)[2]
            fn = ev.fn
            if fn is None:
                continue
            if ev.t_ns > self.now_ns:
                self.now_ns = ev.t_ns
            ev.fn = None
            self.events_run += 1
            fn(*ev.args)
            return True
        return False

    def run_until(self, t_ns: int) -> None:
        """Run every event due at or before ``t_ns``, then set now to ``t_ns`` (never backwards)."""
        heap = self._heap
        pop = _heappop
        n = 0
        outer = self.limit_ns
        self.limit_ns = t_ns
        try:
            while heap and heap[0][0] <= t_ns:
                ev = pop(heap)[2]
                fn = ev.fn
                if fn is None:
                    continue
                if ev.t_ns > self.now_ns:
                    self.now_ns = ev.t_ns
                ev.fn = None
                n += 1
                fn(*ev.args)
        finally:
            self.limit_ns = outer
            self.events_run += n
        if t_ns > self.now_ns:
            self.now_ns = int(t_ns)

    def quiet_until(self, t_ns: int) -> bool:
        """True when an event at ``t_ns`` would be the next to run inside the current
        ``run_until``: nothing else is scheduled before or at it and it is within the bound. The
        caller may then set ``now_ns = t_ns`` and run it inline (counting it in ``events_run``)
        instead of scheduling it: the same order of everything, without the heap round trip."""
        heap = self._heap
        return t_ns <= self.limit_ns and (not heap or heap[0][0] > t_ns)

    def block(self, dt_ns: int) -> None:
        """A blocking operation of ``dt_ns`` > 0 (SPI transfer, ADC conversion, pin write): events
        due meanwhile run; when none is, the clock just moves (the hot path: no loop, no call).
        ``dt_ns`` <= 0 does nothing."""
        if dt_ns > 0:
            t = self.now_ns + dt_ns
            heap = self._heap
            if heap and heap[0][0] <= t:
                self.run_until(t)
            else:
                self.now_ns = t

    def advance(self, dt_ns: int) -> None:
        """Run events for ``dt_ns`` from now (a blocking wait)."""
        self.run_until(self.now_ns + int(dt_ns))

    def pending(self) -> int:
        """Number of live events still scheduled."""
        return sum(1 for _t, _s, ev in self._heap if ev.fn is not None)
