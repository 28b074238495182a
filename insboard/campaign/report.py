"""The campaign's plots (per cell: error distributions, ANEES over time with its band) and
``report.md``."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from insboard.campaign.results import CellStats


def _label(cell: Mapping[str, Any]) -> str:
    parts = [f"{cell['scenario']}", f"grade {cell['grade']}", f"GPS {cell['gps_preset']}"]
    if cell.get("fault_file"):
        parts.append(f"faults {Path(cell['fault_file']).name}")
    if cell.get("host_cmd"):
        parts.append("own host")
    return ", ".join(Path(p).name if "/" in p else p for p in parts)


def write_cell_plots(out: Path, stats: CellStats) -> dict[str, Path]:
    """``<cell>_errors.png`` and ``<cell>_anees.png`` in ``out``; returns the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    cid, axes = stats.cell.cell_id, stats.cell.axes()
    paths: dict[str, Path] = {}
    ok = stats.ok_rows()
    per_run = [r.metrics.get("estimate_mean_m", r.metrics.get("kalman_mean_m")) for r in ok]
    per_run = [float(v) for v in per_run if isinstance(v, (int, float)) and math.isfinite(v)]
    pooled = stats.pooled_errors()
    pooled = pooled[np.isfinite(pooled)]
    if per_run or pooled.size:
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
        if pooled.size:
            a1.hist(pooled, bins=60, color="tab:blue")
            a1.axvline(np.percentile(pooled, 95), color="k", ls="--", label="p95")
            a1.legend()
        a1.set(xlabel="3-D position error, every 1 s of every run [m]", ylabel="count")
        if per_run:
            a2.hist(per_run, bins=min(30, max(5, len(per_run) // 3)), color="tab:orange")
        a2.set(xlabel="mean 3-D error of one run [m]", ylabel="runs")
        fig.suptitle(f"{cid}: {_label(axes)} — {len(ok)} runs")
        fig.tight_layout()
        paths["errors"] = out / f"{cid}_errors.png"
        fig.savefig(paths["errors"], dpi=90)
        plt.close(fig)
    a = stats.anees.result()
    if a.t_s.size:
        fig, ax = plt.subplots(figsize=(10, 4))
        ax.plot(a.t_s, a.anees_t, lw=0.8, label=f"ANEES over {a.n_runs} runs")
        ax.axhline(a.band[0], color="k", ls="--", lw=0.8, label="95 % band χ²₃ₙ/N")
        ax.axhline(a.band[1], color="k", ls="--", lw=0.8)
        ax.axhline(3.0, color="tab:green", lw=0.6)
        if math.isfinite(a.from_t_s):
            ax.axvline(a.from_t_s, color="tab:red", lw=0.8, label="all runs converged")
        ax.set_yscale("log")
        share = f"{100 * a.in_band_share:.1f} %" if math.isfinite(a.in_band_share) else "–"
        ax.set(xlabel="board time [s]", ylabel="position NEES averaged over runs",
               title=f"{cid}: ANEES {a.anees:.3g}, in band {share} of {a.n_steps} steps")
        ax.legend(fontsize=8)
        fig.tight_layout()
        paths["anees"] = out / f"{cid}_anees.png"
        fig.savefig(paths["anees"], dpi=90)
        plt.close(fig)
    return paths


def _f(x: Any, digits: int = 3) -> str:
    return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) else \
        f"{x:.{digits}f}" if isinstance(x, float) else str(x)


def _fig(cell: Mapping[str, Any], key: str, stat: str) -> str:
    v = cell.get(key)
    return _f(v.get(stat)) if isinstance(v, Mapping) else "–"


def write_report(path: Path, summary: Mapping[str, Any], plots: Mapping[str, Mapping[str, Path]],
                 failures: Sequence[tuple[str, str, str]]) -> Path:
    """``report.md``: the headline table per cell, links to the plots, the failed runs."""
    lines = [f"# Campaign {summary['name']}", "",
             f"{summary['n_done']} of {summary['n_runs']} runs done, {summary['n_ok']} ok, "
             f"{summary['n_failed']} failed; engine: {summary.get('engine', '?')}; "
             f"wall {_f(summary.get('wall_s'), 1)} s.", "",
             "Per cell, over its runs: mean / p95 of each run's mean 3-D position error (causal "
             "filter and RTS-smoothed), ANEES (position NEES averaged over the N runs at each "
             "time step, then over the steps after every run converged) against the two-sided "
             "95 % band χ²₃ₙ/N, and the share of those steps inside the band.", "",
             "| cell | setting | n (failed) | causal mean / p95 [m] | smoothed mean / p95 [m] "
             "| ANEES | band | in band |", "|---|---|---|---|---|---|---|---|"]
    for c in summary["cells"]:
        band = c.get("anees_band") or [None, None]
        band_txt = f"{_f(band[0])}–{_f(band[1])}" if band[0] is not None else "–"
        share = c.get("anees_in_band_share")
        lines.append(
            f"| {c['cell']} | {_label(c)} | {c['n']} ({c['n_failed']}) | "
            f"{_fig(c, 'estimate_mean_m', 'mean')} / {_fig(c, 'estimate_mean_m', 'p95')} | "
            f"{_fig(c, 'smoothed_mean_m', 'mean')} / {_fig(c, 'smoothed_mean_m', 'p95')} | "
            f"{_f(c.get('anees'))} | {band_txt} | "
            f"{_f(100 * share, 1) + ' %' if isinstance(share, float) else '–'} |")
    lines += ["", "## Plots", ""]
    for cid, ps in plots.items():
        for name, p in ps.items():
            lines.append(f"![{cid} {name}]({p.relative_to(path.parent)})")
    if failures:
        lines += ["", "## Failed runs", "", "| run | error | reproduce |", "|---|---|---|"]
        for run_id, err, cmd in failures:
            lines.append(f"| {run_id} | {err.replace('|', '/')} | `{cmd}` |")
    lines += ["", "Every run's row, metrics and standalone command: `runs.csv`; statistics: "
              "`summary.json`."]
    path.write_text("\n".join(lines) + "\n")
    return path
