"""The host's own WGS-84 geometry and gravity (the host may not import the emulator).

Frames: e = ECEF (WGS-84), n = local NED. ``mat_ne`` maps ECEF vectors to NED. Geodetic
conversions use pymap3d (vectorised); the per-step gravity is plain Python floats because the
INS calls it at 10 Hz in the hot path.
"""

from __future__ import annotations

import math

import numpy as np
import pymap3d

A_M = 6378137.0                      # WGS-84 semi-major axis
F = 1.0 / 298.257223563              # WGS-84 flattening
E2 = F * (2.0 - F)                   # first eccentricity squared
GM_M3PS2 = 3.986004418e14            # WGS-84 gravitational constant (incl. atmosphere)
J2 = 1.082627e-3                     # second zonal harmonic (WGS-84 / EGM)
OMEGA_IE_RPS = 7.292115e-5           # Earth rate (WGS-84; digest §5: "7.3e-5 rad/s")
_ELL = pymap3d.Ellipsoid.from_name("wgs84")


def gravity_e(x: float, y: float, z: float) -> tuple[float, float, float]:
    """Gravity (gravitation with J2 plus centrifugal) in ECEF at ECEF (x, y, z) m, in m/s^2.

    Groves, *Principles of GNSS, Inertial and Multisensor Navigation*, eq. 2.142 (J2 gravitation)
    plus the centrifugal term ω_ie²·(x, y, 0): this is what a gravity model gives (digest §5: keep
    the centrifugal part instead of dropping it). Agrees with Somigliana normal gravity to ~1e-5.
    """
    r2 = x * x + y * y + z * z
    r = r2 ** 0.5
    k = 1.5 * J2 * (A_M * A_M) / r2
    zr2 = 5.0 * z * z / r2
    c = -GM_M3PS2 / (r2 * r)
    w2 = OMEGA_IE_RPS * OMEGA_IE_RPS
    gx = c * x * (1.0 + k * (1.0 - zr2)) + w2 * x
    gy = c * y * (1.0 + k * (1.0 - zr2)) + w2 * y
    gz = c * z * (1.0 + k * (3.0 - zr2))
    return gx, gy, gz  # works on floats (hot path) and numpy arrays alike


def gravity_gradient_e(pos_e_m: np.ndarray) -> np.ndarray:
    """d(gravitation)/d(position) (3x3), point-mass term only: −(μ/r³)(I − 3 r̂ r̂ᵀ)."""
    r = float(np.linalg.norm(pos_e_m))
    u = pos_e_m / r
    return -(GM_M3PS2 / r ** 3) * (np.eye(3) - 3.0 * np.outer(u, u))


def geodetic_to_ecef(lat_deg, lon_deg, alt_m):
    """Geodetic (deg, deg, m above ellipsoid) → ECEF (m); arrays or scalars."""
    x, y, z = pymap3d.geodetic2ecef(lat_deg, lon_deg, alt_m, ell=_ELL, deg=True)
    return np.stack([np.asarray(x, float), np.asarray(y, float), np.asarray(z, float)], axis=-1)


def ecef_to_geodetic(pos_e_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ECEF (..., 3) → (lat_deg, lon_deg, alt_m), vectorised (pymap3d)."""
    p = np.asarray(pos_e_m, float)
    lat, lon, alt = pymap3d.ecef2geodetic(p[..., 0], p[..., 1], p[..., 2], ell=_ELL, deg=True)
    return np.asarray(lat, float), np.asarray(lon, float), np.asarray(alt, float)


def height_m(x: float, y: float, z: float) -> float:
    """Ellipsoidal height of one ECEF point [m], plain floats for the 1 Hz baro update (pymap3d's
    vectorised call costs ~0.25 ms). Bowring's latitude (1976) refined by one fixed-point step:
    sub-millimetre within ±10 km of the surface (checked against pymap3d in the tests)."""
    p = math.hypot(x, y)
    b = A_M * (1.0 - F)
    ep2 = E2 / (1.0 - E2)
    th = math.atan2(z * A_M, p * b)
    lat = math.atan2(z + ep2 * b * math.sin(th) ** 3, p - E2 * A_M * math.cos(th) ** 3)
    for _ in range(2):
        s = math.sin(lat)
        n = A_M / math.sqrt(1.0 - E2 * s * s)
        h = p / math.cos(lat) - n if abs(lat) < 1.0 else z / s - n * (1.0 - E2)
        lat = math.atan2(z, p * (1.0 - E2 * n / (n + h)))
    s = math.sin(lat)
    n = A_M / math.sqrt(1.0 - E2 * s * s)
    return p / math.cos(lat) - n if abs(lat) < 1.0 else z / s - n * (1.0 - E2)


def mat_ne(lat_deg, lon_deg) -> np.ndarray:
    """Rotation ECEF → NED at (lat, lon) in degrees; shape (..., 3, 3)."""
    la = np.radians(np.asarray(lat_deg, float))
    lo = np.radians(np.asarray(lon_deg, float))
    sl, cl, so, co = np.sin(la), np.cos(la), np.sin(lo), np.cos(lo)
    out = np.empty(la.shape + (3, 3))
    out[..., 0, 0] = -sl * co
    out[..., 0, 1] = -sl * so
    out[..., 0, 2] = cl
    out[..., 1, 0] = -so
    out[..., 1, 1] = co
    out[..., 1, 2] = 0.0
    out[..., 2, 0] = -cl * co
    out[..., 2, 1] = -cl * so
    out[..., 2, 2] = -sl
    return out


def euler_from_mat_nb(mat_nb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ZYX Euler angles (roll, pitch, yaw) in degrees of b relative to NED; (..., 3, 3) input.
    Yaw in [0, 360)."""
    c = np.asarray(mat_nb, float)
    roll = np.degrees(np.arctan2(c[..., 2, 1], c[..., 2, 2]))
    pitch = np.degrees(-np.arcsin(np.clip(c[..., 2, 0], -1.0, 1.0)))
    yaw = np.degrees(np.arctan2(c[..., 1, 0], c[..., 0, 0])) % 360.0
    return roll, pitch, yaw


def mat_nb_from_euler(roll_deg, pitch_deg, yaw_deg) -> np.ndarray:
    """Body → NED rotation from ZYX Euler angles in degrees (standard construction; the thesis's
    printed DCM [4.2] has wrong entries — digest §5 erratum)."""
    r, p, y = (np.radians(np.asarray(a, float)) for a in (roll_deg, pitch_deg, yaw_deg))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    out = np.empty(np.broadcast(r, p, y).shape + (3, 3))
    out[..., 0, 0] = cp * cy
    out[..., 0, 1] = sr * sp * cy - cr * sy
    out[..., 0, 2] = cr * sp * cy + sr * sy
    out[..., 1, 0] = cp * sy
    out[..., 1, 1] = sr * sp * sy + cr * cy
    out[..., 1, 2] = cr * sp * sy - sr * cy
    out[..., 2, 0] = -sp
    out[..., 2, 1] = sr * cp
    out[..., 2, 2] = cr * cp
    return out
