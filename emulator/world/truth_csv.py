"""Truth files written as virtual time advances (ARCHITECTURE.md, "Truth file").

``PATH`` (e.g. ``truth.csv``): one header line, then one row per 10 ms of virtual time:

====================  ======================================================================
t_s                   board time, s (the header ``t_us`` / 1e6; t = 0 at power-on)
pos_x/y/z_e_m         ECEF position, m (WGS-84)
vel_x/y/z_e_mps       ECEF velocity, m/s
roll/pitch/yaw_deg    attitude of the body (x fwd, y right, z down) w.r.t. local NED, degrees;
                      roll [-180, 180), pitch [-90, 90], yaw [0, 360)
lat_deg, lon_deg      geodetic latitude / longitude, degrees
alt_m                 height above the WGS-84 ellipsoid, m
gps_visible           1 if the antenna sees the sky, else 0
====================  ======================================================================

``<PATH stem>_gps.csv``: one row per GPS epoch: ``t_s, has_fix, fix_x_e_m, fix_y_e_m, fix_z_e_m,
err_x_e_m, err_y_e_m, err_z_e_m`` (``has_fix`` 1/0; the fix and error columns are ``nan`` when
there is no fix; error = fix - truth at the epoch). Plain CSV, ``.`` decimal point, no quoting,
``\\n`` line ends; positions with 4 decimals (0.1 mm), velocities 5, angles 6, lat/lon 9.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import IO

import numpy as np

from emulator.world.columns import C_ALT, C_GPS, C_LAT, C_ROLL, C_YAW

TRUTH_COLUMNS = ("t_s", "pos_x_e_m", "pos_y_e_m", "pos_z_e_m", "vel_x_e_mps", "vel_y_e_mps",
                 "vel_z_e_mps", "roll_deg", "pitch_deg", "yaw_deg", "lat_deg", "lon_deg", "alt_m",
                 "gps_visible")
GPS_COLUMNS = ("t_s", "has_fix", "fix_x_e_m", "fix_y_e_m", "fix_z_e_m", "err_x_e_m", "err_y_e_m",
               "err_z_e_m")
ROW_PERIOD_S = 0.01
_ROW = "%.2f,%.4f,%.4f,%.4f,%.5f,%.5f,%.5f,%.6f,%.6f,%.6f,%.9f,%.9f,%.4f,%d\n"


def gps_path_for(path: str | Path) -> Path:
    """``<PATH stem>_gps.csv`` next to PATH."""
    p = Path(path)
    return p.with_name(f"{p.stem}_gps.csv")


class TruthWriter:
    """Appends truth rows every 10 ms of virtual time, and GPS epoch rows.

    Call ``advance(t_s)`` as virtual time advances: it writes every row due at k * 10 ms <= t_s
    not yet written (rows are the trajectory's truth at exactly k * 10 ms). ``gps_epoch(...)``
    writes one row of the GPS file. ``close()`` flushes both files (also a context manager).
    """

    def __init__(self, path: str | Path, trajectory, gps_path: str | Path | None = None) -> None:
        self.path = Path(path)
        self.gps_path = Path(gps_path) if gps_path is not None else gps_path_for(self.path)
        self.trajectory = trajectory
        self._fh: IO[str] = self.path.open("w", newline="")
        self._gps_fh: IO[str] = self.gps_path.open("w", newline="")
        self._fh.write(",".join(TRUTH_COLUMNS) + "\n")
        self._gps_fh.write(",".join(GPS_COLUMNS) + "\n")
        self._next_k = 0
        self.rows_written = 0
        self.epochs_written = 0

    def advance(self, t_s: float) -> int:
        """Write all rows due up to ``t_s``; returns how many were written."""
        last_k = int(t_s / ROW_PERIOD_S + 1e-9)
        k0 = self._next_k
        n = last_k + 1 - k0
        if n <= 0:
            return 0
        rows = self._rows(k0, n)
        if rows is None:
            lines = []
            for k in range(k0, last_k + 1):
                s = self.trajectory.truth_at(k * ROW_PERIOD_S)
                p, v = s.pos_e_m, s.vel_e_mps
                lines.append(_ROW % (k * ROW_PERIOD_S, p[0], p[1], p[2], v[0], v[1], v[2], s.roll_deg,
                                     s.pitch_deg, s.yaw_deg, s.lat_deg, s.lon_deg, s.alt_m, s.gps_visible))
            self._fh.write("".join(lines))
        else:
            cols = np.empty((n, len(TRUTH_COLUMNS)))
            cols[:, 0] = np.arange(k0, last_k + 1) * ROW_PERIOD_S
            cols[:, 1:7] = rows[:, 0:6]
            cols[:, 7:10] = np.degrees(rows[:, C_ROLL:C_YAW + 1])
            cols[:, 10:13] = rows[:, C_LAT:C_ALT + 1]
            cols[:, 13] = rows[:, C_GPS] > 0.5
            self._fh.write((_ROW * n) % tuple(cols.ravel().tolist()))
        self._next_k = last_k + 1
        self.rows_written += n
        return n

    def _rows(self, k0: int, n: int):
        """Truth table rows at k * 10 ms, k = k0 .. k0 + n - 1, from a gridded trajectory
        (None for another kind: then ``truth_at`` per row)."""
        grid_rows = getattr(self.trajectory, "grid_rows", None)
        m = getattr(self.trajectory, "rate_hz", 0.0) * ROW_PERIOD_S
        if grid_rows is None or abs(m - round(m)) > 1e-9 or round(m) < 1:
            return None
        m = int(round(m))
        return grid_rows(k0 * m, (n - 1) * m + 1)[::m]

    def gps_epoch(self, t_s: float, has_fix: bool, fix_pos_e_m=None, fix_err_e_m=None) -> None:
        """One GPS epoch row (e.g. from an ``emulator.gps.api.GpsEpoch``)."""
        if has_fix and fix_pos_e_m is not None and fix_err_e_m is not None:
            f, e = fix_pos_e_m, fix_err_e_m
            tail = f"{f[0]:.4f},{f[1]:.4f},{f[2]:.4f},{e[0]:.4f},{e[1]:.4f},{e[2]:.4f}"
            flag = 1
        else:
            tail, flag = "nan,nan,nan,nan,nan,nan", 0
        self._gps_fh.write(f"{t_s:.6f},{flag},{tail}\n")
        self.epochs_written += 1

    def write_epoch(self, epoch) -> None:
        """Convenience: a ``GpsEpoch``."""
        self.gps_epoch(epoch.t_s, epoch.has_fix, epoch.fix_pos_e_m, epoch.fix_err_e_m)

    def flush(self) -> None:
        self._fh.flush()
        self._gps_fh.flush()

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()
        if not self._gps_fh.closed:
            self._gps_fh.close()

    def __enter__(self) -> "TruthWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _read(path: str | Path, columns: tuple[str, ...]) -> dict[str, np.ndarray]:
    with Path(path).open(newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None or tuple(h.strip() for h in header) != columns:
            raise ValueError(f"{path}: unexpected header {header!r}; expected {','.join(columns)}")
        rows = [[float(x) if x != "" else np.nan for x in r] for r in reader if r]
    data = np.array(rows, dtype=float).reshape(-1, len(columns))
    return {c: data[:, i] for i, c in enumerate(columns)}


def read_truth(path: str | Path) -> dict[str, np.ndarray]:
    """Column name -> array (pure csv + numpy)."""
    return _read(path, TRUTH_COLUMNS)


def read_gps_truth(path: str | Path) -> dict[str, np.ndarray]:
    """Column name -> array of the ``_gps.csv`` file (NaN where there was no fix)."""
    return _read(path, GPS_COLUMNS)
