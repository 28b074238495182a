"""GPS measurement noise from what the receiver reports about itself.

With ``use_receiver_accuracy`` the position noise comes from the receiver's own estimate: the
per-axis 1-σ (N, E, D) of NMEA GST when the stream carries it (a diagonal NED covariance rotated
into ECEF), else UBX pAcc taken as a 3-D 1-σ figure (pAcc/√3 per axis); velocity from sAcc/√3.
Each σ is raised to a floor (a receiver's estimate can be optimistic; a floor keeps one lucky
epoch from pinning the filter) and multiplied by an inflation factor. Without a reported figure,
or with ``use_receiver_accuracy`` off, the profile's fixed σ applies (isotropic).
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


def fix_noise(model: EstimationModel, fix: GpsFix, mat_ne: np.ndarray | None,
              inflation: float = 1.0) -> FixNoise:
    """Measurement noise of one fix (see the module docstring). ``mat_ne`` (ECEF→NED at the fix)
    is needed for the per-axis GST figures; ``inflation`` multiplies the profile's own."""
    sp, sv = model.gps_pos_sigma_m, model.gps_vel_sigma_mps
    if not (model.use_receiver_accuracy or fix.source == "pvt"):
        return FixNoise(None, sp, sv)
    k = model.gps_acc_inflation * inflation
    fp, fv = model.gps_pos_floor_m, model.gps_vel_floor_mps
    if fix.vel_acc_mps is not None and fix.vel_acc_mps > 0:
        sv = max(fix.vel_acc_mps / _SQRT3, fv) * k
    sig = fix.sigma_ned_m
    if sig is not None and mat_ne is not None and fix.source != "pvt":
        s2 = [(max(s, fp) * k) ** 2 for s in sig]
        r = (mat_ne.T * s2) @ mat_ne
        return FixNoise(r, math.sqrt(sum(s2) / 3.0), sv)
    if fix.pos_acc_m is not None and fix.pos_acc_m > 0:
        sp = max(fix.pos_acc_m / _SQRT3, fp) * k
    return FixNoise(None, sp, sv)
