"""Soak: board + host for an hour of board time with a fault every minute (issue 13 item 5).

A scenario of the ``drive`` segments repeated to ``--duration`` (default 3600 s) runs through
the rehearsal (``insboard emulate`` in a subprocess, the host pipeline in this process, over a
pty) with a fault file that puts one fault every ``--every`` seconds, cycling through the
catalogue's kinds with moderate parameters. Printed: peak RSS of the emulator (the largest child)
and of the host (this process), frames received / lost (sequence gaps) / counted by the board
(status frames_dropped_tx) / cut at the end, every error line of the emulator's log, every
fault's applied flag, and the filter's error statistics.

    python benchmarks/bench_soak.py [--duration 3600] [--every 60] [--seed 1] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import tempfile
import time
import tomllib
from pathlib import Path

#: (kind, extra parameters): one per minute, in turn (durations kept short of the next fault)
CYCLE: list[tuple[str, str]] = [
    ("gps_outage", "duration_s = 15.0"),
    ("spi_overclock", "factor = 8.0\nduration_s = 10.0"),
    ("rail_droop", 'rail = "v5"\nvolts = 0.25\nduration_s = 10.0'),
    ("link_drop", "duration_s = 5.0"),
    ("gps_glitch", "duration_s = 10.0\njump_m = 50.0"),
    ("uart_bit_errors", "duration_s = 10.0\nber = 0.0001"),
    ("uart_byte_loss", "duration_s = 10.0\nrate = 0.001"),
    ("spi_dead", 'part = "gyro_z"\nduration_s = 5.0'),
    ("sensor_stuck", 'part = "accel"\nduration_s = 5.0'),
    ("vibration", "duration_s = 10.0\naccel_mps2_rms = 2.0"),
    ("mag_interference", "duration_s = 10.0\napm = 20.0"),
    ("baro_drift", "duration_s = 20.0\npa_per_s = 2.0"),
    ("gps_jam", "duration_s = 15.0\nsatellites = 3"),
    ("brownout", ""),
]


def _scenario(path: Path, duration_s: float) -> None:
    """The drive scenario with its segments repeated until ``duration_s`` is covered."""
    from emulator.world import loader

    src = Path(loader.__file__).with_name("scenarios") / "drive.toml"
    data = tomllib.loads(src.read_text())
    segs = data.pop("segment")
    one = sum(float(s["duration_s"]) for s in segs)
    reps = int(duration_s // one) + 1
    lines = [f'name = "soak"', f'description = "drive x {reps}"']
    for table in ("start", "environment"):
        lines.append(f"[{table}]")
        for k, v in data.get(table, {}).items():
            lines.append(f"{k} = {_toml(v)}")
    for _ in range(reps):
        for s in segs:
            lines.append("[[segment]]")
            lines += [f"{k} = {_toml(v)}" for k, v in s.items()]
    path.write_text("\n".join(lines) + "\n")


def _toml(v) -> str:
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if hasattr(v, "isoformat"):
        return v.isoformat().replace("+00:00", "Z")
    return repr(v)


def _faults(path: Path, duration_s: float, every_s: float) -> list[str]:
    kinds, parts = [], []
    t, k = every_s, 0
    while t < duration_s - 30.0:
        kind, extra = CYCLE[k % len(CYCLE)]
        parts.append(f'[[fault]]\nkind = "{kind}"\nat_s = {t:.1f}\n{extra}\n')
        kinds.append(kind)
        t += every_s
        k += 1
    path.write_text("\n".join(parts))
    return kinds


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3600.0)
    ap.add_argument("--every", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args(argv)
    root = a.out or Path(tempfile.mkdtemp(prefix="bench_soak_"))
    root.mkdir(parents=True, exist_ok=True)
    scen, faults = root / "soak.toml", root / "faults.toml"
    _scenario(scen, a.duration)
    kinds = _faults(faults, a.duration, a.every)
    from insboard.rehearsal import RehearsalError, RehearsalOptions, run_rehearsal

    cmd = [sys.executable, "-m", "insboard.cli", "emulate", "--faults", str(faults)]
    t0 = time.perf_counter()
    errors: list[str] = []
    metrics: dict = {}
    try:
        res = run_rehearsal(RehearsalOptions(scenario=str(scen), duration_s=a.duration, seed=a.seed,
                                             out=root / "run", progress=False, smooth=False,
                                             emulator_cmd=cmd))
        metrics = res.metrics
    except RehearsalError as exc:
        errors.append(f"rehearsal: {exc}")
    wall = time.perf_counter() - t0
    host_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    emu_rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    log = root / "run" / "emulator.log"
    if log.exists():
        errors += [ln for ln in log.read_text(errors="replace").splitlines()
                   if any(w in ln.lower() for w in ("error", "traceback", "exception", "warning"))]
    print(f"soak: {a.duration:g} s board time, {len(kinds)} faults (one per {a.every:g} s), "
          f"seed {a.seed}, wall {wall:.0f} s")
    print(f"peak RSS: emulator {emu_rss:.0f} MiB, host {host_rss:.0f} MiB")
    keys = ("frames_received", "frames_lost", "frames_gaps_missing", "frames_dropped_tx",
            "frames_unsent_at_stop", "tail_partial_bytes", "crc_errors", "corruptions")
    print("frames:", json.dumps({k: metrics.get(k) for k in keys if k in metrics}))
    print("filter:", json.dumps({k: metrics.get(k) for k in ("kalman_mean_m", "kalman_max_m",
                                                               "estimate_mean_m", "estimate_max_m")
                                 if k in metrics}))
    flog = root / "run" / "truth_faults.jsonl"          # the emulator's fault log
    applied = [json.loads(ln) for ln in flog.read_text().splitlines() if ln.strip()] if flog.exists() else []
    print(f"faults logged {len(applied)}, applied {sum(1 for f in applied if f.get('applied'))}:")
    for f in applied:
        print(f"  {f.get('kind')} at {f.get('at_s')}: applied {f.get('applied')} "
              f"({str(f.get('evidence', ''))[:70]})")
    print(f"errors ({len(errors)}):")
    for e in errors:
        print("  " + e)
    return 0 if not errors else 1


if __name__ == "__main__":
    raise SystemExit(main())
