"""host.estimators.gps_noise: the GPS measurement noise from the receiver's own accuracy."""

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from host.estimators.gps_noise import ReportCalibration, fix_noise
from host.estimators.model import EstimationModel
from host.geodesy import mat_ne
from host.samples import GpsFix

THESIS = EstimationModel.load("thesis")
ACC = replace(THESIS, use_receiver_accuracy=True, gps_pos_floor_m=0.5, gps_vel_floor_mps=0.02)


def _fix(pacc=None, sacc=None, sig=None, source="ubx"):
    return GpsFix(0.0, None, True, np.array([4e6, 3e5, 4.9e6]), np.zeros(3), None, None, None, 8,
                  1.0, pacc, sacc, source, sig)


def test_profile_sigma_without_receiver_accuracy():
    n = fix_noise(THESIS, _fix(3.0, 0.3, (1.0, 1.0, 2.0)), None)
    assert n.r_pos_e_m2 is None and n.pos_sigma_m == 7.3 and n.vel_sigma_mps == 0.1


def test_pacc_per_axis_with_floor_and_inflation():
    n = fix_noise(ACC, _fix(3.0 * math.sqrt(3), 0.03), None)
    assert n.r_pos_e_m2 is None and n.pos_sigma_m == pytest.approx(3.0)
    assert n.vel_sigma_mps == pytest.approx(0.02)                  # the floor
    n = fix_noise(replace(ACC, gps_acc_inflation=2.0), _fix(0.1, 1.0), None)
    assert n.pos_sigma_m == pytest.approx(1.0)                     # floor 0.5, then × 2


@given(st.floats(-80, 80), st.floats(-180, 180), st.floats(0.0, 20.0), st.floats(0.0, 20.0),
       st.floats(0.0, 50.0))
@settings(max_examples=60, deadline=None)
def test_gst_sigmas_rotate_into_ecef(lat, lon, sn, se, sd):
    c = mat_ne(lat, lon)
    n = fix_noise(ACC, _fix(99.0, 0.1, (sn, se, sd)), c)
    r_ned = c @ n.r_pos_e_m2 @ c.T
    want = np.diag([max(s, 0.5) ** 2 for s in (sn, se, sd)])
    np.testing.assert_allclose(r_ned, want, atol=1e-9 * (1 + want.max()))
    assert n.pos_sigma_m == pytest.approx(math.sqrt(np.trace(want) / 3))


def _calibrated(informative: bool, n: int = 1500, seed: int = 7, scale: float = 1.0,
                s_m2: float = 1.0) -> ReportCalibration:
    """A calibration fed ``n`` fixes whose reported per-axis σ wanders (log-σ 0.3, iid); the true
    error has the reported σ (``informative``) or a fixed 7.3 m; the report is ``scale`` times
    the truth's level; ``s_m2`` the state's share of the innovation variance (H P Hᵀ)."""
    gen = np.random.default_rng(seed)
    cal = ReportCalibration()
    for _ in range(n):
        true_sig = 7.3 * np.exp(0.3 * gen.standard_normal(3) - 0.09)
        rep = scale * (true_sig if informative else 7.3 * np.exp(0.3 * gen.standard_normal(3) - 0.09))
        sig = true_sig if informative else np.full(3, 7.3)
        nu = gen.standard_normal(3) * np.sqrt(sig ** 2 + s_m2)
        r_used = cal.shrink(rep ** 2)
        cal.add(rep ** 2, 1.0, nu, np.full(3, s_m2), r_used)
    return cal


def test_report_calibration_trusts_the_report_until_the_fixes_speak():
    cal = ReportCalibration()
    v = np.array([50.0, 60.0, 90.0])
    assert np.array_equal(cal.shrink(v), v) and cal.beta == 1.0
    for k in range(3):                  # too few samples for a fit: the prior (β = 1) holds
        cal.add(v * (1 + 0.1 * k), 1.0, np.full(3, 7.0), np.ones(3), v)
    assert cal.beta == 1.0 and math.isnan(cal.beta_hat)


def test_report_calibration_flattens_an_uninformative_report():
    cal = _calibrated(informative=False)
    assert cal.beta < 0.25, (cal.beta, cal.beta_hat)
    v = np.array([30.0, 53.0, 120.0])
    # the used variance is pulled to the running mean (≈ 7.3² · e^0.18 for log-σ 0.3 reports)
    got = cal.shrink(v)
    assert np.all(np.abs(got - cal.mean_ned) <= np.abs(v - cal.mean_ned) * 0.25 + 1e-9)


@pytest.mark.parametrize("scale", [1.0, 2.0, 0.6])
def test_report_calibration_keeps_a_report_that_tracks_the_error(scale):
    # a pessimistic (2×) or optimistic (0.6×) receiver whose report still follows its error:
    # β measures the variation, not the level (the NIS inflation's concern)
    cal = _calibrated(informative=True, scale=scale)
    assert cal.beta > 0.75, (scale, cal.beta, cal.beta_hat)


def test_fix_noise_uses_the_calibrated_variance_but_not_for_the_hosts_own_pvt():
    cal = _calibrated(informative=False)
    n = fix_noise(ACC, _fix(3.0 * math.sqrt(3), 0.03), None, calib=cal)
    want = cal.shrink(np.full(3, 9.0))
    assert n.pos_sigma_m == pytest.approx(math.sqrt(want.mean()))
    assert n.pos_sigma_m > 5.0                          # pulled up toward the ~7.3 m mean
    c = mat_ne(48.0, 11.0)
    n = fix_noise(ACC, _fix(99.0, 0.1, (3.0, 3.0, 3.0)), c, calib=cal)
    np.testing.assert_allclose(np.diag(c @ n.r_pos_e_m2 @ c.T), want, rtol=1e-9)
    pvt = fix_noise(ACC, _fix(3.0 * math.sqrt(3), 0.03, source="pvt"), None, calib=cal)
    assert pvt.pos_sigma_m == pytest.approx(3.0)


def test_the_calibration_shrinks_the_white_share_only():
    # the innovations identify R (the white share); the Gauss-Markov share keeps the report
    from host.estimators.gps_aiding import GpsAiding

    cal = _calibrated(informative=False)
    model = replace(EstimationModel.load("auto"), gps_white_share=0.25, gps_error_model="gauss-markov")
    aid = GpsAiding(model)
    n = fix_noise(model, _fix(3.0 * math.sqrt(3), 0.03), None, calib=cal)
    r, inj = aid.split(n, False, 19, None)
    shrunk, raw = cal.shrink(np.full(3, 9.0)).mean(), 9.0
    np.testing.assert_allclose(np.diag(r), 0.25 * shrunk, rtol=1e-9)
    np.testing.assert_allclose(np.diag(aid.cov_e), 0.75 * raw, rtol=1e-9)
    assert inj is None
