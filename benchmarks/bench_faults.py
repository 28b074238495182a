"""Fault handling over seeds: per fault kind, ``insboard rehearse --faults`` on ``drive`` with
that one fault (the example's parameters, examples/faults/all-kinds.toml) at ``--at`` s, for N
seeds; prints per kind how often it was applied and detected, and the mean / max over seeds of
the host's detection time, error during the fault and mean error in the 30 s after it.

    python benchmarks/bench_faults.py [--seeds 10] [--kinds gps_glitch,brownout] [--at 90]
                                      [--duration 160] [--out DIR] [--jobs 1]

Each run is a subprocess (the real emulator over a real pty): 20 kinds x 10 seeds is about
200 rehearsals of --duration virtual seconds each, so this takes a while (use --kinds/--seeds).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "faults" / "all-kinds.toml"


def fault_file(kind: str, at_s: float, out: Path) -> Path:
    """One ``[[fault]]`` of ``kind`` with the example file's parameters, moved to ``at_s``."""
    entry = next(f for f in tomllib.loads(EXAMPLE.read_text())["fault"] if f["kind"] == kind)
    lines = ["[[fault]]", f'kind = "{kind}"', f"at_s = {at_s!r}"]
    for k, v in entry.items():
        if k not in ("kind", "at_s"):
            lines.append(f"{k} = {json.dumps(v)}")
    path = out / f"{kind}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def run_one(kind: str, seed: int, a: argparse.Namespace, base: Path) -> dict | None:
    out = base / f"{kind}-{seed}"
    out.mkdir(parents=True, exist_ok=True)
    ff = fault_file(kind, a.at, out)
    cmd = [sys.executable, "-m", "insboard.cli", "rehearse", "--scenario", a.scenario,
           "--seed", str(seed), "--duration", str(a.duration), "--faults", str(ff), "--no-progress",
           "--no-smooth", "--out", str(out), "--json", str(out / "m.json")]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if not (out / "m.json").exists():
        print(f"  {kind} seed {seed}: FAILED ({p.returncode}): {p.stderr.strip()[-300:]}", flush=True)
        return None
    m = json.loads((out / "m.json").read_text())
    return (m.get("faults") or [None])[0]


def _stat(xs: list) -> str:
    v = [float(x) for x in xs if x is not None and math.isfinite(float(x))]
    if not v:
        return "        –"
    return f"{sum(v) / len(v):6.2f}/{max(v):<6.2f}"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--kinds", default=None, help="comma-separated (default: every kind)")
    ap.add_argument("--scenario", default="drive")
    ap.add_argument("--at", type=float, default=90.0, help="fault onset, virtual s")
    ap.add_argument("--duration", type=float, default=160.0, help="virtual s per run")
    ap.add_argument("--jobs", type=int, default=1, help="rehearsals in parallel")
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    kinds = a.kinds.split(",") if a.kinds else [f["kind"] for f in
                                                 tomllib.loads(EXAMPLE.read_text())["fault"]]
    base = Path(a.out) if a.out else Path(tempfile.mkdtemp(prefix="bench_faults_"))
    print(f"bench_faults: {len(kinds)} kinds x {a.seeds} seeds, {a.scenario} {a.duration:g} s, "
          f"fault at {a.at:g} s, runs in {base}", flush=True)
    jobs = [(k, s) for k in kinds for s in range(1, a.seeds + 1)]
    with ThreadPoolExecutor(max(1, a.jobs)) as ex:
        results = list(ex.map(lambda ks: run_one(ks[0], ks[1], a, base), jobs))
    by_kind: dict[str, list[dict]] = {k: [] for k in kinds}
    for (k, _s), r in zip(jobs, results):
        if r is not None:
            by_kind[k].append(r)
    print(f"\n{'kind':18s} {'runs':>4s} {'applied':>7s} {'detected':>8s}   "
          f"{'detect s mean/max':>17s} {'err during m mean/max':>21s} {'err after m mean/max':>20s}")
    for k in kinds:
        rs = by_kind[k]
        print(f"{k:18s} {len(rs):4d} {sum(r['applied'] for r in rs):7d} "
              f"{sum(r['detected_s'] is not None for r in rs):8d}   "
              f"{_stat([r['detected_s'] for r in rs]):>17s} "
              f"{_stat([r['err_during_max_m'] for r in rs]):>21s} "
              f"{_stat([r['err_after_mean_m'] for r in rs]):>20s}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
