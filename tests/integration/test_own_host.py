"""``insboard rehearse --host-cmd``: a user's program on the board's link, scored like the
built-in host; failures reported in one line with the recording kept; ``insboard score``."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
GPS_ONLY = f"{sys.executable} {ROOT / 'examples' / 'gps_only_host.py'} {{port}} {{out}}"
INS_GPS = f"{sys.executable} {ROOT / 'examples' / 'ins_gps_host.py'} {{port}} {{out}}"


def _insboard(*args: str, timeout: float = 900) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "insboard.cli", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


def _rehearse(tmp_path: Path, host_cmd: str, *extra: str) -> tuple[subprocess.CompletedProcess, Path]:
    out = tmp_path / "r"
    proc = _insboard("rehearse", "--host-cmd", host_cmd, "--no-progress", "--no-smooth",
                     "--out", str(out), "--json", str(tmp_path / "m.json"), *extra)
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    return proc, out


@pytest.mark.slow
@pytest.mark.parametrize("link", ["pty", "tcp"])
def test_gps_only_example_is_the_gps(tmp_path: Path, link: str) -> None:
    proc, out = _rehearse(tmp_path, GPS_ONLY, "--duration", "30", "--link", link)
    assert proc.returncode == 0, proc.stderr[-3000:]
    m = json.loads((tmp_path / "m.json").read_text())
    assert m["host_exit_status"] == 0 and m["host_ending"] == "exited"
    assert m["host_cmd"] == GPS_ONLY and m["host_wall_s"] > 0
    assert "kalman_mean_m" not in m                # the built-in filter did not run
    assert m["estimate_n"] >= 25 and m["frames_lost"] == 0
    assert abs(m["estimate_mean_m"] / m["gps_mean_m"] - 1.0) < 0.05
    for f in ("estimates.csv", "truth.csv", "scored.csv", "report.md", "recording/raw.bin",
              "error.png"):
        assert (out / f).exists(), f
    assert (out / "scored.csv").read_text().startswith("t_s,err_m,err_h_m,err_v_m,nees_pos,converged\n")
    s_proc = _insboard("score", str(out / "estimates.csv"), str(out / "truth.csv"),
                       "--json", str(tmp_path / "s.json"), "--out", str(tmp_path / "s"))
    assert s_proc.returncode == 0, s_proc.stderr
    s = json.loads((tmp_path / "s.json").read_text())
    for k in ("estimate_mean_m", "estimate_max_m", "estimate_p95_m", "estimate_n",
              "estimate_max_converged_m"):
        assert abs(s[k] - m[k]) <= 1e-6, k
    assert (tmp_path / "s" / "scored.csv").read_bytes() == (out / "scored.csv").read_bytes()


@pytest.mark.slow
def test_ins_gps_example_beats_the_gps(tmp_path: Path) -> None:
    proc, out = _rehearse(tmp_path, INS_GPS, "--duration", "60")
    assert proc.returncode == 0, proc.stderr[-3000:]
    m = json.loads((tmp_path / "m.json").read_text())
    assert m["estimate_n"] > 500 and m["estimate_converged_from"] == "nav_mode"
    assert m["estimate_mean_m"] < 0.5 * m["gps_mean_m"]
    assert m["estimate_nees_n"] == m["estimate_n"] and m["estimate_vel_mean_mps"] < 1.0
    rows = (out / "scored.csv").read_text().splitlines()
    assert len(rows) == m["estimate_n"] + 1 and rows[-1].endswith(",1")


@pytest.mark.slow
def test_failing_program_is_reported_in_one_line_and_the_recording_kept(tmp_path: Path) -> None:
    proc, out = _rehearse(tmp_path, "echo cannot open the thing >&2; exit 3 # {port} {out}",
                          "--duration", "300")
    assert proc.returncode == 1
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "exit status 3" in lines[0] and "cannot open the thing" in lines[0]
    assert (out / "recording" / "raw.bin").exists() and (out / "recording" / "meta.json").exists()


@pytest.mark.slow
def test_malformed_estimates_name_the_line(tmp_path: Path) -> None:
    cmd = ("printf 't_s,lat_deg,lon_deg,alt_m\\n1,51,3.7,10\\n2,51,x,10\\n' > {out}; "
           "cat {port} > /dev/null 2>&1; true")
    proc, out = _rehearse(tmp_path, cmd, "--duration", "5")
    assert proc.returncode == 1
    assert "/estimates.csv:3: lon_deg 'x' is not a number" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert (out / "recording" / "raw.bin").stat().st_size > 0


@pytest.mark.parametrize("args,msg", [
    (["--out", "{file}"], "is a file"),
    (["--out", "{file}/sub"], "is a file, not a folder"),
    (["--json", "{dir}"], "is a folder"),
    (["--host-cmd", "prog {port}"], "must name {out}"),
    (["--host-cmd", "prog {out} {nope}"], "unknown placeholder {nope}"),
])
def test_bad_outputs_and_commands_fail_before_the_run(tmp_path: Path, args, msg) -> None:
    f = tmp_path / "afile"
    f.write_text("x")
    args = [a.replace("{file}", str(f)).replace("{dir}", str(tmp_path)) for a in args]
    proc = _insboard("rehearse", "--no-progress", "--out", str(tmp_path / "o"), *args)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert msg in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o" / "emulator.log").exists()


def test_score_bad_files_exit_2(tmp_path: Path) -> None:
    est = tmp_path / "e.csv"
    est.write_text("t_s,lat_deg\n1,2\n")
    truth = tmp_path / "t.csv"
    truth.write_text("t_s\n")
    proc = _insboard("score", str(est), str(truth))
    assert proc.returncode == 2 and "e.csv:1: lat_deg without lon_deg, alt_m" in proc.stderr
    assert "Traceback" not in proc.stderr
