"""dsPIC30F SPI master (``firmware.hal.SPI``).

SCLK = Fcy / (primary x secondary), primary in {1, 4, 16, 64}, secondary in {1..8} (1:1 with
1:1 is not allowed, dsPIC30F family reference manual, SPIxCON PPRE/SPRE). ``configure`` picks the
fastest SCLK not above the request and not above 10 MHz and returns it (rounded down to Hz).
CKP = CPOL; CKE = 1 - CPHA. A transfer blocks the CPU for words x bits / SCLK plus a per-word
overhead of ``WORD_OVERHEAD_CYCLES`` instruction cycles (write SPIxBUF, poll SPIRBF, read).
``clock_factor`` (the ``spi_overclock`` fault hook, default 1): a wrong prescaler makes SCLK that
many times the request, from the next ``configure``.
"""

from __future__ import annotations

from emulator.bus.spi_bus import MasterConfig, SpiBus
from emulator.mcu.cpu import Cpu

PRIMARY = (1, 4, 16, 64)
SECONDARY = (1, 2, 3, 4, 5, 6, 7, 8)
MAX_SCLK_HZ = 10_000_000
WORD_OVERHEAD_CYCLES = 12


def sclk_options(fcy_hz: int) -> list[tuple[float, int, int]]:
    """All reachable (sclk_hz, primary, secondary), fastest first."""
    opts = [(fcy_hz / (p * s), p, s) for p in PRIMARY for s in SECONDARY if p * s > 1]
    opts.sort(key=lambda o: (-o[0], -o[1]))
    return opts


class SpiMaster:
    """One SPI module bound to a bus."""

    def __init__(self, name: str, cpu: Cpu, bus: SpiBus) -> None:
        self.name = name
        self._cpu = cpu
        self._sched = cpu.sched
        self.bus = bus
        self._opts = sclk_options(cpu.fcy_hz)
        self._cache: dict[tuple, tuple] = {}
        self.clock_factor = 1.0
        self.reset()

    def reset(self) -> None:
        """Reset values: PPRE = 64:1, SPRE = 8:1, CKP = 0, CKE = 0 (CPHA = 1), 8-bit."""
        self.primary, self.secondary = 64, 8
        self._set(self._cpu.fcy_hz / 512, 0, 1, 8)

    def _set(self, sclk: float, cpol: int, cpha: int, bits: int) -> None:
        bit_ps = round(1e12 / sclk)
        gap_ns = self._cpu.cycles_ns(WORD_OVERHEAD_CYCLES)
        self.cfg = MasterConfig(sclk, cpol, cpha, bits, bit_ps, gap_ns)
        self._word_ns_x1000 = bits * bit_ps + gap_ns * 1000

    def configure(self, *, baudrate: int = 1_000_000, polarity: int = 0, phase: int = 0,
                  bits: int = 8) -> int:
        key = (baudrate, polarity, phase, bits, self.clock_factor)
        hit = self._cache.get(key)
        old_cpol = self.cfg.cpol
        if hit is not None:
            cfg, self._word_ns_x1000, self.primary, self.secondary, sclk_int = hit
            self.cfg = cfg
            if cfg.cpol != old_cpol:
                self._idle_edge()
            return sclk_int
        if polarity not in (0, 1) or phase not in (0, 1):
            raise ValueError(f"{self.name}: polarity and phase must be 0 or 1")
        if bits not in (8, 16):
            raise ValueError(f"{self.name}: bits must be 8 or 16, got {bits}")
        limit = min(float(baudrate) * self.clock_factor, MAX_SCLK_HZ)
        for sclk, p, s in self._opts:
            if sclk <= limit:
                self.primary, self.secondary = p, s
                self._set(sclk, int(polarity), int(phase), int(bits))
                self._cache[key] = (self.cfg, self._word_ns_x1000, p, s, int(self.cfg.sclk_hz))
                if self.cfg.cpol != old_cpol:
                    self._idle_edge()
                return int(sclk)
        raise ValueError(f"{self.name}: {baudrate} Hz is below the slowest SCLK "
                         f"{self._opts[-1][0]:.0f} Hz")

    def _idle_edge(self) -> None:
        """SCK moves to its new idle level (CKP) when the module is reconfigured."""
        rec = self.bus.recorder
        if rec.waveforms:
            rec.edge(self._cpu.sched.now_ns, f"{self.bus.name}_sck", self.cfg.cpol)

    @property
    def sclk_hz(self) -> float:
        return self.cfg.sclk_hz

    def transfer_ns(self, nbytes: int) -> int:
        """How long clocking ``nbytes`` takes (CPU blocked)."""
        words = nbytes // (self.cfg.bits // 8)
        return (words * self._word_ns_x1000) // 1000

    def _xfer(self, mosi: bytes) -> bytes:
        cfg = self.cfg
        n = len(mosi)
        if cfg.bits == 16 and n % 2:
            raise ValueError(f"{self.name}: 16-bit mode needs an even number of bytes")
        if not n:
            return b""
        sched = self._sched
        t0 = sched.now_ns
        dur = ((n * 8 // cfg.bits) * self._word_ns_x1000) // 1000
        miso = self.bus.transfer(cfg, mosi, t0, dur)
        sched.block(dur)
        return miso

    def write(self, buf) -> None:
        self._xfer(bytes(buf))

    def readinto(self, buf, *, write_value: int = 0) -> None:
        miso = self._xfer(bytes([write_value & 0xFF]) * len(buf))
        buf[:] = miso

    def write_readinto(self, out_buf, in_buf) -> None:
        n = len(out_buf)
        if n != len(in_buf):
            raise ValueError(f"{self.name}: out_buf and in_buf must have the same length")
        # _xfer(bytes(out_buf)), inlined: this is the call of every sensor read
        cfg = self.cfg
        bits = cfg.bits
        if bits == 16 and n % 2:
            raise ValueError(f"{self.name}: 16-bit mode needs an even number of bytes")
        if not n:
            in_buf[:] = b""
            return
        sched = self._sched
        dur = ((n * 8 // bits) * self._word_ns_x1000) // 1000
        in_buf[:] = self.bus.transfer(cfg, out_buf if out_buf.__class__ is bytes else bytes(out_buf),
                                      sched.now_ns, dur)
        sched.block(dur)
