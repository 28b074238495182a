"""host.display: snapshot, plain lines, rich rendering (no terminal needed)."""

from __future__ import annotations

import io
import sys
from pathlib import Path

from rich.console import Console

sys.path.insert(0, str(Path(__file__).parent))
from hostapp_synth import LAT0, synthetic_stream  # noqa: E402

from host.app import make_navigator, replay_bytes  # noqa: E402
from host.display import PlainLog, plain_line, render, snapshot  # noqa: E402

THESIS = {"model": "thesis"}     # the comments below count with its fixed 7.3 m


def _pipe():
    return replay_bytes(synthetic_stream(12, gps_noise_m=2.0), make_navigator(THESIS))


def test_snapshot_has_position_attitude_and_link_stats() -> None:
    s = snapshot(_pipe(), None)
    assert abs(s["lat_deg"] - LAT0) < 1e-3
    assert s["frames"] > 2000 and s["gaps"] == 0 and s["gps_fixes"] >= 10
    assert s["pos_sigma_m"] > 0
    # 12 fixes at the profile's 7.3 m: σ₃ᴅ ≈ 3.8 m is still over the 2.5 m threshold
    assert s["nav_mode"] == "converging", s["pos_sigma_m"]
    line = plain_line(s)
    assert "frames=" in line and "pos=51.05" in line and "mode=converging" in line


def test_nav_mode_follows_the_filter_from_aligning_to_navigating() -> None:
    raw = synthetic_stream(40, gps_noise_m=2.0)
    early = snapshot(replay_bytes(raw[:3000], make_navigator(THESIS)), None)
    assert early["nav_mode"] == "aligning" and early["lat_deg"] != early["lat_deg"]
    late = snapshot(replay_bytes(raw, make_navigator(THESIS)), None)
    assert late["nav_mode"] == "navigating" and late["pos_sigma_m"] <= 2.5


def test_rich_render_and_plain_log_rate_limit() -> None:
    pipe = _pipe()
    buf = io.StringIO()
    Console(file=buf, width=120).print(render(snapshot(pipe, None)))
    text = buf.getvalue()
    assert "roll / pitch" in text and "CRC errors" in text and "51.05" in text
    assert "nav mode" in text and "baro bias" in text
    out = io.StringIO()
    log = PlainLog(out, interval_s=1e9)
    log.tick(pipe, None)
    log.tick(pipe, None)
    assert len(out.getvalue().splitlines()) == 1
