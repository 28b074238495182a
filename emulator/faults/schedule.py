"""One run's faults: wrap the sensors and the receiver, hook the board, switch each fault on and
off on the virtual clock, and write the proof (the fault log).

    sched = FaultSchedule(faults, seed)
    sensors = sched.wrap_sensors(SensorSuite(...)); gps = sched.wrap_gps(GpsReceiverModel(...))
    board = Board(BoardConfig(sensors=sensors, gps=gps, ...)); sched.attach(board)
    ... link.write(sched.link_filter(uart1.drain_tx(t), t)) ...
    sched.write_log(fault_log_path(truth_path), end_ns)

The fault log (JSON lines, one per fault in file order): ``kind``, ``at_s``, ``end_s`` (null for
a step or an instant), ``applied`` (the effect was observed to happen: a frozen register was
read, a byte was corrupted, an epoch was skipped, ...), ``evidence`` (what was observed, in
words and numbers), ``params``. A fault whose effect never happened is ``applied: false``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from emulator.faults.board_faults import BOARD_KINDS, BoardEffect
from emulator.faults.catalogue import Fault
from emulator.faults.gps_faults import GPS_KINDS, FaultyGps
from emulator.faults.line_faults import LINE_KINDS, LineEffect, LineFaults
from emulator.faults.sensor_faults import SENSOR_KINDS, FaultySensors

NS_PER_S = 1_000_000_000


def fault_log_path(truth_path: str | Path) -> Path:
    """``<truth stem>_faults.jsonl`` next to the truth CSV."""
    p = Path(truth_path)
    return p.with_name(f"{p.stem}_faults.jsonl")


class _LinkDrop:
    def __init__(self, fault: Fault) -> None:
        self.fault = fault
        self.at_ns = round(fault.at_s * NS_PER_S)
        self.end_ns = round(float(fault.end_s or fault.at_s) * NS_PER_S)
        self.dropped = 0
        self.chunks = 0

    def report(self) -> tuple[bool, str]:
        if not self.dropped:
            return False, "no byte was due on the link inside the fault's window"
        return True, f"host link down for {self.fault.duration_s:g} s: {self.dropped} bytes not delivered"


class FaultSchedule:
    """All faults of one run, in file order; see the module docstring."""

    def __init__(self, faults: list[Fault], seed: int) -> None:
        self.faults = sorted(faults, key=lambda f: f.index)
        self.seed = int(seed)
        self.sensors: FaultySensors | None = None
        self.gps: FaultyGps | None = None
        self.board_effects: list[BoardEffect] = []
        self.lines: list[LineEffect] = [LineEffect(f, seed) for f in self.faults if f.kind in LINE_KINDS]
        self.drops = [_LinkDrop(f) for f in self.faults if f.kind == "link_drop"]
        self._board: Any = None

    def __bool__(self) -> bool:
        return bool(self.faults)

    # ------------------------------------------------------------- wiring
    def wrap_sensors(self, source: Any) -> Any:
        """The sensor source with the sensor faults (itself when there are none)."""
        if not any(f.kind in SENSOR_KINDS for f in self.faults):
            return source
        self.sensors = FaultySensors(source, self.faults, self.seed)
        return self.sensors

    def wrap_gps(self, receiver: Any) -> Any:
        """The receiver with the GPS faults (itself when there are none)."""
        if receiver is None or not any(f.kind in GPS_KINDS for f in self.faults):
            return receiver
        self.gps = FaultyGps(receiver, self.faults, self.seed)
        return self.gps

    def attach(self, board: Any) -> None:
        """Hook the board's UART lines and schedule the hardware faults' on/off events."""
        self._board = board
        for uart_name, uart, directions in (("uart1", board.uart1, ("tx", "rx")),
                                            ("gps", board.uart2, ("rx",))):
            mine = [e for e in self.lines if e.fault.get("uart") == uart_name]
            if mine:
                uart.line_fault = LineFaults(mine, directions)
        sched = board.sched
        for f in self.faults:
            if f.kind not in BOARD_KINDS:
                continue
            e = BoardEffect(f, board)
            self.board_effects.append(e)
            sched.call_at(round(f.at_s * NS_PER_S), e.start)
            if f.end_s is not None and f.kind != "brownout":
                sched.call_at(round(f.end_s * NS_PER_S), e.stop)

    def link_filter(self, data: bytes, t_ns: int) -> bytes:
        """Host-link bytes leaving at ``t_ns``: nothing while a ``link_drop`` is on."""
        for d in self.drops:
            if d.at_ns <= t_ns < d.end_ns:
                d.dropped += len(data)
                return b""
        return data

    # -------------------------------------------------------------- proof
    def records(self, t_end_ns: int) -> list[dict[str, Any]]:
        """One record per fault (file order): kind, at_s, end_s, applied, evidence, params."""
        by_fault: dict[int, Any] = {}
        for group in ([self.sensors.effects] if self.sensors else []) + \
                     ([self.gps.effects] if self.gps else []) + [self.lines, self.drops]:
            for e in group:
                by_fault[id(e.fault)] = e
        out = []
        end_s = t_end_ns / NS_PER_S
        for f in self.faults:
            e = by_fault.get(id(f))
            if f.at_s >= end_s:
                applied, evidence = False, f"the run ended at {end_s:g} s, before the fault began"
            elif e is not None:
                applied, evidence = e.report()
            else:
                be = next((b for b in self.board_effects if b.fault is f), None)
                applied, evidence = (be.report(t_end_ns) if be is not None else
                                     (False, "nothing in this run for it to act on (no GPS receiver?)"))
            end = f.end_s
            out.append({"kind": f.kind, "at_s": f.at_s,
                        "end_s": None if end is None else round(end, 9),
                        "applied": bool(applied), "evidence": evidence, "params": dict(f.params)})
        return out

    def write_log(self, path: str | Path, t_end_ns: int) -> list[dict[str, Any]]:
        recs = self.records(t_end_ns)
        with Path(path).open("w", encoding="utf-8") as fh:
            for r in recs:
                fh.write(json.dumps(r, allow_nan=False, default=_jsonable) + "\n")
        return recs


def _jsonable(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return str(v)
