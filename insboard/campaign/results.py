"""Campaign results: one row per run (``runs.csv``, ``runs.jsonl``) and per-cell statistics
(``summary.json``) with the cell's ANEES."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from insboard.campaign.anees import AneesAccumulator
from insboard.campaign.grid import AXES, Cell, Run

ROW_COLUMNS = ("run_id", "cell", *AXES, "seed", "duration_s", "status", "error", "run_wall_s",
               "cpu_s", "max_rss_mb", "out_bytes", "scored", "worker_host", "command")
# per-run figures summarised per cell as mean / p95 / max over the cell's successful runs
MAIN_FIGURES = ("estimate_mean_m", "estimate_p95_m", "estimate_max_m", "estimate_max_converged_m",
                "kalman_mean_m", "kalman_p95_m", "kalman_max_m", "smoothed_mean_m",
                "smoothed_max_m", "gps_mean_m", "nees_pos_mean", "heading_err_mean_deg",
                "run_wall_s", "cpu_s", "max_rss_mb", "out_bytes")


def finite_or_none(x: Any) -> Any:
    """JSON-safe: NaN/inf → None, numpy scalars → Python, recursively."""
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, Mapping):
        return {str(k): finite_or_none(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [finite_or_none(v) for v in x]
    return x


def spread(values: Iterable[Any]) -> dict[str, Any]:
    """Mean, 95th percentile and max of the finite numbers among ``values`` (None when none)."""
    xs = []
    for v in values:
        if isinstance(v, bool) or v is None:
            continue
        try:
            f = float(v)
        except (TypeError, ValueError):
            continue
        if math.isfinite(f):
            xs.append(f)
    if not xs:
        return {"mean": None, "p95": None, "max": None, "n": 0}
    a = np.asarray(xs)
    return {"mean": float(a.mean()), "p95": float(np.percentile(a, 95)), "max": float(a.max()),
            "n": int(a.size)}


def csv_value(v: Any) -> str:
    """A runs.csv cell: floats at full precision (repr), lists/dicts as JSON, None empty."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    if isinstance(v, (list, dict)):
        return json.dumps(finite_or_none(v), sort_keys=True)
    return str(v)


@dataclass
class RunRow:
    """A finished run: its axes, status, costs and metrics."""

    run: Run
    command: str
    status: str                               # ok | failed
    error: str = ""
    info: dict[str, Any] = field(default_factory=dict)   # run_wall_s, cpu_s, …
    metrics: dict[str, Any] = field(default_factory=dict)

    def flat(self) -> dict[str, Any]:
        d: dict[str, Any] = {"run_id": self.run.run_id, "cell": self.run.cell.cell_id,
                             **self.run.cell.axes(), "seed": self.run.seed,
                             "duration_s": self.run.duration_s, "status": self.status,
                             "error": self.error, "command": self.command}
        for k in ("run_wall_s", "cpu_s", "max_rss_mb", "out_bytes", "scored", "worker_host"):
            d[k] = self.info.get(k)
        for k, v in self.metrics.items():
            d.setdefault(k, v)   # never let a metric shadow an axis or the status
        return d


def write_runs_csv(path: Path, rows: Sequence[RunRow]) -> None:
    flats = [r.flat() for r in sorted(rows, key=lambda r: r.run.index)]
    extra = sorted({k for f in flats for k in f} - set(ROW_COLUMNS))
    cols = list(ROW_COLUMNS) + extra
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for f in flats:
            w.writerow([csv_value(f.get(c)) for c in cols])
    tmp.replace(path)


def append_jsonl(path: Path, row: RunRow) -> None:
    with path.open("a") as fh:
        fh.write(json.dumps(finite_or_none(row.flat()), sort_keys=True) + "\n")


class CellStats:
    """Everything the summary needs about one cell, updated as its runs finish."""

    def __init__(self, cell: Cell) -> None:
        self.cell = cell
        self.rows: list[RunRow] = []
        self.anees = AneesAccumulator()
        self.err_1s: list[np.ndarray] = []

    def add(self, row: RunRow, nees: Any = None, err_1s: Any = None) -> None:
        self.rows.append(row)
        if row.status == "ok":
            if nees is not None:
                self.anees.add(nees)
            if err_1s is not None:
                self.err_1s.append(np.asarray(err_1s, dtype=float))

    def ok_rows(self) -> list[RunRow]:
        return [r for r in self.rows if r.status == "ok"]

    def pooled_errors(self) -> np.ndarray:
        return np.concatenate(self.err_1s) if self.err_1s else np.zeros(0)

    def summary(self) -> dict[str, Any]:
        ok = self.ok_rows()
        d: dict[str, Any] = {"cell": self.cell.cell_id, **self.cell.axes(), "n": len(ok),
                             "n_failed": len(self.rows) - len(ok),
                             "seeds": sorted(r.run.seed for r in ok)}
        for fig in MAIN_FIGURES:
            d[fig] = spread((r.metrics.get(fig, r.info.get(fig)) for r in ok))
        d["error_m_pooled_1s"] = spread(self.pooled_errors())
        a = self.anees.result()
        d.update(anees=a.anees, anees_band=list(a.band), anees_in_band_share=a.in_band_share,
                 anees_runs=a.n_runs, anees_steps=a.n_steps, anees_from_t_s=a.from_t_s)
        return finite_or_none(d)


def summary_doc(name: str, source: str, cells: Sequence[CellStats], n_runs: int,
                extra: Mapping[str, Any]) -> dict[str, Any]:
    n_done = sum(len(c.rows) for c in cells)
    n_ok = sum(len(c.ok_rows()) for c in cells)
    return finite_or_none({"name": name, "campaign_file": source, "n_runs": n_runs,
                           "n_done": n_done, "n_ok": n_ok, "n_failed": n_done - n_ok, **extra,
                           "cells": [c.summary() for c in cells]})


def write_json(path: Path, doc: Mapping[str, Any]) -> None:
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(doc, indent=2, sort_keys=False) + "\n")
    tmp.replace(path)
