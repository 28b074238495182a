#!/usr/bin/env python3
"""A minimal loosely coupled INS/GPS host for the insboard board (numpy, pyserial and the
board's frame decoder ``protocol_spec.codec`` only).

    python3 examples/ins_gps_host.py PORT OUT
    insboard rehearse --host-cmd 'python3 examples/ins_gps_host.py {port} {out}'

How it reads the board (protocol_spec/PROTOCOL.md): ``imu_raw`` frames at 100 Hz carry the raw
gyro and accelerometer words (scale factors below, from the spec); ``gps_pps`` marks each GPS
epoch on the board clock; ``gps_bytes`` carries the receiver's output, of which this program uses
UBX NAV-SOL (ECEF position and velocity, with the receiver's accuracy estimates). Body axes:
x forward, y right, z down; ``t_us`` is a u32 microsecond clock (unwrapped here).

The filter: a strapdown INS in a local north-east-down frame fixed at the first fix (flat earth;
fine for a drive of a few km, the GPS updates absorb the rest), and a 15-state error Kalman filter
(position, velocity, attitude, accelerometer and gyro biases) updated with each fix's position
and velocity. The fix belongs to the pulse before it, so the INS state at the pulse time is the
one compared with it. It assumes the board starts at rest (roll, pitch and gyro biases from the
first seconds) and a vehicle that moves forward (heading from the first GPS course above
3 m/s; until then it filters the GPS alone). It writes 10 Hz rows in the estimates format
(docs/estimates.md) with its own position covariance and nav_mode.
"""

from __future__ import annotations

import math
import struct
import sys
from collections import deque

import numpy as np
import serial

from protocol_spec.codec import Decoder, Frame

GYRO_RPS_PER_LSB = math.radians(0.2439)      # ADIS16100 (spec imu_raw.gyro_*_raw)
ACCEL_MPS2_PER_LSB = 0.009576806640625       # LIS3LV02DQ, 1024 LSB/g (spec imu_raw.accel_*_raw)
G_MPS2 = 9.80665
WRAP_US = 1 << 32
A_M, E2 = 6378137.0, 6.69437999014e-3        # WGS-84
# noise densities: generic MEMS values, not the emulator's
ACCEL_NOISE, GYRO_NOISE = 0.2, 0.003          # m/s/√s, rad/√s
ACCEL_BIAS_RW, GYRO_BIAS_RW = 2e-3, 5e-5      # m/s²/√s, rad/s/√s
ALIGN_S, HEADING_SPEED_MPS, OUT_EVERY = 2.0, 3.0, 10


def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def mat_ne(pos_e):
    """ECEF → NED rotation at an ECEF point (latitude from an iterated Bowring-free formula)."""
    x, y, z = pos_e
    lon = math.atan2(y, x)
    p = math.hypot(x, y)
    lat = math.atan2(z, p * (1.0 - E2))
    for _ in range(5):
        n = A_M / math.sqrt(1.0 - E2 * math.sin(lat) ** 2)
        h = p / math.cos(lat) - n
        lat = math.atan2(z, p * (1.0 - E2 * n / (n + h)))
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    return np.array([[-sl * co, -sl * so, cl], [-so, co, 0.0], [-cl * co, -cl * so, -sl]])


class UbxNavSol:
    """Finds NAV-SOL messages (class 0x01, id 0x06) in the receiver's byte stream."""

    def __init__(self):
        self.buf = bytearray()

    def feed(self, data):
        self.buf += data
        out = []
        while True:
            i = self.buf.find(b"\xb5\x62")
            if i < 0:
                del self.buf[:-1]
                return out
            del self.buf[:i]
            if len(self.buf) < 6:
                return out
            length = struct.unpack_from("<H", self.buf, 4)[0]
            if len(self.buf) < 8 + length:
                return out
            msg = bytes(self.buf[:8 + length])
            ck_a = ck_b = 0
            for b in msg[2:6 + length]:
                ck_a = (ck_a + b) & 0xFF
                ck_b = (ck_b + ck_a) & 0xFF
            if (ck_a, ck_b) != (msg[-2], msg[-1]):
                del self.buf[:2]
                continue
            del self.buf[:8 + length]
            if msg[2:4] == b"\x01\x06" and length == 52:
                f = struct.unpack("<IihBBiiiIiiiIHBBI", msg[6:58])
                if f[3] >= 3 and f[4] & 0x01:               # 3-D fix, fix valid
                    out.append((np.array(f[5:8]) / 100.0, f[8] / 100.0,
                                np.array(f[9:12]) / 100.0, f[12] / 100.0))


