"""End to end: ``insboard rehearse`` runs the real emulator (``insboard emulate``) on a pty,
the host reads it through pyserial, and the run is scored against the emulator's truth."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

KEYS = ("gps_mean_m", "gps_max_m", "kalman_mean_m", "kalman_max_m", "smoothed_mean_m",
        "nees_pos_mean", "frames", "frames_lost")


@pytest.mark.slow
def test_rehearse_60_s_over_a_real_pty(tmp_path: Path) -> None:
    out = tmp_path / "r"
    proc = subprocess.run([sys.executable, "-m", "insboard.cli", "rehearse", "--duration", "60",
                           "--no-progress", "--out", str(out), "--json", str(tmp_path / "m.json")],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr
    m = json.loads((tmp_path / "m.json").read_text())
    for k in KEYS:
        assert m.get(k) is not None and math.isfinite(m[k]), k
    assert m["frames_lost"] == 0
    assert m["frames"] > 60 * 200          # imu_raw + adc_raw at 100 Hz at least
    assert m["kalman_mean_m"] < m["gps_mean_m"]
    for f in ("report.md", "metrics.json", "trajectory.png", "error.png", "heading.png",
              "altitude.png", "truth.csv", "recording/raw.bin", "scored.csv"):
        assert (out / f).exists(), f
    # the built-in host's estimates.csv is an instance of docs/estimates.md: any host's figures
    assert m["estimate_n"] == m["kalman_n"] and m["host_cmd"] is None
    assert abs(m["estimate_mean_m"] - m["kalman_mean_m"]) < 1e-9
    assert abs(m["estimate_max_converged_m"] - m["kalman_max_converged_m"]) < 1e-9
    proc = subprocess.run([sys.executable, "-m", "insboard.cli", "score", str(out / "estimates.csv"),
                           str(out / "truth.csv"), "--json", str(tmp_path / "s.json")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    s = json.loads((tmp_path / "s.json").read_text())
    for k in ("estimate_mean_m", "estimate_max_m", "estimate_p95_m", "estimate_n",
              "estimate_max_converged_m", "estimate_nees_pos_mean"):
        assert abs(s[k] - m[k]) <= 1e-6, k
