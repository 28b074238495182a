"""GPIO pins, hardware timers, the input-capture pin and the board clock (HAL members)."""

from __future__ import annotations

from collections.abc import Callable

from emulator.clock import Event, Scheduler
from emulator.mcu.cpu import Cpu


class Pin:
    """A GPIO pin (``firmware.hal.DigitalInOut``).

    As an output, writing ``value`` calls ``on_change(level, t_ns)`` on every level change (the
    bus listens: decoder address lines, chip-selects). As an input it reads ``source(t_ns)``
    (e.g. the SCP1000 DRDY line) or the level last forced with ``drive()``.
    """

    __slots__ = ("name", "_level", "is_output", "on_change", "source", "_sched", "edges",
                 "_cpu", "write_ns")

    def __init__(self, name: str, sched: Scheduler, *, level: bool = True,
                 on_change: Callable[[bool, int], None] | None = None,
                 source: Callable[[int], bool] | None = None, cpu: Cpu | None = None) -> None:
        self.name = name
        self._sched = sched
        self._cpu = cpu
        # a level change costs one instruction cycle (BSET/BCLR LATx), so a chip-select
        # released and asserted again by consecutive writes is never a zero-width pulse
        self.write_ns = cpu.cycles_ns(1) if cpu is not None else 0
        self._level = bool(level)
        self.is_output = False
        self.on_change = on_change
        self.source = source
        self.edges = 0

    @property
    def value(self) -> bool:
        if not self.is_output and self.source is not None:
            return bool(self.source(self._sched.now_ns))
        return self._level

    @value.setter
    def value(self, level: bool) -> None:
        if self.is_output and level != self._level:
            self._level = level = True if level else False     # = bool(level), no call
            self.edges += 1
            sched = self._sched
            cb = self.on_change
            if cb is not None:
                cb(level, sched.now_ns)
            sched.block(self.write_ns)

    def _set(self, level: bool) -> None:
        if level != self._level:
            self._level = level
            self.edges += 1
            if self.on_change is not None:
                self.on_change(level, self._sched.now_ns)

    def switch_to_output(self, value: bool = False) -> None:
        self.is_output = True
        self._set(bool(value))

    def switch_to_input(self) -> None:
        self.is_output = False

    def drive(self, level: bool) -> None:
        """Force the external level of an input pin (test hook)."""
        self._level = bool(level)

    def reset(self, level: bool = True) -> None:
        """Power-on/reset state: input (pulled to ``level``)."""
        self.is_output = False
        self._set(bool(level))


