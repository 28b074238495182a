"""host.ingest: spec scale factors, calibration, t_us unwrapping."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, strategies as st

sys.path.insert(0, str(Path(__file__).parent))
from hostapp_synth import RecordingNavigator  # noqa: E402

from host.ingest import CalibrationProfile, Ingest, TimeUnwrapper, field_scales  # noqa: E402
from protocol_spec import load_spec  # noqa: E402
from protocol_spec.codec import Decoder, Encoder  # noqa: E402


def _spec_field(msg: str, field: str) -> dict:
    m = next(m for m in load_spec()["message"] if m["name"] == msg)
    return next(f for f in m["fields"] if f["name"] == field)


def _run(frames: list[tuple[str, dict, int]], cal: CalibrationProfile | None = None):
    enc, dec = Encoder(), Decoder()
    nav = RecordingNavigator()
    ing = Ingest(nav, cal)
    for name, fields, t_us in frames:
        for ev in dec.feed(enc.encode(name, fields, t_us=t_us)):
            ing.on_event(ev)
    ing.finish()
    return nav, ing


IMU = dict(gyro_x_raw=100, gyro_y_raw=-200, gyro_z_raw=7, accel_x_raw=512, accel_y_raw=-1024,
           accel_z_raw=1024, gyro_x_temp_raw=10, gyro_y_temp_raw=-10, gyro_z_temp_raw=0)


def test_scales_come_from_spec_toml() -> None:
    for msg in ("imu_raw", "adc_raw", "air_data"):
        for name, (scale, offset) in field_scales(msg).items():
            f = _spec_field(msg, name)
            assert scale == pytest.approx(f.get("scale", 1.0))
            assert offset == pytest.approx(f.get("offset", 0.0))


def test_imu_si_values() -> None:
    nav, _ = _run([("imu_raw", IMU, 1000)])
    s = nav.imu[0]
    assert s.t_s == pytest.approx(1e-3)
    np.testing.assert_allclose(s.gyro_b_rps, np.radians([100 * 0.2439, -200 * 0.2439, 7 * 0.2439]))
    g = 9.80665
    np.testing.assert_allclose(s.accel_b_mps2, [g / 2, -g, g], rtol=1e-12)
    np.testing.assert_allclose(s.gyro_temp_c, [25 + 1.453, 25 - 1.453, 25.0])


def test_adc_and_air_si_values() -> None:
    nav, _ = _run([("adc_raw", dict(mag_x_adc=2048, mag_y_adc=4094, mag_z_adc=1,
                                    diff_pressure_adc=4094), 0),
                   ("air_data", dict(pressure_raw=405000, pressure_temp_raw=500), 10)])
    h = nav.mag[0].field_b_apm
    # V = counts*3.3/4096; H = (V - 1.65) * 22000/680 (thesis 7.3.1)
    expect = [(c * 3.3 / 4096 - 1.65) * 22000 / 680 for c in (2048, 4094, 1)]
    np.testing.assert_allclose(h, expect, rtol=1e-9, atol=1e-9)
    assert nav.pitot[0].diff_pressure_pa == pytest.approx(4094 * 3.3 / 4096 / 2.64 * 1000, rel=1e-9)
    sc, off = field_scales("adc_raw")["mag_x_adc"]
    assert h[0] == sc * 2048 + off
    assert nav.baro[0].pressure_pa == pytest.approx(101250.0)
    assert nav.baro[0].temp_c == pytest.approx(25.0)


def test_calibration_profile_applied_and_round_trips(tmp_path: Path) -> None:
    cal = CalibrationProfile(gyro_offset_dps=(1.0, 0.0, -2.0), gyro_scale=(1.0, 2.0, 1.0),
                             accel_offset_mps2=(0.1, 0.0, 0.0), accel_scale=(1.0, 1.0, 0.5),
                             mag_hard_iron_apm=(1.0, 2.0, 3.0),
                             mag_soft_iron=((2.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)))
    p = tmp_path / "cal.json"
    p.write_text(cal.to_json())
    loaded = CalibrationProfile.load(p)
    assert loaded == cal
    nav, _ = _run([("imu_raw", IMU, 0),
                   ("adc_raw", dict(mag_x_adc=2048, mag_y_adc=2048, mag_z_adc=2048,
                                    diff_pressure_adc=0), 0)], loaded)
    s = nav.imu[0]
    np.testing.assert_allclose(np.degrees(s.gyro_b_rps),
                               [100 * 0.2439 - 1.0, 2 * (-200 * 0.2439), 7 * 0.2439 + 2.0])
    assert s.accel_b_mps2[0] == pytest.approx(9.80665 / 2 - 0.1)
    assert s.accel_b_mps2[2] == pytest.approx(9.80665 * 0.5)
    sc, off = field_scales("adc_raw")["mag_x_adc"]
    h0 = sc * 2048 + off
    np.testing.assert_allclose(nav.mag[0].field_b_apm, [2 * (h0 - 1), h0 - 2, h0 - 3], atol=1e-9)


@pytest.mark.parametrize("content", ["{", "[]", '{"gyro_scale": [1, 2]}',
                                     '{"soft_iron": [[1, 0], [0, 1]]}'])
def test_bad_calibration_is_a_clear_error(tmp_path: Path, content: str) -> None:
    p = tmp_path / "bad.json"
    p.write_text(content)
    with pytest.raises(ValueError, match="bad.json"):
        CalibrationProfile.load(p)


def test_unwrap_across_the_32_bit_wrap() -> None:
    u = TimeUnwrapper()
    ts = [2**32 - 20_000, 2**32 - 10_000, 5_000, 15_000]
    out = [u.unwrap_us(t % 2**32) for t in ts]
    assert out == [2**32 - 20_000, 2**32 - 10_000, 2**32 + 5_000, 2**32 + 15_000]
    # a slightly older frame after the wrap maps before it, and does not move the reference
    assert u.unwrap_us(2**32 - 5_000) == 2**32 - 5_000
    assert u.unwrap_us(20_000) == 2**32 + 20_000


@given(st.integers(0, 2**32 - 1), st.lists(st.integers(0, 2**31 - 1), min_size=1, max_size=50))
def test_unwrap_is_monotonic_for_forward_steps(start: int, steps: list[int]) -> None:
    u = TimeUnwrapper()
    t = start
    assert u.unwrap_us(t) == t
    for d in steps:
        t += d
        assert u.unwrap_us(t % 2**32) == t


def test_ingest_unwraps_via_frames_over_two_wraps() -> None:
    frames = []
    t = 0
    for _ in range(5):
        frames.append(("imu_raw", IMU, t % 2**32))
        t += 2**31 - 1
    nav, _ = _run(frames)
    got = [s.t_s for s in nav.imu]
    assert got == pytest.approx([k * (2**31 - 1) * 1e-6 for k in range(5)])
    assert got[-1] > 2 * 2**32 * 1e-6 * 0.99


def test_non_frame_events_and_unknown_messages_are_ignored() -> None:
    nav = RecordingNavigator()
    ing = Ingest(nav)
    dec = Decoder()
    for ev in dec.feed(b"\x00garbage\x00" + Encoder().encode("status", {
            "uptime_ms": 1, "rail_5v_mv": 5000, "rail_9v_mv": 9000, "state": 1, "selftest": 0,
            "spi_faults": 0, "spi_empty_reads": 0, "uart1_overruns": 0, "uart2_overruns": 0,
            "cmd_rejected": 0, "sched_overruns": 0, "adc_clips": 0, "frames_dropped_tx": 0,
            "gps_bytes_dropped": 0, "log_bytes": 0}, t_us=1)):
        ing.on_event(ev)
    assert ing.counts == {"status": 1}
    assert ing.last_status is not None and ing.last_status["rail_5v_mv"] == 5000
    assert not nav.imu and math.isnan(ing.last_t_s)


def test_board_reboot_keeps_time_monotonic() -> None:
    enc, dec = Encoder(), Decoder()
    nav = RecordingNavigator()
    ing = Ingest(nav)
    hello = dict(protocol_version=1, fw_major=0, fw_minor=1, fw_patch=0, board_rev=1,
                 reset_cause=1, selftest=0, imu_rate_hz=100, adc_rate_hz=100, status_rate_hz=1,
                 stream_mask=0, gps_baud=9600)
    wire = enc.encode("imu_raw", IMU, t_us=50_000_000)
    reboot = Encoder()                       # the rebooted board starts at seq 0, t = 0
    wire += reboot.encode("hello", hello, t_us=1_000) + reboot.encode("imu_raw", IMU, t_us=11_000)
    for ev in dec.feed(wire):
        ing.on_event(ev)
    assert ing.board_resets == 1
    assert [s.t_s for s in nav.imu] == pytest.approx([50.0, 51.01])
