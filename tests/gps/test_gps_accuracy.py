"""The receiver's own accuracy estimate (emulator/gps/accuracy.py): GST and NAV-SOL pAcc/sAcc
parse with the reference libraries, agree with each other, follow the true error statistics
(correlated with the error, not equal to it), and leave the thesis preset's fix error alone."""

import io
import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from pynmeagps import NMEAReader
from pyubx2 import NMEA_PROTOCOL, UBX_PROTOCOL, UBXReader

from emulator.gps import nmea
from emulator.gps.accuracy import AccuracyConfig, AccuracyModel, error_ellipse
from emulator.gps.geodesy import ned_matrix
from emulator.gps.presets import PresetError, load_preset, preset_from_dict
from emulator.gps.receiver import GpsReceiverModel
from emulator.gps.standins import LineTrajectory
from emulator.seeding import rng

MOVING = LineTrajectory(vel_e_mps=(12.0, -7.0, 4.0))


def _msgs(data: bytes) -> dict:
    rd = UBXReader(io.BytesIO(data), protfilter=NMEA_PROTOCOL | UBX_PROTOCOL, quitonerror=2,
                   validate=1)
    return {m.identity: m for _raw, m in rd}


def test_gst_and_nav_sol_agree_and_parse():
    rx = GpsReceiverModel(MOVING, "typical", seed=4)
    for i in (0, 5, 40):
        m = _msgs(rx.epoch(i).data)
        gst, sol = m["GPGST"], m["NAV-SOL"]
        sig = np.array([gst.stdLat, gst.stdLong, gst.stdAlt])
        assert (sig > 0).all()
        assert abs(np.linalg.norm(sig) - sol.pAcc / 100) < 0.02       # pAcc = 3-D rss
        assert gst.stdMajor == max(gst.stdLat, gst.stdLong) and gst.rangeRms >= 0
        assert sol.sAcc > 0


def test_gst_without_fix_has_empty_fields():
    from datetime import datetime, timezone
    line = nmea.gst("GP", datetime(2026, 1, 1, tzinfo=timezone.utc), None, None, None)
    msg = NMEAReader.parse(line, validate=1)
    assert msg.msgID == "GST" and msg.stdLat == ""


@given(st.floats(0.0, 999.0), st.floats(0.01, 9000.0), st.floats(0.01, 9000.0),
       st.floats(0.01, 9000.0), st.floats(0.01, 9000.0))
@settings(max_examples=60, deadline=None)
def test_gst_fits_and_round_trips(rms, sn, se, sd, extra):
    from datetime import datetime, timezone
    line = nmea.gst("GP", datetime(2026, 1, 1, 12, 0, 1, tzinfo=timezone.utc), rms,
                    error_ellipse(sn, se), (sn, se, sd))
    assert len(line) <= 82
    m = NMEAReader.parse(line, validate=1)
    assert abs(m.stdLat - sn) <= 0.006 and abs(m.stdAlt - sd) <= 0.006


def _series(preset, n, seed=11):
    rx = GpsReceiverModel(MOVING, preset, seed=seed)
    err, rep = [], []
    for i in range(n):
        e = rx.epoch(i)
        m = _msgs(e.data)["GPGST"]
        truth = MOVING.truth_at(e.t_s)
        err.append(ned_matrix(truth.lat_deg, truth.lon_deg) @ e.fix_err_e_m)
        rep.append((m.stdLat, m.stdLong, m.stdAlt))
    return np.array(err), np.array(rep)


@pytest.mark.slow
def test_typical_reported_sigma_follows_the_true_error_statistics():
    err, rep = _series("typical", 3000)
    # calibrated on average: mean reported variance ≈ error variance per axis (±35 %: ~10
    # condition times of 300 s only)
    ratio = np.mean(rep ** 2, axis=0) / np.mean(err ** 2, axis=0)
    assert np.all((0.65 < ratio) & (ratio < 1.5)), ratio
    # correlated with the error's size, never equal to it
    c = np.corrcoef(rep[:, 0], np.abs(err[:, 0]))[0, 1]
    assert c > 0.15, c
    assert np.all(np.abs(rep - np.abs(err)) > 0) and np.std(rep[:, 0]) > 0.1 * np.mean(rep[:, 0])


def test_thesis_reported_sigma_near_its_constant_sigma():
    err, rep = _series("thesis", 400)
    assert np.all(np.abs(np.median(rep, axis=0) / 7.3 - 1.0) < 0.15)
    assert 0.04 < np.std(np.log(rep[:, 0])) < 0.2          # ~10 % estimation error


def test_accuracy_settings_leave_a_constant_condition_fix_untouched():
    """condition_sigma 0: the fix error does not depend on the report model (same seed)."""
    p = load_preset("thesis")
    q = replace(p, accuracy=replace(p.accuracy, report_noise=0.5, report_scale=2.0))
    a, b = GpsReceiverModel(MOVING, p, seed=2), GpsReceiverModel(MOVING, q, seed=2)
    for i in range(20):
        np.testing.assert_array_equal(a.epoch(i).fix_err_e_m, b.epoch(i).fix_err_e_m)
    assert _msgs(a.epoch(20).data)["NAV-SOL"].pAcc * 1.5 < _msgs(b.epoch(20).data)["NAV-SOL"].pAcc


def test_condition_factor_is_unit_mean_square():
    m = AccuracyModel(AccuracyConfig(condition_sigma=0.3, condition_tau_s=5.0), 1.0,
                      rng(0, "test/acc"))
    c = []
    for i in range(20000):
        m.step(i)
        c.append(m.condition)
    assert abs(np.mean(np.square(c)) - 1.0) < 0.05


@pytest.mark.parametrize("bad", [{"condition_sigma": -0.1}, {"report_noise": 3.0},
                                 {"report_scale": 0.0}, {"condition_tau_s": math.inf},
                                 {"unknown": 1.0}])
def test_bad_accuracy_settings_rejected(bad):
    with pytest.raises(PresetError):
        preset_from_dict({"accuracy": bad})
