"""Baro aiding (the 16th state, a pressure-altitude bias): H and the bias's initial covariance
against independent computations, its effect on the emulator's drive, late-fix replay through
the baro updates, glitch gating, and switching it off."""

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

sys.path.insert(0, str(Path(__file__).parent))

from host.estimators import ekf  # noqa: E402
from host.estimators.ekf import I_BB, N_STATES, POS  # noqa: E402
from host.geodesy import ecef_to_geodetic, geodetic_to_ecef, height_m, mat_ne  # noqa: E402
from host.navigator import NavigatorConfig  # noqa: E402
from host.samples import BaroSample  # noqa: E402


def _up(pos_e):
    lat, lon, _ = ecef_to_geodetic(pos_e)
    return -mat_ne(lat, lon)[2]


@settings(max_examples=200)
@given(st.floats(-90, 90), st.floats(-180, 180), st.floats(-1000, 10_000))
def test_scalar_height_matches_pymap3d(lat, lon, alt):
    x, y, z = geodetic_to_ecef(lat, lon, alt)
    assert abs(height_m(float(x), float(y), float(z)) - alt) < 1e-6
    assert abs(height_m(float(x), float(y), float(z)) - float(ecef_to_geodetic(np.array([x, y, z]))[2])) < 1e-6


@settings(max_examples=25)
@given(st.floats(-80, 80), st.floats(-180, 180), st.floats(-100, 3000))
def test_baro_h_is_the_gradient_of_ellipsoidal_height(lat, lon, alt):
    pos = geodetic_to_ecef(lat, lon, alt)
    h = ekf.baro_measurement(_up(pos))
    num = np.zeros(N_STATES)
    for i in range(3):
        d = np.zeros(3)
        d[i] = 1.0
        num[i] = (ecef_to_geodetic(pos + d)[2] - ecef_to_geodetic(pos - d)[2]) / 2.0
    num[I_BB] = 1.0                     # ẑ = ĥ + b̂: the bias error enters with +1
    assert np.allclose(h[0], num, atol=1e-6)


@settings(max_examples=25)
@given(st.integers(0, 10_000), st.floats(0.01, 2.0))
def test_baro_bias_initial_covariance_is_the_linear_map_of_its_inputs(seed, sigma):
    """b̂ = z − ĥ gives e_h = −upᵀ·δp + n: the covariance of [x; e_h] is J·diag(P, σ²)·Jᵀ."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(N_STATES, N_STATES))
    p = a @ a.T + np.eye(N_STATES)
    up = rng.normal(size=3)
    up /= np.linalg.norm(up)
    got = ekf.init_baro_bias(p, up, sigma)
    # independent construction: the states without the old bias, plus the new noise n
    keep = [i for i in range(N_STATES) if i != I_BB]
    m = len(keep)
    cov_in = np.zeros((m + 1, m + 1))
    cov_in[:m, :m] = p[np.ix_(keep, keep)]
    cov_in[m, m] = sigma ** 2
    j = np.zeros((N_STATES, m + 1))
    for r, i in enumerate(keep):
        j[i, r] = 1.0
    j[I_BB, [keep.index(k) for k in range(3)]] = -up
    j[I_BB, m] = 1.0
    assert np.allclose(got, j @ cov_in @ j.T)
    assert np.all(np.linalg.eigvalsh(got) > -1e-9)
    assert np.allclose(got[np.ix_(keep, keep)], p[np.ix_(keep, keep)])


def _hz():
    try:
        import emu_harness as hz
        hz.run  # noqa: B018
        return hz
    except ImportError as exc:  # pragma: no cover - the emulator is part of the repo
        pytest.skip(f"emulator models not available: {exc}")


def _down_err(nav, traj, est, t_min=60.0):
    t = est["t_s"]
    ok = est["ins_valid"] & (t >= t_min)
    truth = np.array([traj.truth_at(float(x)).pos_e_m for x in t[ok]])
    d = est["pos_e_m"][ok] - truth
    return d @ -_up(truth[0]), np.linalg.norm(d, axis=1)


def _down_sigma(traj, est, t_min):
    """The filter's own vertical σ per row (from its ECEF position covariance)."""
    t = est["t_s"]
    ok = est["ins_valid"] & (t >= t_min)
    up = _up(traj.truth_at(float(t[ok][0])).pos_e_m)
    return np.sqrt(np.einsum("i,nij,j->n", up, est["pos_cov_e_m2"][ok], up))


@pytest.fixture(scope="module")
def drive_pair():
    hz = _hz()
    on = hz.run("drive", seed=4)           # the whole 600 s drive: the gain needs minutes
    off = hz.run("drive", seed=4, baro=False)
    return on, off


