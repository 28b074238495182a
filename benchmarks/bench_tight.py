"""Tight against loose coupling on the ``urban-canyon`` drive with the ``raw`` GPS preset.

For each seed, ``insboard rehearse --scenario urban-canyon --gps-preset raw --coupling C`` for
C = loose and tight (subprocesses: the real emulator over a pty); from each run's scored.csv:
the mean error over all scored rows, the worst error inside the masked stretches (the
scenario's street canyons, 2-3 satellites: no receiver fix) and the mean position NEES (3 dof;
a consistent filter gives ~3). Then the means over seeds and the ratio tight / loose of the
mean error (issue 15's acceptance: <= 0.7).

    nice -n 10 python benchmarks/bench_tight.py [--seeds 3] [--out DIR]
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

COUPLINGS = ("loose", "tight")


def rehearse(out: Path, seed: int, coupling: str) -> dict | None:
    cmd = [sys.executable, "-m", "insboard.cli", "rehearse", "--scenario", "urban-canyon",
           "--gps-preset", "raw", "--coupling", coupling, "--seed", str(seed), "--no-progress",
           "--no-smooth", "--out", str(out), "--json", str(out / "m.json")]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        print(f"  seed {seed} {coupling}: FAILED ({p.returncode}): {p.stderr.strip()[-400:]}")
        return None
    m = json.loads((out / "m.json").read_text())
    m["_wall_s"] = time.perf_counter() - t0
    return m


def _resets(m: dict) -> str:
    """A tight run's recoveries (pr_resets: resets to a fix after the ranges failed)."""
    tc = m.get("tight_coupling")
    return f", pr_resets {tc.get('pr_resets', 0)}" if tc else ""


def figures(out: Path, spans: list[tuple[float, float]]) -> dict[str, float]:
    with open(out / "scored.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["t_s"]) for r in rows])
    err = np.array([float(r["err_m"]) for r in rows])
    nees = np.array([float(r["nees_pos"]) if r["nees_pos"] else np.nan for r in rows])
    masked = np.zeros(t.size, dtype=bool)
    for a, b in spans:
        masked |= (t >= a) & (t < b)
    return {"mean_m": float(err.mean()), "masked_max_m": float(err[masked].max()),
            "masked_mean_m": float(err[masked].mean()), "open_mean_m": float(err[~masked].mean()),
            "nees": float(np.nanmean(nees))}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    from emulator.world.loader import load_trajectory

    spans = load_trajectory("urban-canyon").sky.merged_spans()
    print("masked stretches (s):", ", ".join(f"{x:g}-{y:g}" for x, y in spans))
    base = Path(a.out) if a.out else Path(tempfile.mkdtemp(prefix="bench_tight_"))
    res: dict[str, list[dict]] = {c: [] for c in COUPLINGS}
    for seed in range(1, a.seeds + 1):
        for c in COUPLINGS:
            out = base / f"{c}_{seed}"
            m = rehearse(out, seed, c)
            if m is None:
                continue
            f = figures(out, spans)
            res[c].append(f)
            print(f"seed {seed} {c:5s}: mean {f['mean_m']:.3f} m (open sky {f['open_mean_m']:.3f}, "
                  f"masked {f['masked_mean_m']:.3f}), worst masked {f['masked_max_m']:.2f} m, "
                  f"NEES {f['nees']:.2f}; metrics estimate_mean_m {m['estimate_mean_m']:.3f}, "
                  f"coupling {m.get('coupling')}{_resets(m)}, {m['_wall_s']:.0f} s wall",
                  flush=True)
    if not all(res.values()):
        return 1
    mean = {c: {k: float(np.mean([r[k] for r in res[c]])) for k in res[c][0]} for c in COUPLINGS}
    for c in COUPLINGS:
        v = mean[c]
        print(f"{c:5s} over {len(res[c])} seeds: mean {v['mean_m']:.3f} m, worst masked "
              f"{max(r['masked_max_m'] for r in res[c]):.2f} m (mean of per-seed worst "
              f"{v['masked_max_m']:.2f}), masked mean {v['masked_mean_m']:.3f} m, NEES {v['nees']:.2f}")
    ratio = mean["tight"]["mean_m"] / mean["loose"]["mean_m"]
    print(f"tight / loose mean error: {ratio:.3f} (acceptance <= 0.7: {'met' if ratio <= 0.7 else 'NOT met'})")
    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
