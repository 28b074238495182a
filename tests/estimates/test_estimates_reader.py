"""host.estimates_io: the documented estimates format, read tolerantly; bad files name their
first bad line (property-tested)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings, strategies as st

from host.estimates_io import (COV_ECEF, COV_NED, ECEF, EstimatesFormatError, parse_text,
                               read_estimates)
from host.geodesy import mat_ne
from host.record import read_estimates_csv, write_estimates_csv

LAT, LON, H = 51.05, 3.72, 40.0


def _ecef(lat=LAT, lon=LON, h=H):
    return np.array([float(v) for v in pymap3d.geodetic2ecef(lat, lon, h)])


def test_geodetic_and_ecef_forms_agree():
    lat = np.array([51.0, 51.001, 51.002])
    lon = np.array([3.7, 3.701, 3.702])
    h = np.array([10.0, 12.5, 15.0])
    geo = "t_s,lat_deg,lon_deg,alt_m\n" + "".join(
        f"{i * 0.1},{a!r},{b!r},{c!r}\n" for i, (a, b, c) in enumerate(zip(lat.tolist(), lon.tolist(), h.tolist())))
    x, y, z = pymap3d.geodetic2ecef(lat, lon, h)
    ecef = "t_s,pos_x_e_m,pos_y_e_m,pos_z_e_m\n" + "".join(
        f"{i * 0.1},{a!r},{b!r},{c!r}\n" for i, (a, b, c) in enumerate(zip(x.tolist(), y.tolist(), z.tolist())))
    a, b = parse_text("geo.csv", geo), parse_text("ecef.csv", ecef)
    assert a.position_form == "geodetic" and b.position_form == "ecef"
    np.testing.assert_allclose(a.pos_e_m, b.pos_e_m, atol=1e-6)
    np.testing.assert_array_equal(a.t_s, [0.0, 0.1, 0.2])


def test_ned_velocity_sigma_and_covariance_go_to_ecef():
    text = ("t_s,lat_deg,lon_deg,alt_m,vel_n_mps,vel_e_mps,vel_d_mps,sigma_n_m,sigma_e_m,sigma_d_m\n"
            f"1.0,{LAT},{LON},{H},3.0,4.0,-1.0,1.0,2.0,3.0\n")
    t = parse_text("v.csv", text)
    c_ne = mat_ne(LAT, LON)
    np.testing.assert_allclose(c_ne @ t.vel_e_mps[0], [3.0, 4.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(c_ne @ t.cov_e_m2[0] @ c_ne.T, np.diag([1.0, 4.0, 9.0]), atol=1e-12)
    # a full NED covariance and the equivalent ECEF one read the same
    p_n = np.array([[2.0, 0.3, -0.1], [0.3, 1.5, 0.2], [-0.1, 0.2, 4.0]])
    p_e = c_ne.T @ p_n @ c_ne
    idx = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
    ned = parse_text("n.csv", f"t_s,lat_deg,lon_deg,alt_m,{','.join(COV_NED)}\n"
                     f"1,{LAT},{LON},{H}," + ",".join(repr(float(p_n[i, j])) for i, j in idx) + "\n")
    x, y, z = _ecef().tolist()
    ecef = parse_text("e.csv", f"t_s,{','.join(ECEF)},{','.join(COV_ECEF)}\n"
                      f"1,{x!r},{y!r},{z!r}," + ",".join(repr(float(p_e[i, j])) for i, j in idx) + "\n")
    np.testing.assert_allclose(ned.cov_e_m2, ecef.cov_e_m2, atol=1e-9)


def test_tolerated_layout():
    text = ("# my host, v0.1\n\n"
            " ALT_M , lat_deg,lon_deg , t_s, my_extra ,nav_mode,\n"
            f"{H}, {LAT},{LON}, 0.5 , 7, converging,\n"
            "\n"
            f"{H},{LAT},{LON},0.6,,NAVIGATING\n"
            f"{H},{LAT},{LON},0.7,nan,2\n")
    t = parse_text("x.csv", text)
    assert t.rows_read == 3 and len(t.t_s) == 3
    assert t.converged.tolist() == [False, True, True]
    assert math.isnan(t.columns["my_extra"][1]) and t.columns["my_extra"][0] == 7.0


def test_bad_and_out_of_order_times_are_counted_not_scored():
    rows = [0.1, 0.2, "nan", 0.15, 0.3, 0.3, "", 0.4]
    text = "t_s,lat_deg,lon_deg,alt_m\n" + "".join(f"{t},{LAT},{LON},{H}\n" for t in rows)
    t = parse_text("t.csv", text)
    assert t.t_s.tolist() == [0.1, 0.2, 0.3, 0.4]
    assert (t.rows_read, t.rows_bad_time, t.rows_out_of_order) == (8, 2, 2)
    assert (t.first_bad_time_line, t.first_out_of_order_line) == (4, 5)


def test_json_lines_read_like_csv(tmp_path: Path):
    x, y, z = _ecef().tolist()
    objs = [{"t_s": 1.0 + i, "pos_x_e_m": x + i, "pos_y_e_m": y, "pos_z_e_m": z,
             "nav_mode": "navigating", "yaw_deg": None} for i in range(3)]
    p = tmp_path / "e.jsonl"
    p.write_text("".join(json.dumps(o) + "\n" for o in objs))
    t = read_estimates(p)
    assert t.t_s.tolist() == [1.0, 2.0, 3.0] and t.converged.all()
    assert np.isnan(t.attitude_deg["yaw_deg"]).all()
    np.testing.assert_array_equal(t.pos_e_m[:, 0], [x, x + 1, x + 2])


def test_builtin_host_file_is_an_instance_of_the_format(tmp_path: Path):
    n = 4
    valid = np.array([0, 1, 1, 1], bool)
    pos = np.tile(_ecef(), (n, 1)) + np.arange(n)[:, None]
    pos[0] = np.nan
    cov = np.tile(np.diag([1.0, 2.0, 3.0]), (n, 1, 1))
    est = {"t_s": np.arange(n) * 0.1, "ins_valid": valid, "pos_e_m": pos,
           "vel_e_mps": np.ones((n, 3)), "roll_deg": np.zeros(n), "pitch_deg": np.zeros(n),
           "yaw_deg": np.full(n, 10.0), "pos_cov_e_m2": cov,
           "converged": np.array([0, 0, 1, 1], bool), "accel_bias_b_mps2": np.zeros((n, 3))}
    p = tmp_path / "estimates.csv"
    write_estimates_csv(p, est)
    header = p.read_text().splitlines()[0].split(",")
    assert {"pos_x_e_m", "vel_z_e_mps", "cov_yz_e_m2", "nav_mode", "accel_bias_x_b_mps2"} <= set(header)
    t = read_estimates(p)
    np.testing.assert_array_equal(t.pos_e_m, pos)
    np.testing.assert_array_equal(t.cov_e_m2[1:], cov[1:])
    assert t.nav_mode.tolist() == [0, 1, 2, 2]
    back = read_estimates_csv(p)
    np.testing.assert_array_equal(back["converged"], [0, 0, 1, 1])
    np.testing.assert_array_equal(back["vel_e_mps"], est["vel_e_mps"])


@pytest.mark.parametrize("text,where,what", [
    ("", 1, "empty file"),
    ("lat_deg,lon_deg,alt_m\n1,2,3\n", 1, "no t_s"),
    ("t_s,lat_deg,lon_deg\n1,2,3\n", 1, "without alt_m"),
    ("t_s,yaw_deg\n1,2\n", 1, "no position"),
    ("t_s,t_s,lat_deg,lon_deg,alt_m\n", 1, "twice"),
    ("t_s,lat_deg,lon_deg,alt_m,vel_n_mps\n", 1, "without vel_e_mps, vel_d_mps"),
    ("t_s,lat_deg,lon_deg,alt_m\n1,2,3,4\n1,2,3\n", 3, "expected 4 values"),
    ("t_s,lat_deg,lon_deg,alt_m\n\n1,2,x3,4\n", 3, "lon_deg 'x3' is not a number"),
    ("t_s,lat_deg,lon_deg,alt_m,nav_mode\n1,2,3,4,2\n1,2,3,4,fine\n", 3, "nav_mode 'fine'"),
    ('{"t_s": 1, "lat_deg": 1, "lon_deg": 2, "alt_m": 3}\n{"t_s": 2,\n', 2, "not JSON"),
])
def test_malformed_files_name_the_line(text, where, what):
    with pytest.raises(EstimatesFormatError) as exc:
        parse_text("f.csv", text)
    msg = str(exc.value)
    assert msg.startswith(f"f.csv:{where}: ") and what in msg and "\n" not in msg


def test_unreadable_and_binary_files(tmp_path: Path):
    with pytest.raises(EstimatesFormatError, match="cannot read"):
        read_estimates(tmp_path / "missing.csv")
    p = tmp_path / "b.csv"
    p.write_bytes(b"t_s,lat_deg,lon_deg,alt_m\n1,2,3,4\n\xff\xfe\n")
    with pytest.raises(EstimatesFormatError, match=r"b.csv:3: not UTF-8"):
        read_estimates(p)


_GOOD = st.floats(-1e3, 1e3, allow_nan=False).map(repr)
_BAD = st.sampled_from(["x", "1.2.3", "--1", "0x", "1e", "one", "{}"])


@settings(max_examples=60, deadline=None)
@given(n_rows=st.integers(1, 12), data=st.data())
def test_property_first_bad_cell_is_named(n_rows, data):
    cols = ["t_s", "lat_deg", "lon_deg", "alt_m", "yaw_deg"]
    rows = [[data.draw(_GOOD) for _ in cols] for _ in range(n_rows)]
    n_bad = data.draw(st.integers(1, 3))
    bad_at = sorted({(data.draw(st.integers(0, n_rows - 1)), data.draw(st.integers(0, 4)))
                     for _ in range(n_bad)})
    for r, c in bad_at:
        rows[r][c] = data.draw(_BAD)
    text = ",".join(cols) + "\n" + "".join(",".join(r) + "\n" for r in rows)
    with pytest.raises(EstimatesFormatError) as exc:
        parse_text("p.csv", text)
    assert str(exc.value).startswith(f"p.csv:{bad_at[0][0] + 2}: ")


@settings(max_examples=60, deadline=None)
@given(n_rows=st.integers(1, 10), cut=st.integers(0, 9), extra=st.integers(-3, 3), data=st.data())
def test_property_short_or_long_rows_are_named(n_rows, cut, extra, data):
    cut = min(cut, n_rows - 1)
    if extra in (0, 1):          # 0: a good row; +1 empty is a tolerated trailing comma
        extra = 2
    rows = [",".join(data.draw(_GOOD) for _ in range(4)) for _ in range(n_rows)]
    k = max(1, 4 + extra)
    rows[cut] = ",".join(["1.0"] * k)
    text = "t_s,lat_deg,lon_deg,alt_m\n" + "\n".join(rows) + "\n"
    with pytest.raises(EstimatesFormatError, match=rf"^p.csv:{cut + 2}: expected 4 values"):
        parse_text("p.csv", text)


@settings(max_examples=60, deadline=None)
@given(st.binary(max_size=300))
def test_property_arbitrary_bytes_never_crash(tmp_path_factory, blob):
    p = tmp_path_factory.mktemp("b") / "e.csv"
    p.write_bytes(blob)
    try:
        t = read_estimates(p)
    except EstimatesFormatError as exc:
        assert str(exc).startswith(str(p)) and "\n" not in str(exc)
    else:
        assert len(t.t_s) == len(t.pos_e_m)
