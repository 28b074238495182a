"""``insboard calibrate compass|imu RECORDING_DIR``: calibration constants from a recording.

* ``compass``: a compass-spin recording (level 360° turns, or a full 3-D tumble; only samples
  taken while the gyros see > 5 °/s are fitted, so static stretches do not bias it) → hard iron
  (circle/ellipsoid centre) and soft iron (ellipse/ellipsoid shape) through
  ``host.estimators.compass.CompassCalibration.from_rotation``; written as that class's JSON,
  which ``--calibration`` accepts.
* ``imu``: a static, level recording → gyro offsets (mean rate; the Earth rate, ≤ 0.004 °/s, is
  far below the 0.2439 °/s LSB and is left in) and accelerometer offsets (mean specific force
  minus the level-at-rest value (0, 0, −g), g the normal gravity at the GPS latitude when the
  recording has fixes (Somigliana, WGS-84), else 9.80665 m/s²); written as a calibration
  profile JSON (thesis eq. 4.29: ω_in = M·(ω_out − ω_off), M = I here). An existing profile at
  ``--out`` keeps its other keys.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

HELP = "compass or IMU calibration from a compass-spin or static recording"
STATIC_GYRO_STD_DPS = 2.0
STATIC_ACCEL_STD_MPS2 = 0.5
TURNING_DPS = 5.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("kind", choices=("compass", "imu"), help="what to calibrate")
    parser.add_argument("recording", metavar="RECORDING_DIR", help="a recording (raw.bin)")
    parser.add_argument("--out", metavar="FILE",
                        help="output JSON (default RECORDING_DIR/<kind>_calibration.json)")


class _Collect:
    def __init__(self) -> None:
        self.gyro: list[Any] = []
        self.accel: list[Any] = []
        self.imu_t: list[float] = []
        self.mag: list[Any] = []
        self.mag_t: list[float] = []
        self.lat: list[float] = []

    def on_imu(self, s: Any) -> None:
        self.imu_t.append(s.t_s)
        self.gyro.append(s.gyro_b_rps)
        self.accel.append(s.accel_b_mps2)

    def on_mag(self, s: Any) -> None:
        self.mag_t.append(s.t_s)
        self.mag.append(s.field_b_apm)

    def on_baro(self, s: Any) -> None:
        pass

    def on_pitot(self, s: Any) -> None:
        pass

    def on_gps(self, f: Any) -> None:
        if f.has_fix and f.lat_deg is not None:
            self.lat.append(float(f.lat_deg))


def normal_gravity_mps2(lat_deg: float) -> float:
    """Somigliana's normal gravity on the WGS-84 ellipsoid (NIMA TR8350.2 eq. 4-1)."""
    s2 = math.sin(math.radians(lat_deg)) ** 2
    return 9.7803253359 * (1 + 0.00193185265241 * s2) / math.sqrt(1 - 0.00669437999013 * s2)


def _fail(msg: str) -> int:
    print(f"insboard calibrate: error: {msg}", file=sys.stderr)
    return 2


