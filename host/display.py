"""Live status of a running host: a rich panel (``LiveDisplay``) or plain log lines (``PlainLog``).

Both are driven from the pipeline loop's tick (``host.app.run_live``: at most every 0.25 s, so
the display never refreshes faster than 4 Hz and never runs per frame). Rendering reads the
navigator's newest estimate and the link statistics; it changes nothing in the pipeline.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any, TextIO

import numpy as np

from host.app import HostPipeline, latest_estimate


def _num(row: dict[str, Any], *keys: str) -> float:
    for k in keys:
        if k in row:
            try:
                v = np.asarray(row[k], dtype=float)
                return float(v) if v.ndim == 0 else math.nan
            except (TypeError, ValueError):
                return math.nan
    return math.nan


def snapshot(pipeline: HostPipeline, link: Any) -> dict[str, Any]:
    """Everything the display shows, as plain numbers."""
    row = latest_estimate(pipeline.navigator)
    snap: dict[str, Any] = {
        "t_s": _num(row, "t_s") if row else pipeline.last_t_s,
        "roll_deg": _num(row, "roll_deg"), "pitch_deg": _num(row, "pitch_deg"),
        "yaw_deg": _num(row, "yaw_deg"),
        "heading_mag_deg": _num(row, "heading_mag_deg"),
        "heading_true_deg": _num(row, "heading_true_deg"),
        "baro_alt_m": _num(row, "baro_alt_m"), "airspeed_mps": _num(row, "airspeed_mps"),
        "nis": _num(row, "nis"), "gps_rejected": _num(row, "gps_rejected"),
        "lat_deg": math.nan, "lon_deg": math.nan, "alt_m": math.nan, "pos_sigma_m": math.nan,
        "nav_mode": str(row.get("nav_mode", "–")) if row else "–",
        "baro_bias_m": _num(row, "baro_bias_m"),
    }
    pos = row.get("pos_e_m") if row else None
    if pos is not None and np.all(np.isfinite(pos)) and np.linalg.norm(pos) > 1e6:
        import pymap3d

        lat, lon, alt = pymap3d.ecef2geodetic(*np.asarray(pos, dtype=float))
        snap.update(lat_deg=float(lat), lon_deg=float(lon), alt_m=float(alt))
    for k, v in (row or {}).items():
        a = np.asarray(v)
        if "cov" in k and a.shape == (3, 3):
            snap["pos_sigma_m"] = float(np.sqrt(max(np.trace(a), 0.0)))
    st = pipeline.stats
    snap.update(frames=getattr(link, "frames", st.frames),
                crc_errors=getattr(link, "crc_errors", st.crc_errors),
                gaps=getattr(link, "gaps", st.gaps),
                frames_missing=getattr(link, "frames_missing", st.frames_missing),
                bytes_per_s=getattr(link, "bytes_per_s", math.nan),
                reconnects=getattr(link, "reconnects", st.reconnects),
                connected=getattr(link, "connected", True),
                gps_fixes=pipeline.ingest.gps.counters.get("fixes", 0))
    return snap


def _f(x: float, fmt: str) -> str:
    return "–" if not isinstance(x, (int, float)) or not math.isfinite(x) else format(x, fmt)


def plain_line(s: dict[str, Any]) -> str:
    return (f"t={_f(s['t_s'], '.1f')}s att r/p/y={_f(s['roll_deg'], '.1f')}/"
            f"{_f(s['pitch_deg'], '.1f')}/{_f(s['yaw_deg'], '.1f')} deg "
            f"hdg={_f(s['heading_true_deg'], '.1f')} alt={_f(s['alt_m'], '.1f')}m "
            f"baro={_f(s['baro_alt_m'], '.1f')}m as={_f(s['airspeed_mps'], '.1f')}m/s "
            f"pos={_f(s['lat_deg'], '.6f')},{_f(s['lon_deg'], '.6f')} "
            f"mode={s['nav_mode']} sigma={_f(s['pos_sigma_m'], '.2f')}m nis={_f(s['nis'], '.2f')} "
            f"rej={_f(s['gps_rejected'], '.0f')} | frames={s['frames']} crc={s['crc_errors']} "
            f"gaps={s['gaps']} lost={s['frames_missing']} B/s={_f(s['bytes_per_s'], '.0f')} "
            f"reconn={s['reconnects']}")


class PlainLog:
    """``--no-display``: one plain line every ``interval_s`` wall seconds."""

    def __init__(self, stream: TextIO | None = None, interval_s: float = 1.0) -> None:
        self.stream = stream or sys.stderr
        self.interval_s = interval_s
        self._next = 0.0

    def __enter__(self) -> "PlainLog":
        return self

    def __exit__(self, *exc: Any) -> None:
        return None

    def tick(self, pipeline: HostPipeline, link: Any) -> None:
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + self.interval_s
        print(plain_line(snapshot(pipeline, link)), file=self.stream, flush=True)


def render(s: dict[str, Any]):
    """The rich renderable for one snapshot."""
    from rich.table import Table

    t = Table(title=f"insboard host — board time {_f(s['t_s'], '.1f')} s", show_header=False,
              expand=False)
    t.add_column("k", style="bold")
    t.add_column("v", justify="right")
    t.add_column("k2", style="bold")
    t.add_column("v2", justify="right")
    rows = [
        ("roll / pitch [deg]", f"{_f(s['roll_deg'], '.1f')} / {_f(s['pitch_deg'], '.1f')}",
         "frames", str(s["frames"])),
        ("yaw [deg]", _f(s["yaw_deg"], ".1f"), "CRC errors", str(s["crc_errors"])),
        ("heading mag / true", f"{_f(s['heading_mag_deg'], '.1f')} / "
         f"{_f(s['heading_true_deg'], '.1f')}", "gaps / lost",
         f"{s['gaps']} / {s['frames_missing']}"),
        ("altitude GPS-INS / baro [m]", f"{_f(s['alt_m'], '.1f')} / {_f(s['baro_alt_m'], '.1f')}",
         "bytes/s", _f(s["bytes_per_s"], ".0f")),
        ("airspeed [m/s]", _f(s["airspeed_mps"], ".1f"), "reconnects", str(s["reconnects"])),
        ("lat / lon [deg]", f"{_f(s['lat_deg'], '.6f')} / {_f(s['lon_deg'], '.6f')}",
         "link", "up" if s["connected"] else "[red]down[/red]"),
        ("pos σ [m]", _f(s["pos_sigma_m"], ".2f"), "GPS fixes", str(s["gps_fixes"])),
        ("NIS / GPS rejected", f"{_f(s['nis'], '.2f')} / {_f(s['gps_rejected'], '.0f')}",
         "nav mode", s["nav_mode"]),
        ("baro bias [m]", _f(s["baro_bias_m"], ".2f"), "", ""),
    ]
    for r in rows:
        t.add_row(*r)
    return t


class LiveDisplay:
    """A rich ``Live`` panel refreshed only from :meth:`tick` (no auto-refresh thread)."""

    def __init__(self, console: Any | None = None) -> None:
        from rich.console import Console
        from rich.live import Live

        self._live = Live(console=console or Console(stderr=True), auto_refresh=False,
                          transient=False)

    def __enter__(self) -> "LiveDisplay":
        self._live.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._live.__exit__(*exc)

    def tick(self, pipeline: HostPipeline, link: Any) -> None:
        self._live.update(render(snapshot(pipeline, link)), refresh=True)
