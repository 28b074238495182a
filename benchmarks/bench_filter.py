"""Navigator cost per IMU sample on a synthetic 1-hour run, the same filter's predict/update
(the thesis's 15 states + the baro bias) through filterpy's KalmanFilter for the ratio, and
synthetic accuracy over 10 seeds.

    python benchmarks/bench_filter.py [--seeds N] [--hours H] [--emulator] [--vehicle car]

``--emulator`` adds the figures of the emulator's world/sensor/GPS models (drive, thesis grade,
thesis GPS) fed straight into the Navigator (no board, no link), if those packages import;
``--decompose`` then repeats them with one emulator error source removed at a time (perfect IMU,
no GPS velocity noise, no receiver residual, residual only) and prints a least-squares floor.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "estimators"))
sys.path.insert(0, str(ROOT))

from synth import ImuErrors, make_drive, merged_samples  # noqa: E402

from host.estimators import ekf  # noqa: E402
from host.geodesy import mat_ne  # noqa: E402
from host.navigator import Navigator, NavigatorConfig  # noqa: E402
from host.samples import ImuSample, MagSample  # noqa: E402

THESIS_IMU = ImuErrors(gyro_bias_sigma_dps=1.5, gyro_lsb_dps=0.2439, accel_lsb_mps2=9.80665 / 1024,
                       gyro_scale_sigma=0.01)


def feed(nav, seq, mag_every=0):
    n_imu = 0
    for s in seq:
        if isinstance(s, ImuSample):
            nav.on_imu(s)
            n_imu += 1
            if mag_every and n_imu % mag_every == 0:
                nav.on_mag(MagSample(s.t_s, np.array([18.0, 1.0, 35.0])))
        else:
            nav.on_gps(s)
    return n_imu


def timing(hours: float, vehicle=None) -> None:
    dur = 3600.0 * hours
    run = make_drive(dur, seed=1, errors=THESIS_IMU, fine_hz=200)
    seq = merged_samples(run, 0.5)
    nav = Navigator(NavigatorConfig(vehicle=vehicle))
    t0 = time.process_time()
    n = feed(nav, seq, mag_every=10)
    el = time.process_time() - t0
    print(f"Navigator: {dur:.0f} s synthetic run, {n} IMU samples, {nav.counters['gps_updates']} GPS "
          f"updates, 10 Hz mag: {el:.2f} s CPU = {el / n * 1e6:.2f} us per IMU sample "
          f"(budget ~12 us; 1 h replay budget 10 s incl. decoding)")
    t0 = time.process_time()
    nav.estimates()
    t1 = time.process_time()
    nav.smoothed()
    t2 = time.process_time()
    print(f"estimates(): {t1 - t0:.2f} s, smoothed(): {t2 - t1:.2f} s")

    # the same filter arithmetic: our core vs filterpy, same matrices and step counts
    from filterpy.kalman import KalmanFilter

    model = nav.model
    c = np.eye(3)
    f_e = np.array([0.3, -0.2, 9.81])
    phi = ekf.transition_fast(c, f_e, 0.1)
    qd = ekf.process_noise(c, np.array([0.0, 0.0, 0.2]), 0.1, model)
    h = ekf.gps_measurement(0.0, True, True)
    r = np.diag([7.3 ** 2] * 3 + [0.1 ** 2] * 3)
    p0 = ekf.initial_covariance(model, 7.3, 0.1, 0.03, 0.2, np.eye(3))
    rng = np.random.default_rng(0)
    zs = rng.normal(0, 1, (int(dur), 6))
    n_pred = int(dur * 10)
    kf = KalmanFilter(dim_x=ekf.N_STATES, dim_z=6)
    kf.F, kf.Q, kf.H, kf.R, kf.P = phi, qd, h, r, p0.copy()
    t0 = time.process_time()
    for k in range(n_pred):
        kf.predict()
        if k % 10 == 9:
            kf.update(zs[k // 10])
    t_fp = time.process_time() - t0
    p = p0.copy()
    t0 = time.process_time()
    for k in range(n_pred):
        p = ekf.predict(p, phi, qd)
        if k % 10 == 9:
            _, p, _ = ekf.update(p, zs[k // 10], h, r)
    t_core = time.process_time() - t0
    print(f"{ekf.N_STATES}-state (15 + baro bias) predict x{n_pred} + update x{n_pred // 10}: filterpy {t_fp:.2f} s, "
          f"host.estimators.ekf {t_core:.2f} s (ratio filterpy/ours {t_fp / t_core:.2f}); "
          f"Navigator total incl. mechanisation {el:.2f} s")


def _score(run, nav):
    e, s = nav.estimates(), nav.smoothed()
    t = e["t_s"]
    ok = e["ins_valid"]
    tp = run.truth_pos(t[ok])
    d = e["pos_e_m"][ok] - tp
    err = np.linalg.norm(d, axis=1)
    serr = np.linalg.norm(s["pos_e_m"][ok] - tp, axis=1)
    nees = np.einsum("ni,nij,nj->n", d, np.linalg.inv(e["pos_cov_e_m2"][ok]), d)
    conv = e["converged"][ok]
    gps = np.array([np.linalg.norm(f.pos_e_m - run.truth_pos(np.array([f.t_s]))[0])
                    for f in run.gps if f.has_fix])
    return gps, err, conv, serr, nees, t[ok]


def accuracy(seeds: int, vehicle=None) -> None:
    rows = []
    for seed in range(seeds):
        run = make_drive(600.0, seed=100 + seed, errors=THESIS_IMU)
        nav = Navigator(NavigatorConfig(vehicle=vehicle))
        feed(nav, merged_samples(run, 0.5))
        gps, err, conv, serr, nees, t = _score(run, nav)
        rows.append((gps.mean(), gps.max(), err.mean(), err.max(), err[t >= 60].mean(),
                     err[t >= 60].max(), err[conv].max(), serr.mean(), nees.mean()))
    a = np.array(rows)
    names = ["gps_mean", "gps_max", "ekf_mean", "ekf_max", "ekf_mean_t>=60s", "ekf_max_t>=60s",
             "ekf_max_converged", "smoothed_mean", "nees_pos_mean"]
    print(f"[vehicle={vehicle!r}] synthetic drive 600 s x {seeds} seeds (thesis-like IMU, GPS 7.3 m / 0.1 m/s white):")
    for i, nme in enumerate(names):
        print(f"  {nme:20s} mean {a[:, i].mean():7.3f}  min {a[:, i].min():7.3f}  max {a[:, i].max():7.3f}")
    lo, hi = _chi2_band(3, seeds)
    print(f"  (95 % band of the mean of {seeds} independent chi2(3): {lo:.2f}..{hi:.2f})")
    # outage drift
    drifts = []
    for seed in range(min(seeds, 5)):
        run = make_drive(300.0, seed=200 + seed, errors=THESIS_IMU, gps_outage=(150.0, 180.0))
        nav = Navigator(NavigatorConfig(vehicle=vehicle))
        feed(nav, merged_samples(run, 0.5))
        e = nav.estimates()
        i = int(np.searchsorted(e["t_s"], 179.95))
        d_n = mat_ne(51.05, 3.72) @ (e["pos_e_m"][i] - run.truth_pos(e["t_s"][i:i + 1])[0])
        drifts.append(math.hypot(d_n[0], d_n[1]))
    print(f"  horizontal error at the end of a 30 s GPS outage: mean {np.mean(drifts):.2f} m, "
          f"max {np.max(drifts):.2f} m over {len(drifts)} seeds")


def _chi2_band(dof, n):
    from scipy.stats import chi2
    return chi2.ppf(0.025, dof * n) / n, chi2.ppf(0.975, dof * n) / n


def _emu_rows(hz, seeds: int, label: str, vehicle=None, **kw) -> np.ndarray:
    rows = []
    for seed in range(1, seeds + 1):
        cfg = None if vehicle is None else NavigatorConfig(vehicle=vehicle)
        nav, traj, gps = hz.run(seed=seed, config=cfg, **kw)
        err, nees = hz.score(nav, traj)
        serr, snees = hz.score(nav, traj, nav.smoothed())
        e = nav.estimates()
        conv = e["converged"][e["ins_valid"]]
        rows.append((gps.mean(), err.mean(), err.max(), err[conv].max(), err[conv].mean(),
                     serr.mean(), nees.mean(), snees.mean()))
        if label == "":
            print(f"  seed {seed}: " + " ".join(f"{v:.3f}" for v in rows[-1]), flush=True)
    return np.array(rows)


def _emu_line(label: str, a: np.ndarray) -> str:
    return (f"{label}: gps {a[:, 0].mean():.2f} ekf mean {a[:, 1].mean():.3f} "
            f"({a[:, 1].min():.2f}..{a[:, 1].max():.2f}) max {a[:, 2].mean():.2f} "
            f"max(converged) {a[:, 3].mean():.2f} (worst seed {a[:, 3].max():.2f}) "
            f"mean(converged) {a[:, 4].mean():.3f} smoothed {a[:, 5].mean():.3f} "
            f"({a[:, 5].min():.2f}..{a[:, 5].max():.2f}) nees {a[:, 6].mean():.2f} "
            f"smoothed nees {a[:, 7].mean():.2f}")


def emulator(seeds: int, decompose: bool = False, vehicle=None) -> None:
    try:
        import emu_harness as hz
    except Exception as exc:  # noqa: BLE001
        print(f"emulator models not importable: {exc}")
        return
    print(f"vehicle={vehicle!r}")
    print("emulator drive/thesis/thesis per seed: gps_mean ekf_mean ekf_max ekf_max_converged "
          "ekf_mean_converged smoothed_mean nees smoothed_nees")
    a = _emu_rows(hz, seeds, "", vehicle=vehicle)
    lo, hi = _chi2_band(3, seeds)
    print(_emu_line("emulator drive/thesis/thesis (direct models, quantised IMU), mean over seeds", a)
          + f" (band of the mean of {seeds} chi2(3): {lo:.2f}..{hi:.2f})")
    if decompose:
        _decompose(hz, seeds, vehicle)


def _decompose(hz, seeds: int, vehicle=None) -> None:
    """Where the error comes from: the same filter (same assumed model) with one error source of
    the emulator removed at a time, and the least-squares floor of the GPS data alone."""
    import tempfile

    from emulator.gps.presets import PRESET_DIR

    base = (PRESET_DIR / "thesis.toml").read_text()

    def preset(d: Path, name: str, subs: dict[str, str]) -> str:
        txt = base
        for k, v in subs.items():
            lines = [ln for ln in txt.splitlines() if ln.startswith(k + " =")]
            assert lines, k
            txt = txt.replace(lines[0], f"{k} = {v}")
        f = d / f"{name}.toml"
        f.write_text(txt)
        return str(f)

    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        no_vel = preset(d, "novel", {"vel_sigma_ned_mps": "[0.0, 0.0, 0.0]"})
        white = preset(d, "white", {"pseudorange_sigma_m": "0.0", "range_rate_sigma_mps": "0.0",
                                    "atmosphere_model_error": "0.0"})
        resid = preset(d, "resid", {"pos_sigma_ned_m": "[0.0, 0.0, 0.0]",
                                    "vel_sigma_ned_mps": "[0.0, 0.0, 0.0]"})
        variants = [
            ("perfect IMU, no quantisation", dict(grade="perfect", quantise=False)),
            ("GPS without its 0.1 m/s velocity noise", dict(preset=no_vel)),
            ("GPS 7.3 m / 0.1 m/s white only (receiver's own residual off)", dict(preset=white)),
            ("GPS receiver residual only (7.3 m / 0.1 m/s off)", dict(preset=resid)),
        ]
        for label, kw in variants:
            print(_emu_line("  " + label, _emu_rows(hz, seeds, label, vehicle, **kw)), flush=True)
    print("  " + _ls_floor(seeds))


def _ls_floor(seeds: int) -> str:
    """A lower bound: perfect relative motion, the INS error per ECEF axis only a + b·t + c·t²/2
    (position, velocity, constant acceleration error), fitted by weighted least squares to the
    receiver's fixes (7.3 m / 0.1 m/s); all data (smoother) and data up to each epoch (causal)."""
    from emulator.gps.receiver import GpsReceiverModel
    from emulator.world.loader import load_trajectory

    traj = load_trajectory("drive")
    out = []
    for seed in range(1, seeds + 1):
        g = GpsReceiverModel(traj, "thesis", seed)
        t, pe, ve = [], [], []
        i = 0
        while True:
            ep = g.epoch(i)
            i += 1
            if ep.t_s > traj.duration_s:
                break
            if ep.has_fix:
                tr = traj.truth_at(ep.t_s)
                t.append(ep.t_s)
                pe.append(ep.fix_err_e_m)
                ve.append(np.asarray(ep.fix_vel_e_mps) - tr.vel_e_mps)
        t, pe, ve = np.array(t), np.array(pe), np.array(ve)
        ts = t / 100.0
        a = np.vstack([np.column_stack([np.ones_like(t), ts, 0.5 * ts * ts]) / 7.3,
                       np.column_stack([np.zeros_like(t), np.ones_like(t) / 100.0, ts / 100.0]) / 0.1])
        y = np.concatenate([pe / 7.3, ve / 0.1])
        tq = np.arange(t[0], t[-1], 0.1) / 100.0
        basis = np.column_stack([np.ones_like(tq), tq, 0.5 * tq * tq])
        c = np.linalg.lstsq(a, y, rcond=None)[0]
        smo = np.linalg.norm(basis @ c, axis=1).mean()
        m = len(t)
        causal = []
        for k in range(3, m + 1):
            idx = np.r_[0:k, m:m + k]
            ck = np.linalg.lstsq(a[idx], y[idx], rcond=None)[0]
            causal.append(np.linalg.norm(np.array([1.0, ts[k - 1], 0.5 * ts[k - 1] ** 2]) @ ck))
        out.append((np.mean(causal), smo))
    o = np.array(out)
    return (f"least-squares floor (perfect relative motion, a+bt+ct^2/2 per axis): causal mean "
            f"{o[:, 0].mean():.3f} ({o[:, 0].min():.2f}..{o[:, 0].max():.2f}), smoothed "
            f"{o[:, 1].mean():.3f} ({o[:, 1].min():.2f}..{o[:, 1].max():.2f})")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--emulator", action="store_true")
    ap.add_argument("--vehicle", default=None, choices=["car"],
                    help="NavigatorConfig(vehicle=...): 'car' adds the non-holonomic constraint")
    ap.add_argument("--decompose", action="store_true",
                    help="with --emulator: the error budget (one emulator error source off at a time)")
    a = ap.parse_args()
    timing(a.hours, a.vehicle)
    if a.seeds > 0:
        accuracy(a.seeds, a.vehicle)
    if a.emulator:
        emulator(a.seeds, a.decompose, a.vehicle)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
