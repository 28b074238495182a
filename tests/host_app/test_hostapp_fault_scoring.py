"""Fault scoring (host/fault_scoring.py) and host flags (host/health_flags.py) on synthetic data."""

import math
from types import SimpleNamespace as NS

import numpy as np
import pytest

from host.fault_scoring import fault_table_md, score_faults
from host.health_flags import HealthMonitor, estimate_flags, read_flags, write_flags

T = np.arange(0.0, 200.0, 0.1)


def _err(bump_from, bump_to, height, back_after=0.0):
    e = np.full(T.size, 1.0)
    e[(T >= bump_from) & (T < bump_to + back_after)] = height
    return e


def test_window_errors_detection_and_recovery():
    rec = {"kind": "gps_glitch", "at_s": 100.0, "end_s": 110.0, "applied": True, "evidence": "x",
           "params": {}}
    e = _err(100.0, 110.0, 4.0, back_after=3.0)
    flags = [(50.0, "gps_rejected"), (101.0, "gps_rejected"), (102.0, "gps_nis"), (101.5, "spi_fault")]
    (r,) = score_faults([rec], T, e, flags)
    assert r["detected_s"] == pytest.approx(1.0)          # the first *relevant* flag after onset
    assert r["err_during_max_m"] == pytest.approx(4.0)
    assert r["err_after_mean_m"] == pytest.approx((3.0 * 4.0 + 27.0 * 1.0) / 30.0, abs=0.05)
    assert r["recovered_s"] == pytest.approx(3.0, abs=0.11)
    assert r["applied"] and r["evidence"] == "x"


def test_never_left_never_recovered_no_detection():
    rec = {"kind": "sensor_stuck", "at_s": 100.0, "end_s": 103.0, "applied": True, "evidence": "",
           "params": {"part": "gyro_y"}}
    (r,) = score_faults([rec], T, np.ones(T.size), [(101.0, "gyro_x_stuck")])
    assert r["recovered_s"] == 0.0 and r["detected_s"] is None
    (r,) = score_faults([rec], T, np.ones(T.size), [(101.0, "gyro_y_stuck")])
    assert r["detected_s"] == pytest.approx(1.0)
    e = _err(100.0, 1e9, 30.0)
    (r,) = score_faults([rec], T, e, [])
    assert r["recovered_s"] is None and r["err_during_max_m"] == 30.0


def test_no_duration_scored_over_30_s_and_table():
    rec = {"kind": "brownout", "at_s": 50.0, "end_s": None, "applied": False, "evidence": "a|b",
           "params": {}}
    (r,) = score_faults([rec], T, _err(50.0, 55.0, 9.0), [(50.3, "board_reset")])
    assert r["detected_s"] == pytest.approx(0.3) and r["err_during_max_m"] == 9.0
    md = fault_table_md([r])
    assert "| brownout | 50 | **no** | 0.3 |" in md and "a/b" in md


def test_monitor_flags_stuck_gyro_status_reset_and_clock():
    m = HealthMonitor()
    for k in range(100):
        g = (0.01 * (k % 3), 0.5, 0.0 if k < 50 else 0.2 * math.sin(k))
        m.on_imu(NS(t_s=k * 0.01, gyro_b_rps=g, accel_b_mps2=(0.0, 0.0, -9.8 + 0.01 * (k % 2))))
    names = {n for _t, n in m.flags}
    assert "gyro_y_stuck" in names and "gyro_x_stuck" not in names
    assert [t for t, n in m.flags if n == "gyro_y_stuck"] == [pytest.approx(0.30)]
    m.on_hello(0.0, {})
    m.on_status(1.0, {"spi_faults": 0, "rail_5v_mv": 5010})
    m.on_status(2.0, {"spi_faults": 4, "rail_5v_mv": 4790})
    m.on_hello(3.0, {})
    for k in range(5):
        m.on_pps(10.0 + k * 1.00005)
    names = [n for _t, n in m.flags]
    assert "spi_fault" in names and "rail_out_of_range" in names and "board_reset" in names
    assert "clock_drift" in names


def test_estimate_flags_and_csv_round_trip(tmp_path):
    est = {"t_s": np.arange(10.0), "gps_rejected": np.array([0, 0, 0, 1, 1, 2, 2, 2, 2, 2]),
           "nis": np.array([np.nan, 3.0, np.nan, np.nan, 40.0, np.nan, 1, 1, 1, 1])}
    fl = estimate_flags(est)
    assert (3.0, "gps_rejected") in fl and (5.0, "gps_rejected") in fl and (4.0, "gps_nis") in fl
    write_flags(tmp_path / "flags.csv", fl)
    assert read_flags(tmp_path / "flags.csv") == sorted(fl)
    (tmp_path / "est.csv").write_text("t_s,lat_deg,flags\n1.5,0,gps_nis;spi_fault\n2.5,0,\nx,0,a\n")
    assert read_flags(tmp_path / "est.csv") == [(1.5, "gps_nis"), (1.5, "spi_fault")]
