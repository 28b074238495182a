"""The truth table's column layout and the canonical Euler-angle ranges.

A truth table row (one grid time): ECEF position, ECEF velocity, ``mat_eb`` (row-major), the gyro
truth ``omega_ib_b``, the accelerometer truth ``f_b``, geodetic latitude/longitude (degrees),
height, roll/pitch/yaw (radians, canonical ranges) and GPS sky visibility (1/0).
"""

from __future__ import annotations

import math

import numpy as np

C_POS, C_VEL, C_MAT, C_OMEGA, C_F = slice(0, 3), slice(3, 6), slice(6, 15), slice(15, 18), slice(18, 21)
C_LAT, C_LON, C_ALT, C_ROLL, C_PITCH, C_YAW, C_GPS = 21, 22, 23, 24, 25, 26, 27
N_COLS = 28
_TWO_PI = 2.0 * math.pi
_HALF_PI = 0.5 * math.pi


def canonical_euler_deg(roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
    """Euler angles (rad, any range) -> degrees with roll in [-180, 180), pitch in [-90, 90],
    yaw in [0, 360) for the same rotation."""
    pitch = (pitch + math.pi) % _TWO_PI - math.pi
    if pitch > math.pi / 2 or pitch < -math.pi / 2:
        pitch = math.copysign(math.pi, pitch) - pitch
        roll += math.pi
        yaw += math.pi
    roll = (roll + math.pi) % _TWO_PI - math.pi
    yaw %= _TWO_PI
    if yaw >= _TWO_PI:          # -tiny % 2 pi rounds to 2 pi
        yaw = 0.0
    if roll >= math.pi:
        roll = -math.pi
    return math.degrees(roll), math.degrees(pitch), math.degrees(yaw)


def canonical_euler_rad(roll, pitch, yaw):
    """Vectorised :func:`canonical_euler_deg` in radians."""
    pitch = (pitch + math.pi) % _TWO_PI - math.pi
    flip = (pitch > _HALF_PI) | (pitch < -_HALF_PI)
    pitch = np.where(flip, np.copysign(math.pi, pitch) - pitch, pitch)
    roll = (roll + flip * math.pi + math.pi) % _TWO_PI - math.pi
    yaw = (yaw + flip * math.pi) % _TWO_PI
    yaw[yaw >= _TWO_PI] = 0.0
    roll[roll >= math.pi] = -math.pi
    return roll, pitch, yaw
