"""Drive the Navigator from the emulator's world + sensor + GPS models directly (no board, no
wire): a realistic check of the filter's assumptions against the emulator's error truth. Adds the
parts' quantisation (ADIS16100 0.2439 °/s/LSB, LIS3LV02DQ 1024 LSB/g); the board's rail effects
and the link are left out. Test-side only (host code never imports the emulator)."""

from __future__ import annotations

import numpy as np

from host.navigator import Navigator, NavigatorConfig
from host.samples import BaroSample, GpsFix, ImuSample, MagSample

GYRO_LSB_DPS = 0.2439
ACCEL_LSB = 9.80665 / 1024


def run(scenario: str = "drive", seed: int = 1, grade: str = "thesis", preset: str = "thesis",
        duration_s: float | None = None, gps_delay_s: float = 0.5, config: NavigatorConfig | None = None,
        quantise: bool = True, baro: bool = True, gps_bytes: bool = False, imu_fault=None):
    """``gps_bytes``: the receiver's output bytes go through host.gps_ingest (PPS at the epoch,
    bytes ``gps_delay_s`` later), so the navigator sees what the receiver reports (pAcc, sAcc,
    GST, DOP); otherwise a bare fix without accuracy figures. ``imu_fault(t_s, rate_b_rps,
    accel_b_mps2) -> (rate, accel)``: what the host gets instead (a fault on the IMU only)."""
    from emulator.gps.receiver import GpsReceiverModel
    from emulator.sensors.suite import SensorSuite
    from emulator.world.loader import load_trajectory

    traj = load_trajectory(scenario)
    dur = traj.duration_s if duration_s is None else min(duration_s, traj.duration_s)
    suite = SensorSuite(traj, grade, seed)
    gps = GpsReceiverModel(traj, preset, seed)
    nav = Navigator(config or NavigatorConfig(model="thesis"))   # matched to grade/preset thesis
    temp = np.full(3, 25.0)
    epochs = []
    i = 0
    while True:
        ep = gps.epoch(i)
        if ep.t_s > dur:
            break
        epochs.append(ep)
        i += 1
    j = 0
    n = int(round(dur * 100))
    gyro_q = np.radians(GYRO_LSB_DPS)
    gps_err = []
    from host.gps_ingest import GpsIngest
    ingest = GpsIngest()
    for k in range(1, n + 1):
        t = k / 100.0
        s = suite.sense(t)
        g = np.radians(np.array(s.rate_b_dps))
        a = np.array(s.accel_b_mps2)
        if quantise:
            g = np.round(g / gyro_q) * gyro_q
            a = np.round(a / ACCEL_LSB) * ACCEL_LSB
        while j < len(epochs) and epochs[j].t_s + gps_delay_s <= t:
            ep = epochs[j]
            if gps_bytes:
                for item in ingest.on_pps(ep.t_s) + ingest.feed(ep.data, ep.t_s + gps_delay_s):
                    (nav.on_gps if isinstance(item, GpsFix) else nav.on_pseudoranges)(item)
            else:
                nav.on_gps(GpsFix(ep.t_s, None, ep.has_fix, ep.fix_pos_e_m, ep.fix_vel_e_mps, None,
                                  None, None, 8, 1.0, None, None, "ubx"))
            if ep.has_fix:
                gps_err.append(float(np.linalg.norm(ep.fix_err_e_m)))
            j += 1
        if imu_fault is not None:
            g, a = imu_fault(t, g, a)
        nav.on_imu(ImuSample(t, g, a, temp))
        if k % 10 == 0:
            nav.on_mag(MagSample(t, np.array(s.field_b_apm)))
        if baro and k % 11 == 0:            # ~9 Hz, as the SCP1000 high-speed mode on the board
            nav.on_baro(BaroSample(t, s.pressure_pa, s.pressure_temp_c))
    return nav, traj, np.array(gps_err)


def score(nav: Navigator, traj, est: dict | None = None, warmup_s: float = 0.0):
    e = nav.estimates() if est is None else est
    t = e["t_s"]
    ok = e["ins_valid"] & (t >= warmup_s)
    truth = np.array([traj.truth_at(float(x)).pos_e_m for x in t[ok]])
    d = e["pos_e_m"][ok] - truth
    err = np.linalg.norm(d, axis=1)
    nees = np.einsum("ni,nij,nj->n", d, np.linalg.inv(e["pos_cov_e_m2"][ok]), d)
    return err, nees