def _write(out: Path, text: str) -> int | None:
    """Write ``text`` to ``out``; None on success, else the exit status after a one-line error."""
    try:
        out.write_text(text, encoding="utf-8")
    except OSError as exc:
        return _fail(f"--out {out}: cannot write: {exc.strerror or exc}")
    return None


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from host.app import replay_bytes
    from host.ingest import CalibrationProfile

    from insboard.paths import PathError, check_input_file, check_output_file

    rec = Path(args.recording)
    raw_path = rec / "raw.bin"
    if not rec.is_dir() or not raw_path.exists():
        return _fail(f"{rec}: not a recording (no raw.bin)")
    out = Path(args.out) if args.out else rec / f"{args.kind}_calibration.json"
    try:           # the output is checked before the (long) pass over the recording
        check_input_file(raw_path, "recording")
        check_output_file(out, "--out")
        raw = raw_path.read_bytes()
    except PathError as exc:
        return _fail(str(exc))
    except OSError as exc:
        return _fail(f"{raw_path}: cannot read the recording: {exc.strerror or exc}")
    sink = _Collect()
    from insboard.stopping import stop_on_signals

    with stop_on_signals() as stop:
        print(f"calibrate: reading {len(raw)} bytes of {rec}", file=sys.stderr, flush=True)
        replay_bytes(raw, sink, stop=lambda: bool(stop))
    if stop:
        print(f"calibrate: stopped by signal {stop.signum}; nothing written to {out}",
              file=sys.stderr)
        return stop.exit_status
    if args.kind == "compass":
        from host.estimators.compass import CompassCalibration

        if len(sink.mag) < 10:
            return _fail(f"{rec}: only {len(sink.mag)} magnetometer samples (need >= 10)")
        mag = np.array(sink.mag)
        if len(sink.gyro) >= 10:
            # fit only samples taken while turning: static stretches put many points at one
            # heading and bias the circle/ellipse fit
            rate_dps = np.degrees(np.linalg.norm(np.array(sink.gyro), axis=1))
            turning = np.interp(sink.mag_t, sink.imu_t, rate_dps) > TURNING_DPS
            if turning.sum() >= 50:
                mag = mag[turning]
        try:
            cal = CompassCalibration.from_rotation(mag, source=str(rec))
        except (ValueError, np.linalg.LinAlgError) as exc:
            return _fail(f"{rec}: compass fit failed ({exc}); was the board turned through 360°?")
        if (err := _write(out, cal.to_json() + "\n")) is not None:
            return err
        print(f"hard iron {np.round(cal.hard_iron_apm, 3).tolist()} A/m, soft iron "
              f"{np.round(cal.soft_iron, 4).tolist()} ({len(mag)} of {len(sink.mag)} samples, "
              f"taken while turning) -> {out}")
        return 0
    if len(sink.gyro) < 100:
        return _fail(f"{rec}: only {len(sink.gyro)} IMU samples (need >= 100)")
    gyro_dps = np.degrees(np.array(sink.gyro))
    accel = np.array(sink.accel)
    if gyro_dps.std(axis=0).max() > STATIC_GYRO_STD_DPS or \
            accel.std(axis=0).max() > STATIC_ACCEL_STD_MPS2:
        print("insboard calibrate: warning: the recording does not look static "
              f"(gyro σ {gyro_dps.std(axis=0).round(3).tolist()} °/s, accel σ "
              f"{accel.std(axis=0).round(3).tolist()} m/s²)", file=sys.stderr)
    g = normal_gravity_mps2(float(np.median(sink.lat))) if sink.lat else 9.80665
    gyro_off = gyro_dps.mean(axis=0)
    accel_off = accel.mean(axis=0) - np.array([0.0, 0.0, -g])
    base: dict[str, Any] = {}
    if out.exists():
        try:
            base = json.loads(out.read_bytes().decode("utf-8"))
            CalibrationProfile.from_dict(base)
            if "compass" not in base and ("hard_iron_apm" in base or "soft_iron" in base):
                base = {"compass": base}          # a bare compass file: keep it nested
        except (ValueError, TypeError, AttributeError, OSError):
            return _fail(f"{out}: exists and is not a calibration profile (a JSON object)")
    base.update(gyro_offset_dps=[float(v) for v in gyro_off],
                accel_offset_mps2=[float(v) for v in accel_off])
    profile = CalibrationProfile.from_dict(base)
    if (err := _write(out, profile.to_json() + "\n")) is not None:
        return err
    print(f"gyro offsets {np.round(gyro_off, 4).tolist()} °/s, accel offsets "
          f"{np.round(accel_off, 4).tolist()} m/s² (g = {g:.5f}, {len(gyro_dps)} samples) -> {out}")
    return 0
