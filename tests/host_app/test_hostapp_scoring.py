"""host.scoring / host.truth / plots / report: known offsets → known errors; NEES in band."""

from __future__ import annotations

import math
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from hypothesis import given, strategies as st

from host.plots import write_plots
from host.report import write_report
from host.samples import GpsFix
from host.scoring import (heading_errors, nees, nees_band, outage_drift, position_errors, score,
                          wrap_deg)
from host.truth import Truth, load_gps_truth, load_truth

LAT, LON, H = 51.0, 3.7, 20.0


def _truth(n: int = 2001, dt: float = 0.01, outage: tuple[float, float] | None = None) -> Truth:
    t = np.arange(n) * dt
    east = 10.0 * t
    x, y, z = pymap3d.enu2ecef(east, np.zeros(n), np.zeros(n), LAT, LON, H)
    lat, lon, alt = pymap3d.ecef2geodetic(x, y, z)
    vis = np.ones(n, dtype=bool)
    if outage:
        vis[(t >= outage[0]) & (t <= outage[1])] = False
    vel = np.tile(pymap3d.enu2uvw(10.0, 0.0, 0.0, LAT, LON), (n, 1))
    yaw = (90.0 + 200.0 * t) % 360.0          # wraps several times
    return Truth(t, np.column_stack([x, y, z]), vel, np.zeros(n), np.zeros(n), yaw,
                 np.asarray(lat), np.asarray(lon), np.asarray(alt), vis)


def _fix(t: float, pos: np.ndarray) -> GpsFix:
    return GpsFix(t, datetime(2026, 1, 1, tzinfo=timezone.utc), True, pos, np.zeros(3), None,
                  None, None, 8, 1.0, None, None, "ubx")


@given(st.floats(-50, 50), st.floats(-50, 50), st.floats(-50, 50))
def test_constant_offset_gives_its_norm(dx: float, dy: float, dz: float) -> None:
    tr = _truth(501)
    t = np.arange(0.0, 5.0, 0.1) + 0.003      # between truth rows
    pos = np.column_stack([np.interp(t, tr.t_s, tr.pos_e_m[:, i]) for i in range(3)])
    err = position_errors(t, pos + [dx, dy, dz], tr)
    np.testing.assert_allclose(np.linalg.norm(err, axis=1), math.sqrt(dx * dx + dy * dy + dz * dz),
                               atol=1e-6)


def test_score_known_errors_and_consistent_nees() -> None:
    tr = _truth()
    rng = np.random.default_rng(2)      # (seed 7 lands in the 5 % tail: the band is 95 %)
    t = np.arange(0.0, 20.0, 0.1)
    sig = np.array([1.0, 2.0, 0.5])
    # a consistent filter: error ~ N(0, P), P diagonal in ECEF
    err = rng.normal(size=(len(t), 3)) * sig
    base = np.column_stack([np.interp(t, tr.t_s, tr.pos_e_m[:, i]) for i in range(3)])
    est = {"t_s": t, "pos_e_m": base + err, "pos_cov_e_m2": np.tile(np.diag(sig ** 2), (len(t), 1, 1)),
           "yaw_deg": np.interp(t, tr.t_s, np.degrees(np.unwrap(np.radians(tr.yaw_deg)))) + 2.0,
           "baro_alt_m": np.full(len(t), H + 3.0)}
    gps_t = np.arange(1.0, 20.0, 1.0)
    gps_pos = np.column_stack([np.interp(gps_t, tr.t_s, tr.pos_e_m[:, i]) for i in range(3)])
    fixes = [_fix(tt, p + [3.0, 4.0, 0.0]) for tt, p in zip(gps_t, gps_pos)]
    sm = {"t_s": t, "pos_e_m": base + [0.0, 0.0, 0.25]}
    sc = score(est, tr, fixes, sm)
    m = sc.metrics
    assert m["gps_mean_m"] == pytest.approx(5.0) and m["gps_max_m"] == pytest.approx(5.0)
    assert m["smoothed_mean_m"] == pytest.approx(0.25)
    assert m["kalman_mean_m"] == pytest.approx(np.linalg.norm(err, axis=1).mean())
    assert m["nees_band_lo"] < m["nees_pos_mean"] < m["nees_band_hi"]
    assert m["heading_err_mean_deg"] == pytest.approx(2.0, abs=1e-6)
    assert m["baro_alt_err_mean_m"] == pytest.approx(3.0, abs=0.01)   # tangent line rises
    # an overconfident filter (P 100x too small) falls out of the band
    est_bad = dict(est, pos_cov_e_m2=est["pos_cov_e_m2"] / 100.0)
    assert score(est_bad, tr, fixes).metrics["nees_pos_mean"] > m["nees_band_hi"]


def test_nees_and_band_basics() -> None:
    e = np.array([[1.0, 0.0, 0.0], [np.nan, 0, 0]])
    p = np.array([np.eye(3) * 4.0, np.eye(3)])
    v = nees(e, p)
    assert v[0] == pytest.approx(0.25) and math.isnan(v[1])
    lo, hi = nees_band(3, 1)
    assert lo == pytest.approx(0.2158, abs=1e-3) and hi == pytest.approx(9.348, abs=1e-3)
    lo, hi = nees_band(3, 100)
    assert lo < 3.0 < hi and hi - lo < 1.0


def test_heading_error_wraps() -> None:
    assert wrap_deg(np.array([359.0 - 1.0, -190.0, 180.0])).tolist() == [-2.0, 170.0, -180.0]
    tr = _truth(101)
    t = np.array([0.5])
    true_yaw = (90.0 + 200.0 * 0.5) % 360.0
    assert heading_errors(t, np.array([true_yaw - 359.0]), tr)[0] == pytest.approx(1.0)


