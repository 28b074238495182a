"""Campaign throughput and per-run cost: the same small campaign on a LocalCluster of 1 and of 2
workers (or an existing summary.json), and the projected cost of 10,000 runs.

    python benchmarks/bench_campaign.py [--runs 4] [--duration 120] [--workers 1 2] [--prune]
    python benchmarks/bench_campaign.py --from campaign/summary.json   # figures of a past run

Prints per worker count: runs, wall, runs/hour, CPU-s, peak RSS and output bytes per run (mean
over the runs, from runs.csv), and the projection for 10,000 runs of that duration: CPU-hours,
wall-hours at that worker count, disk. Quote ``uptime``'s load average with the figures: this
machine is shared.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

N_PROJECT = 10_000


def _campaign_file(d: Path, runs: int, duration: float) -> Path:
    f = d / "bench.toml"
    f.write_text(f'name = "bench"\nscenarios = ["drive"]\ngrades = ["thesis"]\n'
                 f'gps_presets = ["thesis"]\nruns = {runs}\nduration_s = {duration}\n')
    return f


def kept_bytes(out: Path) -> int:
    """Bytes left on disk under ``out/runs`` (smaller than written with ``--prune``)."""
    return sum(p.stat().st_size for p in (out / "runs").rglob("*") if p.is_file())


def figures(summary: dict, kept: int | None = None) -> dict:
    cell = summary["cells"][0]
    wall = float(summary["wall_s"])
    n = int(summary["n_ok"])

    def mean(key: str) -> float:
        v = (cell.get(key) or {}).get("mean")
        return float(v) if v is not None else float("nan")

    return {"workers": summary.get("workers"), "runs": n, "failed": summary["n_failed"],
            "wall_s": wall, "runs_per_hour": 3600.0 * n / wall if wall > 0 else float("nan"),
            "run_wall_s": mean("run_wall_s"), "cpu_s": mean("cpu_s"),
            "max_rss_mb": mean("max_rss_mb"), "out_bytes": mean("out_bytes"),
            "duration_s": summary.get("duration_s"),
            "kept_bytes": kept / n if kept is not None and n else float("nan")}


def show(f: dict) -> None:
    rph = f["runs_per_hour"]
    dur = f"{f['duration_s']:g} s" if f["duration_s"] else "scenario-length"
    print(f"workers {f['workers']}: {f['runs']} runs ({f['failed']} failed) of {dur} in "
          f"{f['wall_s']:.1f} s wall → {rph:.1f} runs/hour; per run: "
          f"{f['run_wall_s']:.1f} s wall, {f['cpu_s']:.1f} CPU-s, peak RSS {f['max_rss_mb']:.0f} MB, "
          f"{f['out_bytes'] / 1e6:.2f} MB written, {f['kept_bytes'] / 1e6:.2f} MB kept")
    print(f"  10,000 runs: {N_PROJECT * f['cpu_s'] / 3600:.0f} CPU-hours, "
          f"{N_PROJECT / rph:.0f} h wall at {f['workers']} workers here, "
          f"{N_PROJECT * f['out_bytes'] / 1e9:.0f} GB written, "
          f"{N_PROJECT * f['kept_bytes'] / 1e9:.1f} GB kept")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--duration", type=float, default=120.0)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--prune", action="store_true", help="pass --prune to the campaign")
    ap.add_argument("--from", dest="from_", type=Path, default=None,
                    help="summarise an existing summary.json instead of running")
    a = ap.parse_args()
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if a.from_:
        show(figures(json.loads(a.from_.read_text()), kept_bytes(a.from_.parent)))
        return 0
    base = a.out or Path(tempfile.mkdtemp(prefix="bench_campaign_"))
    base.mkdir(parents=True, exist_ok=True)
    f = _campaign_file(base, a.runs, a.duration)
    for w in a.workers:
        out = base / f"w{w}"
        p = subprocess.run([sys.executable, "-m", "insboard.cli", "campaign", str(f), "--out",
                            str(out), "--workers", str(w), "--no-progress",
                            *(["--prune"] if a.prune else [])],
                           capture_output=True, text=True)
        if p.returncode != 0:
            print(f"workers {w}: campaign failed ({p.returncode}): {p.stderr.strip()[-300:]}")
            continue
        show(figures(json.loads((out / "summary.json").read_text()), kept_bytes(out)))
        print(f"  load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
