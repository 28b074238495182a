"""The dsPIC CPU time model: firmware runs in callbacks that never nest.

* ``Cpu.interrupt(fn, *args)`` is how hardware hands work to the firmware. When no firmware code is
  running the callback runs at once; otherwise it is pended (FIFO, equal priorities) and runs
  when the running one returns.
* ``Cpu.block(dt_ns)`` is a blocking instruction sequence (SPI transfer, ADC conversion,
  ``delay_us``): virtual time advances and the hardware events due meanwhile run (UART bytes
  land in FIFOs, timers expire and pend their callbacks).
* ``Cpu.preempt(fn, *args)`` is a higher-priority interrupt (the dsPIC's nested interrupts, IPL
  above the timers'): it runs at once even while ordinary firmware runs — inside that code's
  blocking operation, the only place where virtual time passes — and must not block itself. One
  that fires while another preempting callback runs pends like an ordinary one.
* ``request_reset()`` (software reset) takes effect after the running callback returns.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any

from emulator.clock import Scheduler

#: dsPIC30F instruction clock used throughout: 7.3728 MHz crystal x PLL16 / 4 = 29.4912 MIPS
#: (the classic UART-friendly dsPIC30F clock; every standard baud rate divides it closely).
FCY_HZ = 29_491_200


class Cpu:
    """Firmware execution context on a Scheduler."""

    __slots__ = ("sched", "fcy_hz", "busy", "_pending", "_reset_hook", "reset_requested",
                 "callbacks_run", "max_pending", "generation", "preempting", "preemptions",
                 "tick_hz", "clock_scale", "_skew")

    def __init__(self, sched: Scheduler, fcy_hz: int = FCY_HZ) -> None:
        self.sched = sched
        self.fcy_hz = int(fcy_hz)
        self.busy = False
        self._pending: deque[tuple[Callable[..., Any], tuple]] = deque()
        self._reset_hook: Callable[[], None] | None = None
        self.reset_requested = False
        self.callbacks_run = 0
        self.max_pending = 0
        self.generation = 0  # bumped at every reset: stale callbacks of an old boot are dropped
        self.preempting = False  # a higher-priority callback is running (nested)
        self.preemptions = 0
        # the crystal (clock_drift fault hook): the oscillator runs at clock_scale x nominal;
        # timers tick at tick_hz, the board clock counts local_ns(t)
        self.tick_hz: float = self.fcy_hz
        self.clock_scale = 1.0
        self._skew: list[tuple[int, int, float]] = []   # (from t_ns, local ns then, scale)

    def local_ns(self, t_ns: int) -> int:
        """Virtual time ``t_ns`` as the board's crystal counts it (ns since the same origin)."""
        if not self._skew:
            return t_ns
        for t0, base, scale in reversed(self._skew):
            if t_ns >= t0:
                return base + int((t_ns - t0) * scale)
        return t_ns

    def set_clock_scale(self, scale: float) -> None:
        """From now on the crystal runs at ``scale`` x its nominal frequency."""
        now = self.sched.now_ns
        self._skew.append((now, self.local_ns(now), float(scale)))
        self.clock_scale = float(scale)
        self.tick_hz = self.fcy_hz if scale == 1.0 else self.fcy_hz * float(scale)

    def set_reset_hook(self, hook: Callable[[], None]) -> None:
        self._reset_hook = hook

    def interrupt(self, fn: Callable[..., Any], *args: Any) -> None:
        """Deliver a firmware callback now, or pend it if firmware code is running."""
        if self.busy:
            pending = self._pending
            pending.append((fn, args))
            if len(pending) > self.max_pending:
                self.max_pending = len(pending)
            return
        self.run_firmware(fn, *args)

    def preempt(self, fn: Callable[..., Any], *args: Any) -> None:
        """A higher-priority interrupt: nest into running ordinary firmware (at its blocking
        point), run at once when idle, pend behind another preempting callback."""
        if not self.busy:
            self.run_firmware(fn, *args)
            return
        if self.preempting:
            self._pending.append((fn, args))
            return
        self.preempting = True
        self.preemptions += 1
        try:
            fn(*args)
            self.callbacks_run += 1
        finally:
            self.preempting = False

    def run_firmware(self, fn: Callable[..., Any], *args: Any) -> None:
        """Run ``fn`` as firmware (then everything pended meanwhile), never nested."""
        if self.busy:
            self._pending.append((fn, args))
            return
        gen = self.generation
        self.busy = True
        try:
            fn(*args)
            self.callbacks_run += 1
            pending = self._pending
            while pending and not self.reset_requested:
                f, a = pending.popleft()
                if self.generation != gen:
                    break
                f(*a)
                self.callbacks_run += 1
        finally:
            self.busy = False
        if self.reset_requested:
            self.reset_requested = False
            self._pending.clear()
            if self._reset_hook is not None:
                self._reset_hook()

    def block(self, dt_ns: int) -> None:
        """Busy CPU for ``dt_ns``: hardware runs, firmware callbacks pend."""
        self.sched.block(dt_ns)

    def cycles_ns(self, cycles: int) -> int:
        """Duration of ``cycles`` instruction cycles, in ns (rounded up)."""
        return -(-cycles * 1_000_000_000 // self.fcy_hz)

    def request_reset(self) -> None:
        self.reset_requested = True
        if not self.busy and self._reset_hook is not None:
            self.reset_requested = False
            self._pending.clear()
            self._reset_hook()

    def clear_pending(self) -> None:
        self._pending.clear()
        self.generation += 1
