"""A rehearsal or recording as MCAP (``insboard export DIR --mcap FILE``), for Foxglove or
PlotJuggler: the board's data, the host's estimates and the truth side by side.

Topics (JSON messages; schemas are JSON Schema):

* ``/gps/fix``, ``/estimates``, ``/truth`` — ``foxglove.LocationFix`` (Foxglove's well-known
  schema: latitude, longitude, ellipsoidal altitude, ENU position covariance). ``/gps/fix`` is
  what the host decoded from the GPS passthrough (with the receiver's accuracy as a diagonal
  covariance), ``/estimates`` the estimates file (docs/estimates.md, covariance rotated to ENU
  when it has one), ``/truth`` the emulator's truth at 10 Hz.
* ``/imu`` — ``insboard.Imu``: the IMU sample in SI units (rad/s, m/s², body axes x forward,
  y right, z down), as the host's ingest makes it.
* ``/board/frames`` — ``insboard.Frame``: every frame decoded from ``raw.bin`` (name, id, seq,
  ``t_us`` and its fields; byte fields base64).

Log time is UTC when the GPS told the board's time (the first fix's UTC minus its board time),
else board time from 0. Messages are written in log-time order.
"""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

LOCATION_FIX_SCHEMA = {
    "title": "foxglove.LocationFix", "type": "object",
    "description": "A navigation satellite fix for any Global Navigation Satellite System",
    "properties": {
        "timestamp": {"type": "object", "title": "time",
                      "properties": {"sec": {"type": "integer", "minimum": 0},
                                     "nsec": {"type": "integer", "minimum": 0,
                                              "maximum": 999999999}}},
        "frame_id": {"type": "string"},
        "latitude": {"type": "number"}, "longitude": {"type": "number"},
        "altitude": {"type": "number"},
        "position_covariance": {"type": "array", "items": {"type": "number"},
                                "minItems": 9, "maxItems": 9},
        "position_covariance_type": {"type": "integer", "title": "foxglove.PositionCovarianceType",
                                     "oneOf": [{"title": "UNKNOWN", "const": 0},
                                               {"title": "APPROXIMATED", "const": 1},
                                               {"title": "DIAGONAL_KNOWN", "const": 2},
                                               {"title": "KNOWN", "const": 3}]},
    },
}
_VEC3 = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}
IMU_SCHEMA = {"title": "insboard.Imu", "type": "object",
              "properties": {"t_s": {"type": "number", "description": "board time"},
                             "gyro_b_rps": _VEC3, "accel_b_mps2": _VEC3,
                             "gyro_temp_c": _VEC3}}
FRAME_SCHEMA = {"title": "insboard.Frame", "type": "object",
                "properties": {"name": {"type": "string"}, "msg_id": {"type": "integer"},
                               "seq": {"type": "integer"}, "t_us": {"type": "integer"},
                               "fields": {"type": "object"}}}


