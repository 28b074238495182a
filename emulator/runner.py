"""Pacing virtual time against the wall clock.

``Runner(sched, speed="max" | "realtime" | factor, hook=fn, hook_period_ns=...)`` advances the
scheduler in slices of ``hook_period_ns`` and calls ``hook(t_ns)`` after each slice (service the
links: read host->board bytes, flush board->host bytes; the hook may block, e.g. to wait for a
slow client at ``max`` speed, and returns False to stop). Slice k ends at exactly
``start + k * hook_period_ns`` (the last one at the end of the run), whatever a blocking call
straddling a boundary did to the scheduler's clock, and ``t_ns`` is that end: a run's slicing is a
pure function of its start, period and duration. In ``realtime`` / factor mode it sleeps so that
virtual time tracks ``speed x`` wall time and measures lateness: how far the wall clock is behind
the virtual schedule (the slice's end) when each slice's hook runs (p50/p99/max in ``stats``).
``stop()`` is thread- and signal-safe; ``run`` returns at the next slice boundary.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from emulator.clock import NS_PER_MS, NS_PER_S, Scheduler


MIN_SPEED = 1e-3      # 1000 wall seconds per virtual second: slower is a typo, not a test
MAX_SPEED = 1e6       # far beyond what the board can run at; use "max" for unpaced
SLEEP_SLICE_S = 0.05  # paced runs sleep in pieces this long, so stop() acts at once


def parse_speed(text: str | float) -> float | None:
    """``"max"`` -> None (unpaced), ``"realtime"`` -> 1.0, a factor in
    [``MIN_SPEED``, ``MAX_SPEED``] -> that factor; anything else raises a one-line ValueError."""
    if isinstance(text, bool):
        raise ValueError(f"speed must be 'max', 'realtime' or a factor, not {text!r}")
    if isinstance(text, (int, float)):
        value = float(text)
    else:
        t = text.strip().lower()
        if t == "max":
            return None
        if t in ("realtime", "real-time", "rt"):
            return 1.0
        try:
            value = float(t.rstrip("x"))
        except ValueError:
            raise ValueError(f"speed must be 'max', 'realtime' or a positive factor, "
                             f"not {text!r}") from None
    if not MIN_SPEED <= value <= MAX_SPEED:       # also NaN and inf
        raise ValueError(f"speed factor must be between {MIN_SPEED:g} and {MAX_SPEED:g} "
                         f"(or 'max' / 'realtime'), not {text!r}")
    return value


@dataclass
class RunStats:
    virtual_s: float
    wall_s: float
    slices: int
    lateness_p50_ms: float
    lateness_p99_ms: float
    lateness_max_ms: float
    stopped: bool

    @property
    def speedup(self) -> float:
        return self.virtual_s / self.wall_s if self.wall_s > 0 else float("inf")

    def summary(self) -> str:
        return (f"{self.virtual_s:.3f} s virtual in {self.wall_s:.3f} s wall "
                f"({self.speedup:.1f}x); lateness p50 {self.lateness_p50_ms:.2f} ms, "
                f"p99 {self.lateness_p99_ms:.2f} ms, max {self.lateness_max_ms:.2f} ms")


class Runner:
    """Drive a Scheduler at a chosen pace with a periodic service hook."""

    def __init__(self, sched: Scheduler, *, speed: str | float = "max",
                 hook: Callable[[int], bool | None] | None = None,
                 hook_period_ns: int = NS_PER_MS,
                 clock: Callable[[], float] = time.perf_counter,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self.sched = sched
        self.speed = parse_speed(speed)
        self.hook = hook
        if hook_period_ns <= 0:
            raise ValueError("hook_period_ns must be positive")
        self.hook_period_ns = int(hook_period_ns)
        self._clock = clock
        self._sleep = sleep
        self._stop = False
        self.lateness_ns: list[int] = []
        self.t_ns = sched.now_ns        # end of the last slice run

    def stop(self) -> None:
        self._stop = True

    def run(self, duration_ns: int | None = None) -> RunStats:
        """Run for ``duration_ns`` of virtual time (None: until ``stop()`` or the hook says so)."""
        sched = self.sched
        t_start = sched.now_ns
        t_end = None if duration_ns is None else t_start + int(duration_ns)
        wall0 = self._clock()
        speed = self.speed
        late: list[int] = []
        slices = 0
        self._stop = False
        stopped = False
        period = self.hook_period_ns
        hook = self.hook
        target = t_start
        while True:
            if self._stop:
                stopped = True
                break
            target += period
            if t_end is not None and target > t_end:
                target = t_end
            sched.run_until(target)
            slices += 1
            if speed is not None:
                due_wall = wall0 + (target - t_start) / NS_PER_S / speed
                now_wall = self._clock()
                if now_wall < due_wall:
                    rest = due_wall - now_wall
                    while rest > 0 and not self._stop:      # stop() acts within a piece
                        self._sleep(min(rest, SLEEP_SLICE_S))
                        rest -= SLEEP_SLICE_S
                    now_wall = self._clock()
                late.append(max(0, int((now_wall - due_wall) * NS_PER_S)))
            if hook is not None and hook(target) is False:
                stopped = True
                break
            if t_end is not None and target >= t_end:
                break
        self.t_ns = target
        wall = self._clock() - wall0
        self.lateness_ns = late
        if late:
            arr = np.asarray(late, dtype=float) / NS_PER_MS
            p50, p99, mx = (float(np.percentile(arr, 50)), float(np.percentile(arr, 99)),
                            float(arr.max()))
        else:
            p50 = p99 = mx = 0.0
        return RunStats((sched.now_ns - t_start) / NS_PER_S, wall, slices, p50, p99, mx,
                        stopped)
