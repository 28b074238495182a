"""PVT: exact recovery without noise (random geometry, clock bias, Sagnac), DOP, errors."""

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

from host.estimators import pvt
from host.geodesy import geodetic_to_ecef

R_SAT = 26_559_700.0


def _scene(rng, n):
    user = geodetic_to_ecef(rng.uniform(-70, 70), rng.uniform(-180, 180), rng.uniform(0, 2000))
    up = user / np.linalg.norm(user)
    sats = []
    while len(sats) < n:
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        if d @ up < 0.2:
            continue
        # point on the orbit sphere along direction d from the user
        b = user @ d
        s = -b + np.sqrt(b * b - (user @ user - R_SAT ** 2))
        sats.append(user + s * d)
    return user, np.array(sats)


def _gdop(user, sats):
    los = (sats - user) / np.linalg.norm(sats - user, axis=1)[:, None]
    g = np.hstack([-los, np.ones((len(sats), 1))])
    return float(np.sqrt(np.trace(np.linalg.inv(g.T @ g))))


def _pseudoranges(user, sats, clock_m):
    """Exact model: find the transmit-frame satellite position whose Sagnac-rotated image is at
    the geometric range (fixed point), plus the clock."""
    rho = np.linalg.norm(sats - user, axis=1)
    for _ in range(5):
        rot = pvt._sagnac(sats, rho)
        rho = np.linalg.norm(rot - user, axis=1)
    return rho + clock_m


@settings(max_examples=40)
@given(st.integers(0, 100_000), st.integers(4, 12), st.floats(-3e5, 3e5))
def test_recovers_position_and_clock(seed, n, clock_m):
    rng = np.random.default_rng(seed)
    user, sats = _scene(rng, n)
    # usable geometry only: at GDOP ~1000 (four satellites nearly on a cone) the solver's 0.1 mm
    # step tolerance alone is worth centimetres, and no receiver reports such a fix
    gdop = _gdop(user, sats)
    assume(gdop < 50.0)
    pr = _pseudoranges(user, sats, clock_m)
    sol = pvt.solve_position(sats, pr)
    # what is left after the last step (< 0.1 mm) is amplified by the geometry: seed 1607, n 4
    # at GDOP 39 gave 1.3 mm
    tol_m = max(1e-3, 1e-4 * gdop)
    assert np.linalg.norm(sol.pos_e_m - user) < tol_m
    assert abs(sol.clock_bias_m - clock_m) < tol_m
    assert np.abs(sol.residuals_m).max() < 1e-3
    assert sol.gdop >= sol.pdop >= sol.hdop > 0


def test_sagnac_matters():
    rng = np.random.default_rng(1)
    user, sats = _scene(rng, 8)
    pr = _pseudoranges(user, sats, 100.0)
    bad = pvt.solve_position(sats, pr, sagnac=False)
    assert np.linalg.norm(bad.pos_e_m - user) > 5.0


def test_velocity_from_doppler():
    rng = np.random.default_rng(2)
    user, sats = _scene(rng, 7)
    v_user = np.array([10.0, -3.0, 1.0])
    v_sat = rng.normal(0, 3000, (7, 3))
    e = (sats - user) / np.linalg.norm(sats - user, axis=1)[:, None]
    drift = 50.0
    rr = np.einsum("ij,ij->i", e, v_sat - v_user) + drift
    doppler = -rr / (pvt.C_MPS / pvt.L1_HZ)
    v, d = pvt.solve_velocity(sats, v_sat, doppler, user)
    assert np.allclose(v, v_user, atol=1e-6) and abs(d - drift) < 1e-6


def test_bad_inputs():
    with pytest.raises(ValueError):
        pvt.solve_position(np.zeros((3, 3)), np.zeros(3))
    with pytest.raises(ValueError):
        pvt.solve_position(np.full((4, 3), np.nan), np.zeros(4))
