"""Land-vehicle non-holonomic constraint (NavigatorConfig(vehicle="car")): H against numerical
differentiation, its effect on a synthetic drive, late-fix replay, smoother, and vehicle=None
unchanged."""

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

sys.path.insert(0, str(Path(__file__).parent))
from synth import THESIS_IMU, make_drive, run_navigator  # noqa: E402

from host.estimators import ekf  # noqa: E402
from host.estimators.ekf import ATT, VEL  # noqa: E402
from host.estimators.ins import rotvec_to_mat  # noqa: E402
from host.geodesy import mat_nb_from_euler, mat_ne  # noqa: E402
from host.navigator import Navigator, NavigatorConfig  # noqa: E402

_run = run_navigator


def _h_of(x, c_eb, vel):
    """h(x̂) = [Ĉᵇ_e·v̂]_{y,z} for the estimate perturbed by the error state x
    (estimate − truth: Ĉᵉ_b = exp([ε×])·Cᵉ_b, v̂ = v + δv)."""
    c = rotvec_to_mat(x[ATT]) @ c_eb
    return (c.T @ (vel + x[VEL]))[1:3]


@settings(max_examples=20)
@given(st.integers(0, 10_000))
def test_nhc_h_matches_numerical_jacobian(seed):
    rng = np.random.default_rng(seed)
    c_eb = mat_ne(*rng.uniform(-80, 80, 1), *rng.uniform(-180, 180, 1)).T @ mat_nb_from_euler(
        *rng.uniform(-30, 30, 2), rng.uniform(0, 360))
    vel = rng.normal(0, 15, 3)
    y, h = ekf.nhc_measurement(c_eb, vel)
    assert np.allclose(y, _h_of(np.zeros(ekf.N_STATES), c_eb, vel), atol=1e-12)
    h_num = np.zeros((2, ekf.N_STATES))
    eps = np.array([1.0] * 3 + [1e-4] * 3 + [1e-6] * 3 + [1.0] * 7)
    for i in range(ekf.N_STATES):
        dx = np.zeros(ekf.N_STATES)
        dx[i] = eps[i]
        h_num[:, i] = (_h_of(dx, c_eb, vel) - _h_of(-dx, c_eb, vel)) / (2 * eps[i])
    assert np.allclose(h, h_num, rtol=1e-6, atol=1e-6 * (1 + np.abs(vel).max()))
    # and the sign matters: the ε block with the opposite sign is far off
    assert not np.allclose(-h[:, ATT], h_num[:, ATT], atol=1e-3)


@pytest.fixture(scope="module")
def pair():
    run = make_drive(240.0, seed=21, errors=THESIS_IMU)
    return run, _run(run), _run(run, config=NavigatorConfig(model="thesis", vehicle="car"))


def _lateral_vertical_err(run, est, t_min=30.0):
    """Velocity error resolved in the TRUE body axes: (lateral y, vertical z) per row."""
    t = est["t_s"]
    ok = est["ins_valid"] & (t >= t_min)
    idx = np.searchsorted(run.t_s, t[ok] - 1e-9)
    dv = est["vel_e_mps"][ok] - run.truth_vel(t[ok])
    dv_b = np.einsum("nji,nj->ni", run.mat_eb[idx], dv)
    return dv_b[:, 1], dv_b[:, 2]


def _pos_err(run, est, t_min=30.0):
    t = est["t_s"]
    ok = est["ins_valid"] & (t >= t_min)
    return np.linalg.norm(est["pos_e_m"][ok] - run.truth_pos(t[ok]), axis=1)


def test_nhc_reduces_lateral_velocity_error(pair):
    run, nav0, nav1 = pair
    assert nav1.counters.get("nhc_updates", 0) > 150          # ~1 Hz over the aligned run
    assert "nhc_updates" not in nav0.counters
    lat0, vert0 = _lateral_vertical_err(run, nav0.estimates())
    lat1, vert1 = _lateral_vertical_err(run, nav1.estimates())
    rms = lambda x: float(np.sqrt(np.mean(x * x)))           # noqa: E731
    # 1 Hz NHC at σ 0.15 m/s beside 1 Hz GPS velocity at σ 0.1 m/s adds (0.1/0.15)² = 44 % of
    # the velocity information: expect ~1/√1.44 ≈ 0.83 of the error (0.80 on this seed)
    assert rms(lat1) < 0.9 * rms(lat0), (rms(lat1), rms(lat0))
    assert rms(vert1) < 0.9 * rms(vert0), (rms(vert1), rms(vert0))
    # the position does not get worse; the smoother (with the NHC rows in its history) beats the
    # filter and is itself not worse than without the constraint
    e0, e1 = _pos_err(run, nav0.estimates()), _pos_err(run, nav1.estimates())
    s0, s1 = _pos_err(run, nav0.smoothed()), _pos_err(run, nav1.smoothed())
    assert e1.mean() < 1.05 * e0.mean()
    assert s1.mean() < e1.mean()
    assert s1.mean() < 1.05 * s0.mean()
    slat, _ = _lateral_vertical_err(run, nav1.smoothed())
    assert rms(slat) < rms(lat1)


