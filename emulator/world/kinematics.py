"""From geodetic position, NED velocity/acceleration and Euler angles/rates to the truth table.

* attitude C_nb = Rz(yaw) Ry(pitch) Rx(roll); mat_eb = C_en C_nb;
* gyro truth omega_ib_b = omega_nb_b(Euler rates) + C_bn (omega_ie_n + omega_en_n);
* accelerometer truth f_b = C_bn (dv_n/dt + (2 omega_ie_n + omega_en_n) x v_n - g_n)
  (Groves 2013, eqs. 5.46 and 5.54; g = normal gravity incl. centrifugal, :mod:`earth`).

Shared by scenarios (:mod:`emulator.world.motion`) and trajectory replay (:mod:`replay`).
"""

from __future__ import annotations

import numpy as np

from emulator.world import earth
from emulator.world.columns import C_ALT, C_GPS, C_LAT, C_LON, C_ROLL, C_YAW, N_COLS


def euler_to_mat_nb(roll, pitch, yaw) -> np.ndarray:
    """C_nb = Rz(yaw) Ry(pitch) Rx(roll), (n, 3, 3) (standard aerospace sequence)."""
    sr, cr = np.sin(roll), np.cos(roll)
    sp, cp = np.sin(pitch), np.cos(pitch)
    sy, cy = np.sin(yaw), np.cos(yaw)
    return np.stack([
        np.stack([cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy], axis=-1),
        np.stack([cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy], axis=-1),
        np.stack([-sp, sr * cp, cr * cp], axis=-1),
    ], axis=-2)


def euler_rates_to_omega_nb_b(roll, pitch, rolld, pitchd, yawd) -> np.ndarray:
    sr, cr = np.sin(roll), np.cos(roll)
    sp, cp = np.sin(pitch), np.cos(pitch)
    return np.stack([rolld - yawd * sp, pitchd * cr + yawd * sr * cp, -pitchd * sr + yawd * cr * cp], axis=-1)


def assemble_table(lat, lon, alt, vel_n, acc_n, euler, euler_rates, gps) -> np.ndarray:
    """The truth table from geodetic position, NED velocity and its derivative, Euler angles and
    their rates (each (n, 3): roll, pitch, yaw) and GPS visibility.

    Written out component by component (the block hot path: no (n, 3, 3) temporaries); the table
    is column-major (each column contiguous), rows are still ``table[i]``."""
    n = lat.size
    tab = np.empty((n, N_COLS), order="F")
    vn, ve, vd = vel_n[:, 0], vel_n[:, 1], vel_n[:, 2]
    sl, cl = np.sin(lat), np.cos(lat)
    so, co = np.sin(lon), np.cos(lon)
    s2 = sl * sl
    w = np.sqrt(1.0 - earth.E2 * s2)
    re = earth.A_M / w
    rn = re * ((1.0 - earth.E2) / (w * w))
    re_h, rn_h = re + alt, rn + alt
    # position and velocity in ECEF (earth.geodetic_to_ecef, mat_en @ v_n)
    slco, slso, clco, clso = sl * co, sl * so, cl * co, cl * so
    tab[:, 0] = re_h * clco
    tab[:, 1] = re_h * clso
    tab[:, 2] = (re * (1.0 - earth.E2) + alt) * sl
    tab[:, 3] = -slco * vn - so * ve - clco * vd
    tab[:, 4] = -slso * vn + co * ve - clso * vd
    tab[:, 5] = cl * vn - sl * vd
    # Earth and transport rates in NED (earth.omega_ie_n, omega_en_n), gravity along down
    wie_n, wie_d = earth.OMEGA_IE_RPS * cl, -earth.OMEGA_IE_RPS * sl
    wen_n, wen_e = ve / re_h, -vn / rn_h
    wen_d = -wen_n * (sl / cl)
    gm = earth.normal_gravity_mps2(lat, alt)
    a2n, a2e, a2d = 2.0 * wie_n + wen_n, wen_e, 2.0 * wie_d + wen_d      # 2 w_ie + w_en
    fn = acc_n[:, 0] + (a2e * vd - a2d * ve)
    fe = acc_n[:, 1] + (a2d * vn - a2n * vd)
    fd = acc_n[:, 2] + (a2n * ve - a2e * vn) - gm
    wn, we, wd = wie_n + wen_n, wen_e, wie_d + wen_d                     # w_ie + w_en
    # attitude C_nb (euler_to_mat_nb, written out) and the body-frame IMU truth
    roll, pitch, yaw = euler[:, 0], euler[:, 1], euler[:, 2]
    sr, cr = np.sin(roll), np.cos(roll)
    sp, cp = np.sin(pitch), np.cos(pitch)
    sy, cy = np.sin(yaw), np.cos(yaw)
    srsp, crsp = sr * sp, cr * sp
    c = ((cp * cy, srsp * cy - cr * sy, crsp * cy + sr * sy),
         (cp * sy, srsp * sy + cr * cy, crsp * sy - sr * cy),
         (-sp, sr * cp, cr * cp))
    rolld, pitchd, yawd = euler_rates[:, 0], euler_rates[:, 1], euler_rates[:, 2]
    tab[:, 15] = (rolld - yawd * sp) + (c[0][0] * wn + c[1][0] * we + c[2][0] * wd)
    tab[:, 16] = (pitchd * cr + yawd * sr * cp) + (c[0][1] * wn + c[1][1] * we + c[2][1] * wd)
    tab[:, 17] = (-pitchd * sr + yawd * cr * cp) + (c[0][2] * wn + c[1][2] * we + c[2][2] * wd)
    for j in range(3):
        tab[:, 18 + j] = c[0][j] * fn + c[1][j] * fe + c[2][j] * fd
    # mat_eb = C_en C_nb (C_en rows: [-sl co, -so, -cl co], [-sl so, co, -cl so], [cl, 0, -sl])
    for j in range(3):
        tab[:, 6 + j] = -slco * c[0][j] - so * c[1][j] - clco * c[2][j]
        tab[:, 9 + j] = -slso * c[0][j] + co * c[1][j] - clso * c[2][j]
        tab[:, 12 + j] = cl * c[0][j] - sl * c[2][j]
    tab[:, C_LAT] = np.degrees(lat)
    tab[:, C_LON] = np.degrees(lon)
    tab[:, C_ALT] = alt
    tab[:, C_ROLL] = roll              # canonicalised by the trajectory
    tab[:, C_ROLL + 1] = pitch
    tab[:, C_YAW] = yaw
    tab[:, C_GPS] = gps
    return tab
