"""An SPI bus between one master and its slaves, with the board's electrical faults applied.

Per slot the netlist's implications are computed once (``SlotRuntime``): whether the MCU's
3.3 V levels reach the part through its buffers (``to_part``) and the part's levels reach the
MCU (``from_part``), over-voltages, and the propagation delays that skew MISO. Per master
configuration (SCLK, CPOL/CPHA) a small plan is cached. Faults, all deterministic and counted:

* ``empty``       nothing / an empty slot selected: MISO idles high, every byte reads 0xFF.
* ``misread``     a high level below the receiver's V_IH (5 V CMOS part driven at 3.3 V without
                  the HCT): the part sees no CS, SCK or MOSI edges and its output stays low, so
                  the MCU reads 0x00 bytes; likewise a MISO path that cannot reach the MCU's V_IH.
* ``overvoltage`` a driver above the receiver's absolute maximum (a 5 V MISO straight into the
                  3.3 V dsPIC without the LCX): the data passes (clamp diodes), the fault is
                  counted per transfer and marked in the trace.
* ``mode``        master CPOL/CPHA differ from the part's: the part samples MOSI one edge late
                  (its command arrives shifted right by one bit) and the master samples MISO one
                  edge early (shifted left by one bit, the last bit read as the idle high).
* ``overclock``   SCLK above the part's maximum: both directions are shifted right by one bit.
* ``timing``      SCK path delay + the part's SCK-to-MISO time + MISO buffer delay + the dsPIC's
                  input set-up exceed half an SCLK period: the master samples the previous bit
                  (MISO shifted right by one bit).
* ``partial_word`` an odd byte count to a 16-bit part: the trailing byte is not a whole word, the
                  part never sees it and it reads 0xFF.
* ``dead``        the ``spi_dead`` fault hook (``SlotRuntime.dead``): the part's MISO driver is
                  off, the line floats high and every byte reads 0xFF (the part still hears MOSI).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from emulator.bus import levels
from emulator.bus.trace import Transaction, TraceRecorder
from emulator.netlist import SlotSpec

COUNTER_KEYS = ("transactions", "transfers", "bytes", "empty", "misread", "overvoltage", "mode",
                "overclock", "timing", "partial_word", "glitches", "dead")


@dataclass(slots=True)
class MasterConfig:
    """The master's current configuration (set by ``SpiMaster.configure``)."""

    sclk_hz: float
    cpol: int
    cpha: int
    bits: int
    bit_ps: int     # one SCLK period in picoseconds
    gap_ns: int     # per-word overhead between words


def _shift_right(data: bytes, fill: int) -> bytes:
    n = len(data)
    v = int.from_bytes(data, "big")
    return ((v >> 1) | (fill << (8 * n - 1))).to_bytes(n, "big")


def _shift_left(data: bytes, fill: int) -> bytes:
    n = len(data)
    v = int.from_bytes(data, "big")
    return (((v << 1) & ((1 << (8 * n)) - 1)) | fill).to_bytes(n, "big")


