"""Rehearsal accuracy over seeds: ``insboard rehearse`` on drive/thesis for N seeds (default 10),
mean and spread of gps_mean_m, kalman_mean_m, kalman_max_m, smoothed_mean_m, nees_pos_mean;
then one drive-outage run and its horizontal drift at the end of the 30 s GPS outage.

    python benchmarks/bench_rehearse.py [--seeds 10] [--duration S] [--out DIR] [--no-baro]
        [--profile NAME|FILE]

The host runs its default estimation profile (``auto``) unless ``--profile`` says otherwise.

Each run is a subprocess (the real emulator over a real pty), so this takes a while.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

KEYS = ("gps_mean_m", "gps_max_m", "kalman_mean_m", "kalman_max_m", "kalman_first_m",
        "kalman_max_settled_m", "kalman_mean_converged_m", "kalman_max_converged_m",
        "converged_after_s", "smoothed_mean_m", "nees_pos_mean", "frames_lost")


def rehearse(out: Path, scenario: str, seed: int, duration: float | None,
             extra: list[str] = ()) -> dict | None:
    cmd = [sys.executable, "-m", "insboard.cli", "rehearse", "--scenario", scenario,
           "--seed", str(seed), "--no-progress", "--out", str(out), "--json", str(out / "m.json"),
           *extra]
    if duration:
        cmd += ["--duration", str(duration)]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        print(f"  {scenario} seed {seed}: FAILED ({p.returncode}): {p.stderr.strip()[-400:]}")
        return None
    m = json.loads((out / "m.json").read_text())
    m["_wall_s"] = wall
    return m


def _v(x) -> float:
    return math.nan if x is None else float(x)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--duration", type=float, default=None, help="virtual s per run (default: whole scenario)")
    ap.add_argument("--out", default=None)
    ap.add_argument("--no-baro", action="store_true", help="the filter without baro aiding")
    ap.add_argument("--profile", default=None, help="the host's estimation profile (default: auto)")
    a = ap.parse_args()
    extra = (["--no-baro"] if a.no_baro else []) + (["--profile", a.profile] if a.profile else [])
    base = Path(a.out) if a.out else Path(tempfile.mkdtemp(prefix="bench_rehearse_"))
    rows = []
    for seed in range(1, a.seeds + 1):
        m = rehearse(base / f"drive_{seed}", "drive", seed, a.duration, extra)
        if m is None:
            continue
        rows.append(m)
        print(f"  drive seed {seed:2d}: " + ", ".join(f"{k}={_v(m.get(k)):.3f}" for k in KEYS)
              + f"  ({m['_wall_s']:.0f} s wall)", flush=True)
    if rows:
        print(f"drive/thesis over {len(rows)} seeds (mean ± std, [min, max]):")
        for k in KEYS:
            v = np.array([_v(r.get(k)) for r in rows])
            print(f"  {k:16s} {np.nanmean(v):8.3f} ± {np.nanstd(v):6.3f}  "
                  f"[{np.nanmin(v):.3f}, {np.nanmax(v):.3f}]")
        from scipy.stats import chi2
        n = len(rows)
        print(f"  (95 % band of the mean NEES of {n} independent runs, 3 dof: "
              f"{chi2.ppf(0.025, 3 * n) / n:.2f}..{chi2.ppf(0.975, 3 * n) / n:.2f}; "
              "kalman_first_m is the first estimate = the INS started at the first fix, a floor "
              "under any causal whole-run max)")
        print("  thesis table 1: GPS 11.6863 / 40.6268 m, Kalman 1.6002 / 5.9530 m")
    m = rehearse(base / "drive_outage", "drive-outage", 1, a.duration, extra)
    if m is not None:
        outs = m.get("outages") or []
        for o in outs:
            print(f"drive-outage: outage {o['start_s']:.0f}-{o['end_s']:.0f} s "
                  f"({o['duration_s']:.0f} s): horizontal error at start {o['horizontal_start_m']:.2f} m, "
                  f"at end {o['horizontal_end_m']:.2f} m")
        if not outs:
            print("drive-outage: no outage inside the run (check --duration)")
    print(f"outputs in {base}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
