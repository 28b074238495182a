"""LIS3LV02DQ 3-axis ±2/±6 g digital accelerometer, SPI slave model.

Datasheet: ST LIS3LV02DQ (Rev 1, 2005); register facts cross-checked against the Linux
``misc/lis3lv02d`` driver (read only). 3.3 V part. SPI mode 3 (CPOL = 1, CPHA = 1), 8-bit words.
SCLK: the datasheet allows 8 MHz; the board runs the bus at 1 MHz and this model declares
``max_sclk_hz = 1 MHz`` (thesis §7, digest §2).

Frame: first byte ``RW<<7 | MS<<6 | ADDR[5:0]`` (RW 1 = read; MS 1 = auto-increment the address
after each data byte, 0 = repeat the same address), then data bytes. The reply to the first
byte is 0x00; to data byte k, the register at ADDR (+k with MS). Writes take effect per byte.

Registers (address name reset access)::

    0x0F WHO_AM_I 0x3A r        0x16-0x18 OFFSET_X/Y/Z, 0x19-0x1B GAIN_X/Y/Z rw (factory trim,
    0x20 CTRL_REG1 0x07 rw      stored, no effect)
         PD1 PD0 DF1 DF0 ST Zen Yen Xen: PD 00 power-down, else on; DF 00 40 Hz, 01 160 Hz,
         10 640 Hz, 11 2560 Hz (ODR); ST self-test; x/y/z enable (disabled axis reads 0)
    0x21 CTRL_REG2 0x00 rw  FS BDU BLE BOOT IEN DRDY SIM DAS: FS 0 ±2 g (1024 LSB/g),
         1 ±6 g (340 LSB/g); BDU block data update; BLE 1 = big endian (MSB at the _L address);
         BOOT reloads trim (self-clearing); DAS 0 = 12-bit right-justified (sign-extended to
         16 bits, -2048..2047), 1 = 16-bit left-justified (the 12-bit value << 4)
    0x22 CTRL_REG3 0x08 rw      0x23 HP_FILTER_RESET r (dummy read, 0x00)
    0x27 STATUS_REG 0x00 r  ZYXOR ZOR YOR XOR ZYXDA ZDA YDA XDA
    0x28-0x2D OUTX_L OUTX_H OUTY_L OUTY_H OUTZ_L OUTZ_H r
    0x30 FF_WU_CFG rw, 0x31 FF_WU_SRC r, 0x32 FF_WU_ACK r, 0x34-0x36 FF_WU_THS_L/H, DURATION rw,
    0x38 DD_CFG rw, 0x39 DD_SRC r, 0x3A DD_ACK r, 0x3C-0x3F DD_THSI_L/H, DD_THSE_L/H rw
    (interrupt engines are stored, not modelled); other addresses reserved (read 0x00)

Timing: after power-up (PD != 00, or a DF change) samples come at t_on + k/ODR, k = 1, 2, ...
Each new sample sets xDA (and ZYXDA); a sample arriving while xDA is still set sets xOR/ZYXOR.
Reading OUTx_H clears xDA and xOR; ZYXDA/ZYXOR clear when no axis has new data/overrun.
BDU = 1: once one byte of an axis pair is read, that pair is not updated until the other byte
is read. Powered down: outputs read 0. Self-test (ST = 1) adds (+250, +250, +400) LSB at ±2 g
(scaled by 340/1024 at ±6 g) — emulation values inside the datasheet's windows; check a window.
Physical inputs: ``accel_b_mps2`` (x, y, z) in m/s², ``temp_c`` (no temperature output).

Faults counted (never raised): ``reserved_address``, ``write_read_only``, ``not_selected``,
``bad_input`` (a NaN/inf acceleration; the previous sample is kept).
"""

from __future__ import annotations

import struct