@pytest.mark.slow
def test_baro_aiding_damps_the_vertical_channel(drive_pair):
    (nav1, traj, _), (nav0, _, _) = drive_pair
    assert nav1.counters["baro_updates"] >= 500             # ~1 Hz over ~570 s of INS
    assert "baro_updates" not in nav0.counters
    rms = lambda x: float(np.sqrt(np.mean(x * x)))           # noqa: E731
    for get in ("estimates", "smoothed"):
        est1, est0 = getattr(nav1, get)(), getattr(nav0, get)()
        # the unaided vertical channel averages GPS height over ~σ_p/σ_v ≈ 73 s; with the bias
        # random walk (0.03 m/√s) over ~σ_p/q_b ≈ 240 s: σ ∝ 1/√window → ≈ 0.55 of it
        # (measured 0.62 filter, 0.64 smoother — the baro's own noise takes a little)
        s1, s0 = _down_sigma(traj, est1, 120.0).mean(), _down_sigma(traj, est0, 120.0).mean()
        assert s1 < 0.7 * s0, (get, s1, s0)
        d1, e1 = _down_err(nav1, traj, est1, 120.0)
        d0, e0 = _down_err(nav0, traj, est0, 120.0)
        assert rms(d1) < 0.85 * rms(d0), (get, rms(d1), rms(d0))
        assert e1.mean() < e0.mean(), get
    b = nav1.estimates()["baro_bias_m"]
    assert np.isnan(nav0.estimates()["baro_bias_m"]).all()
    assert np.isfinite(b[nav1.estimates()["ins_valid"]]).all()


@pytest.mark.slow
def test_baro_bias_estimate_matches_the_sensor_truth(drive_pair):
    """The estimated bias = ISA pressure altitude of the true static pressure (with the emulated
    sensor's offset) minus the ellipsoidal height, within a few σ of its own covariance."""
    from emulator.sensors.suite import SensorSuite
    from host.estimators.airdata import P0_PA, pressure_altitude_m

    (nav, traj, _), _ = drive_pair
    suite = SensorSuite(traj, "thesis", 4)
    e = nav.estimates()
    i = len(e["t_s"]) - 1
    t = float(e["t_s"][i])
    # the sensed pressure carries noise (~1.5 Pa ≈ 0.13 m); average a second of samples
    ps = [suite.sense(t - 1.0 + k / 100).pressure_pa for k in range(101)]
    alt = float(np.mean([pressure_altitude_m(p, P0_PA) for p in ps]))
    true_bias = alt - traj.truth_at(t).alt_m
    sigma = float(np.sqrt(nav.h.p[i][I_BB, I_BB]))
    assert abs(e["baro_bias_m"][i] - true_bias) < 4.0 * sigma + 0.2, (e["baro_bias_m"][i], true_bias, sigma)


@pytest.mark.slow
def test_late_fixes_replay_the_baro_updates():
    """A fix that arrives 0.6 s late re-runs the blocks since its epoch, re-applying the baro
    updates there: position, velocity and baro-bias σ agree with prompt fixes to < 1 % (the
    attitude and accelerometer-bias σ differ by up to 30 % with or without baro: the heading is
    aligned from a different fix's course when the fixes come late)."""
    hz = _hz()
    a, traj, _ = hz.run("drive", seed=5, duration_s=120.0, gps_delay_s=0.05)
    b, _, _ = hz.run("drive", seed=5, duration_s=120.0, gps_delay_s=0.6)
    _, ea = _down_err(a, traj, a.estimates(), 40.0)
    _, eb = _down_err(b, traj, b.estimates(), 40.0)
    assert abs(ea.mean() - eb.mean()) < 0.05 * ea.mean()
    t = np.array(a.h.t_s)
    for tt in (60.05, 110.05):
        i = int(np.argmin(np.abs(t - tt)))
        idx = [0, 1, 2, 3, 4, 5, I_BB]
        da, db = np.sqrt(np.diag(a.h.p[i])[idx]), np.sqrt(np.diag(b.h.p[i])[idx])
        assert np.allclose(da, db, rtol=0.01), (tt, np.abs(da / db - 1).max())
    assert a.counters["baro_updates"] == b.counters["baro_updates"]


