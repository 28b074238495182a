"""Record → replay: the same bytes give bit-identical estimates (live over a pty, and offline)."""

from __future__ import annotations

import json
import os
import sys
import threading
import tty
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

sys.path.insert(0, str(Path(__file__).parent))
from hostapp_synth import RecordingNavigator, synthetic_stream  # noqa: E402

from host.app import HostPipeline, make_navigator, replay_bytes, replay_recording, run_live  # noqa: E402
from host.ingest import CalibrationProfile  # noqa: E402
from host.record import Recorder, read_estimates_csv, write_estimates_csv  # noqa: E402

RAW = synthetic_stream(40)


def test_estimates_csv_round_trips_bit_exact(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    a = rng.normal(size=(5, 3, 3))          # a covariance is symmetric: the file keeps one triangle
    est = {"t_s": np.arange(5) * 0.1, "pos_e_m": rng.normal(size=(5, 3)) * 1e6,
           "pos_cov_e_m2": a + np.swapaxes(a, 1, 2), "nis": np.array([np.nan, 1, 2, np.inf, 3]),
           "gps_rejected": np.arange(5), "ins_valid": np.array([0, 1, 1, 1, 1], dtype=bool),
           "short": np.zeros(2)}
    p = tmp_path / "e.csv"
    write_estimates_csv(p, est)
    back = read_estimates_csv(p)
    for k in ("t_s", "pos_e_m", "pos_cov_e_m2", "nis", "gps_rejected"):
        np.testing.assert_array_equal(back[k], est[k])
    assert (tmp_path / "e_short.csv").exists()
    write_estimates_csv(tmp_path / "f.csv", back | {"short": est["short"]})


def test_replay_is_chunk_invariant_with_the_real_navigator() -> None:
    a = make_navigator()
    replay_bytes(RAW, a, chunk=65536)
    b = make_navigator()
    replay_bytes(RAW, b, chunk=997)
    ea, eb = a.estimates(), b.estimates()
    assert len(ea["t_s"]) > 300
    for k in ea:
        np.testing.assert_array_equal(ea[k], eb[k])


@settings(max_examples=10, deadline=None)
@given(st.integers(1, 5000))
def test_fake_navigator_sees_same_samples_for_any_chunking(chunk: int) -> None:
    a, b = RecordingNavigator(), RecordingNavigator()
    replay_bytes(RAW[:60000], a)
    replay_bytes(RAW[:60000], b, chunk=chunk)
    assert [s.t_s for s in a.imu] == [s.t_s for s in b.imu]
    assert [(f.t_s, f.source) for f in a.gps] == [(f.t_s, f.source) for f in b.gps]


def _pty_pair():
    master, slave = os.openpty()
    tty.setraw(slave)
    return master, slave, os.ttyname(slave)


def test_live_over_pty_records_and_replays_bit_exact(tmp_path: Path) -> None:
    master, slave, path = _pty_pair()
    rec_dir = tmp_path / "rec"
    cal = CalibrationProfile(gyro_offset_dps=(0.1, -0.2, 0.05))
    recorder = Recorder(rec_dir, {"port": path, "options": {
        "calibration": json.loads(cal.to_json()), "navigator": None}})
    nav = make_navigator(None, cal)
    pipe = HostPipeline(nav, cal, recorder)
    done = threading.Event()

    def writer() -> None:
        # garbage first: a client that connects mid-stream sees a partial frame
        os.write(master, b"\x17\x42junk")
        for i in range(0, len(RAW), 4096):
            os.write(master, RAW[i:i + 4096])
        done.set()

    total = len(RAW) + 6
    th = threading.Thread(target=writer, daemon=True)
    from host.link import open_port

    port = open_port(path, timeout=0.05)
    th.start()
    try:
        run_live(path, pipe, port=port, until=lambda: done.is_set() and
                 pipe.decoder.counters.bytes_in >= total)
    finally:
        th.join(5)
    summary = pipe.summary()
    recorder.close(nav.estimates(), summary)
    os.close(master)
    os.close(slave)
    assert (rec_dir / "raw.bin").read_bytes() == b"\x17\x42junk" + RAW
    assert summary["frames_missing"] == 0 and summary["corruptions"] == 1
    res = replay_recording(rec_dir, tmp_path / "out", smooth=True)
    live_csv = (rec_dir / "estimates.csv").read_bytes()
    assert len(live_csv.splitlines()) > 300
    assert res.estimates_csv.read_bytes() == live_csv
    assert res.smoothed_csv is not None and res.smoothed_csv.exists()


def test_replay_of_a_directory_without_raw_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        replay_recording(tmp_path)
