"""Scoring estimates against truth: 3-D errors, NEES, heading/altitude errors, outage drift.

Truth is interpolated linearly at each estimate's time (truth rows are 10 ms apart); GPS fixes
are scored at their own epoch times. NEES (normalised estimation error squared) of the 3-D
position: ``e·P⁻¹·e`` with ``P`` the filter's ECEF position covariance; for a consistent filter
it is χ²(3), so the mean of ``n`` values lies in ``[χ²₀.₀₂₅(3n), χ²₀.₉₇₅(3n)] / n`` with 95 %
probability (Bar-Shalom, Li & Kirubarajan, "Estimation with Applications to Tracking and
Navigation", §5.4 — for independent samples; filter errors are correlated, so read the band as
a guide).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pymap3d

from host.samples import GpsFix
from host.truth import Truth

SETTLE_S = 30.0       # the "settled" figures skip this long after the filter's first estimate
THESIS_TABLE1 = {"gps_mean_m": 11.6863, "gps_max_m": 40.6268,
                 "kalman_mean_m": 1.6002, "kalman_max_m": 5.9530}


def interp_rows(t_query: np.ndarray, t_ref: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation of each column of ``values`` (N, k) at ``t_query``."""
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        return np.interp(t_query, t_ref, values)
    return np.column_stack([np.interp(t_query, t_ref, values[:, i])
                            for i in range(values.shape[1])])


def in_span(t: np.ndarray, truth: Truth) -> np.ndarray:
    return (t >= truth.t_s[0]) & (t <= truth.t_s[-1])


def position_errors(t_s: np.ndarray, pos_e_m: np.ndarray, truth: Truth) -> np.ndarray:
    """Estimate minus truth (N, 3) in ECEF; NaN rows where t is outside the truth span."""
    t_s = np.asarray(t_s, dtype=float)
    err = np.asarray(pos_e_m, dtype=float) - interp_rows(t_s, truth.t_s, truth.pos_e_m)
    err[~in_span(t_s, truth)] = np.nan
    return err


def to_enu(err_e: np.ndarray, lat_deg: np.ndarray, lon_deg: np.ndarray) -> np.ndarray:
    """Rotate ECEF error vectors into local east/north/up at the given places."""
    e, n, u = pymap3d.uvw2enu(err_e[:, 0], err_e[:, 1], err_e[:, 2], lat_deg, lon_deg)
    return np.column_stack([e, n, u])