G_MPS2 = 9.80665
WHO_AM_I, CTRL_REG1, CTRL_REG2, CTRL_REG3, STATUS_REG, OUTX_L = 0x0F, 0x20, 0x21, 0x22, 0x27, 0x28
READ_BIT, MS_BIT = 0x80, 0x40
_BURST_XYZ = READ_BIT | MS_BIT | OUTX_L
_BURST_LE = struct.Struct("<BHHH").pack    # the burst reply: a dummy byte, then X, Y, Z words
_BURST_BE = struct.Struct(">BHHH").pack
ODR_HZ = (40, 160, 640, 2560)
LSB_PER_G = (1024.0, 340.0)
SELFTEST_LSB = (250, 250, 400)
RESET = {0x0F: 0x3A, 0x16: 0, 0x17: 0, 0x18: 0, 0x19: 0x80, 0x1A: 0x80, 0x1B: 0x80,
         0x20: 0x07, 0x21: 0x00, 0x22: 0x08, 0x23: 0, 0x27: 0,
         0x28: 0, 0x29: 0, 0x2A: 0, 0x2B: 0, 0x2C: 0, 0x2D: 0,
         0x30: 0, 0x31: 0, 0x32: 0, 0x34: 0, 0x35: 0, 0x36: 0,
         0x38: 0, 0x39: 0, 0x3A: 0, 0x3C: 0, 0x3D: 0, 0x3E: 0, 0x3F: 0}
_SCALE = tuple(lsb / G_MPS2 for lsb in LSB_PER_G)
_SELFTEST = tuple(tuple(round(d * lsb / LSB_PER_G[0]) for d in SELFTEST_LSB) for lsb in LSB_PER_G)
READ_ONLY = frozenset({0x0F, 0x23, 0x27, 0x28, 0x29, 0x2A, 0x2B, 0x2C, 0x2D, 0x31, 0x32, 0x39, 0x3A})


