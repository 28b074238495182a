"""ADIS16100 yaw-rate gyroscope (±300 °/s), SPI slave model.

Datasheet: Analog Devices ADIS16100 Rev. B (same serial interface as the ADIS16080; register
facts cross-checked against the Linux ``iio/gyro/adis16080.c`` driver, read only).

Bus: 16-bit words, MSB first, SPI mode 3 (CPOL = 1, CPHA = 1: SCLK idles high, DOUT changes on
the falling edge, both ends sample on the rising edge), one word per chip-select assertion.
SCLK ≤ 6.15 MHz (thesis §7), 5 V part (behind the LCX/HCT level shifters).

DIN control word (clocked in during frame n)::

    bit 15      WRITE   1 = load bits 11:10 and 4 into the control register; 0 = ignore the word
    bits 14:12  0
    bits 11:10  ADD1:ADD0  channel converted in the NEXT frame:
                00 gyro rate, 01 temperature, 10 AIN1, 11 AIN2
    bits 9:5    0
    bit 4       CODING  0 = two's complement, 1 = offset binary (applies to the next frame)
    bits 3:0    0
    reset value 0x0000: gyro channel, two's complement

DOUT word (clocked out during frame n; the conversion is sampled at frame n's CS falling edge,
of the channel/coding in the control register then, i.e. as set by frame n-1: *one frame late*)::

    bits 15:14  0
    bits 13:12  ADD1:ADD0 of the channel being output
    bits 11:0   12-bit data (two's complement or offset binary = two's complement + 2048)

Scales (12 bits): rate 0.2439 °/s/LSB (300 °/s = 1230 LSB; output saturates at ±1230 LSB,
the ±300 °/s measurement range), temperature 0.1453 °C/LSB (6.88 LSB/°C), 0 LSB at +25 °C
(UNVERIFIED, issue 12: the ADIS16100 datasheet could not be read through the sources tried; the
Linux IIO driver drivers/iio/gyro/adis16080.c, which serves the ADIS16080 and the ADIS16100 with
one table, reports 60/585 °C/LSB ≈ 0.1026 °C/LSB, "85 C = 585, 25 C = 0" — possibly the
ADIS16080's figure; 0.1453 = 1/6.88 looks like a datasheet LSB/°C figure. Spec, firmware and
host keep 0.1453 until the datasheet decides),
AIN1/AIN2 0..5 V (2·VREF, VREF = 2.5 V) at 5 V/4096 per LSB, 2.5 V = 0 in two's complement.
The first frame after power-up outputs the gyro channel. Supply: the rate null is ratiometric,
so the rate output moves with the supply error at 37 °/s/V (thesis eq. 4.26, digest §5):
``rate_out = rate_dps + 37·(supply_v - 5.0)``.

Faults counted (never raised): ``partial_word`` (odd byte count), ``extra_words`` (more than
one word in one CS assertion; answered with 0x0000), ``reserved_bits`` (a WRITE word with
non-zero reserved bits), ``not_selected`` (exchange without select), ``bad_input`` (a NaN/inf
physical input; the output rails at +full scale).

``stuck`` (the ``sensor_stuck`` fault hook): the conversion register holds the last word of
each channel from before the fault; ``stuck_reads`` counts the frames that returned a held word.
"""

from __future__ import annotations

RATE_DPS_PER_LSB = 0.2439
RATE_SATURATION_LSB = 1230
TEMP_C_PER_LSB = 0.1453
TEMP_ZERO_C = 25.0
AIN_V_PER_LSB = 5.0 / 4096
SUPPLY_SENSITIVITY_DPS_PER_V = 37.0
SUPPLY_NOMINAL_V = 5.0

CH_GYRO, CH_TEMP, CH_AIN1, CH_AIN2 = 0, 1, 2, 3
WRITE_BIT = 0x8000
CODING_BIT = 0x0010
ADDR_SHIFT = 10
RESERVED_MASK = 0x73EF  # bits 14:12, 9:5, 3:0
_CONTROL_MASK = (3 << ADDR_SHIFT) | CODING_BIT     # the bits a WRITE word loads
_WORD_BYTES: dict[int, bytes] = {}                  # DOUT word -> its two bytes (MSB first)
_LSB_PER_DPS, _LSB_PER_C, _LSB_PER_V = 1.0 / RATE_DPS_PER_LSB, 1.0 / TEMP_C_PER_LSB, 1.0 / AIN_V_PER_LSB


def control_word(channel: int, offset_binary: bool = False, write: bool = True) -> int:
    """The DIN word selecting ``channel`` (CH_*) for the next frame."""
    return (WRITE_BIT if write else 0) | ((channel & 3) << ADDR_SHIFT) | (CODING_BIT if offset_binary else 0)


def decode_word(word: int) -> tuple[int, int]:
    """(channel, signed 12-bit value) of a two's-complement DOUT word."""
    raw = word & 0x0FFF
    return (word >> 12) & 3, raw - 4096 if raw & 0x800 else raw