def stats(x: np.ndarray) -> dict[str, float]:
    """Mean, max, RMS, 95th percentile of the finite values (NaN when there are none)."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"mean": math.nan, "max": math.nan, "rms": math.nan, "p95": math.nan, "n": 0}
    return {"mean": float(x.mean()), "max": float(np.abs(x).max()),
            "rms": float(np.sqrt(np.mean(x * x))), "p95": float(np.percentile(np.abs(x), 95)),
            "n": int(x.size)}


def nees(err_e: np.ndarray, cov_e: np.ndarray) -> np.ndarray:
    """Per-sample ``e·P⁻¹·e`` (NaN where e or P is not finite or P is singular)."""
    err_e = np.asarray(err_e, dtype=float)
    cov_e = np.asarray(cov_e, dtype=float)
    out = np.full(len(err_e), np.nan)
    ok = np.all(np.isfinite(err_e), axis=1) & np.all(np.isfinite(cov_e), axis=(1, 2))
    if ok.any():
        e = err_e[ok]
        P = cov_e[ok]
        det = np.linalg.det(P)
        good = det > 0
        vals = np.full(len(e), np.nan)
        if good.any():
            x = np.linalg.solve(P[good], e[good][..., None])[..., 0]
            vals[good] = np.einsum("ij,ij->i", e[good], x)
        out[ok] = vals
    return out


def nees_band(dof: int, n: int, prob: float = 0.95) -> tuple[float, float]:
    """Two-sided ``prob`` band of the mean of ``n`` independent χ²(dof) values."""
    if n <= 0:
        return (math.nan, math.nan)
    from scipy.stats import chi2      # heavy (~0.5 s, tens of MB): only when a band is asked for

    a = (1.0 - prob) / 2.0
    return (float(chi2.ppf(a, dof * n) / n), float(chi2.ppf(1.0 - a, dof * n) / n))


def wrap_deg(x: np.ndarray) -> np.ndarray:
    """Angles into [−180, 180)."""
    return (np.asarray(x, dtype=float) + 180.0) % 360.0 - 180.0


def heading_errors(t_s: np.ndarray, yaw_deg: np.ndarray, truth: Truth) -> np.ndarray:
    """Estimate minus truth heading, wrapped; the truth is unwrapped before interpolation."""
    t_s = np.asarray(t_s, dtype=float)
    truth_unwrapped = np.degrees(np.unwrap(np.radians(truth.yaw_deg)))
    err = wrap_deg(np.asarray(yaw_deg, dtype=float) - np.interp(t_s, truth.t_s, truth_unwrapped))
    err[~in_span(t_s, truth)] = np.nan
    return err


def altitude_of(pos_e_m: np.ndarray) -> np.ndarray:
    """Ellipsoidal height of ECEF positions (NaN rows stay NaN)."""
    pos = np.asarray(pos_e_m, dtype=float)
    out = np.full(len(pos), np.nan)
    ok = np.all(np.isfinite(pos), axis=1)
    if ok.any():
        _, _, h = pymap3d.ecef2geodetic(pos[ok, 0], pos[ok, 1], pos[ok, 2])
        out[ok] = h
    return out


def outage_intervals(truth: Truth) -> list[tuple[float, float]]:
    """``(start_s, end_s)`` of each stretch where the truth says the GPS sky is hidden."""
    vis = np.asarray(truth.gps_visible, dtype=bool)
    out: list[tuple[float, float]] = []
    i, n = 0, len(vis)
    while i < n:
        if not vis[i]:
            j = i
            while j + 1 < n and not vis[j + 1]:
                j += 1
            out.append((float(truth.t_s[i]), float(truth.t_s[j])))
            i = j + 1
        else:
            i += 1
    return out


def outage_drift(t_s: np.ndarray, pos_e_m: np.ndarray, truth: Truth) -> list[dict[str, float]]:
    """Horizontal (and 3-D) error at the start and at the end of each GPS outage."""
    t_s = np.asarray(t_s, dtype=float)
    err = position_errors(t_s, pos_e_m, truth)
    res = []
    for start, end in outage_intervals(truth):
        i0 = int(np.searchsorted(t_s, start, side="right")) - 1
        i1 = int(np.searchsorted(t_s, end, side="right")) - 1
        if i0 < 0 or i1 < 0 or not np.all(np.isfinite(err[[i0, i1]])):
            continue
        lat = np.interp(t_s[[i0, i1]], truth.t_s, truth.lat_deg)
        lon = np.interp(t_s[[i0, i1]], truth.t_s, truth.lon_deg)
        enu = to_enu(err[[i0, i1]], lat, lon)
        res.append({"start_s": start, "end_s": end, "duration_s": end - start,
                    "horizontal_start_m": float(np.hypot(*enu[0, :2])),
                    "horizontal_end_m": float(np.hypot(*enu[1, :2])),
                    "error_3d_end_m": float(np.linalg.norm(err[i1]))})
    return res


def fixes_to_arrays(fixes: Sequence[GpsFix]) -> tuple[np.ndarray, np.ndarray]:
    """Times (n,) and ECEF positions (n, 3) of the fixes that have a position."""
    good = [f for f in fixes if f.has_fix and f.pos_e_m is not None]
    if not good:
        return np.zeros(0), np.zeros((0, 3))
    return (np.array([f.t_s for f in good], dtype=float),
            np.array([f.pos_e_m for f in good], dtype=float))


def _find(cols: Mapping[str, np.ndarray], *names: str) -> np.ndarray | None:
    for n in names:
        if n in cols:
            return np.asarray(cols[n])
    return None


def _nanmean(x: np.ndarray) -> float:
    """np.nanmean without its warning: NaN when every value is NaN (or there is none)."""
    x = x[~np.isnan(x)]
    return float(x.mean()) if x.size else math.nan


def find_pos_cov(cols: Mapping[str, np.ndarray]) -> np.ndarray | None:
    """The (N, 3, 3) position covariance among the estimate arrays, whatever its name."""
    for name in ("pos_cov_e_m2", "pos_cov_e", "pos_cov", "P_pos_e_m2"):
        if name in cols:
            return np.asarray(cols[name])
    for name, v in cols.items():
        a = np.asarray(v)
        if "cov" in name and a.ndim == 3 and a.shape[1:] == (3, 3):
            return a
    return None


@dataclass
class Scores:
    metrics: dict[str, Any]
    series: dict[str, np.ndarray]   # for plots: errors vs time etc.


def score_gps(fixes: Sequence[GpsFix], truth: Truth,
              gps_truth_err_e_m: np.ndarray | None = None) -> Scores:
    """The ``gps_*`` figures: the host's decoded fixes at their epoch times (and the
    receiver's own error from the truth's GPS file, when given)."""
    m: dict[str, Any] = {}
    gt, gpos = fixes_to_arrays(fixes)
    gerr = np.linalg.norm(position_errors(gt, gpos, truth), axis=1) if len(gt) else np.zeros(0)
    s = stats(gerr)
    m.update(gps_mean_m=s["mean"], gps_max_m=s["max"], gps_rms_m=s["rms"], gps_n=s["n"])
    if gps_truth_err_e_m is not None and len(gps_truth_err_e_m):
        m["gps_receiver_mean_m"] = stats(np.linalg.norm(gps_truth_err_e_m, axis=1))["mean"]
    return Scores(m, {"gps_t_s": gt, "gps_err_m": gerr, "gps_pos_e_m": gpos})


def score(estimates: Mapping[str, np.ndarray], truth: Truth, fixes: Sequence[GpsFix] = (),
          smoothed: Mapping[str, np.ndarray] | None = None,
          gps_truth_err_e_m: np.ndarray | None = None, settle_s: float = SETTLE_S) -> Scores:
    """All metrics of one run. Estimates without a finite position (before the filter is
    initialised) are not scored. The primary Kalman figures cover every scored estimate (the
    initial convergence from the first fix included); ``*_settled_*`` skip the first
    ``settle_s`` seconds after the first scored estimate (a time-based rule); ``*_converged_*``
    cover only the rows the filter itself flags ``converged`` (its own 3-D position σ under its
    threshold, decided without truth) and are NaN when the estimates carry no such flag. All
    three are reported: the whole-run figures stay the primary ones."""
    m: dict[str, Any] = {}
    series: dict[str, np.ndarray] = {}
    t = np.asarray(estimates["t_s"], dtype=float)
    pos = np.asarray(estimates["pos_e_m"], dtype=float)
    err = position_errors(t, pos, truth)
    e3 = np.linalg.norm(err, axis=1)
    series.update(t_s=t, kalman_err_m=e3)
    s = stats(e3)
    m.update(kalman_mean_m=s["mean"], kalman_max_m=s["max"], kalman_rms_m=s["rms"],
             kalman_p95_m=s["p95"], kalman_n=s["n"])
    finite = np.flatnonzero(np.isfinite(e3))
    # the first estimate is the INS started at the first fix: a floor under the whole-run max
    m["kalman_first_m"] = float(e3[finite[0]]) if finite.size else math.nan
    finite_t = t[np.isfinite(e3)]
    settled = t >= (finite_t[0] + settle_s) if finite_t.size else np.zeros(len(t), bool)
    s = stats(e3[settled])
    m.update(kalman_mean_settled_m=s["mean"], kalman_max_settled_m=s["max"], settle_s=settle_s)
    conv = estimates.get("converged") if hasattr(estimates, "get") else None
    if conv is not None and len(conv) == len(t):
        conv = np.asarray(conv, dtype=bool)
        s = stats(e3[conv])
        m.update(kalman_mean_converged_m=s["mean"], kalman_max_converged_m=s["max"],
                 kalman_converged_n=s["n"],
                 converged_after_s=float(t[conv & np.isfinite(e3)][0] - finite_t[0])
                 if s["n"] and finite_t.size else math.nan)
    else:
        m.update(kalman_mean_converged_m=math.nan, kalman_max_converged_m=math.nan,
                 kalman_converged_n=0, converged_after_s=math.nan)

    gps = score_gps(fixes, truth, gps_truth_err_e_m)
    m.update(gps.metrics)
    series.update(gps.series)

    if smoothed is not None and "pos_e_m" in smoothed:
        st = np.asarray(smoothed.get("t_s", t), dtype=float)
        se = np.linalg.norm(position_errors(st, np.asarray(smoothed["pos_e_m"]), truth), axis=1)
        series.update(smoothed_t_s=st, smoothed_err_m=se)
        s = stats(se)
        m.update(smoothed_mean_m=s["mean"], smoothed_max_m=s["max"])
    else:
        m.update(smoothed_mean_m=math.nan, smoothed_max_m=math.nan)

    cov = find_pos_cov(estimates)
    if cov is not None and len(cov) == len(t):
        nv = nees(err, cov)
        series["nees_pos"] = nv
        finite = nv[np.isfinite(nv)]
        lo, hi = nees_band(3, int(finite.size))
        one_lo, one_hi = nees_band(3, 1)
        m.update(nees_pos_mean=float(finite.mean()) if finite.size else math.nan,
                 nees_band_lo=lo, nees_band_hi=hi,
                 nees_in_band_frac=float(np.mean((finite >= one_lo) & (finite <= one_hi)))
                 if finite.size else math.nan,
                 pos_sigma_mean_m=_nanmean(np.sqrt(np.trace(cov, axis1=1, axis2=2))))
    else:
        m.update(nees_pos_mean=math.nan, nees_band_lo=math.nan, nees_band_hi=math.nan,
                 nees_in_band_frac=math.nan)

    yaw = _find(estimates, "yaw_deg", "heading_true_deg")
    if yaw is not None:
        he = heading_errors(t, yaw, truth)
        he[~np.isfinite(e3)] = np.nan
        series["heading_err_deg"] = he
        s = stats(np.abs(he))
        m.update(heading_err_mean_deg=s["mean"], heading_err_max_deg=s["max"],
                 heading_err_rms_deg=stats(he)["rms"],
                 heading_err_max_settled_deg=stats(np.abs(he[settled]))["max"])
    truth_alt = np.interp(t, truth.t_s, truth.alt_m)
    alt_k = altitude_of(pos)
    series.update(kalman_alt_m=alt_k, truth_alt_m=truth_alt)
    ka = stats(np.abs(alt_k - truth_alt))
    m.update(alt_err_mean_m=ka["mean"], alt_err_max_m=ka["max"])
    baro = _find(estimates, "baro_alt_m")
    if baro is not None:
        baro = np.asarray(baro, dtype=float)
        series["baro_alt_m"] = baro
        ba = stats(np.abs(baro - truth_alt))
        m.update(baro_alt_err_mean_m=ba["mean"], baro_alt_err_max_m=ba["max"])
    drift = outage_drift(t, pos, truth)
    m["outages"] = drift
    m["outage_drift_end_m"] = drift[-1]["horizontal_end_m"] if drift else math.nan
    return Scores(m, series)


# -- any host's estimates file (host/estimates_io.py): the ``estimate_*`` figures ---------------

CONVERGED_SIGMA_M = 2.5   # = NavigatorConfig.converged_sigma_m: the built-in filter's criterion
SCORED_ROWS_PER_WRITE = 5000
SCORED_COLUMNS = ("t_s", "err_m", "err_h_m", "err_v_m", "nees_pos", "converged")


@dataclass
class RowScores:
    """Per scored row (``OUT/scored.csv``): 3-D, horizontal and vertical (up, signed) error,
    position NEES (NaN without a covariance) and converged (1/0, NaN when unknown)."""

    t_s: np.ndarray
    err_m: np.ndarray
    err_h_m: np.ndarray
    err_v_m: np.ndarray
    nees_pos: np.ndarray
    converged: np.ndarray


def converged_rows(table: Any, sigma_limit_m: float = CONVERGED_SIGMA_M) -> np.ndarray | None:
    """The program's ``nav_mode`` claim, else its own 3-D σ under ``sigma_limit_m`` (the
    built-in filter's rule), else None (unknown)."""
    if table.nav_mode is not None:
        return table.nav_mode == 2
    if table.cov_e_m2 is not None:
        with np.errstate(invalid="ignore"):
            return np.sqrt(np.trace(table.cov_e_m2, axis1=1, axis2=2)) <= sigma_limit_m
    return None


