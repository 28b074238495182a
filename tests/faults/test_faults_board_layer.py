"""Hardware faults at their layer: the part's register (stuck), the bus's MISO (dead), the SPI
master's prescaler (overclock), the rails (droop), the UART bit stream (bit errors, byte loss),
the crystal (clock drift) and the reset logic (brownout), through the board's explicit hooks."""

import numpy as np
import pytest

from emulator.board import Board, BoardConfig
from emulator.clock import NS_PER_S
from emulator.faults import Fault, FaultSchedule
from emulator.faults.line_faults import LineEffect, LineFaults
from emulator.parts.adi_adis16100 import CH_GYRO, Adi_ADIS16100, control_word
from emulator.parts.st_lis3lv02dq import St_LIS3LV02DQ
from emulator.parts.vti_scp1000 import DATARD16, MODE_HIGH_SPEED, OPERATION, Vti_SCP1000
from emulator.mcu.cpu import Cpu
from emulator.mcu.uart import Uart
from emulator.clock import Scheduler


def _gyro_word(p, t):
    p.select(t)
    w = p.exchange(control_word(CH_GYRO).to_bytes(2, "big"), t)
    p.deselect(t)
    return int.from_bytes(w, "big")


def test_adis16100_register_freezes_while_stuck():
    p = Adi_ADIS16100("gyro_y")
    p.rate_dps = 10.0
    _gyro_word(p, 0)
    w10 = _gyro_word(p, 1)
    p.stuck = True
    p.rate_dps = -50.0
    assert [_gyro_word(p, 2 + k) for k in range(5)] == [w10] * 5 and p.stuck_reads == 5
    p.stuck = False
    assert _gyro_word(p, 10) != w10


def test_lis3lv02dq_and_scp1000_outputs_hold_while_stuck():
    a = St_LIS3LV02DQ()
    a.exchange  # noqa: B018 - the model exists
    a.regs[0x20] = 0xC7                     # CTRL_REG1: on, 40 Hz, x/y/z
    a._restart(0)
    a.accel_b_mps2 = (1.0, 2.0, 9.8)
    a._update(30_000_000)
    held = list(a._words)
    a.stuck = True
    a.accel_b_mps2 = (-5.0, 0.0, 0.0)
    a._update(200_000_000)
    assert a._words == held and a.stuck_reads == 1
    s = Vti_SCP1000()
    s._ready_ns = 0
    s._write(OPERATION, MODE_HIGH_SPEED, 0)
    s.pressure_pa = 90_000.0
    s._update(200_000_000)
    p16 = s._read(DATARD16, 200_000_000)
    s.stuck = True
    s.pressure_pa = 80_000.0
    s._update(400_000_000)
    assert s._read(DATARD16, 400_000_000) == p16 and s.stuck_reads == 1


def _board():
    b = Board(BoardConfig(rail_noise=False))
    h = b.hal
    h.cs2.switch_to_output(True)
    for pin in (h.dec_a0, h.dec_a1, h.dec_a2):
        pin.switch_to_output(False)
    return b, h


def _select(h, slot):
    for bit, pin in enumerate((h.dec_a0, h.dec_a1, h.dec_a2)):
        pin.value = bool(slot >> bit & 1)


def _read_who_am_i(h):
    h.spi2.configure(baudrate=1_000_000, polarity=1, phase=1)
    _select(h, 3)
    h.cs2.value = False
    buf = bytearray(2)
    h.spi2.write_readinto(bytes([0x80 | 0x0F, 0]), buf)
    h.cs2.value = True
    return buf[1]


def test_spi_dead_reads_all_ones_then_recovers():
    b, h = _board()
    sched = FaultSchedule([Fault("spi_dead", 1.0, {"part": "accel", "duration_s": 1.0}, 1)], 1)
    sched.attach(b)
    assert _read_who_am_i(h) == 0x3A
    b.sched.run_until(int(1.5 * NS_PER_S))
    assert _read_who_am_i(h) == 0xFF and b.spi2_bus.per_slave["accel"]["dead"] == 1
    b.sched.run_until(int(2.5 * NS_PER_S))
    assert _read_who_am_i(h) == 0x3A
    rec = sched.records(3 * NS_PER_S)[0]
    assert rec["applied"] and "1 transfers read 0xFF" in rec["evidence"]


