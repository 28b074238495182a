"""Synthetic board streams for the host-app tests and benchmarks (bytes made with the real codec
Encoder, GPS output made with pynmeagps/pyubx2). Not a test module (no ``test_`` prefix)."""

from __future__ import annotations

import math
from datetime import datetime, timedelta, timezone

import numpy as np
import pymap3d
from pynmeagps import NMEAMessage
from pyubx2 import UBXMessage

from protocol_spec.codec import Encoder

START_UTC = datetime(2026, 6, 1, 12, 0, 0, tzinfo=timezone.utc)
GPS_EPOCH = datetime(1980, 1, 6, tzinfo=timezone.utc)
LEAP_S = 18
LAT0, LON0, H0 = 51.05, 3.72, 50.0


def nmea_sentence(body: str) -> bytes:
    """``$body*CS\\r\\n`` with the XOR checksum."""
    cs = 0
    for ch in body.encode():
        cs ^= ch
    return f"${body}*{cs:02X}\r\n".encode()


def gps_epoch_bytes(utc: datetime, lat: float, lon: float, alt_m: float,
                    vel_enu_mps: tuple[float, float, float] = (0.0, 0.0, 0.0), *,
                    fix: bool = True, ubx: bool = True, nmea: bool = True,
                    p_acc_m: float = 5.0, s_acc_mps: float = 0.1,
                    gst_sigma_ned_m: tuple[float, float, float] | None = None) -> bytes:
    """One receiver epoch: GGA, RMC, VTG, GSA, GSV (+ GST with ``gst_sigma_ned_m``) (NMEA) then
    UBX NAV-SOL."""
    out = b""
    t = utc.time().replace(tzinfo=None)
    e, n, u = vel_enu_mps
    speed = math.hypot(e, n)
    course = math.degrees(math.atan2(e, n)) % 360.0
    sep = 47.0
    if nmea:
        out += NMEAMessage("GP", "GGA", 0, time=t, lat=lat, NS="N" if lat >= 0 else "S",
                           lon=lon, EW="E" if lon >= 0 else "W", quality=1 if fix else 0,
                           numSV=8 if fix else 0, HDOP=1.1 if fix else "",
                           alt=round(alt_m - sep, 3) if fix else "", altUnit="M",
                           sep=sep, sepUnit="M", diffAge="", diffStation="").serialize()
        out += NMEAMessage("GP", "RMC", 0, time=t, status="A" if fix else "V", lat=lat,
                           NS="N" if lat >= 0 else "S", lon=lon, EW="E" if lon >= 0 else "W",
                           spd=round(speed / (1852 / 3600), 4), cog=round(course, 3),
                           date=utc.date(), mv="", mvEW="", posMode="A").serialize()
        out += NMEAMessage("GP", "VTG", 0, cogt=round(course, 3), cogtUnit="T", cogm="",
                           cogmUnit="M", sogn=round(speed / (1852 / 3600), 4), sognUnit="N",
                           sogk=round(speed * 3.6, 4), sogkUnit="K", posMode="A").serialize()
        out += nmea_sentence("GPGSA,A,3,01,02,03,04,05,06,07,08,,,,,1.8,1.1,1.4")
        out += nmea_sentence("GPGSV,2,1,08,01,40,083,46,02,17,308,41,03,07,344,39,04,22,228,45")
        if gst_sigma_ned_m is not None:
            sn, se, sd = gst_sigma_ned_m
            out += NMEAMessage("GP", "GST", 0, time=t, rangeRms=0.8, stdMajor=max(sn, se),
                               stdMinor=min(sn, se), orient=0.0 if sn >= se else 90.0,
                               stdLat=sn, stdLong=se, stdAlt=sd).serialize()
    if ubx:
        x, y, z = pymap3d.geodetic2ecef(lat, lon, alt_m)
        vx, vy, vz = pymap3d.enu2uvw(e, n, u, lat, lon)
        gps = utc + timedelta(seconds=LEAP_S) - GPS_EPOCH
        week = gps.days // 7
        tow_ms = int(round((gps - timedelta(weeks=week)).total_seconds() * 1000))
        out += UBXMessage("NAV", "NAV-SOL", 0, iTOW=tow_ms, fTOW=0, week=week,
                          gpsFix=3 if fix else 0, gpsfixOK=1 if fix else 0,
                          ecefX=int(round(x * 100)), ecefY=int(round(y * 100)),
                          ecefZ=int(round(z * 100)), pAcc=int(round(p_acc_m * 100)),
                          ecefVX=int(round(vx * 100)), ecefVY=int(round(vy * 100)),
                          ecefVZ=int(round(vz * 100)), sAcc=int(round(s_acc_mps * 100)),
                          pDOP=1.8, numSV=8 if fix else 0).serialize()
    return out


