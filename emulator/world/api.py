"""What the world tells the rest of the emulator: the truth of the board's motion and place.

Conventions (fixed once here, as pyins does): frames e (ECEF, WGS-84), i (inertial), b (body =
the board's sensor axes: x forward, y right, z down), n (local NED, for display only). ``vec_a``
is a vector in frame a; ``mat_ab`` maps b-frame vectors to frame a. SI units, names carry them.
Time ``t_s`` is seconds since emulated power-on (t = 0 is the scenario's start, at its UTC
``start_utc``); the board clock reads the same time in microseconds.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from typing import Protocol

import numpy as np


@dataclass(frozen=True, slots=True)
class TruthSample:
    """The board's true state at ``t_s``."""

    t_s: float
    pos_e_m: np.ndarray         # (3,) ECEF position
    vel_e_mps: np.ndarray       # (3,) ECEF velocity
    mat_eb: np.ndarray          # (3, 3) body -> ECEF
    omega_ib_b_rps: np.ndarray  # (3,) inertial angular rate in body axes (what a gyro senses)
    f_b_mps2: np.ndarray        # (3,) specific force in body axes (what an accelerometer senses)
    lat_deg: float
    lon_deg: float
    alt_m: float                # height above the WGS-84 ellipsoid
    roll_deg: float             # attitude of b relative to local NED
    pitch_deg: float
    yaw_deg: float
    gps_visible: bool           # the segment lets the GPS antenna see the sky


class Trajectory(Protocol):
    """A truth trajectory, sampled internally at >= 1 kHz and interpolated between.

    Implemented by :class:`emulator.world.stream.StreamingTrajectory` (a scenario or a replayed
    CSV, made in bounded blocks as it is read; ``emulator.world.loader.load_trajectory(name_or_
    path)`` makes one) and by :class:`emulator.world.trajectory.GridTrajectory` (a whole grid in
    memory, for tools and tests). Both also offer ``rate_hz`` and ``grid_rows(j0, n)`` (the grid
    rows themselves, as the sensors and the truth writer read them); other implementations need
    only ``truth_at``. Reads come with times near the present: far back in time is recomputed.
    """

    start_utc: datetime
    duration_s: float

    def truth_at(self, t_s: float) -> TruthSample: ...
