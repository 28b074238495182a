"""host.estimators.gps_error: the learner tells white from correlated GPS error from the fixes
alone (fix minus integrated Doppler), and the Gauss-Markov helpers build the augmented model."""

import math

import numpy as np
import pytest

from host.estimators.gps_error import GM, GpsErrorLearner, augment, pad
from host.geodesy import mat_ne

C_NE = mat_ne(51.0, 3.7)


def _feed(err_ned: np.ndarray, sigma: np.ndarray, vel_noise: float = 0.05, seed: int = 0):
    """A car at 15 m/s in a slow turn; fix = truth + error (NED → ECEF), velocity = truth + noise."""
    g = np.random.default_rng(seed)
    lr = GpsErrorLearner(w0=0.05, tau0_s=120.0)
    pos0 = np.array([4.0e6, 2.6e5, 4.9e6])
    for k, e in enumerate(err_ned):
        a = 0.01 * k
        v_n = np.array([15 * math.cos(a), 15 * math.sin(a), 0.0])
        p_n = np.array([1500 * math.sin(a), 1500 * (1 - math.cos(a)), 0.0])
        pos = pos0 + C_NE.T @ (p_n + e)
        vel = C_NE.T @ (v_n + g.normal(0, vel_noise, 3))
        lr.add(float(k), pos, vel, sigma ** 2, C_NE, True)
    return lr


def _gm(n, sigma, tau, seed):
    g = np.random.default_rng(seed)
    phi = math.exp(-1.0 / tau)
    x = np.zeros((n, 3))
    x[0] = sigma * g.standard_normal(3)
    for k in range(1, n):
        x[k] = phi * x[k - 1] + sigma * math.sqrt(1 - phi * phi) * g.standard_normal(3)
    return x


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_white_error_is_recognised_as_white(seed):
    sig = np.array([7.3, 7.3, 7.3])
    err = np.random.default_rng(seed).normal(0, 7.3, (400, 3))
    lr = _feed(err, sig, 0.1, seed)
    assert lr.w == 1.0
    d1 = lr.structure[1][0]
    assert 0.8 < d1 < 1.2


@pytest.mark.parametrize("seed", [1, 2])
def test_gauss_markov_error_share_and_time(seed):
    sig = np.array([2.1, 2.1, 3.6])
    err = _gm(600, sig, 60.0, seed) + np.random.default_rng(seed + 9).normal(0, 0.3, (600, 3))
    lr = _feed(err, np.hypot(sig, 0.3), 0.05, seed)
    assert lr.w < 0.15
    assert 30.0 < lr.tau_s < 150.0, lr.tau_s


def test_prior_until_enough_fixes_and_gap_restarts():
    lr = _feed(np.zeros((5, 3)), np.ones(3))
    assert (lr.w, lr.tau_s) == (0.05, 120.0) and lr.fits == 0
    n = lr.structure[1][1]
    lr.add(100.0, np.zeros(3), np.zeros(3), np.ones(3), C_NE, True)   # a 95 s gap: new chain
    assert lr.structure[1][1] == n


def test_augment_and_pad():
    m = augment(np.eye(16) * 2.0, np.full((3, 3), 0.5))
    assert m.shape == (19, 19) and m[17, 18] == 0.5 and m[3, 3] == 2.0 and m[3, 17] == 0.0
    h = pad(np.ones((4, 16)), gm=True)
    assert h.shape == (4, 19)
    np.testing.assert_array_equal(h[:3, GM], np.eye(3))
    assert not h[3, GM].any()