def truth_geodetic(east_m: float) -> tuple[float, float, float]:
    """The synthetic drive: due east along the parallel LAT0 at height H0."""
    return LAT0, LON0 + math.degrees(east_m / (6378137.0 * math.cos(math.radians(LAT0)))), H0


def write_truth(path, duration_s: float, *, speed_mps: float = 10.0, t0_s: float = 1.0,
                gps_log: list | None = None) -> None:
    """Truth CSVs (ARCHITECTURE.md format) of :func:`synthetic_stream`'s drive."""
    from pathlib import Path

    path = Path(path)
    lines = ["t_s,pos_x_e_m,pos_y_e_m,pos_z_e_m,vel_x_e_mps,vel_y_e_mps,vel_z_e_mps,roll_deg,"
             "pitch_deg,yaw_deg,lat_deg,lon_deg,alt_m,gps_visible"]
    for i in range(int(duration_s * 100) + 1):
        t = t0_s + i * 0.01
        lat, lon, h = truth_geodetic(speed_mps * (t - t0_s))
        x, y, z = pymap3d.geodetic2ecef(lat, lon, h)
        vx, vy, vz = pymap3d.enu2uvw(speed_mps, 0.0, 0.0, lat, lon)
        lines.append(f"{t:.3f},{x:.4f},{y:.4f},{z:.4f},{vx:.5f},{vy:.5f},{vz:.5f},0,0,90,"
                     f"{lat:.9f},{lon:.9f},{h:.4f},1")
    path.write_text("\n".join(lines) + "\n")
    g = ["t_s,has_fix,fix_x_e_m,fix_y_e_m,fix_z_e_m,err_x_e_m,err_y_e_m,err_z_e_m"]
    for t, fix, tru in gps_log or []:
        e = fix - tru
        g.append(f"{t:.3f},1,{fix[0]:.4f},{fix[1]:.4f},{fix[2]:.4f},{e[0]:.4f},{e[1]:.4f},{e[2]:.4f}")
    path.with_name(f"{path.stem}_gps.csv").write_text("\n".join(g) + "\n")


def chunks(data: bytes, size: int = 64) -> list[bytes]:
    return [data[i:i + size] for i in range(0, len(data), size)]


