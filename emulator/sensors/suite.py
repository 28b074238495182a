"""``SensorSuite``: the board's transducers with seeded error models (a ``SensorSource``).

Output model per gyro / accelerometer axis (digest §5, eqs. 4.23-4.29):
``y = M (I + S) x_true + b_fixed + b_turn_on + b_GM(t) + b_RRW(t) + k_T (T - 25 C) + n(t)``
with M the small-angle misalignment (off-diagonals) and S the scale-factor errors (diagonal),
b_fixed drawn once per seeded unit, b_turn_on drawn at every power-up (``power_cycle``), b_GM a
first-order Gauss-Markov bias instability, b_RRW a rate random walk, k_T a temperature coefficient
on the scenario's board temperature, n band-limited white noise. Static pressure (SCP1000): ISA
pressure at the truth height + offset + temperature coefficient + noise; pitot (MPXV7002):
1/2 rho V_x |V_x| (air-relative velocity along body x) + offset + noise; magnetic field: WMM at the
start place/date, rotated into body axes, through the airframe's soft/hard iron + noise.

Noise semantics: each noise is generated at 1 kHz with density N and averaged over the sensor's
``window_s`` (a boxcar), so a reader sampling every ``window_s`` sees independent samples of
sigma N / sqrt(window_s): the Allan deviation at tau is N / sqrt(tau) (tested for a 100 Hz reader).
Faster readers see the overlapping average (same ADEV for tau >> window); slower readers alias,
as with a real sensor. The motion itself is not filtered (the perfect grade returns the truth).
Output is held for 1 ms (the internal update). Everything is computed in 1 s blocks, vectorised.
"""

from __future__ import annotations

import math

import numpy as np

from emulator.seeding import rng
from emulator.sensors.api import SensedInputs
from emulator.sensors.grade import Grade, load_grade
from emulator.world import magnetic
from emulator.world.atmosphere import R_AIR_J_PER_KG_K, geopotential_m, pitot_dp_pa
from emulator.world.scenario import Environment
from emulator.world.columns import C_ALT, C_LAT, C_LON, N_COLS

FINE_HZ = 1000.0
BLOCK = 1000
DRIFT_HZ = 100.0
T_REF_C = 25.0
_EPS = 1e-6


class _BoxcarNoise:
    """White noise of density ``density`` per sqrt(Hz) at 1 kHz, boxcar-averaged over a window."""

    def __init__(self, gen: np.random.Generator, density: float, window_s: float, n_ch: int) -> None:
        self.gen, self.n_ch = gen, n_ch
        self.m = max(1, int(round(window_s * FINE_HZ)))
        self.sig = density * math.sqrt(FINE_HZ)
        self.tail = gen.standard_normal((self.m - 1, n_ch)) * self.sig if self.sig > 0 else None

    def block(self, n: int) -> np.ndarray:
        if self.sig == 0.0:
            return np.zeros((n, self.n_ch))
        x = self.gen.standard_normal((n, self.n_ch)) * self.sig
        ext = np.concatenate([self.tail, x]) if self.m > 1 else x
        c = np.concatenate([np.zeros((1, self.n_ch)), np.cumsum(ext, axis=0)])
        if self.m > 1:
            self.tail = ext[-(self.m - 1):]
        return (c[self.m:] - c[:-self.m]) / self.m


