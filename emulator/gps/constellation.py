"""A synthetic GPS constellation: a Walker delta pattern, in ECEF, flown from broadcast ephemerides.

Orbits follow the nominal GPS design (IS-GPS-200 / the GPS SPS Performance Standard): 6 planes,
55 deg inclination, semi-major axis 26 559.7 km, i.e. a period of half a sidereal day
(n = sqrt(mu / a^3), mu = 3.986005e14 m^3/s^2 as in IS-GPS-200). The Walker pattern places
each satellite's node and mean argument of latitude; the satellite then moves exactly as its
quantised broadcast ephemeris says (emulator/gps/ephemeris.py: small eccentricity, harmonic
corrections, IS-GPS-200 Table 20-IV), so a host that decodes the broadcast ephemeris computes
the same positions, and the satellite clocks follow their broadcast clock terms.

Time argument: ``gps_s``, seconds of GPS time since the GPS epoch (1980-01-06). The Earth's
rotation angle is ``OMEGA_E_RPS * gps_s`` (the orientation at the GPS epoch is a fixed
convention of this model, not the real sidereal time).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from emulator.gps.ephemeris import ConstellationEphemerides

MU_M3PS2 = 3.986005e14            # IS-GPS-200 Earth gravitational parameter
OMEGA_E_RPS = 7.2921151467e-5     # IS-GPS-200 / WGS-84 Earth rotation rate
C_MPS = 299_792_458.0             # speed of light (IS-GPS-200)
SEMI_MAJOR_AXIS_M = 26_559_700.0  # nominal GPS orbit (digest: half a sidereal day)
INCLINATION_DEG = 55.0


@dataclass(frozen=True)
class WalkerConstellation:
    """Walker delta pattern ``inclination: total/planes/phasing``; PRNs 1..total."""

    planes: int = 6
    per_plane: int = 4
    phasing: int = 2
    inclination_deg: float = INCLINATION_DEG
    semi_major_axis_m: float = SEMI_MAJOR_AXIS_M
    raan0_deg: float = 0.0
    arg_lat0_deg: float = 0.0

    def __post_init__(self) -> None:
        if self.planes < 1 or self.per_plane < 1:
            raise ValueError("a constellation needs at least one plane and one satellite per plane")
        if not 0 <= self.phasing < self.planes:
            raise ValueError(f"Walker phasing must be in 0..{self.planes - 1}, got {self.phasing}")
        if self.semi_major_axis_m <= 6.4e6:
            raise ValueError("semi-major axis must be above the Earth's surface")
        total = self.planes * self.per_plane
        plane = np.repeat(np.arange(self.planes), self.per_plane)
        slot = np.tile(np.arange(self.per_plane), self.planes)
        raan = math.radians(self.raan0_deg) + plane * (2 * math.pi / self.planes)
        u0 = (math.radians(self.arg_lat0_deg) + slot * (2 * math.pi / self.per_plane)
              + plane * (2 * math.pi * self.phasing / total))
        inc = math.radians(self.inclination_deg)
        object.__setattr__(self, "ephemerides", ConstellationEphemerides(
            np.arange(1, total + 1), raan, u0, inc, self.semi_major_axis_m))

    @property
    def count(self) -> int:
        return self.planes * self.per_plane

    @property
    def prns(self) -> np.ndarray:
        return np.arange(1, self.count + 1)

    @property
    def mean_motion_rps(self) -> float:
        """Mean motion of the broadcast orbits, sqrt(mu / A^3) + delta n (common to all)."""
        return float(self.ephemerides.mean_motion_rps[0])

    def state_e(self, gps_s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """ECEF positions and velocities ``(n, 3)`` of every satellite at ``gps_s``.

        ``gps_s`` may be a scalar (all satellites at one time) or an ``(n,)`` array (one time per
        satellite, e.g. each signal's transmission time). Velocity is relative to the rotating
        Earth (IS-GPS-200 Table 20-IV rates).
        """
        pos, vel, _clk, _rate = self.ephemerides.state(gps_s)
        return pos, vel

    def clock_state(self, gps_s: np.ndarray | float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities, satellite L1 clock offsets [s] and rates [s/s] at ``gps_s``."""
        return self.ephemerides.state(gps_s)


def row_norms(x: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(x, axis=1)`` of a real (n, 3) array, without its argument handling:
    numpy computes exactly ``sqrt(add.reduce(x * x, axis=1))`` for it (the same values)."""
    return np.sqrt(np.add.reduce(x * x, axis=1))


def sagnac_rotate(vec_e: np.ndarray, flight_s: np.ndarray) -> np.ndarray:
    """Express ECEF vectors of the transmission time in the ECEF frame of the reception time:
    rotate each row about z by -omega_e * flight time (the Earth turned meanwhile)."""
    ang = OMEGA_E_RPS * np.asarray(flight_s, dtype=float)
    c, s = np.cos(ang), np.sin(ang)
    out = np.empty_like(vec_e)
    out[:, 0] = c * vec_e[:, 0] + s * vec_e[:, 1]
    out[:, 1] = -s * vec_e[:, 0] + c * vec_e[:, 1]
    out[:, 2] = vec_e[:, 2]
    return out


@dataclass(frozen=True, slots=True)
class SignalGeometry:
    """Light-time-corrected geometry of each satellite's signal received at ``rx_gps_s``."""

    tx_gps_s: np.ndarray        # (n,) transmission time
    sat_pos_tx_e_m: np.ndarray  # (n, 3) position at tx, ECEF of tx time (what an ephemeris gives)
    sat_vel_tx_e_mps: np.ndarray
    sat_pos_e_m: np.ndarray     # (n, 3) same position in the ECEF frame of the reception time
    sat_vel_e_mps: np.ndarray
    range_m: np.ndarray         # (n,) geometric range |sat_pos_e_m - receiver|
    los_e: np.ndarray           # (n, 3) unit vectors receiver -> satellite
    range_rate_mps: np.ndarray  # (n,) d(range)/dt = los . (v_sat - v_rx)
    sat_clock_s: np.ndarray     # (n,) satellite L1 clock offset at tx (broadcast clock terms)
    sat_clock_rate: np.ndarray  # (n,) its rate [s/s]


def signal_geometry(constellation: WalkerConstellation, rx_gps_s: float, pos_e_m: np.ndarray,
                    vel_e_mps: np.ndarray, iterations: int = 2) -> SignalGeometry:
    """Solve the light-time equation tau = |R3(w tau) r_sat(t - tau) - r_rx| / c for every
    satellite and return the geometry. The start (the instantaneous range) is off by ~2e-7 s;
    each iteration shrinks the error by ~v/c (3e-6), so after two iterations the
    remaining inconsistency is < 1e-12 s (nanometres of range)."""
    pos_tx, _ = constellation.state_e(rx_gps_s)
    tau = row_norms(pos_tx - pos_e_m) / C_MPS
    for k in range(iterations):
        tx = rx_gps_s - tau
        pos_tx, vel_tx, clk, clk_rate = constellation.clock_state(tx)
        pos_rx = sagnac_rotate(pos_tx, tau)
        if k < iterations - 1:
            tau = row_norms(pos_rx - pos_e_m) / C_MPS
    vel_rx = sagnac_rotate(vel_tx, tau)
    diff = pos_rx - pos_e_m
    rng_m = row_norms(diff)
    los = diff / rng_m[:, None]
    rate = np.einsum("ij,ij->i", los, vel_rx - vel_e_mps)
    return SignalGeometry(tx, pos_tx, vel_tx, pos_rx, vel_rx, rng_m, los, rate, clk, clk_rate)


def enu_matrix(lat_deg: float, lon_deg: float) -> np.ndarray:
    """Rows: east, north, up unit vectors in ECEF at geodetic ``lat_deg``, ``lon_deg``."""
    la, lo = math.radians(lat_deg), math.radians(lon_deg)
    sla, cla, slo, clo = math.sin(la), math.cos(la), math.sin(lo), math.cos(lo)
    return np.array([[-slo, clo, 0.0],
                     [-sla * clo, -sla * slo, cla],
                     [cla * clo, cla * slo, sla]])


def elevation_azimuth_deg(los_e: np.ndarray, mat_enu_e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Elevation and azimuth (0..360, clockwise from north) of unit line-of-sight vectors."""
    enu = los_e @ mat_enu_e.T
    el = np.degrees(np.arcsin(np.clip(enu[:, 2], -1.0, 1.0)))
    az = np.degrees(np.arctan2(enu[:, 0], enu[:, 1])) % 360.0
    return el, az