class InsGps:
    def __init__(self):
        self.mode = 0                         # 0 aligning, 1 converging (GPS only), 2 navigating
        self.static_f, self.static_w = [], []
        self.t = None
        self.origin = None
        self.c_ne = None
        self.p = np.zeros(3)
        self.v = np.zeros(3)
        self.c_nb = np.eye(3)
        self.ba = np.zeros(3)
        self.bg = np.zeros(3)
        self.P = np.eye(15)
        self.history = deque(maxlen=300)      # (t, p, v): the state at a past pulse
        self.fixes_navigating = 0

    # -- INS ---------------------------------------------------------------------------------
    def imu(self, t, w_b, f_b):
        dt = 0.0 if self.t is None else t - self.t
        self.t = t
        if self.mode == 0 or (self.mode == 1 and not self.static_done()):
            self.static_f.append(f_b)
            self.static_w.append(w_b)
        if self.mode == 0 or not 0.0 < dt < 0.1:
            return
        if self.mode == 1:                    # no heading yet: constant-velocity model
            self.p = self.p + self.v * dt
            self._propagate(dt, np.zeros(3), ins=False)
        else:
            w = w_b - self.bg
            f = f_b - self.ba
            ang = w * dt
            th = np.linalg.norm(ang)
            k = skew(ang)
            rot = np.eye(3) + (math.sin(th) / th if th > 1e-12 else 1.0) * k + \
                ((1.0 - math.cos(th)) / th ** 2 if th > 1e-12 else 0.5) * (k @ k)
            self.c_nb = self.c_nb @ rot
            f_n = self.c_nb @ f
            acc = f_n + np.array([0.0, 0.0, G_MPS2])
            self.p = self.p + self.v * dt + 0.5 * acc * dt * dt
            self.v = self.v + acc * dt
            self._propagate(dt, f_n, ins=True)
        self.history.append((t, self.p.copy(), self.v.copy()))

    def static_done(self):
        return len(self.static_f) >= ALIGN_S * 100

    def _propagate(self, dt, f_n, ins):
        F = np.zeros((15, 15))
        F[0:3, 3:6] = np.eye(3)
        q = np.zeros(15)
        if ins:
            F[3:6, 6:9] = skew(f_n)
            F[3:6, 9:12] = -self.c_nb
            F[6:9, 12:15] = self.c_nb
            q[3:6], q[6:9] = ACCEL_NOISE ** 2, GYRO_NOISE ** 2
            q[9:12], q[12:15] = ACCEL_BIAS_RW ** 2, GYRO_BIAS_RW ** 2
        else:
            q[3:6] = 1.0                      # 1 m/s²: a car's manoeuvres, unmodelled
        phi = np.eye(15) + F * dt
        self.P = phi @ self.P @ phi.T + np.diag(q * dt)

    # -- GPS ---------------------------------------------------------------------------------
    def fix(self, t_pps, pos_e, pacc, vel_e, sacc):
        if self.origin is None:
            self.origin, self.c_ne = pos_e, mat_ne(pos_e)
        p_g = self.c_ne @ (pos_e - self.origin)
        v_g = self.c_ne @ vel_e
        if self.mode == 0:
            if not self.static_f:
                return
            f = np.mean(self.static_f, axis=0)
            roll, pitch = math.atan2(-f[1], -f[2]), math.atan2(f[0], math.hypot(f[1], f[2]))
            self.c_nb = euler_to_c_nb(roll, pitch, 0.0)
            self.p, self.v = p_g.copy(), v_g.copy()
            self.P = np.diag([pacc ** 2] * 3 + [sacc ** 2] * 3 + [0.02 ** 2] * 2 + [1.0]
                             + [0.1 ** 2] * 3 + [0.01 ** 2] * 3)
            self.mode = 1
            return
        if self.mode == 1:
            if self.static_done() and np.linalg.norm(self.static_w, axis=1).max() < 0.05:
                self.bg = np.mean(self.static_w, axis=0)        # at rest: the gyro biases
            if math.hypot(v_g[0], v_g[1]) > HEADING_SPEED_MPS:
                r, pch, _ = c_nb_to_euler(self.c_nb)
                self.c_nb = euler_to_c_nb(r, pch, math.atan2(v_g[1], v_g[0]))
                self.P[6:9, :] = self.P[:, 6:9] = 0.0
                self.P[6:9, 6:9] = np.diag([0.02 ** 2, 0.02 ** 2, 0.1 ** 2])
                self.mode = 2
        # the state at the pulse the fix refers to (nearest stored IMU step)
        past = min(self.history, key=lambda h: abs(h[0] - t_pps), default=(t_pps, self.p, self.v))
        z = np.concatenate([past[1] - p_g, past[2] - v_g])
        H = np.zeros((6, 15))
        H[0:3, 0:3] = H[3:6, 3:6] = np.eye(3)
        R = np.diag([max(pacc, 0.5) ** 2 / 3.0] * 3 + [max(sacc, 0.05) ** 2 / 3.0] * 3)
        S = H @ self.P @ H.T + R
        K = self.P @ H.T @ np.linalg.inv(S)
        dx = K @ z
        self.P = (np.eye(15) - K @ H) @ self.P
        self.P = 0.5 * (self.P + self.P.T)
        self.p = self.p - dx[0:3]
        self.v = self.v - dx[3:6]
        if self.mode == 2:
            self.c_nb = (np.eye(3) + skew(dx[6:9])) @ self.c_nb
            u, _, vt = np.linalg.svd(self.c_nb)
            self.c_nb = u @ vt
            self.ba = self.ba - dx[9:12]
            self.bg = self.bg - dx[12:15]
            self.fixes_navigating += 1
        self.history = deque(((t, p - dx[0:3], v - dx[3:6]) for t, p, v in self.history),
                             maxlen=300)

    def row(self):
        pos_e = self.origin + self.c_ne.T @ self.p
        roll, pitch, yaw = (math.degrees(a) for a in c_nb_to_euler(self.c_nb))
        c = self.P[0:3, 0:3]
        mode = 2 if self.mode == 2 and self.fixes_navigating >= 10 else min(self.mode, 1)
        vals = [self.t, *pos_e, *self.v, roll, pitch, yaw if self.mode == 2 else math.nan,
                c[0, 0], c[0, 1], c[0, 2], c[1, 1], c[1, 2], c[2, 2]]
        return ",".join(repr(float(x)) for x in vals) + f",{mode}\n"     # nan: no heading yet


