"""The receiver's own accuracy estimate (UBX pAcc/sAcc, NMEA GST) and the conditions behind it.

A real receiver's reported accuracy follows the conditions that set its error (geometry,
multipath, signal strength, ionospheric activity) but it cannot see its own error, so the
estimate is *correlated with* the true error statistics, never equal to the error. Model:

* a **condition factor** c_k = exp(x_k − σ_c²), x a first-order Gauss-Markov process (σ_c =
  ``condition_sigma``, τ = ``condition_tau_s``), multiplies the preset's solution-error process
  (position and velocity): the error's scale wanders with the conditions (E[c²] = 1, so the
  preset's σ stays the rms level). σ_c = 0 gives c ≡ 1 exactly (the thesis preset's white
  noise is untouched).
* the receiver's **per-axis 1-σ estimate** (local N, E, D) is
  ``report_scale · r_k · sqrt((c_k·σ_sol,i)² + (DOP_i·UERE)²)`` with DOP_N = DOP_E = HDOP/√2,
  DOP_D = VDOP and r_k = exp(y_k − σ_r²) its own estimation error (y Gauss-Markov, σ_r =
  ``report_noise``, τ = ``report_tau_s``; E[r²] = 1). ``report_scale`` ≠ 1 is a receiver that
  is systematically optimistic (< 1) or pessimistic (> 1).
* pAcc = the 3-D root-sum-square of the per-axis σ; sAcc likewise for velocity (σ_vel and
  PDOP·σ_range-rate). GST reports the per-axis σ (lat, lon, alt), the horizontal error
  ellipse and the RMS of the fix's post-fit pseudorange residuals.

Draws come from ``emulator.seeding.rng(seed, "gps/accuracy")``: a fixed number per epoch, and no
other stream changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from emulator.gps.errors import GaussMarkov, NormalBlocks


@dataclass(frozen=True, slots=True)
class AccuracyConfig:
    condition_sigma: float = 0.0       # log-scale σ of the error-scale factor (0: constant)
    condition_tau_s: float = 300.0
    report_noise: float = 0.1          # log-scale σ of the receiver's own estimation error
    report_tau_s: float = 10.0
    report_scale: float = 1.0          # reported σ / true σ on average


@dataclass(frozen=True, slots=True)
class ReportedAccuracy:
    sigma_ned_m: tuple[float, float, float]   # per-axis 1-σ estimate, local N, E, D
    pacc_m: float                             # 3-D (root-sum-square)
    sacc_mps: float                           # 3-D velocity


class AccuracyModel:
    """Advances the condition and report processes once per epoch (``step``)."""

    def __init__(self, cfg: AccuracyConfig, dt_s: float, gen: np.random.Generator) -> None:
        self.cfg = cfg
        first = gen.standard_normal(2)
        self._cond = GaussMarkov(np.array(cfg.condition_sigma), cfg.condition_tau_s, dt_s, first[0])
        self._rep = GaussMarkov(np.array(cfg.report_noise), cfg.report_tau_s, dt_s, first[1])
        self._draws = NormalBlocks(gen, 2)
        self._c_var = cfg.condition_sigma ** 2
        self._r_var = cfg.report_noise ** 2

    def step(self, index: int) -> None:
        w = self._draws.take()
        if index > 0:
            self._cond.step(w[0])
            self._rep.step(w[1])

    @property
    def condition(self) -> float:
        """c_k, the factor on the solution-error process (exactly 1.0 when σ_c = 0)."""
        if self._c_var == 0.0:
            return 1.0
        return math.exp(float(self._cond.value) - self._c_var)

    def report(self, pos_sigma_ned_m, vel_sigma_ned_mps, hdop: float, vdop: float, pdop: float,
               uere_m: float, range_rate_sigma_mps: float) -> ReportedAccuracy:
        c = self.condition
        r = self.cfg.report_scale * math.exp(float(self._rep.value) - self._r_var)
        dops = (hdop / math.sqrt(2.0), hdop / math.sqrt(2.0), vdop)
        sig = tuple(r * math.hypot(c * s, d * uere_m) for s, d in zip(pos_sigma_ned_m, dops))
        v = c * float(np.linalg.norm(vel_sigma_ned_mps))
        sacc = r * math.hypot(v, pdop * range_rate_sigma_mps)
        return ReportedAccuracy(sig, math.sqrt(sum(s * s for s in sig)), sacc)


def error_ellipse(sigma_n_m: float, sigma_e_m: float) -> tuple[float, float, float]:
    """(semi-major σ, semi-minor σ, orientation of the major axis in degrees from true north)
    of a horizontal error with independent N/E components."""
    if sigma_n_m >= sigma_e_m:
        return sigma_n_m, sigma_e_m, 0.0
    return sigma_e_m, sigma_n_m, 90.0
