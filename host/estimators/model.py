"""What the filter ASSUMES about the sensors (kept apart from the emulator's error truth).

An ``EstimationModel`` holds noise densities, initial bias uncertainties and bias dynamics; the
built-in profiles live in ``host/estimators/profiles/<name>.toml`` and any TOML file path with the
same keys is accepted. Angles in the TOML are in degrees for readability (keys say so); the
dataclass holds SI.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

PROFILE_DIR = Path(__file__).with_name("profiles")


@dataclass(frozen=True)
class EstimationModel:
    """Filter assumptions (SI). White noise as one-sided densities (= random-walk coefficients)."""

    gyro_arw_rps_rthz: float          # angle random walk incl. quantisation
    accel_vrw_mps2_rthz: float        # velocity random walk incl. quantisation
    gyro_bias_sigma_rps: float        # initial (turn-on) bias σ
    accel_bias_sigma_mps2: float
    gyro_bias_rw_rps_rts: float       # bias random walk (instability, temperature drift)
    accel_bias_rw_mps2_rts: float
    gyro_scale_sigma: float           # unmodelled scale factor → attitude noise σ_sf²·ω²·τ_sf
    gyro_scale_tau_s: float
    accel_scale_sigma: float          # the same for the accelerometer, on |f + g|
    gps_pos_sigma_m: float            # per axis, when the receiver gives no accuracy
    gps_vel_sigma_mps: float
    use_receiver_accuracy: bool       # R from pAcc/sAcc (3-D figures, /√3 per axis)
    gate_sigma: float                 # innovation gate (PX4: 5σ)
    init_heading_sigma_rad: float
    init_tilt_sigma_rad: float
    reset_after_rejections: int       # consecutive rejected fixes → reset to GPS
    static_gyro_sigma_rps: float      # gyro std below which the IMU is deemed static
    baro_alt_sigma_m: float = 0.0     # white noise of one 1 Hz baro altitude update; 0: no baro aiding
    baro_bias_rw_mps_rts: float = 0.0  # random walk of the baro altitude bias (weather, drift)
    baro_scale_sigma: float = 0.0     # unmodelled pressure-altitude scale error → bias noise ∝ v_up
    baro_scale_tau_s: float = 60.0
    # reported accuracy (use_receiver_accuracy): σ = max(reported, floor) · inflation
    gps_pos_floor_m: float = 0.0      # per axis
    gps_vel_floor_mps: float = 0.0
    gps_acc_inflation: float = 1.0
    # GPS position error model (host/estimators/gps_error.py): "white" (each fix independent),
    # "gauss-markov" (white share and correlation time as given), "learn" (both learned from the
    # fixes, these values as the prior)
    gps_error_model: str = "white"
    gps_white_share: float = 1.0      # share of the fix variance that is white
    gps_error_tau_s: float = 60.0     # correlation time of the rest
    gps_nis_adapt: bool = False       # innovation-based R inflation
    gps_nis_window: int = 100         # fixes
    gps_max_inflation: float = 3.0
    gps_report_learn: bool = False    # learn how informative the reported accuracy is (gps_noise.py)

    @classmethod
    def from_dict(cls, d: dict) -> "EstimationModel":
        deg = math.radians
        try:
            return cls(
                gyro_arw_rps_rthz=deg(float(d["gyro_arw_dps_rthz"])),
                accel_vrw_mps2_rthz=float(d["accel_vrw_mps2_rthz"]),
                gyro_bias_sigma_rps=deg(float(d["gyro_bias_sigma_dps"])),
                accel_bias_sigma_mps2=float(d["accel_bias_sigma_mps2"]),
                gyro_bias_rw_rps_rts=deg(float(d["gyro_bias_rw_dps_rts"])),
                accel_bias_rw_mps2_rts=float(d["accel_bias_rw_mps2_rts"]),
                gyro_scale_sigma=float(d.get("gyro_scale_sigma", 0.0)),
                gyro_scale_tau_s=float(d.get("gyro_scale_tau_s", 3.0)),
                accel_scale_sigma=float(d.get("accel_scale_sigma", 0.0)),
                gps_pos_sigma_m=float(d["gps_pos_sigma_m"]),
                gps_vel_sigma_mps=float(d["gps_vel_sigma_mps"]),
                use_receiver_accuracy=bool(d.get("use_receiver_accuracy", False)),
                gate_sigma=float(d.get("gate_sigma", 5.0)),
                init_heading_sigma_rad=deg(float(d.get("init_heading_sigma_deg", 10.0))),
                init_tilt_sigma_rad=deg(float(d.get("init_tilt_sigma_deg", 2.0))),
                reset_after_rejections=int(d.get("reset_after_rejections", 10)),
                static_gyro_sigma_rps=deg(float(d.get("static_gyro_sigma_dps", 1.0))),
                baro_alt_sigma_m=float(d.get("baro_alt_sigma_m", 0.0)),
                baro_bias_rw_mps_rts=float(d.get("baro_bias_rw_mps_rts", 0.0)),
                baro_scale_sigma=float(d.get("baro_scale_sigma", 0.0)),
                baro_scale_tau_s=float(d.get("baro_scale_tau_s", 60.0)),
                gps_pos_floor_m=float(d.get("gps_pos_floor_m", 0.0)),
                gps_vel_floor_mps=float(d.get("gps_vel_floor_mps", 0.0)),
                gps_acc_inflation=float(d.get("gps_acc_inflation", 1.0)),
                gps_error_model=str(d.get("gps_error_model", "white")),
                gps_white_share=float(d.get("gps_white_share", 1.0)),
                gps_error_tau_s=float(d.get("gps_error_tau_s", 60.0)),
                gps_nis_adapt=bool(d.get("gps_nis_adapt", False)),
                gps_nis_window=int(d.get("gps_nis_window", 100)),
                gps_max_inflation=float(d.get("gps_max_inflation", 3.0)),
                gps_report_learn=bool(d.get("gps_report_learn", False)),
            )._checked()
        except KeyError as exc:
            raise ValueError(f"estimation model: missing key {exc.args[0]!r}") from None
        except (TypeError, ValueError) as exc:
            raise ValueError(f"estimation model: bad value ({exc})") from None

    def _checked(self) -> "EstimationModel":
        if self.gps_error_model not in ("white", "gauss-markov", "learn"):
            raise ValueError(f"estimation model: gps_error_model {self.gps_error_model!r} "
                             "(white, gauss-markov or learn)")
        if not (0.0 < self.gps_white_share <= 1.0 and self.gps_error_tau_s > 0.0
                and self.gps_nis_window >= 1 and self.gps_max_inflation >= 1.0
                and self.gps_acc_inflation > 0.0 and self.gps_pos_floor_m >= 0.0
                and self.gps_vel_floor_mps >= 0.0):
            raise ValueError("estimation model: gps_white_share in (0, 1], gps_error_tau_s > 0, "
                             "gps_nis_window >= 1, gps_max_inflation >= 1, floors >= 0")
        return self

    @classmethod
    def load(cls, name_or_path: str = "thesis") -> "EstimationModel":
        """A built-in profile name (``thesis``, ``tactical``) or a TOML file path."""
        p = Path(name_or_path)
        if not p.suffix:
            p = PROFILE_DIR / f"{name_or_path}.toml"
        if not p.is_file():
            known = ", ".join(sorted(q.stem for q in PROFILE_DIR.glob("*.toml")))
            raise ValueError(f"unknown estimation profile {name_or_path!r} (known: {known})")
        try:
            data = tomllib.loads(p.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{p}: {exc}") from None
        return cls.from_dict(data.get("model", data))

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}
