"""Issue 13, item 3 (first part): the host's recording is write-through. After a SIGKILL,
``raw.bin`` holds every byte the host had read (byte-exact against what was sent), meta.json
is the complete start-time version, and ``insboard replay`` reads it and reports the truncated
last frame."""

from __future__ import annotations

import json
import signal
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from cli_procs import SYNC, Proc, TcpBoard, stream  # noqa: E402

from host.record import Recorder, load_meta  # noqa: E402
from insboard.cli import main  # noqa: E402
from protocol_spec.codec import Encoder  # noqa: E402


def test_recorder_writes_through_and_replaces_meta_atomically(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "r", {"port": "x"})
    assert load_meta(tmp_path / "r")["complete"] is False       # written at start
    rec.write(b"abc")
    assert (tmp_path / "r" / "raw.bin").read_bytes() == b"abc"   # no user-space buffer
    rec.write(b"\x00" * 70_000)
    assert (tmp_path / "r" / "raw.bin").stat().st_size == 70_003
    rec.update_meta(note="mid-run")
    assert load_meta(tmp_path / "r")["note"] == "mid-run"
    rec.close(None, {"frames": 0})
    meta = load_meta(tmp_path / "r")
    assert meta["complete"] is True and meta["raw_bytes"] == 70_003
    assert [p.name for p in (tmp_path / "r").iterdir() if p.name.startswith(".")] == []


@pytest.mark.slow
def test_sigkill_loses_no_recorded_byte_and_replay_reports_the_cut_frame(tmp_path: Path,
                                                                          capsys) -> None:
    frame = Encoder().encode("status", {
        "uptime_ms": 1, "rail_5v_mv": 5000, "rail_9v_mv": 9000, "state": 1, "selftest": 0,
        "spi_faults": 0, "spi_empty_reads": 0, "uart1_overruns": 0, "uart2_overruns": 0,
        "cmd_rejected": 0, "sched_overruns": 0, "adc_clips": 0, "frames_dropped_tx": 0,
        "gps_bytes_dropped": 0, "log_bytes": 0}, t_us=99_000_000)
    cut = frame[: len(frame) // 2]           # the host is killed inside this frame
    payload = stream(20.0) + cut
    rec = tmp_path / "rec"
    raw = rec / "raw.bin"
    board = TcpBoard(payload, reading=lambda: raw.exists() and raw.stat().st_size > 0,
                     chunk=777, pause_s=0.001)
    board.start()
    host = Proc(["host", "--port", board.url, "--record", str(rec), "--no-display",
                 "--timeout-s", "0"])
    try:
        assert board.done.wait(120), host.text()[-2000:]
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not raw.read_bytes().endswith(payload):
            time.sleep(0.05)
        assert host.p.poll() is None, host.text()
        host.p.send_signal(signal.SIGKILL)
        host.finish(30)
    finally:
        board.close()
        if host.p.poll() is None:
            host.p.kill()
    got = raw.read_bytes()
    k = len(got) - len(payload)
    assert k >= 1 and got[:k] == SYNC * k          # the sync bytes the host read, then ...
    assert got[k:] == payload                      # ... every byte sent, exactly
    meta = json.loads((rec / "meta.json").read_text())
    assert meta["complete"] is False and meta["port"] == board.url
    rc = main(["replay", str(rec)])
    out, err = capsys.readouterr()
    assert rc == 0, err
    held = len(cut) - cut.rindex(0) - 1        # after the frame's opening delimiter
    assert held > 5
    assert f"the last frame is truncated: raw.bin ends {held} bytes into it" in err
    assert "not closed" in err
    assert f"replayed {len(got)} bytes" in out
