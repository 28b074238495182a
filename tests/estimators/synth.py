"""Numpy-only synthetic truth + IMU + GPS for the estimator tests and the filter benchmark.

The truth is a car driving on the plane tangent to WGS-84 at ``origin`` (exact in ECEF: the
tangent frame is fixed in e), with C¹ speed and heading (raised-cosine acceleration and turn-rate
pulses), sampled on a 1 kHz grid. IMU truth is derived consistently with the host mechanisation's
physics: fᵇ = Cᵇ_e·(p̈ − g(p) + 2Ω×ṗ), ωᵇ_ib = ψ̇·z + Cᵇ_e·ωᵉ_ie, each 100 Hz sample the average
over the 10 ms ending at its time stamp. Errors (seeded): turn-on biases, white noise, optional
scale factor and quantisation; GPS at whole seconds with white position/velocity noise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from host.geodesy import OMEGA_IE_RPS, geodetic_to_ecef, gravity_e, mat_ne
from host.samples import GpsFix, ImuSample

ORIGIN = (51.05, 3.72, 10.0)
FINE_HZ = 1000
IMU_HZ = 100


@dataclass
class ImuErrors:
    gyro_bias_sigma_dps: float = 1.0
    accel_bias_sigma_mps2: float = 0.05
    gyro_noise_dps_rthz: float = 0.03
    accel_noise_mps2_rthz: float = 0.001
    gyro_scale_sigma: float = 0.0
    gyro_lsb_dps: float = 0.0         # 0.2439 for the ADIS16100
    accel_lsb_mps2: float = 0.0       # 9.80665/1024 for the LIS3LV02DQ


@dataclass
class SynthRun:
    t_s: np.ndarray            # IMU times (n,)
    gyro_b_rps: np.ndarray     # measured (n, 3)
    accel_b_mps2: np.ndarray
    pos_e_m: np.ndarray        # truth at IMU times
    vel_e_mps: np.ndarray
    mat_eb: np.ndarray         # (n, 3, 3)
    gyro_true_b_rps: np.ndarray
    accel_true_b_mps2: np.ndarray
    gps: list[GpsFix] = field(default_factory=list)
    gyro_bias_rps: np.ndarray | None = None
    accel_bias_mps2: np.ndarray | None = None

    def imu_samples(self) -> list[ImuSample]:
        temp = np.full(3, 25.0)
        return [ImuSample(float(t), g, a, temp)
                for t, g, a in zip(self.t_s, self.gyro_b_rps, self.accel_b_mps2)]

    def truth_pos(self, t_s: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(t_s, self.t_s, self.pos_e_m[:, i]) for i in range(3)], -1)

    def truth_vel(self, t_s: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(t_s, self.t_s, self.vel_e_mps[:, i]) for i in range(3)], -1)


def _pulse(t: np.ndarray, t0: float, dur: float, area: float) -> np.ndarray:
    """A raised-cosine pulse on [t0, t0+dur] whose integral is ``area`` (C¹ integral)."""
    x = (t - t0) / dur
    inside = (x >= 0) & (x <= 1)
    return np.where(inside, area / dur * (1 - np.cos(2 * np.pi * np.clip(x, 0, 1))), 0.0)


def drive_profile(duration_s: float):
    """(vdot(t), psidot(t)) builders: stops, accelerations to 8–15 m/s, ±90° turns."""
    events = []   # (kind, t0, dur, area)
    t = 5.0
    k = 0
    speeds = [12.0, 9.0, 15.0, 10.0]
    while t < duration_s - 40:
        v = speeds[k % len(speeds)]
        events.append(("acc", t, 6.0, v)); t += 8.0
        events.append(("turn", t, 6.0, np.pi / 2 * (1 if k % 3 else -1))); t += 12.0
        events.append(("turn", t, 5.0, -np.pi / 2)); t += 10.0
        events.append(("acc", t, 6.0, -v)); t += 10.0
        k += 1
    return events


def make_drive(duration_s: float = 120.0, seed: int = 0, errors: ImuErrors | None = None,
               gps_pos_sigma_m: float = 7.3, gps_vel_sigma_mps: float = 0.1,
               gps_outage: tuple[float, float] | None = None, perfect: bool = False,
               fine_hz: int = FINE_HZ) -> SynthRun:
    """A seeded synthetic drive; ``fine_hz`` (a multiple of 100) trades accuracy for memory."""
    rng = np.random.default_rng(seed)
    err = ImuErrors() if errors is None else errors
    n_fine = int(round(duration_s * fine_hz)) + 1
    tf = np.arange(n_fine) / fine_hz
    vdot = np.zeros(n_fine)
    psidot = np.zeros(n_fine)
    for kind, t0, dur, area in drive_profile(duration_s):
        (vdot if kind == "acc" else psidot)[:] += _pulse(tf, t0, dur, area)
    dtf = 1.0 / fine_hz

    def cumtrapz(y):
        out = np.zeros_like(y)
        out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * dtf, axis=0)
        return out

    v = cumtrapz(vdot)
    psi = cumtrapz(psidot) + np.radians(30.0)
    c, s = np.cos(psi), np.sin(psi)
    vel_n = np.stack([v * c, v * s, np.zeros_like(v)], -1)
    acc_n = np.stack([vdot * c - v * psidot * s, vdot * s + v * psidot * c, np.zeros_like(v)], -1)
    pos_n = cumtrapz(vel_n)
    p0 = geodetic_to_ecef(*ORIGIN)
    mat_en = mat_ne(ORIGIN[0], ORIGIN[1]).T
    pos_e = p0 + pos_n @ mat_en.T
    vel_e = vel_n @ mat_en.T
    acc_e = acc_n @ mat_en.T
    mat_nb = np.zeros((n_fine, 3, 3))
    mat_nb[:, 0, 0], mat_nb[:, 0, 1] = c, -s
    mat_nb[:, 1, 0], mat_nb[:, 1, 1] = s, c
    mat_nb[:, 2, 2] = 1.0
    mat_eb = mat_en @ mat_nb
    g = np.array(gravity_e(pos_e[:, 0], pos_e[:, 1], pos_e[:, 2])).T
    w_e = np.array([0.0, 0.0, OMEGA_IE_RPS])
    cor = 2.0 * np.cross(w_e, vel_e)
    f_e = acc_e - g + cor
    f_b = np.einsum("nji,nj->ni", mat_eb, f_e)
    w_b = np.einsum("nji,j->ni", mat_eb, w_e)
    w_b[:, 2] += psidot
    # 100 Hz samples: trapezoid average over the 10 ms ending at each stamp
    step = fine_hz // IMU_HZ
    idx = np.arange(step, n_fine, step)

    def avg(x):
        cs = np.zeros((n_fine,) + x.shape[1:])
        cs[1:] = np.cumsum(0.5 * (x[1:] + x[:-1]), axis=0)
        return (cs[idx] - cs[idx - step]) / step

    gyro_t, accel_t = avg(w_b), avg(f_b)
    n = len(idx)
    gb = np.zeros(3) if perfect else rng.normal(0, np.radians(err.gyro_bias_sigma_dps), 3)
    ab = np.zeros(3) if perfect else rng.normal(0, err.accel_bias_sigma_mps2, 3)
    gyro, accel = gyro_t.copy(), accel_t.copy()
    if not perfect:
        sf = 1.0 + rng.normal(0, err.gyro_scale_sigma, 3)
        gyro = gyro * sf + gb + rng.normal(0, np.radians(err.gyro_noise_dps_rthz) * np.sqrt(IMU_HZ), (n, 3))
        accel = accel + ab + rng.normal(0, err.accel_noise_mps2_rthz * np.sqrt(IMU_HZ), (n, 3))
        if err.gyro_lsb_dps > 0:
            q = np.radians(err.gyro_lsb_dps)
            gyro = np.round(gyro / q) * q
        if err.accel_lsb_mps2 > 0:
            accel = np.round(accel / err.accel_lsb_mps2) * err.accel_lsb_mps2
    run = SynthRun(tf[idx], gyro, accel, pos_e[idx], vel_e[idx], mat_eb[idx], gyro_t, accel_t,
                   gyro_bias_rps=gb, accel_bias_mps2=ab)
    for ts in np.arange(1.0, tf[-1] + 1e-9, 1.0):
        i = int(round(ts * fine_hz))
        visible = gps_outage is None or not (gps_outage[0] <= ts < gps_outage[1])
        pe = pos_e[i] + (0.0 if perfect else rng.normal(0, gps_pos_sigma_m, 3))
        ve = vel_e[i] + (0.0 if perfect else rng.normal(0, gps_vel_sigma_mps, 3))
        run.gps.append(GpsFix(float(ts), None, visible, pe if visible else None,
                              ve if visible else None, None, None, None, 8 if visible else 0,
                              1.0, None, None, "ubx"))
    return run


def merged_samples(run: SynthRun, gps_delay_s: float = 0.3) -> list:
    """IMU samples and GPS fixes in arrival order (each fix arrives ``gps_delay_s`` after its
    epoch, as over a 9600-baud UART)."""
    imu = run.imu_samples()
    out, j = [], 0
    fixes = sorted(run.gps, key=lambda f: f.t_s)
    for s in imu:
        while j < len(fixes) and fixes[j].t_s + gps_delay_s <= s.t_s:
            out.append(fixes[j]); j += 1
        out.append(s)
    return out


THESIS_IMU = ImuErrors(gyro_bias_sigma_dps=1.5, gyro_lsb_dps=0.2439, accel_lsb_mps2=9.80665 / 1024,
                       gyro_scale_sigma=0.01)
"""Thesis-like IMU errors (digest §5 scaled to typical; the parts' quantisation)."""


def run_navigator(run: SynthRun, delay: float = 0.3, config=None):
    """A Navigator fed the run's IMU samples and GPS fixes (fixes ``delay`` s late)."""
    from host.navigator import Navigator, NavigatorConfig

    nav = Navigator(config or NavigatorConfig(model="thesis"))   # matched to the thesis-like run
    for s in merged_samples(run, delay):
        if isinstance(s, ImuSample):
            nav.on_imu(s)
        else:
            nav.on_gps(s)
    return nav