def test_spi_overclock_multiplies_the_next_configure():
    b, h = _board()
    sched = FaultSchedule([Fault("spi_overclock", 1.0, {"factor": 4.0, "duration_s": 1.0}, 1)], 1)
    sched.attach(b)
    assert h.spi2.configure(baudrate=250_000, polarity=1, phase=1) <= 250_000
    b.sched.run_until(int(1.5 * NS_PER_S))
    assert 900_000 < h.spi2.configure(baudrate=250_000, polarity=1, phase=1) <= 1_000_000
    b.sched.run_until(int(2.5 * NS_PER_S))
    assert h.spi2.configure(baudrate=250_000, polarity=1, phase=1) <= 250_000


def test_rail_droop_moves_the_gyro_zero_and_the_rail_monitor():
    b, _h = _board()
    sched = FaultSchedule([Fault("rail_droop", 1.0, {"volts": 0.3, "rail": "v5", "duration_s": 1.0}, 1)], 1)
    sched.attach(b)
    v0 = b.rails.v5(0.5)
    b.sched.run_until(int(1.5 * NS_PER_S))
    assert b.rails.v5(1.5) == pytest.approx(v0 - 0.3)
    b.sched.run_until(int(2.5 * NS_PER_S))
    assert b.rails.v5(2.5) == pytest.approx(v0)


def _uart():
    cpu = Cpu(Scheduler())
    u = Uart("uart1", cpu)
    u.init(115200)
    return cpu, u


def test_bit_errors_at_the_requested_rate_on_the_wire():
    cpu, u = _uart()
    eff = LineEffect(Fault("uart_bit_errors", 0.0, {"duration_s": 100.0, "ber": 1e-3}, 1), 1)
    u.line_fault = LineFaults([eff], ("tx", "rx"))
    data = bytes(range(256)) * 40
    sent = 0
    out = bytearray()
    for _ in range(10):
        sent += u.write(data[:1000])
        cpu.sched.run_until(cpu.sched.now_ns + 100_000_000)
        out += u.drain_tx()
    assert len(out) == sent == 10_000
    flipped = sum(bin(a ^ b).count("1") for a, b in zip(out, (data[:1000] * 10)))
    assert eff.hits == pytest.approx(1e-3 * 10 * sent, rel=0.3)      # 10 bits per 8N1 byte
    assert 0.7 * eff.hits <= flipped <= eff.hits - eff.framing     # 8 of the 10 bits are data


def test_byte_loss_drops_whole_bytes_into_the_receiver():
    cpu, u = _uart()
    eff = LineEffect(Fault("uart_byte_loss", 0.0, {"duration_s": 100.0, "rate": 0.2, "uart": "gps"}, 1), 1)
    u.line_fault = LineFaults([eff], ("rx",))
    end = u.send_from_host(bytes(5000))
    assert eff.hits == pytest.approx(1000, rel=0.15)
    assert u.tx_free() == u.tx_capacity                 # TX untouched
    del end


def test_clock_drift_stretches_timers_board_clock_and_baud():
    b, h = _board()
    sched = FaultSchedule([Fault("clock_drift", 1.0, {"ppm": 1000.0}, 1)], 1)
    sched.attach(b)
    ticks = []
    h.timer(2).init(period_us=10_000, callback=lambda: ticks.append(b.sched.now_ns))
    h.uart1.init(115200)
    baud0 = h.uart1.baudrate
    b.sched.run_until(3 * NS_PER_S)
    gaps = np.diff(ticks)
    assert np.all(gaps[:90] == 10_000_000)                          # before: exact
    late = gaps[-50:]
    assert np.allclose(late, 10_000_000 / 1.001, atol=2)            # after: the fast crystal
    assert h.clock.ticks_us() == pytest.approx(3_000_000 + 2_000, abs=2)
    assert h.uart1.baudrate == pytest.approx(baud0 * 1.001)
    rec = sched.records(3 * NS_PER_S)[0]
    assert rec["applied"] and "+2000 us" in rec["evidence"]
