"""The transaction-level fast paths give the same bytes as the cycle-level model.

Without observers (no kept transactions, no waveforms: how ``insboard emulate`` runs without
``--vcd``) SPI2's chip-select edges and transfers take the fast paths (``enable_edge``,
``SpiBus.transfer``'s clean-plan branch); with a trace kept and waveforms recorded every edge and
transfer goes through the general, cycle-level code. A random program of transactions (any slot,
right and wrong SPI modes, odd lengths, address set before or after the enable, dead MISO,
stuck parts, the overclock hook) must read the same MISO bytes and count the same on both."""

from __future__ import annotations

import os

from hypothesis import given, settings, strategies as st

from emulator.board import Board, BoardConfig

#: (baud, CPOL, CPHA, bits): the gyros' and accelerometer's modes, a wrong mode, too fast, 500 kHz
MODES = ((1_000_000, 1, 1, 16), (1_000_000, 1, 1, 8), (1_000_000, 0, 0, 8), (8_000_000, 1, 1, 8),
         (500_000, 0, 0, 8), (1_000_000, 0, 1, 16))

#: each fitted slot's own mode (a transaction the fast path serves): gyros, accelerometer, SCP1000
RIGHT_MODE = {0: 0, 1: 0, 2: 0, 3: 1, 4: 4}
_txn = st.tuples(st.just("txn"), st.integers(0, 7), st.integers(0, len(MODES) - 1),
                 st.binary(min_size=1, max_size=9), st.booleans())
_right = st.integers(0, 4).flatmap(lambda slot: st.tuples(
    st.just("txn"), st.just(slot), st.just(RIGHT_MODE[slot]),
    st.binary(min_size=1, max_size=4).map(lambda b: b * 2 if slot < 3 else b), st.just(True)))
_dead = st.tuples(st.just("dead"), st.integers(0, 4), st.booleans())
_stuck = st.tuples(st.just("stuck"), st.sampled_from(["gyro_x", "gyro_y", "gyro_z", "accel"]),
                   st.booleans())
_factor = st.tuples(st.just("factor"), st.sampled_from([1.0, 1.0, 2.5]))
_wait = st.tuples(st.just("wait"), st.integers(1, 3_000_000))
PROGRAM = st.lists(st.one_of(_right, _right, _txn, _dead, _stuck, _factor, _wait), max_size=40)


def _run(program: list[tuple], observed: bool):
    board = Board(BoardConfig(seed=3, trace_transactions=1000 if observed else 0,
                              waveforms=observed))
    hal = board.hal
    hal.cs2.switch_to_output(True)
    lines = (hal.dec_a0, hal.dec_a1, hal.dec_a2)
    for pin in lines:
        pin.switch_to_output(False)
    spi = hal.spi2
    slots = board.spi2_bus.slots
    reads: list[object] = []

    def address(slot: int) -> None:
        for bit, pin in enumerate(lines):
            pin.value = bool(slot >> bit & 1)

    for step in program:
        kind = step[0]
        if kind == "txn":
            _, slot, mode, data, address_first = step
            baud, pol, pha, bits = MODES[mode]
            reads.append(spi.configure(baudrate=baud, polarity=pol, phase=pha, bits=bits))
            if address_first:
                address(slot)
                hal.cs2.value = False
            else:                        # the wrong order: a chip-select glitch
                hal.cs2.value = False
                address(slot)
            rx = bytearray(len(data))
            try:
                spi.write_readinto(data, rx)
                reads.append(bytes(rx))
            except ValueError as exc:    # an odd byte count in 16-bit mode
                reads.append(str(exc))
            hal.cs2.value = True
        elif kind == "dead":
            if step[1] in slots:
                slots[step[1]].dead = step[2]
        elif kind == "stuck":
            board.parts[step[1]].stuck = step[2]
        elif kind == "factor":
            board.spi2_master.clock_factor = step[1]
        else:
            board.sched.run_until(board.sched.now_ns + step[1])
    bus = board.spi2_bus
    parts = {name: (dict(p.faults), getattr(p, "stuck_reads", 0)) for name, p in board.parts.items()}
    return reads, dict(bus.counters), {k: dict(v) for k, v in bus.per_slave.items()}, parts, board.sched.now_ns


@settings(max_examples=int(os.environ.get("FASTPATH_EXAMPLES", "60")), deadline=None)
@given(PROGRAM)
def test_spi2_fast_and_cycle_level_paths_agree(program):
    fast = _run(program, observed=False)
    slow = _run(program, observed=True)
    assert fast == slow


def test_a_session_writes_the_same_bytes_with_and_without_a_vcd(tmp_path):
    """The firmware on the whole board (drive scenario, GPS): a run with ``--vcd`` (every path
    cycle-level) and one without (fast paths) send the same link bytes and truth."""
    from insboard.session import Session, SessionConfig

    outs = []
    for name, vcd in (("fast", None), ("traced", str(tmp_path / "t.vcd"))):
        d = tmp_path / name
        d.mkdir()
        sess = Session(SessionConfig(speed="max", duration_s=3.0, link=f"file:{d / 'link.bin'}",
                                     truth=str(d / "truth.csv"), vcd=vcd))
        sess.run()
        sess.close()
        outs.append(((d / "link.bin").read_bytes(), (d / "truth.csv").read_bytes()))
    assert outs[0][0] and outs[0] == outs[1]