class _Drift:
    """First-order Gauss-Markov (sigma, tau) plus random walk (K per sqrt(s)), generated at
    ``DRIFT_HZ`` and held (the steps are far below the white noise: sigma sqrt(2/(tau f)))."""

    def __init__(self, gen_gm, gen_rw, sigma: float, tau_s: float, k_rw: float, n_ch: int) -> None:
        self.gen_gm, self.gen_rw, self.n_ch = gen_gm, gen_rw, n_ch
        self.phi = math.exp(-1.0 / (DRIFT_HZ * tau_s))
        self.q = sigma * math.sqrt(1.0 - self.phi ** 2)
        self.k = k_rw / math.sqrt(DRIFT_HZ)
        self.gm = gen_gm.standard_normal(n_ch) * sigma   # stationary start
        self._pk: dict[int, np.ndarray] = {}              # phi^k, k = 0 .. n-1, per block length
        self.rw = np.zeros(n_ch)

    def block(self, n_fine: int) -> np.ndarray:
        hold = int(FINE_HZ // DRIFT_HZ)
        n = n_fine // hold
        out = np.zeros((n, self.n_ch))
        if self.q == 0.0 and self.k == 0.0:
            return np.zeros((n_fine, self.n_ch))
        if self.q > 0.0:
            w = self.gen_gm.standard_normal((n, self.n_ch)) * self.q
            phi = self.phi
            if (n - 1) * -math.log(phi) < 1.0:
                # y[k] = phi y[k-1] + w[k] = phi^k (phi y[-1] + sum_{j<=k} phi^-j w[j]); the
                # scaling stays within e^1, so the cumulative sum loses no precision
                pk = self._pk.get(n)
                if pk is None:
                    pk = self._pk[n] = (phi ** np.arange(n))[:, None]
                y = pk * (phi * self.gm + np.cumsum(w / pk, axis=0))
                out += y
                self.gm = y[-1].copy()
            else:                        # short correlation times: the recursion itself
                for c in range(self.n_ch):
                    yc, col = float(self.gm[c]), []
                    for wk in w[:, c].tolist():
                        yc = wk + phi * yc
                        col.append(yc)
                    out[:, c] = col
                    self.gm[c] = yc
        if self.k > 0.0:
            r = self.rw + np.cumsum(self.gen_rw.standard_normal((n, self.n_ch)) * self.k, axis=0)
            self.rw = r[-1].copy()
            out += r
        return np.repeat(out, hold, axis=0)


class _ImuAxes:
    """Per-unit constants and processes of a 3-axis gyro or accelerometer triad."""

    def __init__(self, seed: int, kind: str, p, unit: str) -> None:
        g = rng(seed, f"{kind}/unit")
        self.fixed = g.standard_normal(3) * p[f"fixed_offset_sigma_{unit}"]
        self.scale = g.standard_normal(3) * p["scale_factor_sigma"]
        mis = g.standard_normal((3, 3)) * math.radians(p["misalignment_sigma_deg"])
        np.fill_diagonal(mis, 0.0)
        self.matrix = (np.eye(3) + mis) @ np.diag(1.0 + self.scale)
        self.temp_coeff = g.standard_normal(3) * p[f"temp_coeff_sigma_{unit}_per_c"]
        self.self_heating_c = p["self_heating_c"]
        self.turn_on_sigma = p[f"turn_on_sigma_{unit}"]
        self.noise = _BoxcarNoise(rng(seed, f"{kind}/noise"), p[f"noise_density_{unit}_rt_hz"], p["window_s"], 3)
        self.drift = _Drift(rng(seed, f"{kind}/bias_instability"), rng(seed, f"{kind}/rate_random_walk"),
                            p[f"bias_instability_{unit}"], p["bias_corr_time_s"],
                            p[f"rate_random_walk_{unit}_rt_s"], 3)

    def output(self, truth: np.ndarray, temp_c: np.ndarray, noise: np.ndarray, drift: np.ndarray) -> np.ndarray:
        return (truth @ self.matrix.T + self.fixed + drift + noise
                + (temp_c + self.self_heating_c - T_REF_C)[:, None] * self.temp_coeff)


class SensorSuite:
    """All transducers of the board over one truth trajectory (implements ``SensorSource``).

    ``grade`` is a name, a TOML path or a :class:`Grade`; ``environment`` defaults to the
    trajectory's. The constructor is power-up 0; each ``power_cycle()`` draws the next turn-on
    offsets (stream ``<sensor>/turn_on/<n>``), so the n-th power-up is repeatable.
    """

    def __init__(self, trajectory, grade: str | Grade = "thesis", seed: int = 1,
                 environment: Environment | None = None) -> None:
        self.trajectory = trajectory
        self.grade = load_grade(grade)
        self.seed = int(seed)
        self.environment = environment if environment is not None else getattr(
            trajectory, "environment", None) or Environment()
        gr = self.grade
        self.gyro = _ImuAxes(self.seed, "gyro", gr.gyro, "dps")
        self.accel = _ImuAxes(self.seed, "accel", gr.accel, "mps2")
        g = rng(self.seed, "pressure/unit")
        self.pressure_offset_pa = float(g.standard_normal() * gr.pressure["offset_sigma_pa"])
        self.pressure_temp_coeff = float(g.standard_normal() * gr.pressure["temp_coeff_sigma_pa_per_c"])
        self.diff_offset_pa = float(rng(self.seed, "diff_pressure/unit").standard_normal()
                                    * gr.diff_pressure["offset_sigma_pa"])
        self._p_noise = _BoxcarNoise(rng(self.seed, "pressure/noise"), gr.pressure["noise_density_pa_rt_hz"],
                                     gr.pressure["window_s"], 1)
        self._dp_noise = _BoxcarNoise(rng(self.seed, "diff_pressure/noise"),
                                      gr.diff_pressure["noise_density_pa_rt_hz"], gr.diff_pressure["window_s"], 1)
        self._m_noise = _BoxcarNoise(rng(self.seed, "mag/noise"), gr.mag["noise_density_apm_rt_hz"],
                                     gr.mag["window_s"], 3)
        t0 = trajectory.truth_at(0.0)
        self.field_n0_apm = magnetic.field_n_apm(t0.lat_deg, t0.lon_deg, t0.alt_m, trajectory.start_utc)
        env = self.environment
        self._atm = env.atmosphere
        self._wind_n = env.wind_n_mps
        self._soft = np.array(env.soft_iron, dtype=float)
        self._hard = np.array(env.hard_iron_apm, dtype=float)
        self.power_ups = 0
        self._turn_on = np.zeros(16)
        self._draw_turn_on()
        self._blk_idx = -1
        self._blk = np.zeros((BLOCK, 16))
        self._prev_idx = -1                    # the block before, kept for slightly late readers
        self._prev_blk = np.zeros((BLOCK, 16))

    # --- power ---
    def _draw_turn_on(self) -> None:
        k = self.power_ups
        self._turn_on[0:3] = rng(self.seed, f"gyro/turn_on/{k}").standard_normal(3) * self.gyro.turn_on_sigma
        self._turn_on[3:6] = rng(self.seed, f"accel/turn_on/{k}").standard_normal(3) * self.accel.turn_on_sigma

    def power_cycle(self) -> None:
        old = self._turn_on.copy()
        self.power_ups += 1
        self._draw_turn_on()
        self._blk += self._turn_on - old      # rows not yet read get the new offsets

    @property
    def turn_on_offsets(self) -> tuple[np.ndarray, np.ndarray]:
        """(gyro deg/s, accel m/s^2) turn-on offsets of the current power-up (error truth)."""
        return self._turn_on[0:3].copy(), self._turn_on[3:6].copy()

    # --- blocks ---
    def _truth_rows(self, t: np.ndarray) -> np.ndarray:
        tr = self.trajectory
        grid_rows = getattr(tr, "grid_rows", None)
        if grid_rows is not None:          # a gridded trajectory: rows at (a multiple of) 1 kHz
            m = tr.rate_hz / FINE_HZ
            if m == int(m):
                m = int(m)
                return grid_rows(int(round(t[0] * FINE_HZ)) * m, (t.size - 1) * m + 1)[::m]
        rows = np.empty((t.size, N_COLS))
        for k, tk in enumerate(t):
            s = tr.truth_at(float(tk))
            rows[k, 0:3], rows[k, 3:6], rows[k, 6:15] = s.pos_e_m, s.vel_e_mps, np.ravel(s.mat_eb)
            rows[k, 15:18], rows[k, 18:21] = s.omega_ib_b_rps, s.f_b_mps2
            rows[k, C_LAT], rows[k, C_LON], rows[k, C_ALT] = s.lat_deg, s.lon_deg, s.alt_m
        return rows

    def _noise_block(self) -> tuple:
        return (self.gyro.noise.block(BLOCK), self.gyro.drift.block(BLOCK), self.accel.noise.block(BLOCK),
                self.accel.drift.block(BLOCK), self._p_noise.block(BLOCK)[:, 0], self._dp_noise.block(BLOCK)[:, 0],
                self._m_noise.block(BLOCK))

    def _compute_block(self, b: int) -> None:
        prev = self._blk_idx if self._blk_idx == b - 1 else -1
        while self._blk_idx < b - 1:       # keep the random streams independent of the call pattern
            self._noise_block()
            self._blk_idx += 1
        gn, gd, an, ad, pn, dpn, mn = self._noise_block()
        self._prev_idx, self._prev_blk, self._blk = prev, self._blk, self._prev_blk
        self._blk_idx = b
        t = (b * BLOCK + np.arange(BLOCK)) / FINE_HZ
        rows = self._truth_rows(t)
        temp = np.asarray(self.environment.board_temperature_c(t), dtype=float)
        out = self._blk
        out[:, 0:3] = self.gyro.output(np.degrees(rows[:, 15:18]), temp, gn, gd)
        out[:, 3:6] = self.accel.output(rows[:, 18:21], temp, an, ad)
        out[:, 6:9] = (temp + self.gyro.self_heating_c)[:, None]
        out[:, 9] = temp + self.accel.self_heating_c
        geo = geopotential_m(rows[:, C_ALT])
        p_pa = self._atm.pressure_pa(geo)
        out[:, 10] = p_pa + self.pressure_offset_pa + self.pressure_temp_coeff * (temp - T_REF_C) + pn
        out[:, 11] = temp
        # local NED -> ECEF of the wind and of the start place's field (earth.mat_en, written out),
        # then into body axes with mat_eb (row-major in columns 6..14: m_rc = rows[:, 6 + 3 r + c])
        lat, lon = np.radians(rows[:, C_LAT]), np.radians(rows[:, C_LON])
        sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)

        def to_e(u_n):
            un, ue, ud = (float(x) for x in u_n)
            return (-sl * co * un - so * ue - cl * co * ud, -sl * so * un + co * ue - cl * so * ud,
                    cl * un - sl * ud)

        m = [rows[:, 6 + k] for k in range(9)]
        wind_e = to_e(self._wind_n)
        vx = sum(m[3 * r] * (rows[:, 3 + r] - wind_e[r]) for r in range(3))   # air velocity along x_b
        rho = p_pa / (R_AIR_J_PER_KG_K * self._atm.temperature_k(geo))
        out[:, 12] = pitot_dp_pa(rho, vx) + self.diff_offset_pa + dpn
        field_e = to_e(self.field_n0_apm)
        field_b = np.empty((t.size, 3))
        for c in range(3):
            field_b[:, c] = m[c] * field_e[0] + m[3 + c] * field_e[1] + m[6 + c] * field_e[2]
        out[:, 13:16] = magnetic.apply_airframe(field_b, self._soft, self._hard) + mn
        out += self._turn_on

    def sense(self, t_s: float) -> SensedInputs:
        j = int(t_s * FINE_HZ + _EPS)
        if j < 0:
            j = 0
        b, k = divmod(j, BLOCK)
        if b != self._blk_idx:
            if b == self._prev_idx:
                v = self._prev_blk[k].tolist()
                return SensedInputs(t_s, (v[0], v[1], v[2]), (v[3], v[4], v[5]), (v[6], v[7], v[8]), v[9],
                                    v[10], v[11], v[12], (v[13], v[14], v[15]))
            if b < self._blk_idx:
                raise ValueError(f"sense() times must not decrease by more than 1 s "
                                 f"(t = {t_s} s, block {self._blk_idx} already computed)")
            self._compute_block(b)
        v = self._blk[k].tolist()
        return SensedInputs(t_s, (v[0], v[1], v[2]), (v[3], v[4], v[5]), (v[6], v[7], v[8]), v[9], v[10],
                            v[11], v[12], (v[13], v[14], v[15]))
