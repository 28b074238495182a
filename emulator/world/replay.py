"""Replay a recorded trajectory CSV as a truth trajectory (streamed in blocks).

Input CSV (header required): ``t_s, lat_deg, lon_deg, alt_m, roll_deg, pitch_deg, yaw_deg`` and
optionally ``gps_visible`` (1/0). Position is taken to local NED at the first row (a frame fixed to
the Earth), each coordinate and each (unwrapped) Euler angle is fitted with a cubic smoothing
spline (scipy ``make_smoothing_spline``; ``lam=None`` chooses the smoothing by GCV), and the spline
derivatives give velocity, acceleration and Euler rates on the 1 kHz grid, block by block; the
IMU truth follows as for scenarios (:func:`emulator.world.kinematics.assemble_table`). Time 0 is
the first row.
"""

from __future__ import annotations

import csv
import math
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from emulator.world import earth
from emulator.world.kinematics import assemble_table
from emulator.world.motion import GRID_RATE_HZ
from emulator.world.scenario import Environment
from emulator.world.stream import StreamingTrajectory

REQUIRED = ("t_s", "lat_deg", "lon_deg", "alt_m", "roll_deg", "pitch_deg", "yaw_deg")


class ReplayError(ValueError):
    """The trajectory CSV is malformed (message names the file, row or column)."""


def read_trajectory_csv(path: str | Path) -> dict[str, np.ndarray]:
    p = Path(path)
    try:
        with p.open(newline="") as fh:
            reader = csv.DictReader(fh)
            if reader.fieldnames is None:
                raise ReplayError(f"{p}: empty file")
            names = [n.strip() for n in reader.fieldnames]
            missing = [c for c in REQUIRED if c not in names]
            if missing:
                raise ReplayError(f"{p}: missing column(s) {', '.join(missing)}")
            cols: dict[str, list[float]] = {c: [] for c in names}
            for i, row in enumerate(reader, start=2):
                for raw_name, val in row.items():
                    try:
                        cols[raw_name.strip()].append(float(val))
                    except (TypeError, ValueError):
                        raise ReplayError(f"{p}: line {i}, column {raw_name.strip()}: not a number: {val!r}") from None
    except OSError as exc:
        raise ReplayError(f"{p}: cannot read: {exc.strerror}") from exc
    data = {k: np.asarray(v, dtype=float) for k, v in cols.items()}
    t = data["t_s"]
    if t.size < 8:
        raise ReplayError(f"{p}: need at least 8 rows, got {t.size}")
    if np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
        raise ReplayError(f"{p}: t_s must be finite and strictly increasing")
    return data


class ReplayMotion:
    """Smoothing splines through a recorded track, evaluated block by block (no state)."""

    def __init__(self, d: dict[str, np.ndarray], start_utc: datetime, environment: Environment | None,
                 name: str, lam: float | None, rate_hz: float) -> None:
        from scipy.interpolate import make_smoothing_spline

        t_raw = d["t_s"]
        self.t_in = t_raw - t_raw[0]
        self.rate_hz = float(rate_hz)
        self.n_rows = int(math.floor(self.t_in[-1] * rate_hz)) + 1
        self.start_utc, self.name = start_utc, name
        self.environment = environment if environment is not None else Environment()
        self.lat0, self.lon0 = math.radians(d["lat_deg"][0]), math.radians(d["lon_deg"][0])
        self.alt0 = float(d["alt_m"][0])
        pos_e_in = earth.geodetic_to_ecef(np.radians(d["lat_deg"]), np.radians(d["lon_deg"]), d["alt_m"])
        ned_in = earth.ecef_to_ned(pos_e_in, self.lat0, self.lon0, self.alt0)
        ang_in = np.unwrap(np.radians(np.stack([d["roll_deg"], d["pitch_deg"], d["yaw_deg"]], axis=-1)), axis=0)
        self.pos_sp = [make_smoothing_spline(self.t_in, ned_in[:, k], lam=lam) for k in range(3)]
        self.ang_sp = [make_smoothing_spline(self.t_in, ang_in[:, k], lam=lam) for k in range(3)]
        self.vel_sp = [sp.derivative(1) for sp in self.pos_sp]
        self.acc_sp = [sp.derivative(2) for sp in self.pos_sp]
        self.angd_sp = [sp.derivative(1) for sp in self.ang_sp]
        self.gps_in = d.get("gps_visible")

    def initial_state(self) -> None:
        return None

    def block(self, i0: int, i1: int, state: None):
        t = np.arange(i0, i1 + 1) / self.rate_hz
        pos, vel, acc, ang, angd = (np.stack([f(t) for f in fs], axis=-1) for fs in (
            self.pos_sp, self.vel_sp, self.acc_sp, self.ang_sp, self.angd_sp))
        lat0, lon0, alt0 = self.lat0, self.lon0, self.alt0
        c_en0 = earth.mat_en(lat0, lon0)
        pos_e = earth.ned_to_ecef(pos, lat0, lon0, alt0)
        vel_e, acc_e = vel @ c_en0.T, acc @ c_en0.T
        lat, lon, alt = earth.ecef_to_geodetic(pos_e)
        c_ne = np.swapaxes(earth.mat_en(lat, lon), -1, -2)
        vel_n = np.einsum("nij,nj->ni", c_ne, vel_e)
        w_en = earth.omega_en_n(lat, alt, vel_n)
        acc_n = np.einsum("nij,nj->ni", c_ne, acc_e) - np.cross(w_en, vel_n)   # d/dt of local NED comps
        gps = np.ones(t.size)
        if self.gps_in is not None:
            gps = (np.interp(t, self.t_in, self.gps_in) >= 0.5).astype(float)
        return assemble_table(lat, lon, alt, vel_n, acc_n, ang, angd, gps), None


def trajectory_from_csv(path: str | Path, *, start_utc: datetime | None = None,
                        environment: Environment | None = None, lam: float | None = None,
                        rate_hz: float = GRID_RATE_HZ) -> StreamingTrajectory:
    """A truth trajectory through the CSV's samples (smoothed by ``lam``, GCV if None)."""
    d = read_trajectory_csv(path)
    start = start_utc or datetime(2026, 6, 15, 12, 0, tzinfo=timezone.utc)
    return StreamingTrajectory(ReplayMotion(d, start, environment, Path(path).stem, lam, rate_hz))