class St_LIS3LV02DQ:
    """One LIS3LV02DQ; ``accel_b_mps2`` is read at each output-data-rate tick."""

    name = "accel"
    word_bits = 8
    cpol = 1
    cpha = 1
    max_sclk_hz = 1.0e6
    supply_v_nominal = 3.3

    def __init__(self, name: str = "accel") -> None:
        self.name = name
        self.accel_b_mps2: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.temp_c = 25.0
        self.faults: dict[str, int] = {}
        self.stuck = False              # sensor_stuck fault hook: the output registers hold
        self.stuck_reads = 0            # output-data-rate samples not taken while stuck
        self.power_cycle()

    def power_cycle(self, t_ns: int = 0) -> None:
        """Power-on reset: registers to their reset values, device powered down."""
        self.regs = bytearray(0x40)
        for addr, value in RESET.items():
            self.regs[addr] = value
        self._words = [0, 0, 0]
        self._da = [False, False, False]
        self._or = [False, False, False]
        self._held = [-1, -1, -1]       # BDU: half (0 L / 1 H) read first, -1 = none
        self._t_on_ns = t_ns
        self._tick = 0
        self._period_ns = 0
        self._selected = False

    def _fault(self, kind: str) -> None:
        self.faults[kind] = self.faults.get(kind, 0) + 1

    def _restart(self, t_ns: int) -> None:
        ctrl1 = self.regs[CTRL_REG1]
        self._t_on_ns, self._tick = t_ns, 0
        self._period_ns = 1_000_000_000 // ODR_HZ[(ctrl1 >> 4) & 3] if ctrl1 & 0xC0 else 0
        if not self._period_ns:
            self._words = [0, 0, 0]

    def _sample(self) -> list[int]:
        ctrl1, ctrl2 = self.regs[CTRL_REG1], self.regs[CTRL_REG2]
        scale, st_lsb = _SCALE[ctrl2 >> 7], _SELFTEST[ctrl2 >> 7] if ctrl1 & 0x08 else (0, 0, 0)
        shift = 4 if ctrl2 & 0x01 else 0
        a = self.accel_b_mps2
        words = [0, 0, 0]
        for axis in (0, 1, 2):
            if ctrl1 & (1 << axis):
                code = round(a[axis] * scale) + st_lsb[axis]
                code = -2048 if code < -2048 else 2047 if code > 2047 else code
                words[axis] = (code << shift) & 0xFFFF
        return words

    def _update(self, t_ns: int) -> None:
        """Bring the output registers and status bits up to time ``t_ns``."""
        if not self._period_ns:
            return
        tick = (t_ns - self._t_on_ns) // self._period_ns
        if tick <= self._tick:
            return
        missed = tick - self._tick > 1
        self._tick = tick
        try:
            if self.stuck:
                self.stuck_reads += 1
                words = list(self._words)
            else:
                words = self._sample()
        except (ValueError, OverflowError):           # NaN/inf input: keep the last sample
            self._fault("bad_input")
            words = list(self._words)
        bdu = self.regs[CTRL_REG2] & 0x40
        da, ov, out = self._da, self._or, self._words        # per axis, written out
        ov[0] = ov[0] or da[0] or missed
        ov[1] = ov[1] or da[1] or missed
        ov[2] = ov[2] or da[2] or missed
        da[0] = da[1] = da[2] = True
        if bdu:
            held = self._held
            if held[0] < 0:
                out[0] = words[0]
            if held[1] < 0:
                out[1] = words[1]
            if held[2] < 0:
                out[2] = words[2]
        else:
            out[0], out[1], out[2] = words[0], words[1], words[2]

    def _read(self, addr: int) -> int:
        if OUTX_L <= addr <= OUTX_L + 5:
            axis, half = (addr - OUTX_L) >> 1, (addr - OUTX_L) & 1
            word = self._words[axis]
            big_endian = self.regs[CTRL_REG2] & 0x20
            value = (word >> 8) if (half ^ (1 if big_endian else 0)) else (word & 0xFF)
            held = self._held[axis]
            if not self.regs[CTRL_REG2] & 0x40:
                self._held[axis] = -1
            else:
                self._held[axis] = half if held < 0 else (-1 if held != half else held)
            if half:
                self._da[axis] = self._or[axis] = False
            return value
        if addr == STATUS_REG:
            da, ov = self._da, self._or
            return ((ov[2] << 6) | (ov[1] << 5) | (ov[0] << 4) | (da[2] << 2) | (da[1] << 1) | da[0]
                    | ((da[0] or da[1] or da[2]) << 3) | ((ov[0] or ov[1] or ov[2]) << 7))
        if addr not in RESET:
            self._fault("reserved_address")
            return 0
        return self.regs[addr]

    def _write(self, addr: int, value: int, t_ns: int) -> None:
        if addr not in RESET:
            self._fault("reserved_address")
        elif addr in READ_ONLY:
            self._fault("write_read_only")
        else:
            old = self.regs[addr]
            self.regs[addr] = value & (0xEF if addr == CTRL_REG2 else 0xFF)  # BOOT self-clears
            if addr == CTRL_REG1 and (old ^ value) & 0xF0:
                self._restart(t_ns)

    def select(self, t_ns: int) -> None:
        self._selected = True
        self._cmd: int | None = None
        self._count = 0

    def exchange(self, mosi: bytes, t_ns: int) -> bytes:
        if not self._selected:
            self._fault("not_selected")
            return b"\xff" * len(mosi)
        self._update(t_ns)
        if (self._cmd is None and len(mosi) == 7 and mosi[0] == _BURST_XYZ
                and self._held == [-1, -1, -1]):
            return self._burst_xyz()
        out = bytearray(len(mosi))
        for i, byte in enumerate(mosi):
            if self._cmd is None:
                self._cmd = byte
                continue
            cmd = self._cmd
            addr = ((cmd & 0x3F) + (self._count if cmd & MS_BIT else 0)) & 0x3F
            self._count += 1
            if cmd & READ_BIT:
                out[i] = self._read(addr)
            else:
                self._write(addr, byte, t_ns)
        return bytes(out)

    def _burst_xyz(self) -> bytes:
        """Fast path for the usual OUTX_L..OUTZ_H auto-increment read (same result as bytewise)."""
        self._cmd, self._count = _BURST_XYZ, 6
        self._da = [False, False, False]
        self._or = [False, False, False]
        x, y, z = self._words
        if self.regs[CTRL_REG2] & 0x20:
            return _BURST_BE(0, x, y, z)        # = bytes((0, x >> 8, x & 0xFF, ...)), 16-bit words
        return _BURST_LE(0, x, y, z)            # = bytes((0, x & 0xFF, x >> 8, ...))

    def deselect(self, t_ns: int) -> None:
        self._selected = False
