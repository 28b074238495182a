"""host.scoring.score_table: the truth interpolated at each estimate's time; per-row scores."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pymap3d
from hypothesis import given, settings, strategies as st

from host.estimates_io import parse_text, read_estimates
from host.scoring import SCORED_COLUMNS, score_table, write_scored_csv
from host.truth import Truth

LAT, LON, H = 51.0, 3.7, 20.0
SPEED = 10.0      # m/s east


def _truth(n: int = 3001, dt: float = 0.01) -> Truth:
    t = np.arange(n) * dt
    x, y, z = pymap3d.enu2ecef(SPEED * t, np.zeros(n), np.zeros(n), LAT, LON, H)
    lat, lon, alt = pymap3d.ecef2geodetic(x, y, z)
    vel = np.tile(pymap3d.enu2uvw(SPEED, 0.0, 0.0, LAT, LON), (n, 1))
    return Truth(t, np.column_stack([x, y, z]), vel, np.zeros(n), np.zeros(n), np.full(n, 90.0),
                 np.asarray(lat), np.asarray(lon), np.asarray(alt), np.ones(n, bool))


def _rows(t_s, truth: Truth, delay_s: float = 0.0, up_m: float = 0.0) -> str:
    """An ECEF estimates file: the truth delayed by ``delay_s`` (and raised by ``up_m``)."""
    ts = np.asarray(t_s, float)
    pos = np.column_stack([np.interp(ts - delay_s, truth.t_s, truth.pos_e_m[:, i])
                           for i in range(3)])
    lat = np.interp(ts, truth.t_s, truth.lat_deg)
    lon = np.interp(ts, truth.t_s, truth.lon_deg)
    pos = pos + np.column_stack(pymap3d.enu2uvw(0.0, 0.0, up_m, lat, lon))
    return "t_s,pos_x_e_m,pos_y_e_m,pos_z_e_m\n" + "".join(
        f"{t!r},{p[0]!r},{p[1]!r},{p[2]!r}\n" for t, p in zip(ts.tolist(), pos.tolist()))


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(1.0, 29.0), min_size=2, max_size=40, unique=True))
def test_truth_delayed_half_a_second_scores_as_such(times):
    truth = _truth()
    t = sorted(times)                       # irregular times, between the truth's rows
    m, rows = score_table(parse_text("d.csv", _rows(t, truth, delay_s=0.5)), truth)
    assert m["estimate_n"] == len(t)
    np.testing.assert_allclose(rows.err_m, SPEED * 0.5, atol=2e-6)
    np.testing.assert_allclose(rows.err_h_m, SPEED * 0.5, atol=2e-6)
    # the truth runs straight along the first point's east: up tilts by distance / R
    np.testing.assert_allclose(rows.err_v_m, 0.0, atol=5.0 * 300.0 / 6.3e6)
    assert abs(m["estimate_mean_m"] - 5.0) < 2e-6 and abs(m["estimate_max_m"] - 5.0) < 2e-6


def test_on_time_estimates_score_zero_and_vertical_offset_is_vertical():
    truth = _truth()
    m, rows = score_table(parse_text("z.csv", _rows([1.005, 2.5, 7.0], truth)), truth)
    assert m["estimate_max_m"] < 1e-6
    m, rows = score_table(parse_text("u.csv", _rows([1.005, 2.5, 7.0], truth, up_m=3.0)), truth)
    np.testing.assert_allclose(rows.err_v_m, 3.0, atol=1e-6)
    np.testing.assert_allclose(rows.err_h_m, 0.0, atol=1e-6)


def test_rows_outside_truth_or_without_position_are_counted():
    truth = _truth()
    text = _rows([-1.0, 0.5, 1.0], truth) + "2.0,,,\n" + _rows([40.0], truth).split("\n", 1)[1]
    m, rows = score_table(parse_text("o.csv", text), truth)
    assert (m["estimate_n"], m["estimate_rows_outside_truth"], m["estimate_rows_no_position"],
            m["estimate_rows"]) == (2, 2, 1, 5)
    assert rows.t_s.tolist() == [0.5, 1.0]


def test_nees_from_sigma_and_convergence_from_nav_mode_or_sigma(tmp_path: Path):
    truth = _truth()
    lat, lon, alt = (float(truth.lat_deg[100]), float(truth.lon_deg[100]), float(truth.alt_m[100]))
    # 2 m north of the truth, σ_n = 2 m → NEES 1; converged by nav_mode on the second row only
    la, lo, h = pymap3d.enu2geodetic(0.0, 2.0, 0.0, lat, lon, alt)
    base = f"{float(la)!r},{float(lo)!r},{float(h)!r},2.0,1.0,1.0"
    text = ("t_s,lat_deg,lon_deg,alt_m,sigma_n_m,sigma_e_m,sigma_d_m,nav_mode\n"
            f"1.0,{base},converging\n1.0000001,{base},navigating\n")
    m, rows = score_table(parse_text("n.csv", text), truth)
    np.testing.assert_allclose(rows.nees_pos, 1.0, rtol=1e-4)
    assert rows.converged.tolist() == [0.0, 1.0]
    assert m["estimate_converged_n"] == 1 and m["estimate_converged_from"] == "nav_mode"
    # without nav_mode: the 3-D σ (√6 m) against the built-in filter's 2.5 m rule
    m2, rows2 = score_table(parse_text("s.csv", text.replace(",nav_mode", "")
                                       .replace(",converging", "").replace(",navigating", "")), truth)
    assert rows2.converged.tolist() == [1.0, 1.0] and m2["estimate_converged_from"] == "sigma"
    p = write_scored_csv(tmp_path / "scored.csv", rows)
    lines = Path(p).read_text().splitlines()
    assert lines[0] == ",".join(SCORED_COLUMNS) and lines[2].endswith(",1")


def test_no_covariance_leaves_nees_and_converged_empty(tmp_path: Path):
    truth = _truth()
    m, rows = score_table(parse_text("g.csv", _rows([1.0, 2.0], truth)), truth)
    assert math.isnan(m["estimate_max_converged_m"]) and "estimate_nees_pos_mean" not in m
    write_scored_csv(tmp_path / "scored.csv", rows)
    assert (tmp_path / "scored.csv").read_text().splitlines()[1].endswith(",,")


def test_optional_columns_are_scored():
    truth = _truth()
    text = _rows([1.0, 2.0], truth).splitlines()
    v_e = pymap3d.enu2uvw(SPEED, 1.0, 0.0, LAT, LON)          # 1 m/s north error
    out = [text[0] + ",vel_x_e_mps,vel_y_e_mps,vel_z_e_mps,yaw_deg,roll_deg"]
    out += [ln + f",{float(v_e[0])!r},{float(v_e[1])!r},{float(v_e[2])!r},95.0,-2.0" for ln in text[1:]]
    m, _ = score_table(parse_text("v.csv", "\n".join(out) + "\n"), truth)
    assert abs(m["estimate_vel_mean_mps"] - 1.0) < 1e-6
    assert abs(m["estimate_heading_err_mean_deg"] - 5.0) < 1e-9
    assert abs(m["estimate_roll_err_mean_deg"] - 2.0) < 1e-9


def test_score_reads_files(tmp_path: Path):
    truth = _truth()
    p = tmp_path / "e.csv"
    p.write_text(_rows([3.0, 4.0], truth, delay_s=0.5))
    m, _ = score_table(read_estimates(p), truth)
    assert abs(m["estimate_mean_m"] - 5.0) < 1e-6
