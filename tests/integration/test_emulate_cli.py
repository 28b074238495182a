"""`insboard emulate` end to end: file link at max speed decodes cleanly; pty + pyserial ping."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from protocol_spec.codec import Decoder, Encoder, Frame
from protocol_spec.messages import pack_args

EMU = [sys.executable, "-m", "insboard.cli", "emulate"]


def test_bad_arguments_exit_2():
    for extra in (["--speed", "warp"], ["--link", "serial:9"], ["--duration", "-1"]):
        p = subprocess.run(EMU + extra, capture_output=True, text=True, timeout=120)
        assert p.returncode == 2, (extra, p.stderr)
        assert "Traceback" not in p.stderr and p.stderr.strip().count("\n") == 0


def test_bad_fault_file(tmp_path):
    f = tmp_path / "faults.toml"
    f.write_text('[[fault]]\nat_s = 1\nkind = "meteor"\n')
    p = subprocess.run(EMU + ["--faults", str(f)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "meteor" in p.stderr and "Traceback" not in p.stderr


@pytest.mark.slow
def test_file_link_max_speed_decodes_cleanly(tmp_path):
    out = tmp_path / "out.bin"
    truth = tmp_path / "truth.csv"
    p = subprocess.run(EMU + ["--link", f"file:{out}", "--speed", "max", "--duration", "20",
                              "--truth", str(truth)],
                       capture_output=True, text=True, timeout=170)
    assert p.returncode == 0, p.stderr
    assert p.stdout.splitlines()[0] == f"uart1: file:{out}"
    dec = Decoder()
    evs = dec.feed(out.read_bytes())
    fr = [e for e in evs if isinstance(e, Frame)]
    c = dec.counters
    assert c.crc_errors == c.cobs_errors == c.length_errors == c.gaps == 0
    imu = [f for f in fr if f.name == "imu_raw"]
    assert 1990 <= len(imu) <= 2001 and fr[0].name == "hello"
    names = {f.name for f in fr}
    assert {"adc_raw", "air_data", "gps_bytes", "gps_pps", "status"} <= names
    rows = truth.read_text().splitlines()
    assert rows[0].startswith("t_s,pos_x_e_m") and 2000 <= len(rows) - 1 <= 2002
    gps_rows = (tmp_path / "truth_gps.csv").read_text().splitlines()
    assert len(gps_rows) - 1 >= 18
    assert "frames sent" in p.stderr and "dropped (tx full) 0" in p.stderr


@pytest.mark.slow
def test_pty_client_pings(tmp_path):
    serial = pytest.importorskip("serial")
    proc = subprocess.Popen(EMU + ["--speed", "realtime", "--duration", "30", "--gps-preset", "none",
                                   "--scenario", "static"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline().strip()
        assert line.startswith("uart1: /dev/"), line
        port = serial.Serial(line.split(": ", 1)[1], timeout=0.2)
        enc = Encoder()
        port.write(enc.encode("command", {"req_id": 42, "opcode": 2,
                                          "args": pack_args("ping", {"token": 1234})}, t_us=0))
        dec = Decoder()
        got = []
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            got += [e for e in dec.feed(port.read(4096)) if isinstance(e, Frame)]
            if any(f.name == "ack" for f in got):
                break
        ack = [f for f in got if f.name == "ack"]
        assert ack and ack[0].fields["req_id"] == 42
        assert int.from_bytes(ack[0].fields["result"], "little") == 1234
        assert any(f.name == "imu_raw" for f in got)
        port.close()
    finally:
        proc.terminate()
        proc.wait(timeout=20)


@pytest.mark.slow
def test_pty_max_speed_stalls_instead_of_losing_data():
    serial = pytest.importorskip("serial")
    proc = subprocess.Popen(EMU + ["--speed", "max", "--duration", "15", "--scenario", "static"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline().strip()
        assert line.startswith("uart1: /dev/"), line
        port = serial.Serial(line.split(": ", 1)[1], timeout=0.1)
        dec = Decoder()
        frames = []
        slow_until = time.monotonic() + 3.0            # a slow reader first: the emulator must wait
        deadline = time.monotonic() + 150
        while time.monotonic() < deadline:
            try:
                # never ask for more than is waiting: pyserial discards a partial read on hang-up
                waiting = port.in_waiting
                chunk = port.read(min(waiting, 512) if time.monotonic() < slow_until else waiting)
                if not waiting:
                    time.sleep(0.01)
            except (serial.SerialException, OSError):  # the emulator closed the pty: all read
                break
            if time.monotonic() < slow_until:
                time.sleep(0.05)
            frames += [e for e in dec.feed(chunk) if isinstance(e, Frame)]
            if not chunk and proc.poll() is not None:
                break
        port.close()
        assert proc.wait(timeout=30) == 0
        c = dec.counters
        assert c.gaps == 0 and c.crc_errors == 0, c
        imu = [f for f in frames if f.name == "imu_raw"]
        assert 1490 <= len(imu) <= 1501
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.slow
def test_rail_droop_fault_shows_in_status(tmp_path):
    faults = tmp_path / "droop.toml"
    faults.write_text('[[fault]]\nat_s = 2\nkind = "rail_droop"\nvolts = 0.3\nrail = "v5"\nduration_s = 2\n')
    out = tmp_path / "d.bin"
    p = subprocess.run(EMU + ["--link", f"file:{out}", "--speed", "max", "--duration", "6", "--scenario",
                              "static", "--gps-preset", "none", "--faults", str(faults)],
                       capture_output=True, text=True, timeout=170)
    assert p.returncode == 0, p.stderr
    status = [(f.t_us, f.fields["rail_5v_mv"]) for f in Decoder().feed(out.read_bytes())
              if isinstance(f, Frame) and f.name == "status"]
    before = [mv for t, mv in status if t < 2_000_000]
    during = [mv for t, mv in status if 2_000_000 < t < 4_000_000]
    after = [mv for t, mv in status if t > 4_100_000]
    assert before and during and after
    assert all(abs(b - d - 300) < 20 for b in before for d in during)
    assert all(abs(a - before[0]) < 20 for a in after)


@pytest.mark.slow
def test_gps_outage_fault_silences_the_receiver(tmp_path):
    faults = tmp_path / "go.toml"
    faults.write_text('[[fault]]\nat_s = 2.5\nkind = "gps_outage"\nduration_s = 3\n')
    out = tmp_path / "g.bin"
    p = subprocess.run(EMU + ["--link", f"file:{out}", "--speed", "max", "--duration", "8", "--scenario",
                              "static", "--faults", str(faults)], capture_output=True, text=True, timeout=170)
    assert p.returncode == 0, p.stderr
    fr = [f for f in Decoder().feed(out.read_bytes()) if isinstance(f, Frame)]
    assert [f.t_us for f in fr if f.name == "gps_pps"][:4] == [1_000_000, 2_000_000, 6_000_000, 7_000_000]
    # the 2 s epoch's ~540 bytes (with GST) end by ~2.62 s at 9600 Bd; nothing of epochs 3..5
    assert not [f for f in fr if f.name == "gps_bytes" and 2_700_000 < f.t_us < 6_000_000]


@pytest.mark.slow
def test_spi_overclock_fault_counted_by_firmware(tmp_path):
    faults = tmp_path / "oc.toml"
    faults.write_text('[[fault]]\nat_s = 2\nkind = "spi_overclock"\nfactor = 6\nduration_s = 2\n')
    out = tmp_path / "o.bin"
    p = subprocess.run(EMU + ["--link", f"file:{out}", "--speed", "max", "--duration", "6", "--scenario",
                              "static", "--gps-preset", "none", "--faults", str(faults)],
                       capture_output=True, text=True, timeout=170)
    assert p.returncode == 0, p.stderr
    st = [(f.t_us, f.fields["spi_faults"]) for f in Decoder().feed(out.read_bytes())
          if isinstance(f, Frame) and f.name == "status"]
    assert st[0][1] == 0                                   # before the fault
    assert st[-1][1] > 50 and st[-1][1] == st[-2][1]       # counted during it, stable after


@pytest.mark.slow
def test_raw_gps_preset_runs_uart2_at_the_receivers_baud(tmp_path):
    """The `raw` preset's receiver talks at 115200 Bd; the firmware's UART2 must follow, or every
    GPS byte would be a framing error (0xFF) and the passthrough would overflow."""
    out = tmp_path / "r.bin"
    p = subprocess.run(EMU + ["--link", f"file:{out}", "--speed", "max", "--duration", "4", "--scenario",
                              "static", "--gps-preset", "raw"], capture_output=True, text=True, timeout=170)
    assert p.returncode == 0, p.stderr
    fr = [f for f in Decoder().feed(out.read_bytes()) if isinstance(f, Frame)]
    assert [f.fields["gps_baud"] for f in fr if f.name == "hello"] == [115200]
    gps = b"".join(f.fields["data"] for f in fr if f.name == "gps_bytes")
    assert b"$GPGGA" in gps or b"$GNGGA" in gps
    assert b"\xb5\x62\x02\x10" in gps                     # UBX RXM-RAW header reached the host
    last = [f for f in fr if f.name == "status"][-1].fields
    assert last["gps_bytes_dropped"] == 0 and last["uart2_overruns"] == 0
