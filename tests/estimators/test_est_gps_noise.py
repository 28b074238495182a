"""host.estimators.gps_noise: the GPS measurement noise from the receiver's own accuracy."""

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from host.estimators.gps_noise import fix_noise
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