class Adi_ADIS16100:
    """One ADIS16100; physical inputs are SI attributes read at each conversion."""

    word_bits = 16
    cpol = 1
    cpha = 1
    max_sclk_hz = 6.15e6
    supply_v_nominal = SUPPLY_NOMINAL_V

    def __init__(self, name: str = "gyro") -> None:
        self.name = name
        self.rate_dps = 0.0
        self.temp_c = 25.0
        self.supply_v = SUPPLY_NOMINAL_V
        self.ain1_v = 0.0
        self.ain2_v = 0.0
        self.faults: dict[str, int] = {}
        self.stuck = False
        self.stuck_reads = 0
        self.last_out: list[int | None] = [None, None, None, None]   # per channel
        self.power_cycle()

    def power_cycle(self) -> None:
        """Power-on reset: control register 0x0000 (gyro, two's complement)."""
        self._control = 0
        self._selected = False
        self._words_in_frame = 0
        self._out = 0

    def _fault(self, kind: str) -> None:
        self.faults[kind] = self.faults.get(kind, 0) + 1

    def _convert(self) -> int:
        """The DOUT word for the channel/coding now in the control register."""
        control = self._control
        ch = (control >> ADDR_SHIFT) & 3
        if ch == CH_GYRO:
            code = round((self.rate_dps + SUPPLY_SENSITIVITY_DPS_PER_V * (self.supply_v - SUPPLY_NOMINAL_V))
                         * _LSB_PER_DPS)
            code = -RATE_SATURATION_LSB if code < -RATE_SATURATION_LSB else (
                RATE_SATURATION_LSB if code > RATE_SATURATION_LSB else code)
        else:
            if ch == CH_TEMP:
                code = round((self.temp_c - TEMP_ZERO_C) * _LSB_PER_C)
            else:
                code = round((self.ain1_v if ch == CH_AIN1 else self.ain2_v) * _LSB_PER_V) - 2048
            code = -2048 if code < -2048 else 2047 if code > 2047 else code
        if control & CODING_BIT:
            code += 2048
        return (ch << 12) | (code & 0x0FFF)

    def select(self, t_ns: int) -> None:
        """CS falling edge: the ADC samples the channel selected by the previous frame."""
        self._selected = True
        self._words_in_frame = 0
        control = self._control
        ch = (control >> ADDR_SHIFT) & 3
        if self.stuck and self.last_out[ch] is not None:
            self._out = self.last_out[ch]
            self.stuck_reads += 1
            return
        if ch == CH_GYRO and not control & CODING_BIT:
            # the usual conversion (_convert's gyro branch, two's complement), inlined
            try:
                code = round((self.rate_dps + SUPPLY_SENSITIVITY_DPS_PER_V
                              * (self.supply_v - SUPPLY_NOMINAL_V)) * _LSB_PER_DPS)
            except (ValueError, OverflowError):       # NaN/inf input: a railed output
                self._fault("bad_input")
                out = self._out = ch << 12 | 0x7FF
            else:
                code = -RATE_SATURATION_LSB if code < -RATE_SATURATION_LSB else (
                    RATE_SATURATION_LSB if code > RATE_SATURATION_LSB else code)
                out = self._out = code & 0x0FFF
            self.last_out[0] = out
            return
        try:
            self._out = self._convert()
        except (ValueError, OverflowError):           # NaN/inf input: a railed output
            self._fault("bad_input")
            self._out = ch << 12 | 0x7FF
        self.last_out[ch] = self._out

    def exchange(self, mosi: bytes, t_ns: int) -> bytes:
        """Clock whole 16-bit words (MSB first); only the first word of a frame is valid."""
        if not self._selected:
            self._fault("not_selected")
            return b"\xff" * len(mosi)
        n = len(mosi)
        if n == 2 and not self._words_in_frame:         # the normal case: one word per frame
            self._words_in_frame = 1
            word = (mosi[0] << 8) | mosi[1]
            if word & WRITE_BIT and not word & RESERVED_MASK:     # _take(word), inlined
                self._control = word & _CONTROL_MASK
            else:
                self._take(word)
            out = self._out
            b = _WORD_BYTES.get(out)             # = out.to_bytes(2, "big"), one object per word
            if b is None:
                b = _WORD_BYTES[out] = out.to_bytes(2, "big")
            return b
        if n & 1:
            self._fault("partial_word")
        out = bytearray(n)
        for i in range(0, n - 1, 2):
            if self._words_in_frame:
                self._fault("extra_words")
            else:
                out[i], out[i + 1] = self._out >> 8, self._out & 0xFF
                self._take((mosi[i] << 8) | mosi[i + 1])
            self._words_in_frame += 1
        return bytes(out)

    def _take(self, word: int) -> None:
        """Latch a DIN word: with WRITE set it selects the next frame's channel and coding."""
        if word & WRITE_BIT:
            if word & RESERVED_MASK:
                self._fault("reserved_bits")
            self._control = word & ((3 << ADDR_SHIFT) | CODING_BIT)

    def deselect(self, t_ns: int) -> None:
        """CS released: the frame ends; the next select starts the next conversion."""
        self._selected = False
