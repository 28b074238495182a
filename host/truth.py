"""Reader for the emulator's truth files (docs/ARCHITECTURE.md "Truth file"), host side.

The host may not import the emulator, so this reads the documented CSV format itself:
``PATH`` — one row per 10 ms: ``t_s, pos_x_e_m, pos_y_e_m, pos_z_e_m, vel_x_e_mps, vel_y_e_mps,
vel_z_e_mps, roll_deg, pitch_deg, yaw_deg, lat_deg, lon_deg, alt_m, gps_visible``;
``<stem>_gps.csv`` — one row per GPS epoch: ``t_s, has_fix, fix_x_e_m, fix_y_e_m, fix_z_e_m,
err_x_e_m, err_y_e_m, err_z_e_m``. ``t_s`` is board time. Booleans may be 0/1 or true/false.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from itertools import islice
from pathlib import Path

import numpy as np

TRUTH_COLUMNS = ("t_s", "pos_x_e_m", "pos_y_e_m", "pos_z_e_m", "vel_x_e_mps", "vel_y_e_mps",
                 "vel_z_e_mps", "roll_deg", "pitch_deg", "yaw_deg", "lat_deg", "lon_deg", "alt_m",
                 "gps_visible")
GPS_COLUMNS = ("t_s", "has_fix", "fix_x_e_m", "fix_y_e_m", "fix_z_e_m", "err_x_e_m",
               "err_y_e_m", "err_z_e_m")
_BOOL = {"true": 1.0, "false": 0.0, "yes": 1.0, "no": 0.0, "": float("nan")}


@dataclass(frozen=True)
class Truth:
    t_s: np.ndarray
    pos_e_m: np.ndarray        # (N, 3)
    vel_e_mps: np.ndarray      # (N, 3)
    roll_deg: np.ndarray
    pitch_deg: np.ndarray
    yaw_deg: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    alt_m: np.ndarray
    gps_visible: np.ndarray    # bool


@dataclass(frozen=True)
class GpsTruth:
    t_s: np.ndarray
    has_fix: np.ndarray        # bool
    fix_e_m: np.ndarray        # (N, 3)
    err_e_m: np.ndarray        # (N, 3) fix minus truth


def _read_table(path: Path, required: tuple[str, ...]) -> dict[str, np.ndarray]:
    try:
        with path.open() as fh:
            first = fh.readline()
            header = [h.strip() for h in first.split(",")]
            missing = [c for c in required if c not in header] if first else []
            if first and not missing:
                try:                        # fast path: plain numbers, parsed as the file is read
                    with warnings.catch_warnings():     # a header only: the slow path says so
                        warnings.simplefilter("ignore", UserWarning)
                        data = np.loadtxt(fh, delimiter=",", dtype=float, ndmin=2)
                    if data.size and data.shape[1] == len(header):
                        return {h: data[:, i] for i, h in enumerate(header)}
                except ValueError:
                    pass
        lines = path.read_text().splitlines() if first else []
    except OSError as exc:
        raise ValueError(f"{path}: cannot read truth file: {exc}") from exc
    if not lines:
        raise ValueError(f"{path}: empty truth file")
    if missing:
        raise ValueError(f"{path}: missing column(s) {', '.join(missing)}")
    rows = []
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cells = [c.strip() for c in line.split(",")]
        if len(cells) != len(header):
            raise ValueError(f"{path}:{n}: expected {len(header)} values, got {len(cells)}")
        try:
            rows.append([_BOOL[c.lower()] if c.lower() in _BOOL else float(c) for c in cells])
        except ValueError as exc:
            raise ValueError(f"{path}:{n}: {exc}") from exc
    data = np.array(rows, dtype=float).reshape(-1, len(header))
    return {h: data[:, i] for i, h in enumerate(header)}


TRUTH_BLOCK_ROWS = 20_000


def _rows_needed(data: np.ndarray, t_col: int, vis_col: int, q: np.ndarray) -> np.ndarray:
    """Mask of the rows of a contiguous piece of the table that interpolation at the sorted
    times ``q`` reads (the two rows around each time inside the piece) and the rows on either
    side of each change of ``gps_visible``."""
    t = data[:, t_col]
    keep = np.zeros(len(t), bool)
    inside = q[(q >= t[0]) & (q < t[-1])]
    j = np.searchsorted(t, inside, side="right") - 1
    keep[j] = keep[j + 1] = True
    vis = data[:, vis_col] > 0.5
    change = np.flatnonzero(vis[1:] != vis[:-1])
    keep[change] = keep[change + 1] = True
    return keep


def _read_near(path: Path, q: np.ndarray) -> dict[str, np.ndarray] | None:
    """The truth table's rows needed at times ``q`` (see :func:`load_truth`), read in blocks of
    rows; None when the file is not plain numbers (the whole-table reader then decides)."""
    pieces = []
    try:
        with path.open() as fh:
            header = [h.strip() for h in fh.readline().split(",")]
            if any(c not in header for c in TRUTH_COLUMNS):
                return None
            t_col, vis_col = header.index("t_s"), header.index("gps_visible")
            carry: np.ndarray | None = None          # the previous block's last row (kept)
            while lines := list(islice(fh, TRUTH_BLOCK_ROWS)):
                data = np.loadtxt(lines, delimiter=",", dtype=float, ndmin=2)
                if not data.size:
                    continue
                if data.shape[1] != len(header):
                    return None
                if carry is not None:
                    data = np.vstack([carry, data])
                keep = _rows_needed(data, t_col, vis_col, q)
                keep[0] = True                           # the first row, or the carry
                pieces.append(data[:-1][keep[:-1]])
                carry = data[-1:]
    except (OSError, ValueError):
        return None
    if carry is None:
        return None
    data = np.concatenate(pieces + [carry])
    return {h: data[:, i] for i, h in enumerate(header)}


def load_truth(path: str | Path, near: np.ndarray | None = None) -> Truth:
    """Read the 100 Hz truth CSV; raises ValueError naming the file on bad content.

    ``near``: the only times the truth will be interpolated at (any order). Then only the rows
    that matter are kept — the two rows around each of those times, the first and the last row
    and the rows on either side of each change of ``gps_visible`` — read in blocks, so memory
    is ~2 rows per time rather than the whole table, while ``np.interp`` at those times, the
    span and the GPS outage intervals are exactly the whole table's (host/scoring.py)."""
    c = None
    if near is not None:
        q = np.unique(np.asarray(near, dtype=float))
        c = _read_near(Path(path), q[np.isfinite(q)])
    c = c if c is not None else _read_table(Path(path), TRUTH_COLUMNS)
    return Truth(t_s=c["t_s"],
                 pos_e_m=np.column_stack([c["pos_x_e_m"], c["pos_y_e_m"], c["pos_z_e_m"]]),
                 vel_e_mps=np.column_stack([c["vel_x_e_mps"], c["vel_y_e_mps"], c["vel_z_e_mps"]]),
                 roll_deg=c["roll_deg"], pitch_deg=c["pitch_deg"], yaw_deg=c["yaw_deg"],
                 lat_deg=c["lat_deg"], lon_deg=c["lon_deg"], alt_m=c["alt_m"],
                 gps_visible=c["gps_visible"] > 0.5)


def gps_truth_path(truth_path: str | Path) -> Path:
    """``<stem>_gps.csv`` next to the truth file."""
    p = Path(truth_path)
    return p.with_name(f"{p.stem}_gps.csv")


def load_gps_truth(path: str | Path) -> GpsTruth:
    c = _read_table(Path(path), GPS_COLUMNS)
    return GpsTruth(t_s=c["t_s"], has_fix=c["has_fix"] > 0.5,
                    fix_e_m=np.column_stack([c["fix_x_e_m"], c["fix_y_e_m"], c["fix_z_e_m"]]),
                    err_e_m=np.column_stack([c["err_x_e_m"], c["err_y_e_m"], c["err_z_e_m"]]))
