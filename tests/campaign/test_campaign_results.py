"""runs.csv / summary.json writing and the per-cell statistics."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from insboard.campaign import grid
from insboard.campaign.anees import RunNees
from insboard.campaign.results import (CellStats, RunRow, csv_value, spread, summary_doc,
                                       write_json, write_runs_csv)
from insboard.campaign.spec import parse_campaign
from insboard.campaign.task import read_scored, thin

CAMPAIGN = parse_campaign({"name": "r", "scenarios": ["drive"], "grades": ["thesis", "tactical"],
                           "gps_presets": ["thesis"], "seeds": [3, 1]}, checks={})


def test_spread_by_hand():
    s = spread([1.0, 2.0, 3.0, 4.0, None, math.nan, "x", True])
    assert s == {"mean": 2.5, "p95": pytest.approx(3.85), "max": 4.0, "n": 4}
    assert spread([]) == {"mean": None, "p95": None, "max": None, "n": 0}


def test_csv_values_keep_full_precision():
    x = 0.1 + 0.2
    assert float(csv_value(x)) == x
    assert csv_value(math.nan) == "" and csv_value(None) == ""
    assert json.loads(csv_value([{"a": 1.5}])) == [{"a": 1.5}]
    assert csv_value(True) == "true"


def _rows():
    rs = grid.runs(CAMPAIGN)
    m = {"estimate_mean_m": 1.0 / 3.0, "smoothed_mean_m": 0.5, "run": {"seed": 3},
         "status": "metric must not shadow"}
    return [RunRow(rs[0], "insboard rehearse --seed 3", "ok", info={"run_wall_s": 2.0},
                   metrics=m),
            RunRow(rs[1], "insboard rehearse --seed 1", "failed", error="timeout after 1 s"),
            RunRow(rs[2], "cmd", "ok", metrics={"estimate_mean_m": 2.0, "extra_key": 7})]


def test_runs_csv_has_axes_status_command_and_every_metric(tmp_path):
    p = tmp_path / "runs.csv"
    write_runs_csv(p, _rows())
    rows = list(csv.DictReader(p.open()))
    assert [r["run_id"] for r in rows] == ["c000-s3", "c000-s1", "c001-s3"]
    first = rows[0]
    assert first["scenario"] == "drive" and first["grade"] == "thesis" and first["seed"] == "3"
    assert first["status"] == "ok" and first["command"] == "insboard rehearse --seed 3"
    assert float(first["estimate_mean_m"]) == 1.0 / 3.0
    assert json.loads(first["run"]) == {"seed": 3}
    assert rows[1]["status"] == "failed" and rows[1]["error"] == "timeout after 1 s"
    assert rows[1]["estimate_mean_m"] == "" and rows[2]["extra_key"] == "7"
    assert rows[2]["grade"] == "tactical"


def test_summary_per_cell_with_anees(tmp_path):
    rows = _rows()
    cells = {c.index: CellStats(c) for c in grid.cells(CAMPAIGN)}
    cells[0].add(rows[0], RunNees(np.arange(3), np.array([3.0, 3.0, 3.0]), 0), [1.0, 2.0])
    cells[0].add(rows[1])
    cells[1].add(rows[2], None, None)
    doc = summary_doc("r", "r.toml", list(cells.values()), 4, {"engine": "x"})
    write_json(tmp_path / "summary.json", doc)
    doc = json.loads((tmp_path / "summary.json").read_text())
    c0, c1 = doc["cells"]
    assert (doc["n_runs"], doc["n_done"], doc["n_ok"], doc["n_failed"]) == (4, 3, 2, 1)
    for key in ("scenario", "grade", "gps_preset", "fault_file", "host_cmd", "n", "anees",
                "anees_band", "anees_in_band_share"):
        assert key in c0 and key in c1
    assert (c0["n"], c0["n_failed"], c0["grade"], c0["fault_file"]) == (1, 1, "thesis", None)
    assert c0["estimate_mean_m"]["mean"] == pytest.approx(1 / 3)
    assert c0["anees"] == 3.0 and c0["anees_in_band_share"] == 1.0
    assert c0["anees_band"] == pytest.approx([0.2158, 9.3484], abs=1e-4)
    assert c0["error_m_pooled_1s"]["max"] == 2.0
    assert c1["anees"] is None and c1["anees_band"] == [None, None]


def test_read_scored_and_thin(tmp_path):
    p = tmp_path / "scored.csv"
    p.write_text("t_s,err_m,err_h_m,err_v_m,nees_pos,converged\n"
                 "0.1,1.5,1.0,0.5,,0\n0.2,2.5,2.0,0.5,3.5,1\n1.1,4.0,3.0,1.0,2.0,\n")
    s = read_scored(p)
    assert s["t_s"].tolist() == [0.1, 0.2, 1.1]
    assert math.isnan(s["nees_pos"][0]) and s["nees_pos"][1] == 3.5
    assert s["converged"].tolist() == [False, True, False]
    assert thin(s["t_s"], s["err_m"], 1.0).tolist() == [2.5, 4.0]


def test_report_and_plots_from_synthetic_cells(tmp_path):
    from insboard.campaign.report import write_cell_plots, write_report

    rows = _rows()
    cells = {c.index: CellStats(c) for c in grid.cells(CAMPAIGN)}
    steps = np.arange(50)
    for k, r in enumerate((rows[0], rows[1])):
        cells[0].add(r, RunNees(steps, np.full(50, 2.0 + k), 5), np.linspace(0.5, 3.0, 50))
    cells[1].add(rows[2])
    doc = summary_doc("r", "r.toml", list(cells.values()), 4, {"engine": "test", "wall_s": 1.0})
    plots = {s.cell.cell_id: write_cell_plots(tmp_path / "plots", s) for s in cells.values()}
    assert sorted(p.name for p in plots["c000"].values()) == ["c000_anees.png", "c000_errors.png"]
    assert all(p.stat().st_size > 1000 for p in plots["c000"].values())
    text = write_report(tmp_path / "report.md", doc, plots,
                        [(rows[1].run.run_id, rows[1].error, rows[1].command)]).read_text()
    assert "| c000 | drive, grade thesis, GPS thesis | 1 (1) | 0.333 / 0.333 |" in text
    assert "plots/c000_anees.png" in text and "timeout after 1 s" in text
