"""Each SCP1000 reading carries the inputs of its own conversion (issue 12 fidelity fix): the
part samples pressure when it completes a conversion (noticed at the DRDY poll), not the value
the board last gave it at an SPI access, up to one 0.11 s conversion period older."""

import numpy as np

from emulator.board import Board, BoardConfig
from emulator.clock import NS_PER_S
from emulator.sensors.scripted import ScriptedSensors

RAMP_PA_PER_S = 100.0


def _xfer(h, data):
    h.spi2.configure(baudrate=500_000, polarity=0, phase=0)
    h.dec_a0.value, h.dec_a1.value, h.dec_a2.value = False, False, True      # Y4: pressure
    h.cs2.value = False
    buf = bytearray(len(data))
    h.spi2.write_readinto(bytes(data), buf)
    h.cs2.value = True
    return buf


def test_reading_carries_its_own_conversion_pressure():
    t = np.array([0.0, 10.0])
    b = Board(BoardConfig(sensors=ScriptedSensors(pressure_pa=(t, 90_000.0 + RAMP_PA_PER_S * t)),
                          rail_noise=False))
    h = b.hal
    h.cs2.switch_to_output(True)
    for pin in (h.dec_a0, h.dec_a1, h.dec_a2):
        pin.switch_to_output(False)
    b.sched.run_until(int(0.1 * NS_PER_S))
    _xfer(h, [0x03 << 2 | 2, 0x09])                        # OPERATION = high-speed continuous
    b.sched.run_until(int(0.5 * NS_PER_S))
    assert h.pressure_drdy.value                            # the poll notices conversion 3
    hi = _xfer(h, [0x1F << 2, 0])[1] & 7
    lo = _xfer(h, [0x20 << 2, 0, 0])
    p = ((hi << 16) | (lo[1] << 8) | lo[2]) * 0.25
    assert abs(p - (90_000.0 + RAMP_PA_PER_S * 0.5)) < 2.0   # its own inputs, not p(0.1 s)