class SlotRuntime:
    """A slave on the bus plus what its netlist line implies (precomputed)."""

    __slots__ = ("spec", "slave", "fwd", "ret", "sck_delay_ns", "t_dout_ns", "plans",
                 "word_bytes", "has_supply", "fwd_ok", "name", "dead", "clean_cfg", "exchange")

    def __init__(self, spec: SlotSpec, slave: object, *, via_decoder: bool) -> None:
        self.spec = spec
        self.slave = slave
        fam = levels.part_family(spec.supply_v)
        to_path = ["mcu33"] + ([spec.to_part] if spec.to_part else []) + [fam]
        from_path = [fam] + ([spec.from_part] if spec.from_part else []) + ["mcu33"]
        self.fwd = levels.check_path(to_path)
        self.ret = levels.check_path(from_path)
        self.fwd_ok = self.fwd.ok       # the part sees CS/SCK/MOSI at all (hot path: one lookup)
        self.name = spec.name
        clk_buf = levels.FAMILIES[levels.CLOCK_BUFFER].t_pd_ns
        self.sck_delay_ns = clk_buf + self.fwd.delay_ns
        self.t_dout_ns = float(getattr(slave, "t_dout_ns", levels.DEFAULT_T_DOUT_NS))
        self.plans: dict[tuple, tuple] = {}
        self.word_bytes = max(1, int(getattr(slave, "word_bits", 8)) // 8)
        self.has_supply = hasattr(slave, "supply_v")
        self.dead = False               # spi_dead fault hook: MISO undriven
        #: the last master configuration whose plan has no fault (the transfer fast path:
        #: ``cfg is clean_cfg`` instead of a plan lookup); None until one is planned
        self.clean_cfg: MasterConfig | None = None
        self.exchange = getattr(slave, "exchange", None)
        del via_decoder

    def plan(self, cfg: MasterConfig) -> tuple:
        """(faults, dead_value or None, mosi_shift, miso_shift) for this configuration."""
        p = self.plans.get(id(cfg))
        if p is not None and p[4] is cfg:
            return p
        faults: list[str] = []
        dead = None
        mosi_shift = miso_shift = 0
        s = self.slave
        if not self.fwd.ok or not self.ret.ok:
            faults.append("misread")
            dead = 0x00
        if self.fwd.overvoltage or self.ret.overvoltage:
            faults.append("overvoltage")
        if (cfg.cpol, cfg.cpha) != (int(s.cpol), int(s.cpha)):
            faults.append("mode")
            mosi_shift, miso_shift = 1, -1
        elif cfg.sclk_hz > float(s.max_sclk_hz) * (1 + 1e-9):
            faults.append("overclock")
            mosi_shift, miso_shift = 1, 1
        else:
            half_ns = cfg.bit_ps / 2000.0
            skew = self.sck_delay_ns + self.t_dout_ns + self.ret.delay_ns + levels.MCU_SETUP_NS
            if skew > half_ns:
                faults.append("timing")
                miso_shift = 1
        p = (tuple(faults), dead, mosi_shift, miso_shift, cfg)
        self.plans[id(cfg)] = p
        if not faults:
            self.clean_cfg = cfg
        return p


class SpiBus:
    """Slaves selected by index (decoder output or the single CS); transfers with faults."""

    def __init__(self, name: str, recorder: TraceRecorder,
                 before_select: Callable[[SlotRuntime, int], None] | None = None) -> None:
        self.name = name
        self.slots: dict[int, SlotRuntime] = {}
        self.recorder = recorder
        self.before_select = before_select
        self.selected: int | None = None
        self._rt: SlotRuntime | None = None
        self._txn: Transaction | None = None
        self._last_faults: tuple = ()
        self.counters: dict[str, int] = dict.fromkeys(COUNTER_KEYS, 0)
        self.per_slave: dict[str, dict[str, int]] = {}

    def attach(self, index: int, rt: SlotRuntime) -> None:
        self.slots[index] = rt
        self.per_slave[rt.spec.name] = {}

    # -------------------------------------------------------------- select
    def select_index(self, index: int | None, t_ns: int) -> None:
        """The chip-select lines now pick ``index`` (None: nothing)."""
        if index == self.selected:
            return
        self.release(t_ns)              # ends the current slave's transaction, if any
        if index is None:
            return
        self.selected = index
        rt = self._rt = self.slots.get(index)
        if rt is not None:
            before = self.before_select
            if before is not None:
                before(rt, t_ns)
            if rt.fwd_ok:
                rt.slave.select(t_ns)
            if self.recorder.keep:
                self._txn = Transaction(self.name, rt.name, t_ns)
            else:
                self.counters["transactions"] += 1

    def release(self, t_ns: int) -> None:
        """``select_index(None, t_ns)``: the chip-select lines pick nothing (the hot path of a
        chip-select release, one call)."""
        if self.selected is None:
            return
        old = self._rt
        if old is not None:
            if old.fwd_ok:
                old.slave.deselect(t_ns)
            txn = self._txn             # only a selected slave has an open transaction
            if txn is not None:
                txn.t_end_ns = t_ns
                self.counters["transactions"] += 1
                rec = self.recorder
                rec.total_transactions += 1
                rec.transactions.append(txn)
                self._txn = None
            self._rt = None
        self.selected = None

    # ------------------------------------------------------------ transfer
    def transfer(self, cfg: MasterConfig, mosi: bytes, t_ns: int, dur_ns: int) -> bytes:
        """Clock ``mosi`` out from ``t_ns``; returns what the master samples on MISO."""
        c = self.counters
        c["transfers"] += 1
        n = len(mosi)
        c["bytes"] += n
        rt = self._rt
        if (rt is not None and rt.clean_cfg is cfg and self._txn is None and not rt.dead
                and not n % rt.word_bytes):
            # the usual transfer: a selected part, a plan without faults for this configuration,
            # whole words, no transaction kept (no trace), MISO driven: the part answers as is
            miso = rt.exchange(mosi, t_ns)
            if self.recorder.waveforms:
                self.recorder.transfer(t_ns, self.name, bytes(mosi), miso, cfg.bit_ps, cfg.bits,
                                       cfg.gap_ns, cfg.cpol, cfg.cpha)
            return miso
        if rt is None:
            c["empty"] += 1
            miso = b"\xff" * n
            c["transactions"] += 1
            if self.recorder.keep:
                self.recorder.add_transaction(Transaction(
                    self.name, None, t_ns, t_ns + dur_ns, cfg.cpol, cfg.cpha, cfg.bits,
                    cfg.sclk_hz, bytearray(mosi), bytearray(miso), ["empty"]))
        else:
            p = rt.plans.get(id(cfg))
            if p is None or p[4] is not cfg:
                p = rt.plan(cfg)
            faults, dead, mosi_shift, miso_shift, _ = p
            if not faults and not n % rt.word_bytes:
                miso = rt.slave.exchange(mosi, t_ns)
            else:
                miso = self._faulty(rt, faults, dead, mosi_shift, miso_shift, mosi, t_ns)
                faults = self._last_faults
                ps = self.per_slave[rt.spec.name]
                for f in faults:
                    c[f] += 1
                    ps[f] = ps.get(f, 0) + 1
            if rt.dead:                 # spi_dead: nothing drives MISO, the pull-up reads 1s
                miso = b"\xff" * n
                faults = ("dead",)
                c["dead"] += 1
                ps = self.per_slave[rt.spec.name]
                ps["dead"] = ps.get("dead", 0) + 1
            txn = self._txn
            if txn is not None:
                txn.cpol = cfg.cpol
                txn.cpha = cfg.cpha
                txn.bits = cfg.bits
                txn.sclk_hz = cfg.sclk_hz
                txn.mosi += mosi
                txn.miso += miso
                if faults:
                    for f in faults:
                        if f not in txn.faults:
                            txn.faults.append(f)
        rec = self.recorder
        if rec.waveforms:
            rec.transfer(t_ns, self.name, bytes(mosi), miso, cfg.bit_ps, cfg.bits, cfg.gap_ns,
                         cfg.cpol, cfg.cpha)
        return miso

    def _faulty(self, rt: SlotRuntime, faults: tuple, dead: int | None, mosi_shift: int,
                miso_shift: int, mosi: bytes, t_ns: int) -> bytes:
        n = len(mosi)
        if dead is not None:
            self._last_faults = faults
            return bytes([dead]) * n
        wb = rt.word_bytes
        whole = n - n % wb
        seen = mosi[:whole] if whole != n else mosi
        if mosi_shift and seen:
            seen = _shift_right(seen, 0)
        reply = bytes(rt.slave.exchange(bytes(seen), t_ns)) if seen else b""
        if whole != n:
            reply += b"\xff" * (n - whole)
            faults = faults + ("partial_word",)
        if miso_shift > 0:
            reply = _shift_right(reply, 1)
        elif miso_shift < 0:
            reply = _shift_left(reply, 1)
        self._last_faults = faults
        return reply

    def glitch(self) -> None:
        self.counters["glitches"] += 1