class HwTimer:
    """A periodic timer (``firmware.hal.Timer``): 32-bit timer pair on Fcy, prescale 1.

    The period is quantised to whole instruction cycles, ``round(period_us * Fcy / 1e6)``; tick k
    falls at ``start + k * cycles / Fcy`` exactly (no drift). An expiry while the previous
    interrupt is still pending is lost (the IF bit is already set) and counted in ``missed``.
    """

    __slots__ = ("index", "_cpu", "_sched", "_cb", "_event", "_start_ns", "_cycles", "_k",
                 "_pending", "missed", "fired")

    def __init__(self, index: int, cpu: Cpu) -> None:
        self.index = index
        self._cpu = cpu
        self._sched = cpu.sched
        self._cb: Callable[[], None] | None = None
        self._event: Event | None = None
        self._start_ns = 0
        self._cycles = 0
        self._k = 0
        self._pending = False
        self.missed = 0
        self.fired = 0

    def init(self, *, period_us: int, callback: Callable[[], None]) -> None:
        if not callable(callback):
            raise TypeError("timer callback must be callable")
        cycles = round(float(period_us) * self._cpu.fcy_hz / 1e6)
        if cycles < 1 or cycles > 0xFFFFFFFF:
            raise ValueError(f"timer period {period_us} us is outside 1 cycle .. 2^32 cycles")
        self.deinit()
        self._cb = callback
        self._cycles = cycles
        self._start_ns = self._sched.now_ns
        self._k = 0
        self._schedule_next()

    def _schedule_next(self) -> None:
        self._k = k = self._k + 1
        t = self._start_ns + int(k * self._cycles * 1_000_000_000 // self._cpu.tick_hz)
        self._event = self._sched.call_at(t, self._expire)

    def retime(self, old_tick_hz: float) -> None:
        """The crystal changed (``Cpu.set_clock_scale``): later ticks follow the new rate,
        counted from the last tick (no phase jump)."""
        if self._cb is None or self._event is None:
            return
        last = self._start_ns + int((self._k - 1) * self._cycles * 1_000_000_000 // old_tick_hz)
        Scheduler.cancel(self._event)
        self._start_ns, self._k = last, 0
        self._schedule_next()

    def _expire(self) -> None:
        self._k = k = self._k + 1          # _schedule_next, inlined (one call per expiry)
        cpu = self._cpu
        t = self._start_ns + int(k * self._cycles * 1_000_000_000 // cpu.tick_hz)
        self._event = self._sched.call_at(t, self._expire)
        if self._pending:
            self.missed += 1
            return
        self._pending = True
        if cpu.busy:                       # cpu.interrupt(self._run), inlined
            cpu.interrupt(self._run)
        else:
            cpu.run_firmware(self._run)

    def _run(self) -> None:
        self._pending = False
        cb = self._cb
        if cb is not None:
            self.fired += 1
            cb()

    def deinit(self) -> None:
        Scheduler.cancel(self._event)
        self._event = None
        self._cb = None
        self._pending = False

    @property
    def period_ns(self) -> float:
        return self._cycles * 1e9 / self._cpu.tick_hz


class EdgeCapture:
    """Input capture (``firmware.hal.EdgeCapture``): the edge time is latched by hardware, the
    handler runs (maybe later) with it in microseconds since power-on."""

    __slots__ = ("_cpu", "_handler", "_epoch_ns", "captures", "lost")

    def __init__(self, cpu: Cpu, epoch_ns: Callable[[], int]) -> None:
        self._cpu = cpu
        self._handler: Callable[[int], None] | None = None
        self._epoch_ns = epoch_ns
        self.captures = 0
        self.lost = 0

    def irq(self, handler: Callable[[int], None] | None) -> None:
        self._handler = handler

    def rising_edge(self, t_ns: int | None = None) -> None:
        """Hardware side: a rising edge at ``t_ns`` (default now)."""
        t = self._cpu.sched.now_ns if t_ns is None else int(t_ns)
        self.captures += 1
        if self._handler is None:
            self.lost += 1
            return
        cpu = self._cpu
        cpu.interrupt(self._deliver, (cpu.local_ns(t) - cpu.local_ns(self._epoch_ns())) // 1000)

    def _deliver(self, t_us: int) -> None:
        h = self._handler
        if h is not None:
            h(t_us)


class BoardClock:
    """``firmware.hal.Clock``: microseconds since power-on; ``delay_us`` blocks the CPU.

    ``epoch_ns`` is the virtual time of the last power-on (the board sets it)."""

    __slots__ = ("_cpu", "_sched", "epoch_ns")

    def __init__(self, cpu: Cpu, epoch_ns: int = 0) -> None:
        self._cpu = cpu
        self._sched = cpu.sched
        self.epoch_ns = int(epoch_ns)

    def ticks_us(self) -> int:
        cpu = self._cpu
        if not cpu._skew:               # a nominal crystal: local time is virtual time
            return (self._sched.now_ns - self.epoch_ns) // 1000
        return (cpu.local_ns(self._sched.now_ns) - cpu.local_ns(self.epoch_ns)) // 1000

    def delay_us(self, us: int) -> None:
        if us < 0:
            raise ValueError(f"negative delay {us} us")
        self._cpu.block(int(us) * 1000)
