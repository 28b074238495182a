"""GPS measurement noise from what the receiver reports about itself.

With ``use_receiver_accuracy`` the position noise comes from the receiver's own estimate: the
per-axis 1-σ (N, E, D) of NMEA GST when the stream carries it (a diagonal NED covariance rotated
into ECEF), else UBX pAcc taken as a 3-D 1-σ figure (pAcc/√3 per axis); velocity from sAcc/√3.
Each σ is raised to a floor (a receiver's estimate can be optimistic; a floor keeps one lucky
epoch from pinning the filter) and multiplied by an inflation factor. Without a reported figure,
or with ``use_receiver_accuracy`` off, the profile's fixed σ applies (isotropic).

With ``gps_report_learn`` the floored per-axis variance is first shrunk toward its running mean
by how informative the reports have proved (:class:`ReportCalibration`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from host.estimators.model import EstimationModel
from host.samples import GpsFix

_SQRT3 = math.sqrt(3.0)


@dataclass(frozen=True, slots=True)
class FixNoise:
    r_pos_e_m2: np.ndarray | None   # (3, 3) ECEF covariance, or None: isotropic pos_sigma_m²
    pos_sigma_m: float              # rms per-axis σ (initialisation, resets)
    vel_sigma_mps: float
    reported: "FixNoise | None" = None   # with a calibration: the unshrunk report (the
                                         # Gauss-Markov share keeps it, gps_aiding.py)


class ReportCalibration:
    """How much of the reported variance's epoch-to-epoch variation is real, learned from the
    innovations (a two-component variance-component estimate, after LS-VCE: Teunissen &
    Amiri-Simkooei 2008; covariance matching of the innovations: Mehra 1970).

    Per axis i (local N, E, D) of fix k, with v the reported variance (floored, uninflated),
    m its running mean (window ``window`` fixes, before fix k), w the white share of the error
    model, ν the position innovation and S = (H P⁻ Hᵀ)ᵢᵢ its predicted share from the state,

        E[ν² − S] = α·w·m + γ·w·(v − m),

    i.e. the true white variance is a constant part plus a part that follows the report. The
    two coefficients are the weighted least-squares fit (weights 1/(S + R)², the variance of
    ν² being 2(S + R)²; exponential forgetting over ``window`` fixes), its covariance from the
    residual scatter. β̂ = γ/α is the share of the report's variation that is real (1: the
    report tracks the error; 0: its variation is noise), combined with the prior β ~ N(1,
    ``prior_sd``²) — trust the receiver until its fixes say otherwise — as the posterior mean,
    kept in [0, 1]. The white share of the fix's variance (its R) is then w·(m + β·(v − m)):
    the level stays the report's (the NIS inflation corrects an optimistic one), only the
    epoch-to-epoch weighting is shrunk; the innovations identify R, so the correlated
    (Gauss-Markov) share keeps the report as it is.
    """

    def __init__(self, window: int = 300, prior_sd: float = 1.0, min_samples: int = 10) -> None:
        self.window, self.prior_sd, self.min_samples = window, prior_sd, min_samples
        self.mean_ned: np.ndarray | None = None
        self.beta = 1.0
        self.beta_hat = math.nan          # the data's own estimate (NaN until it has one)
        self._n = 0
        self._a = np.zeros((2, 2))
        self._b = np.zeros(2)
        self._yy = 0.0
        self._neff = 0.0

    def shrink(self, var_ned_m2: np.ndarray) -> np.ndarray:
        """The per-axis variance to use for a fix reporting ``var_ned_m2``."""
        m = self.mean_ned
        return var_ned_m2 if m is None else m + self.beta * (var_ned_m2 - m)

    def add(self, var_ned_m2: np.ndarray, white_share: float, nu_ned_m: np.ndarray,
            s_ned_m2: np.ndarray, r_ned_m2: np.ndarray) -> None:
        """One accepted fix: its reported per-axis variance (floored, uninflated), the white
        share of the error model, the position innovation and the diagonals of H P⁻ Hᵀ and of
        the R used (NED)."""
        v = np.asarray(var_ned_m2, float)
        m = self.mean_ned
        if m is not None:
            rho = 1.0 - 1.0 / self.window
            pred = np.asarray(s_ned_m2, float) + np.asarray(r_ned_m2, float)
            x = np.stack([white_share * m, white_share * (v - m)]) / pred       # (2, axes)
            y = (np.asarray(nu_ned_m, float) ** 2 - s_ned_m2) / pred
            self._a = rho * self._a + x @ x.T
            self._b = rho * self._b + x @ y
            self._yy = rho * self._yy + float(y @ y)
            self._neff = rho * self._neff + len(y)
            self._solve()
        self._n += 1
        k = 1.0 / min(self._n, self.window)
        self.mean_ned = v.copy() if m is None else m + k * (v - m)

    def _solve(self) -> None:
        if self._neff < self.min_samples:
            return
        det = self._a[0, 0] * self._a[1, 1] - self._a[0, 1] ** 2
        if not det > 1e-12 * max(self._a[0, 0] * self._a[1, 1], 1e-300):
            return
        inv = np.array([[self._a[1, 1], -self._a[0, 1]], [-self._a[0, 1], self._a[0, 0]]]) / det
        alpha, gamma = inv @ self._b
        if not alpha > 0.0:
            return
        s2 = max(self._yy - float(self._b @ inv @ self._b), 0.0) / max(self._neff - 2.0, 1.0)
        cov = s2 * inv
        bh = gamma / alpha
        var_b = (cov[1, 1] - 2.0 * bh * cov[0, 1] + bh * bh * cov[0, 0]) / (alpha * alpha)
        self.beta_hat = float(bh)
        p0 = 1.0 / (self.prior_sd * self.prior_sd)
        pd = 1.0 / var_b if var_b > 0.0 else 0.0
        self.beta = float(min(1.0, max(0.0, (p0 + pd * bh) / (p0 + pd))))


def reported_var_ned(model: EstimationModel, fix: GpsFix, gst: bool) -> np.ndarray | None:
    """The fix's reported per-axis position variance (N, E, D), floored, uninflated: GST's
    σ when ``gst`` (and the fix has them), else (pAcc/√3)² on every axis; None: no report."""
    fp = model.gps_pos_floor_m
    if gst and fix.sigma_ned_m is not None:
        return np.array([max(s, fp) ** 2 for s in fix.sigma_ned_m])
    if fix.pos_acc_m is not None and fix.pos_acc_m > 0:
        return np.full(3, max(fix.pos_acc_m / _SQRT3, fp) ** 2)
    return None


def fix_noise(model: EstimationModel, fix: GpsFix, mat_ne: np.ndarray | None,
              inflation: float = 1.0, calib: ReportCalibration | None = None) -> FixNoise:
    """Measurement noise of one fix (see the module docstring). ``mat_ne`` (ECEF→NED at the fix)
    is needed for the per-axis GST figures; ``inflation`` multiplies the profile's own;
    ``calib`` shrinks a receiver's report (not the host's own PVT)."""
    sp, sv = model.gps_pos_sigma_m, model.gps_vel_sigma_mps
    if not (model.use_receiver_accuracy or fix.source == "pvt"):
        return FixNoise(None, sp, sv)
    k = model.gps_acc_inflation * inflation
    fp, fv = model.gps_pos_floor_m, model.gps_vel_floor_mps
    if fix.vel_acc_mps is not None and fix.vel_acc_mps > 0:
        sv = max(fix.vel_acc_mps / _SQRT3, fv) * k
    gst = fix.sigma_ned_m is not None and mat_ne is not None and fix.source != "pvt"
    if calib is not None and fix.source != "pvt":
        var = reported_var_ned(model, fix, gst)
        if var is None:
            return FixNoise(None, sp, sv)
        raw, s2 = var * (k * k), calib.shrink(var) * (k * k)
        if gst:
            return FixNoise((mat_ne.T * s2) @ mat_ne, math.sqrt(float(s2.mean())), sv,
                            FixNoise((mat_ne.T * raw) @ mat_ne, math.sqrt(float(raw.mean())), sv))
        return FixNoise(None, math.sqrt(float(s2.mean())), sv,
                        FixNoise(None, math.sqrt(float(raw.mean())), sv))
    if gst:
        s2 = [(max(s, fp) * k) ** 2 for s in fix.sigma_ned_m]
        r = (mat_ne.T * s2) @ mat_ne
        return FixNoise(r, math.sqrt(sum(s2) / 3.0), sv)
    if fix.pos_acc_m is not None and fix.pos_acc_m > 0:
        sp = max(fix.pos_acc_m / _SQRT3, fp) * k
    return FixNoise(None, sp, sv)