def test_outage_drift_is_the_horizontal_error_at_the_outage_end() -> None:
    tr = _truth(outage=(5.0, 15.0))
    t = np.arange(0.0, 20.0, 0.1)
    base = np.column_stack([np.interp(t, tr.t_s, tr.pos_e_m[:, i]) for i in range(3)])
    drift = np.clip(t - 5.0, 0.0, 10.0)[:, None] * 0.5        # 0.5 m/s northward drift in outage
    north_e = np.array(pymap3d.enu2uvw(0.0, 1.0, 0.0, LAT, LON))
    d = outage_drift(t, base + drift * north_e, tr)
    assert len(d) == 1
    assert d[0]["horizontal_end_m"] == pytest.approx(5.0, abs=0.06)
    assert d[0]["horizontal_start_m"] == pytest.approx(0.0, abs=1e-6)


def test_truth_reader_accepts_the_documented_format(tmp_path: Path) -> None:
    p = tmp_path / "truth.csv"
    p.write_text("t_s, pos_x_e_m, pos_y_e_m, pos_z_e_m, vel_x_e_mps, vel_y_e_mps, vel_z_e_mps, "
                 "roll_deg, pitch_deg, yaw_deg, lat_deg, lon_deg, alt_m, gps_visible\n"
                 "0.00,1,2,3,0,0,0,0,0,90,51,3.7,20,1\n0.01,1,2,3.1,0,0,0,0,0,90,51,3.7,20,0\n")
    tr = load_truth(p)
    assert tr.pos_e_m.shape == (2, 3) and tr.gps_visible.tolist() == [True, False]
    g = tmp_path / "truth_gps.csv"
    g.write_text("t_s,has_fix,fix_x_e_m,fix_y_e_m,fix_z_e_m,err_x_e_m,err_y_e_m,err_z_e_m\n"
                 "1.0,1,1,2,3,0.5,0,0\n2.0,0,,,,,,\n")
    gt = load_gps_truth(g)
    assert gt.has_fix.tolist() == [True, False] and gt.err_e_m[0, 0] == 0.5
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,foo\n1,2\n")
    with pytest.raises(ValueError, match="bad.csv"):
        load_truth(bad)


def test_plots_and_report_are_written(tmp_path: Path) -> None:
    tr = _truth(501)
    t = np.arange(0.0, 5.0, 0.1)
    base = np.column_stack([np.interp(t, tr.t_s, tr.pos_e_m[:, i]) for i in range(3)])
    est = {"t_s": t, "pos_e_m": base + 1.0, "pos_cov_e_m2": np.tile(np.eye(3), (len(t), 1, 1)),
           "yaw_deg": np.full(len(t), 90.0), "baro_alt_m": np.full(len(t), H)}
    sc = score(est, tr, [_fix(1.0, base[10] + 2.0)], est)
    plots = write_plots(tmp_path, est, tr, sc)
    assert set(plots) == {"trajectory", "error", "heading", "altitude"}
    assert all(p.stat().st_size > 1000 for p in plots.values())
    rep = write_report(tmp_path / "report.md", sc.metrics | {"frames": 10, "frames_lost": 0}, plots)
    text = rep.read_text()
    assert "| GPS mean error [m] |" in text and "11.6863" in text and "](error.png)" in text


def test_settled_figures_skip_the_initial_convergence() -> None:
    tr = _truth(6001)
    t = np.arange(0.0, 60.0, 0.1)
    base = np.column_stack([np.interp(t, tr.t_s, tr.pos_e_m[:, i]) for i in range(3)])
    big = np.where(t < 10.0, 8.0, 1.0)[:, None] * np.array([1.0, 0.0, 0.0])
    est = {"t_s": t, "pos_e_m": base + big}
    est["pos_e_m"][:5] = np.nan                         # not initialised yet
    m = score(est, tr, settle_s=20.0).metrics
    assert m["kalman_max_m"] == pytest.approx(8.0)
    assert m["kalman_max_settled_m"] == pytest.approx(1.0) == m["kalman_mean_settled_m"]


def test_converged_figures_follow_the_filters_own_flag(tmp_path: Path) -> None:
    tr = _truth(6001)
    t = np.arange(0.0, 60.0, 0.1)
    base = np.column_stack([np.interp(t, tr.t_s, tr.pos_e_m[:, i]) for i in range(3)])
    # large errors early, one 3 m spike at t = 40 s while the filter still says converged,
    # a 6 m spike at t = 50 s where it says it is not (e.g. after a reset)
    mag = np.where(t < 5.0, 9.0, 1.0)
    mag[400] = 3.0
    mag[500] = 6.0
    est = {"t_s": t, "pos_e_m": base + mag[:, None] * np.array([0.0, 1.0, 0.0]),
           "converged": (t >= 8.0) & (np.arange(len(t)) != 500)}
    m = score(est, tr, settle_s=20.0).metrics
    assert m["kalman_max_m"] == pytest.approx(9.0)             # whole run: honest, kept
    assert m["kalman_max_settled_m"] == pytest.approx(6.0)     # time rule keeps the 6 m spike
    assert m["kalman_max_converged_m"] == pytest.approx(3.0)   # the filter's own criterion
    assert m["converged_after_s"] == pytest.approx(8.0)
    assert m["kalman_converged_n"] == int(est["converged"].sum())
    # no flag → NaN, not a silent copy of another figure
    m2 = score({"t_s": t, "pos_e_m": est["pos_e_m"]}, tr).metrics
    assert math.isnan(m2["kalman_max_converged_m"])
    text = write_report(tmp_path / "r.md", m, {}).read_text()
    assert "whole run (incl. initial convergence)" in text
    assert "in navigation mode" in text and "3.0000" in text