def score_table(table: Any, truth: Truth) -> tuple[dict[str, Any], RowScores]:
    """``estimate_*`` metrics and per-row scores of an EstimateTable against the truth.

    Scored rows: a finite position at a time inside the truth's span (the truth is interpolated
    at each ``t_s``). Every optional column present is scored: velocity (3-D error), roll,
    pitch, yaw (wrapped), NEES with a covariance."""
    m: dict[str, Any] = {}
    t = np.asarray(table.t_s, dtype=float)
    has_pos = np.all(np.isfinite(table.pos_e_m), axis=1)
    inside = in_span(t, truth) if len(truth.t_s) else np.zeros(len(t), bool)
    rows = has_pos & inside
    ts, pos = t[rows], table.pos_e_m[rows]
    err = pos - interp_rows(ts, truth.t_s, truth.pos_e_m).reshape(-1, 3)
    lat = np.interp(ts, truth.t_s, truth.lat_deg)
    lon = np.interp(ts, truth.t_s, truth.lon_deg)
    enu = to_enu(err, lat, lon) if len(ts) else np.zeros((0, 3))
    e3 = np.linalg.norm(err, axis=1)
    conv_all = converged_rows(table)
    conv = conv_all[rows].astype(float) if conv_all is not None else np.full(len(ts), np.nan)
    nv = nees(err, table.cov_e_m2[rows]) if table.cov_e_m2 is not None else np.full(len(ts), np.nan)
    rs = RowScores(ts, e3, np.hypot(enu[:, 0], enu[:, 1]), enu[:, 2], nv, conv)
    s = stats(e3)
    m.update(estimate_mean_m=s["mean"], estimate_max_m=s["max"], estimate_p95_m=s["p95"],
             estimate_rms_m=s["rms"], estimate_n=s["n"],
             estimate_h_mean_m=stats(rs.err_h_m)["mean"], estimate_h_max_m=stats(rs.err_h_m)["max"],
             estimate_v_mean_m=stats(np.abs(rs.err_v_m))["mean"],
             estimate_v_max_m=stats(rs.err_v_m)["max"],
             estimate_first_t_s=float(ts[0]) if len(ts) else math.nan,
             estimate_rows=int(table.rows_read), estimate_rows_bad_time=int(table.rows_bad_time),
             estimate_rows_out_of_order=int(table.rows_out_of_order),
             estimate_rows_no_position=int((~has_pos).sum()),
             estimate_rows_outside_truth=int((has_pos & ~inside).sum()),
             estimate_position_form=table.position_form)
    ok = conv == 1.0
    s = stats(e3[ok]) if conv_all is not None else stats(np.zeros(0))
    m.update(estimate_max_converged_m=s["max"], estimate_mean_converged_m=s["mean"],
             estimate_converged_n=s["n"],
             estimate_converged_from="nav_mode" if table.nav_mode is not None else
             "sigma" if table.cov_e_m2 is not None else None)
    if table.cov_e_m2 is not None:
        finite = nv[np.isfinite(nv)]
        m.update(estimate_nees_pos_mean=float(finite.mean()) if finite.size else math.nan,
                 estimate_nees_n=int(finite.size))
    if table.vel_e_mps is not None:
        verr = table.vel_e_mps[rows] - interp_rows(ts, truth.t_s, truth.vel_e_mps).reshape(-1, 3)
        s = stats(np.linalg.norm(verr, axis=1))
        m.update(estimate_vel_mean_mps=s["mean"], estimate_vel_max_mps=s["max"])
    for name, ref in (("roll_deg", truth.roll_deg), ("pitch_deg", truth.pitch_deg),
                      ("yaw_deg", truth.yaw_deg)):
        if name in table.attitude_deg:
            unwrapped = np.degrees(np.unwrap(np.radians(ref)))
            ae = np.abs(wrap_deg(table.attitude_deg[name][rows] - np.interp(ts, truth.t_s, unwrapped)))
            s = stats(ae)
            key = "heading" if name == "yaw_deg" else name[:-4]
            m.update({f"estimate_{key}_err_mean_deg": s["mean"], f"estimate_{key}_err_max_deg": s["max"]})
    return m, rs


def write_scored_csv(path: Any, rows: RowScores) -> Any:
    """``OUT/scored.csv``: ``t_s,err_m,err_h_m,err_v_m,nees_pos,converged`` (empty cell: none)."""
    def cell(x: float) -> str:
        return repr(float(x)) if math.isfinite(x) else ""

    cols = (rows.t_s, rows.err_m, rows.err_h_m, rows.err_v_m, rows.nees_pos, rows.converged)
    with open(path, "w", newline="") as fh:
        fh.write(",".join(SCORED_COLUMNS) + "\n")
        for a in range(0, len(rows.t_s), SCORED_ROWS_PER_WRITE):     # bounded text per write
            part = [c[a:a + SCORED_ROWS_PER_WRITE].tolist() for c in cols]
            fh.write("".join(f"{cell(t)},{cell(e)},{cell(h)},{cell(v)},{cell(n)},"
                             f"{'' if not math.isfinite(c) else int(c)}\n"
                             for t, e, h, v, n, c in zip(*part)))
    return path