def synthetic_stream(duration_s: float, *, imu_hz: int = 100, speed_mps: float = 10.0,
                     seed: int = 1, gps_delay_s: float = 0.05, t0_us: int = 1_000_000,
                     first_utc: datetime = START_UTC, gps_noise_m: float = 0.0,
                     gps_log: list | None = None) -> bytes:
    """Bytes of a board driving east at constant speed, level: imu_raw + adc_raw at imu_hz,
    air_data at ~9 Hz, gps_pps + gps_bytes (≤ 64-byte chunks at 9600 Bd) at 1 Hz, status at 1 Hz."""
    rng = np.random.default_rng(seed)
    enc = Encoder()
    parts: list[bytes] = [enc.encode("hello", {
        "protocol_version": 1, "fw_major": 0, "fw_minor": 1, "fw_patch": 0, "board_rev": 1,
        "reset_cause": 0, "selftest": 0x1FF, "imu_rate_hz": imu_hz, "adc_rate_hz": imu_hz,
        "status_rate_hz": 1, "stream_mask": 0x3F, "gps_baud": 9600}, t_us=t0_us)]
    n = int(duration_s * imu_hz)
    dt_us = 1_000_000 // imu_hz
    gyro = rng.normal(0, 2, (n, 3)).round().astype(int)
    acc = np.column_stack([rng.normal(0, 3, n), rng.normal(0, 3, n),
                           rng.normal(-1024, 3, n)]).round().astype(int)
    imu_id = 0x02
    adc_id = 0x03
    pending: list[tuple[int, bytes]] = []      # (t_us, frame) for GPS, merged in time order
    for k in range(1, int(duration_s)):
        t_pps = t0_us + k * 1_000_000
        pending.append((t_pps, b"pps"))
        utc = first_utc + timedelta(seconds=k)
        lat, lon, h = truth_geodetic(speed_mps * k)
        noise = rng.normal(0.0, gps_noise_m, 3) if gps_noise_m > 0 else np.zeros(3)
        x, y, z = pymap3d.enu2ecef(noise[0], noise[1], noise[2], lat, lon, h)
        flat, flon, fh = pymap3d.ecef2geodetic(x, y, z)
        if gps_log is not None:
            gps_log.append((t_pps / 1e6, np.array([x, y, z]),
                            np.array(pymap3d.geodetic2ecef(lat, lon, h))))
        data = gps_epoch_bytes(utc, float(flat), float(flon), float(fh), (speed_mps, 0.0, 0.0))
        t_byte = t_pps + int(gps_delay_s * 1e6)
        for c in chunks(data):
            t_byte += int(len(c) * 1e7 / 9600)
            pending.append((t_byte, c))
    pending.sort(key=lambda p: p[0])
    pi = 0
    for i in range(n):
        t = t0_us + i * dt_us
        while pi < len(pending) and pending[pi][0] <= t:
            tp, payload = pending[pi]
            if payload == b"pps":
                parts.append(enc.encode("gps_pps", {"pulse_count": pi}, t_us=tp))
            else:
                parts.append(enc.encode("gps_bytes", {"data": payload}, t_us=tp))
            pi += 1
        g, a = gyro[i], acc[i]
        parts.append(enc.encode_id(imu_id, (int(g[0]), int(g[1]), int(g[2]), int(a[0]),
                                            int(a[1]), int(a[2]), 0, 1, 2), t))
        parts.append(enc.encode_id(adc_id, (2800, 2048, 3100, 0), t))
        if i % 11 == 0:
            parts.append(enc.encode("air_data", {"pressure_raw": 4 * 100725,
                                                 "pressure_temp_raw": 400}, t_us=t))
        if i % imu_hz == 0:
            parts.append(enc.encode("status", {
                "uptime_ms": t // 1000, "rail_5v_mv": 5000, "rail_9v_mv": 9000, "state": 1,
                "selftest": 0x1FF, "spi_faults": 0, "spi_empty_reads": 0, "uart1_overruns": 0,
                "uart2_overruns": 0, "cmd_rejected": 0, "sched_overruns": 0, "adc_clips": 0,
                "frames_dropped_tx": 0, "gps_bytes_dropped": 0, "log_bytes": 0}, t_us=t))
    return b"".join(parts)


class RecordingNavigator:
    """A stand-in Navigator: keeps every sample and returns deterministic 'estimates'
    derived from them (a running mean of gyro z and the last GPS position at 10 Hz)."""

    def __init__(self, config=None) -> None:
        self.config = config
        self.imu, self.mag, self.baro, self.pitot, self.gps = [], [], [], [], []
        self._t, self._pos, self._acc = [], [], 0.0
        self._next = None
        self._last_pos = np.full(3, np.nan)

    def on_imu(self, s) -> None:
        self.imu.append(s)
        self._acc += float(s.gyro_b_rps[2]) * 1e-3 + float(s.accel_b_mps2[2]) * 1e-7
        if self._next is None:
            self._next = s.t_s
        if s.t_s >= self._next:
            self._t.append(s.t_s)
            self._pos.append(self._last_pos + self._acc)
            self._next += 0.1

    def on_mag(self, s) -> None:
        self.mag.append(s)

    def on_baro(self, s) -> None:
        self.baro.append(s)

    def on_pitot(self, s) -> None:
        self.pitot.append(s)

    def on_gps(self, f) -> None:
        self.gps.append(f)
        if f.pos_e_m is not None:
            self._last_pos = np.asarray(f.pos_e_m, dtype=float)

    def on_pseudoranges(self, p) -> None:
        pass

    def estimates(self):
        n = len(self._t)
        pos = np.array(self._pos).reshape(n, 3)
        return {"t_s": np.array(self._t), "pos_e_m": pos,
                "pos_cov_e_m2": np.tile(np.eye(3), (n, 1, 1)),
                "gps_rejected": np.zeros(n, dtype=int)}

    def smoothed(self):
        return self.estimates()
