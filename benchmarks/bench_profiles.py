"""Estimation profiles on the same bytes: record N seeds once, replay each with every profile.

Each seed of the scenario (default ``drive``, thesis grade and GPS preset) is recorded once
with ``insboard rehearse`` (the real emulator over a real pty; skipped when DIR/<scenario>_<seed>
already holds a recording), then its ``raw.bin`` is replayed in this process with each profile
(``host.app.replay_bytes``: what ``insboard replay --profile P`` runs) and scored against the
run's truth: causal mean 3-D error, RTS-smoothed mean error, mean position NEES (3 dof). Printed:
per seed, per profile mean ± its standard error over seeds, and each profile's paired difference
to the first one (mean ± standard error of the per-seed differences: the same bytes, so the
difference is the profiles', not the seeds').

    python benchmarks/bench_profiles.py [--seeds 10] [--duration 600] [--dir DIR]
        [--profiles thesis,auto] [--scenario drive] [--grade thesis] [--gps-preset thesis]
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

KEYS = (("kalman_mean_m", "causal m"), ("smoothed_mean_m", "smoothed m"), ("nees_pos_mean", "NEES"))


def record(out: Path, a: argparse.Namespace, seed: int) -> None:
    cmd = [sys.executable, "-m", "insboard.cli", "rehearse", "--scenario", a.scenario,
           "--grade", a.grade, "--gps-preset", a.gps_preset, "--seed", str(seed),
           "--duration", str(a.duration), "--no-progress", "--no-smooth", "--out", str(out)]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"recording seed {seed} failed ({p.returncode}): {p.stderr.strip()[-300:]}")


def replay(run_dir: Path, profile: str) -> tuple[dict[str, float], float, dict]:
    """(metrics, CPU seconds, the GPS error summary) of one replay of ``run_dir``'s recording."""
    from host.app import make_navigator, recording_setup, replay_bytes
    from host.scoring import score
    from host.truth import load_truth

    rec = run_dir / "recording"
    calibration, nav_config = recording_setup(rec)
    raw = (rec / "raw.bin").read_bytes()
    t0 = time.process_time()
    nav = make_navigator(dict(nav_config or {}, model=profile), calibration)
    replay_bytes(raw, nav, calibration)
    est, sm = nav.estimates(), nav.smoothed()
    cpu = time.process_time() - t0
    truth = load_truth(run_dir / "truth.csv",
                       near=np.concatenate([np.asarray(est["t_s"]), np.asarray(sm["t_s"])]))
    m = score(est, truth, (), sm).metrics
    return {k: float(m[k]) for k, _ in KEYS}, cpu, nav.gps_error_summary()


def _mse(v: np.ndarray) -> str:
    se = v.std(ddof=1) / math.sqrt(len(v)) if len(v) > 1 else math.nan
    return f"{v.mean():.3f} ± {se:.3f}"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--dir", default=None, help="recordings (kept; reused when present)")
    ap.add_argument("--profiles", default="thesis,auto")
    ap.add_argument("--scenario", default="drive")
    ap.add_argument("--grade", default="thesis")
    ap.add_argument("--gps-preset", default="thesis")
    a = ap.parse_args()
    base = Path(a.dir) if a.dir else Path(tempfile.mkdtemp(prefix="bench_profiles_"))
    profiles = a.profiles.split(",")
    print(f"{a.scenario}, grade {a.grade}, GPS preset {a.gps_preset}, {a.seeds} seeds × "
          f"{a.duration:g} s; recordings in {base}; load {os.getloadavg()[0]:.1f}")
    res = {p: [] for p in profiles}
    cpu = {p: 0.0 for p in profiles}
    for seed in range(1, a.seeds + 1):
        run_dir = base / f"{a.scenario}_{seed}"
        if not (run_dir / "recording" / "raw.bin").is_file():
            record(run_dir, a, seed)
        line = []
        for p in profiles:
            m, c, g = replay(run_dir, p)
            res[p].append([m[k] for k, _ in KEYS])
            cpu[p] += c
            extra = f" w={g['report_weight']:.2f}" if "report_weight" in g else ""
            line.append(f"{p}: " + " ".join(f"{m[k]:.3f}" for k, _ in KEYS) + extra)
        print(f"  seed {seed:2d}  " + " | ".join(line), flush=True)
    print(f"{'profile':18s} " + " ".join(f"{h:>16s}" for _, h in KEYS) + "   replay CPU s")
    arr = {p: np.array(res[p]) for p in profiles}
    for p in profiles:
        print(f"{p:18s} " + " ".join(f"{_mse(arr[p][:, i]):>16s}" for i in range(len(KEYS)))
              + f"   {cpu[p]:.0f}")
    for p in profiles[1:]:
        d = arr[p] - arr[profiles[0]]
        print(f"{p + ' − ' + profiles[0]:18s} "
              + " ".join(f"{_mse(d[:, i]):>16s}" for i in range(len(KEYS))))
    print(f"load {os.getloadavg()[0]:.1f} (1-min average, at the end)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