def _json_value(v: Any) -> Any:
    if isinstance(v, (bytes, bytearray, memoryview)):
        return base64.b64encode(bytes(v)).decode()
    if isinstance(v, (list, tuple)):
        return [_json_value(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, np.generic):
        return v.item()
    return v


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _location(ns: int, frame_id: str, lat: float, lon: float, alt: float,
              cov_enu: np.ndarray | None, cov_type: int) -> dict[str, Any]:
    cov = [0.0] * 9 if cov_enu is None else [float(x) if math.isfinite(x) else 0.0
                                              for x in np.asarray(cov_enu).ravel()]
    return {"timestamp": _stamp(ns), "frame_id": frame_id, "latitude": float(lat),
            "longitude": float(lon), "altitude": float(alt), "position_covariance": cov,
            "position_covariance_type": cov_type if cov_enu is not None else 0}


class _Collect:
    """Ingest sink: IMU samples and GPS fixes."""

    def __init__(self) -> None:
        self.imu: list[Any] = []
        self.fixes: list[Any] = []

    def on_imu(self, s: Any) -> None:
        self.imu.append(s)

    def on_gps(self, f: Any) -> None:
        self.fixes.append(f)

    def on_mag(self, s: Any) -> None:
        pass

    on_baro = on_pitot = on_mag


def find_inputs(directory: Path) -> dict[str, Path]:
    """raw.bin, estimates and truth of a rehearsal folder (``recording/raw.bin``) or a
    recording folder; ValueError when there is no raw.bin."""
    d = Path(directory)
    found: dict[str, Path] = {}
    for raw in (d / "raw.bin", d / "recording" / "raw.bin"):
        if raw.is_file():
            found["raw"] = raw
            break
    else:
        raise ValueError(f"{d}: no raw.bin or recording/raw.bin (not a rehearsal or recording)")
    for name in ("estimates.csv", "estimates.jsonl"):
        for cand in (d / name, d / "recording" / name):
            if cand.is_file() and "estimates" not in found:
                found["estimates"] = cand
    if (d / "truth.csv").is_file():
        found["truth"] = d / "truth.csv"
    return found


def export_mcap(directory: str | Path, mcap_path: str | Path) -> dict[str, int]:
    """Write the MCAP file; returns messages per topic. ValueError on unusable inputs."""
    from mcap.writer import Writer

    from host.app import HostPipeline
    from host.estimates_io import read_estimates
    from host.geodesy import ecef_to_geodetic, mat_ne
    from host.truth import load_truth

    inputs = find_inputs(Path(directory))
    frames: list[Any] = []
    sink = _Collect()
    pipe = HostPipeline(sink, None, None, on_frame=frames.append)
    raw = inputs["raw"].read_bytes()
    for i in range(0, len(raw), 1 << 16):
        pipe.feed(raw[i:i + (1 << 16)])
    pipe.finish()
    utc_fixes = [f for f in sink.fixes if f.utc is not None]
    offset_ns = (int(round((utc_fixes[0].utc.timestamp() - utc_fixes[0].t_s) * 1e9))
                 if utc_fixes else 0)

    def ns_of(t_s: float) -> int:
        return max(0, int(round(t_s * 1e9)) + offset_ns)

    out: list[tuple[int, str, dict[str, Any]]] = []
    for f in frames:
        out.append((ns_of(f.t_us / 1e6), "/board/frames",
                    {"name": f.name, "msg_id": f.msg_id, "seq": f.seq, "t_us": f.t_us,
                     "fields": {k: _json_value(v) for k, v in f.fields.items()}}))
    for s in sink.imu:
        out.append((ns_of(s.t_s), "/imu", {"t_s": s.t_s, "gyro_b_rps": _json_value(list(s.gyro_b_rps)),
                                           "accel_b_mps2": _json_value(list(s.accel_b_mps2)),
                                           "gyro_temp_c": _json_value(list(s.gyro_temp_c))}))
    for f in sink.fixes:
        if not f.has_fix or f.lat_deg is None:
            continue
        acc = f.pos_acc_m
        cov = np.diag([acc * acc / 3.0] * 3) if acc else None
        out.append((ns_of(f.t_s), "/gps/fix", _location(ns_of(f.t_s), "gps", f.lat_deg,
                                                          f.lon_deg, f.alt_m or 0.0, cov, 2)))
    if "estimates" in inputs:
        tab = read_estimates(inputs["estimates"])
        ok = np.all(np.isfinite(tab.pos_e_m), axis=1)
        lat, lon, alt = ecef_to_geodetic(np.where(ok[:, None], tab.pos_e_m, 1.0))
        for i in np.flatnonzero(ok):
            cov = None
            if tab.cov_e_m2 is not None and np.all(np.isfinite(tab.cov_e_m2[i])):
                c_ne = mat_ne(lat[i], lon[i])
                ned = c_ne @ tab.cov_e_m2[i] @ c_ne.T
                perm = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]])       # NED → ENU
                cov = perm @ ned @ perm.T
            ns = ns_of(float(tab.t_s[i]))
            out.append((ns, "/estimates", _location(ns, "estimates", lat[i], lon[i], alt[i],
                                                     cov, 3)))
    if "truth" in inputs:
        tr = load_truth(inputs["truth"])
        for i in range(0, len(tr.t_s), 10):
            ns = ns_of(float(tr.t_s[i]))
            out.append((ns, "/truth", _location(ns, "truth", tr.lat_deg[i], tr.lon_deg[i],
                                                 tr.alt_m[i], None, 0)))
    out.sort(key=lambda m: m[0])
    counts: dict[str, int] = {}
    with open(mcap_path, "wb") as fh:
        w = Writer(fh)
        w.start(profile="", library="insboard export")
        loc = w.register_schema("foxglove.LocationFix", "jsonschema",
                                json.dumps(LOCATION_FIX_SCHEMA).encode())
        schemas = {"/imu": w.register_schema("insboard.Imu", "jsonschema",
                                             json.dumps(IMU_SCHEMA).encode()),
                   "/board/frames": w.register_schema("insboard.Frame", "jsonschema",
                                                      json.dumps(FRAME_SCHEMA).encode())}
        channels = {t: w.register_channel(t, "json", schemas.get(t, loc))
                    for t in ("/board/frames", "/imu", "/gps/fix", "/estimates", "/truth")}
        for seq, (ns, topic, msg) in enumerate(out):
            w.add_message(channels[topic], log_time=ns, data=json.dumps(msg).encode(),
                          publish_time=ns, sequence=seq & 0xFFFFFFFF)
            counts[topic] = counts.get(topic, 0) + 1
        w.finish()
    return counts
