"""Issue 13, item 1: every long-running command stops cleanly on SIGINT and SIGTERM within 2 s,
writing what it has. Each test runs the real command as a subprocess, waits until it is in
its long phase, sends the signal and checks the time to exit and the output files."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from cli_procs import Proc, TcpBoard, stream  # noqa: E402

LIMIT_S = 2.0
SIGNALS = [pytest.param(signal.SIGINT, id="SIGINT"), pytest.param(signal.SIGTERM, id="SIGTERM")]

pytestmark = pytest.mark.slow


def _status(sig: int) -> int:
    return 128 + sig


def _wait_file(path: Path, p: Proc, timeout_s: float = 90.0) -> None:
    """Until ``path`` exists and is not empty (the command is writing)."""
    deadline = time.monotonic() + timeout_s
    while not (path.exists() and path.stat().st_size > 0):
        assert p.p.poll() is None, p.text()
        assert time.monotonic() < deadline, p.text()
        time.sleep(0.05)


def _no_traceback(p: Proc) -> None:
    assert "Traceback" not in p.text(), p.text()[-3000:]


@pytest.fixture(scope="module")
def long_recording(tmp_path_factory) -> Path:
    """A recording far longer than any replay here can finish before the signal (a 60 s
    stream repeated: the host sees board restarts, which it handles)."""
    d = tmp_path_factory.mktemp("long") / "rec"
    d.mkdir()
    (d / "raw.bin").write_bytes(stream(60.0) * 60)
    (d / "meta.json").write_text(json.dumps({"options": {}}))
    return d


@pytest.mark.parametrize("sig", SIGNALS)
def test_emulate_stops_and_writes_truth(sig: int, tmp_path: Path) -> None:
    truth = tmp_path / "truth.csv"
    link = tmp_path / "uart1.bin"
    p = Proc(["emulate", "--scenario", "obstacle", "--speed", "realtime", "--link", f"file:{link}",
              "--truth", str(truth)])
    p.wait_for("t =     0.0 s")                   # the run loop has begun
    _wait_file(link, p)
    dt = p.signal_and_time(sig)
    assert dt < LIMIT_S, p.text()
    assert p.p.returncode == 0          # the rehearsal stops its emulator this way
    assert "stopped at t =" in p.text()
    assert len(truth.read_text().splitlines()) >= 2 and link.stat().st_size > 0
    _no_traceback(p)


@pytest.mark.parametrize("sig", SIGNALS)
def test_host_stops_and_closes_the_recording(sig: int, tmp_path: Path) -> None:
    rec = tmp_path / "rec"
    board = TcpBoard(stream(30.0), repeat=True, pause_s=0.01,
                     reading=lambda: (rec / "raw.bin").exists())
    board.start()
    p = Proc(["host", "--port", board.url, "--record", str(rec), "--no-display"])
    try:
        p.wait_for("frames=")                   # the first periodic log line: streaming
        dt = p.signal_and_time(sig)
    finally:
        board.close()
    assert dt < LIMIT_S, p.text()
    assert p.p.returncode == _status(sig), p.text()
    meta = json.loads((rec / "meta.json").read_text())
    assert meta["complete"] is True and meta["raw_bytes"] == (rec / "raw.bin").stat().st_size
    assert (rec / "estimates.csv").exists()
    _no_traceback(p)


@pytest.mark.parametrize("sig", SIGNALS)
def test_replay_stops_and_writes_the_estimates_so_far(sig: int, long_recording: Path,
                                                      tmp_path: Path) -> None:
    out = tmp_path / "out"
    p = Proc(["replay", str(long_recording), "--out", str(out)])
    p.wait_for("replaying")
    dt = p.signal_and_time(sig)
    assert dt < LIMIT_S, p.text()
    assert p.p.returncode == _status(sig), p.text()
    assert "stopped by signal" in p.text()
    assert (out / "estimates.csv").read_text().count("\n") >= 1
    _no_traceback(p)


@pytest.mark.parametrize("sig", SIGNALS)
def test_calibrate_stops_without_writing_a_calibration(sig: int, long_recording: Path,
                                                       tmp_path: Path) -> None:
    out = tmp_path / "cal.json"
    p = Proc(["calibrate", "imu", str(long_recording), "--out", str(out)])
    p.wait_for("calibrate: reading")
    dt = p.signal_and_time(sig)
    assert dt < LIMIT_S, p.text()
    assert p.p.returncode == _status(sig), p.text()
    assert "nothing written" in p.text() and not out.exists()
    _no_traceback(p)


@pytest.mark.parametrize("sig", SIGNALS)
def test_trace_stops_and_writes_the_vcd_so_far(sig: int, tmp_path: Path) -> None:
    vcd = tmp_path / "t.vcd"
    p = Proc(["trace", "--duration", "3600", "--out", str(vcd)])
    p.wait_for("trace: running")
    dt = p.signal_and_time(sig, limit_s=60)
    assert dt < LIMIT_S, p.text()
    assert p.p.returncode == _status(sig), p.text()
    assert "writing what was traced" in p.text() and "value changes" in p.text()
    assert vcd.read_text().startswith("$")
    _no_traceback(p)


@pytest.mark.parametrize("sig", SIGNALS)
def test_decode_of_stdin_stops_with_its_summary(sig: int) -> None:
    p = Proc(["decode", "-"], stdin=subprocess.PIPE)
    assert p.p.stdin is not None
    p.p.stdin.write(stream(3.0))
    p.p.stdin.flush()                   # the pipe stays open: decode waits for more
    p.wait_for('"message"')
    dt = p.signal_and_time(sig)
    assert dt < LIMIT_S, p.text()
    assert p.p.returncode == _status(sig), p.text()
    assert '{"summary"' in "".join(p.out)
    _no_traceback(p)


@pytest.mark.parametrize("sig", SIGNALS)
def test_rehearse_stops_and_keeps_the_recording(sig: int, tmp_path: Path) -> None:
    out = tmp_path / "reh"
    raw = out / "recording" / "raw.bin"
    p = Proc(["rehearse", "--scenario", "obstacle", "--speed", "realtime", "--out", str(out),
              "--no-progress"])
    _wait_file(raw, p)
    dt = p.signal_and_time(sig)
    assert dt < LIMIT_S, p.text()
    assert p.p.returncode == _status(sig) or (sig == signal.SIGINT and p.p.returncode == 130), \
        p.text()
    assert json.loads((out / "recording" / "meta.json").read_text())["complete"] is True
    _no_traceback(p)