def test_smoother_history_holds_the_nhc_updates(pair):
    """Rows with only an NHC update carry its correction dx and the post-update P: without them
    the smoothed result would be inconsistent with the filter."""
    _, nav0, nav1 = pair
    n_dx0 = sum(d is not None for d in nav0.h.dx)
    n_dx1 = sum(d is not None for d in nav1.h.dx)
    assert n_dx1 >= n_dx0 + 150
    # the smoother's last row equals the filter's (no data after it)
    e, s = nav1.estimates(), nav1.smoothed()
    assert np.allclose(e["pos_e_m"][-1], s["pos_e_m"][-1])
    assert np.allclose(e["pos_cov_e_m2"][-1], s["pos_cov_e_m2"][-1])


def test_nhc_late_fix_replay_equals_prompt_fixes():
    """Late fixes re-run the blocks since their epoch, re-applying the constraint updates there:
    the result ≈ the same fixes applied at once — state and covariance (the covariance would
    differ by the NHC information if the replay skipped the constraint)."""
    run = make_drive(120.0, seed=22, errors=THESIS_IMU)
    cfg = NavigatorConfig(model="thesis", vehicle="car")
    a, b = _run(run, delay=0.0, config=cfg), _run(run, delay=0.6, config=cfg)
    ea, eb = _pos_err(run, a.estimates()), _pos_err(run, b.estimates())
    assert abs(ea.mean() - eb.mean()) < 0.05 * ea.mean()
    # interior rows (the last fixes of the late run are still pending at the end): σ agree to
    # < 0.5 %; a replay that skipped the NHC updates differs by 25–50 % in the attitude σ
    t = np.array(a.h.t_s)
    for tt in (60.05, 110.05):
        i = int(np.argmin(np.abs(t - tt)))
        da, db = np.sqrt(np.diag(a.h.p[i])), np.sqrt(np.diag(b.h.p[i]))
        assert np.allclose(da, db, rtol=0.02), (tt, np.abs(da / db - 1).max())
    la, _ = _lateral_vertical_err(run, a.estimates())
    lb, _ = _lateral_vertical_err(run, b.estimates())
    assert abs(np.sqrt(np.mean(la ** 2)) - np.sqrt(np.mean(lb ** 2))) < 0.02


def test_nhc_deterministic():
    run = make_drive(80.0, seed=23, errors=THESIS_IMU)
    cfg = NavigatorConfig(model="thesis", vehicle="car")
    a, b = _run(run, delay=0.6, config=cfg), _run(run, delay=0.6, config=cfg)
    ea, eb = a.estimates(), b.estimates()
    for k in ea:
        assert np.array_equal(ea[k], eb[k], equal_nan=True), k
    sa, sb = a.smoothed(), b.smoothed()
    for k in sa:
        assert np.array_equal(sa[k], sb[k], equal_nan=True), k


def test_vehicle_none_is_bit_identical():
    """vehicle=None (the default) takes none of the NHC code: the same as a plain Navigator, and
    the NHC parameters have no effect without a vehicle."""
    run = make_drive(60.0, seed=24, errors=THESIS_IMU)
    ref = _run(run, delay=0.6)
    for cfg in (NavigatorConfig(model="thesis", vehicle=None),
                NavigatorConfig(model="thesis", vehicle=None, nhc_sigma_mps=(0.01, 0.01),
                                nhc_rate_hz=10.0)):
        nav = _run(run, delay=0.6, config=cfg)
        assert nav.counters == ref.counters
        for get in ("estimates", "smoothed"):
            x, y = getattr(ref, get)(), getattr(nav, get)()
            for k in x:
                assert np.array_equal(x[k], y[k], equal_nan=True), (get, k)


def test_unknown_vehicle_rejected():
    with pytest.raises(ValueError):
        Navigator(NavigatorConfig(model="thesis", vehicle="boat"))
