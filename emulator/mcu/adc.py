"""The dsPIC 12-bit ADC (``firmware.hal.AnalogIn`` per channel).

A conversion samples the channel's voltage at the conversion's start, compares it with
V_ref = the 3.3 V rail *at that moment* (so a rail error shows up in the counts), and blocks
the CPU for the conversion time. dsPIC30F 12-bit ADC: Tad >= 334 ns, 14 Tad per conversion plus
sampling; at this board's settings one conversion (sample + convert) takes ``CONVERSION_NS``.
Result: ``clip(floor(V / V_ref * 4096), 0, 4095)``; ``read_u16`` returns it << 4. Samples at 0
or 4095 are counted as clips.
"""

from __future__ import annotations

from collections.abc import Callable

from emulator.mcu.cpu import Cpu

#: one sample + conversion: 1 Tad sampling + 14 Tad conversion at Tad = 667 ns (~100 ksps).
CONVERSION_NS = 10_000
ADC_BITS = 12
FULL_SCALE = (1 << ADC_BITS) - 1
NOMINAL_VREF_V = 3.3


class AdcChannel:
    """One analog input: ``voltage(t_ns) -> V`` against ``vref(t_ns) -> V``."""

    __slots__ = ("name", "_cpu", "_voltage", "_vref", "conversions", "clips", "last_counts")

    def __init__(self, name: str, cpu: Cpu, voltage: Callable[[int], float],
                 vref: Callable[[int], float]) -> None:
        self.name = name
        self._cpu = cpu
        self._voltage = voltage
        self._vref = vref
        self.conversions = 0
        self.clips = 0
        self.last_counts = 0

    def read_counts(self) -> int:
        """Convert once and return the 12-bit result (blocks for ``CONVERSION_NS``)."""
        return self.read_u16() >> 4

    def read_u16(self) -> int:
        """One conversion, left-justified to 16 bits (the firmware's call: the whole conversion
        is here)."""
        sched = self._cpu.sched
        t = sched.now_ns
        v = self._voltage(t)
        if v.__class__ is not float:
            v = float(v)
        vref = self._vref(t)
        if vref.__class__ is not float:
            vref = float(vref)
        if vref <= 0 or v != v:  # dead reference or NaN input: reads as 0
            counts = 0
            self.clips += 1
        else:
            counts = int(v / vref * 4096.0) if v > 0 else 0
            if counts >= FULL_SCALE:
                counts = FULL_SCALE
                self.clips += 1
            elif counts == 0:
                self.clips += 1
        self.conversions += 1
        self.last_counts = counts
        sched.block(CONVERSION_NS)
        return counts << 4

    @property
    def value(self) -> int:  # CircuitPython AnalogIn.value alias
        return self.read_u16()

    @property
    def reference_voltage(self) -> float:
        return NOMINAL_VREF_V