@pytest.mark.slow
def test_a_baro_glitch_is_gated_and_counted():
    hz = _hz()

    class Glitchy:
        """Wrap a navigator: one static-pressure sample 480 Pa (~40 m) off at t ≈ 60 s."""

        def __init__(self, nav):
            self.nav, self.done = nav, False

        def __getattr__(self, k):
            return getattr(self.nav, k)

        def on_baro(self, s):
            if not self.done and s.t_s >= 60.0:
                self.done = True
                s = BaroSample(s.t_s, s.pressure_pa - 480.0, s.temp_c)
            self.nav.on_baro(s)

    import emu_harness
    orig = emu_harness.Navigator
    emu_harness.Navigator = lambda cfg=None: Glitchy(orig(cfg))
    try:
        g, traj, _ = hz.run("drive", seed=6, duration_s=90.0)
    finally:
        emu_harness.Navigator = orig
    c, _, _ = hz.run("drive", seed=6, duration_s=90.0)
    assert g.nav.counters.get("baro_rejected", 0) == 1
    assert c.counters.get("baro_rejected", 0) == 0
    dg, _ = _down_err(g.nav, traj, g.nav.estimates(), 30.0)
    dc, _ = _down_err(c, traj, c.estimates(), 30.0)
    assert np.abs(dg).max() < np.abs(dc).max() + 0.5


@pytest.mark.slow
def test_baro_aiding_off_leaves_no_trace():
    """baro_aiding=False, or a model without baro_alt_sigma_m: no baro updates, bias NaN, and
    the same estimates as a run that never saw a pressure sample."""
    import dataclasses

    from host.estimators.model import EstimationModel
    hz = _hz()
    ref, _, _ = hz.run("drive", seed=7, duration_s=60.0, baro=False)
    m0 = dataclasses.replace(EstimationModel.load("thesis"), baro_alt_sigma_m=0.0)
    for cfg in (NavigatorConfig(model="thesis", baro_aiding=False), NavigatorConfig(model=m0)):
        nav, _, _ = hz.run("drive", seed=7, duration_s=60.0, config=cfg)
        assert "baro_updates" not in nav.counters
        e, r = nav.estimates(), ref.estimates()
        for k in ("pos_e_m", "vel_e_mps", "pos_cov_e_m2", "baro_bias_m"):
            assert np.array_equal(e[k], r[k], equal_nan=True), k


def test_baro_bias_noise_grows_with_vertical_speed():
    """The pressure-altitude scale error (the day's temperature off ISA) moves the bias by
    s·v_up: Q_bb = rw²·T + σ_s²·v_up²·τ_s·T, the other entries untouched."""
    from host.estimators.model import EstimationModel

    m = EstimationModel.load("thesis")
    c, w = np.eye(3), np.array([0.0, 0.0, 0.1])
    q0 = ekf.process_noise(c, w, 0.1, m)
    q5 = ekf.process_noise(c, w, 0.1, m, v_up_mps=5.0)
    qm5 = ekf.process_noise(c, w, 0.1, m, v_up_mps=-5.0)
    assert q0[I_BB, I_BB] == pytest.approx(m.baro_bias_rw_mps_rts ** 2 * 0.1)
    extra = (m.baro_scale_sigma * 5.0) ** 2 * m.baro_scale_tau_s * 0.1
    assert q5[I_BB, I_BB] - q0[I_BB, I_BB] == pytest.approx(extra)
    assert np.array_equal(q5, qm5)
    q5[I_BB, I_BB] = q0[I_BB, I_BB]
    assert np.array_equal(q5, q0)


@pytest.mark.slow
def test_baro_aiding_in_flight_stays_consistent():
    """Climbs and descents: the ISA pressure altitude is off the true height by the day's
    temperature (the flight scenario is 2 °C warm); with the scale-error noise the filter stays
    consistent and baro aiding still helps (without it: NEES 5.1, worse than unaided)."""
    hz = _hz()
    on, traj, _ = hz.run("flight", seed=1)
    off, _, _ = hz.run("flight", seed=1, baro=False)
    e1, n1 = hz.score(on, traj, warmup_s=60.0)
    e0, n0 = hz.score(off, traj, warmup_s=60.0)
    assert on.counters["baro_updates"] > 100
    assert n1.mean() < 4.0, n1.mean()
    assert e1.mean() < e0.mean(), (e1.mean(), e0.mean())


def test_baro_h_carries_the_sample_time_offset():
    """A sample dt after the state time sees δp + δv·dt (as gps_measurement does)."""
    up = np.array([0.6, 0.0, 0.8])
    h = ekf.baro_measurement(up, -0.05)
    assert np.allclose(h[0, POS], up) and np.allclose(h[0, 3:6], -0.05 * up) and h[0, I_BB] == 1.0
    assert np.array_equal(ekf.baro_measurement(up)[0, 3:6], np.zeros(3))
