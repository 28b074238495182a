"""``insboard export DIR --mcap FILE``: read back with the mcap reader."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pymap3d
from mcap.reader import make_reader

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "host_app"))
from hostapp_synth import synthetic_stream  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def test_export_reads_back(tmp_path: Path) -> None:
    rec = tmp_path / "rec"
    rec.mkdir()
    (rec / "raw.bin").write_bytes(synthetic_stream(5))
    x, y, z = (float(v) for v in pymap3d.geodetic2ecef(51.0, 3.7, 20.0))
    (rec / "estimates.csv").write_text(
        "t_s,pos_x_e_m,pos_y_e_m,pos_z_e_m,sigma_n_m,sigma_e_m,sigma_d_m\n"
        f"2.0,{x!r},{y!r},{z!r},1.0,2.0,3.0\n2.1,,,,,,\n")
    out = tmp_path / "x.mcap"
    proc = subprocess.run([sys.executable, "-m", "insboard.cli", "export", str(rec), "--mcap",
                           str(out)], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    topics: dict[str, list] = {}
    with out.open("rb") as fh:
        for schema, channel, msg in make_reader(fh).iter_messages():
            topics.setdefault(channel.topic, []).append((schema.name, msg.log_time,
                                                         json.loads(msg.data)))
    assert len(topics["/imu"]) >= 400 and len(topics["/board/frames"]) > len(topics["/imu"])
    assert {"gps_pps", "gps_bytes", "imu_raw"} <= {m[2]["name"] for m in topics["/board/frames"]}
    assert len(topics["/gps/fix"]) >= 3 and topics["/gps/fix"][0][0] == "foxglove.LocationFix"
    (name, t_ns, est), = topics["/estimates"]          # the row without a position is skipped
    assert name == "foxglove.LocationFix" and abs(est["latitude"] - 51.0) < 1e-9
    assert abs(est["altitude"] - 20.0) < 1e-6 and est["position_covariance_type"] == 3
    cov = est["position_covariance"]                   # ENU: east 4, north 1, up 9
    assert [round(cov[i], 9) for i in (0, 4, 8)] == [4.0, 1.0, 9.0]
    times = [m[1] for msgs in topics.values() for m in msgs]
    assert min(times) > 1.7e18                         # UTC from the GPS, not board time
    gps0 = topics["/gps/fix"][0][2]
    assert gps0["timestamp"]["sec"] * 10**9 + gps0["timestamp"]["nsec"] == topics["/gps/fix"][0][1]


def test_export_bad_folder_exit_2(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "insboard.cli", "export", str(tmp_path),
                           "--mcap", str(tmp_path / "x.mcap")], capture_output=True, text=True,
                          timeout=120, cwd=ROOT)
    assert proc.returncode == 2 and "no raw.bin" in proc.stderr and "Traceback" not in proc.stderr