def euler_to_c_nb(roll, pitch, yaw):
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([[cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy],
                     [cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy],
                     [-sp, sr * cp, cr * cp]])


def c_nb_to_euler(c):
    return (math.atan2(c[2, 1], c[2, 2]), -math.asin(max(-1.0, min(1.0, c[2, 0]))),
            math.atan2(c[1, 0], c[0, 0]))


HEADER = ("t_s,pos_x_e_m,pos_y_e_m,pos_z_e_m,vel_n_mps,vel_e_mps,vel_d_mps,roll_deg,pitch_deg,"
          "yaw_deg,cov_nn_m2,cov_ne_m2,cov_nd_m2,cov_ee_m2,cov_ed_m2,cov_dd_m2,nav_mode\n")


def main(port_url, out_path):
    port = serial.serial_for_url(port_url, baudrate=115200, timeout=0.05)
    decoder, ubx, nav = Decoder(), UbxNavSol(), InsGps()
    last_us, wraps, pps_t, n_imu = None, 0, None, 0
    with open(out_path, "w") as out:
        out.write(HEADER)
        while True:
            try:
                data = port.read(8192)
            except (serial.SerialException, OSError, KeyboardInterrupt):
                break
            for ev in decoder.feed(data):
                if not isinstance(ev, Frame):
                    continue
                if last_us is not None and ev.t_us < last_us - WRAP_US // 2:
                    wraps += 1
                last_us = ev.t_us
                t = (ev.t_us + wraps * WRAP_US) / 1e6
                if ev.name == "imu_raw":
                    f = ev.fields
                    w_b = np.array([f["gyro_x_raw"], f["gyro_y_raw"], f["gyro_z_raw"]]) * GYRO_RPS_PER_LSB
                    f_b = np.array([f["accel_x_raw"], f["accel_y_raw"], f["accel_z_raw"]]) * ACCEL_MPS2_PER_LSB
                    nav.imu(t, w_b, f_b)
                    n_imu += 1
                    if nav.mode > 0 and n_imu % OUT_EVERY == 0:
                        out.write(nav.row())
                elif ev.name == "gps_pps":
                    pps_t = t
                elif ev.name == "gps_bytes" and pps_t is not None:
                    for pos_e, pacc, vel_e, sacc in ubx.feed(ev.fields["data"]):
                        nav.fix(pps_t, pos_e, pacc, vel_e, sacc)
            out.flush()
    port.close()
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        print("usage: python3 examples/ins_gps_host.py PORT OUT", file=sys.stderr)
        sys.exit(2)
    sys.exit(main(sys.argv[1], sys.argv[2]))
