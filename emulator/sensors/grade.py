"""Sensor grades: the error TRUTH of the transducers (what the emulator applies), as TOML files.

These are the emulator's hidden "Parameters" (pyins's sense); what a host filter *assumes* is its
own business and must never be read from here. A grade is a built-in name (``emulator/sensors/
grades/<name>.toml``: ``thesis`` (default), ``perfect``, ``tactical``) or a path to a TOML file with
the same sections and keys (all required, all numbers >= 0; errors name the file and key).
Sigma values are 1-sigma of the population: each seeded run draws its own unit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

from emulator.named_files import builtin_stems, read_toml, resolve_named_toml

GRADES_DIR = Path(__file__).with_name("grades")
DEFAULT_GRADE = "thesis"

_IMU = ("noise_density_{u}_rt_hz", "window_s", "fixed_offset_sigma_{u}", "turn_on_sigma_{u}",
        "bias_instability_{u}", "bias_corr_time_s", "rate_random_walk_{u}_rt_s",
        "temp_coeff_sigma_{u}_per_c", "scale_factor_sigma", "misalignment_sigma_deg", "self_heating_c")
SECTIONS: dict[str, tuple[str, ...]] = {
    "gyro": tuple(k.format(u="dps") for k in _IMU),
    "accel": tuple(k.format(u="mps2") for k in _IMU),
    "pressure": ("noise_density_pa_rt_hz", "window_s", "offset_sigma_pa", "temp_coeff_sigma_pa_per_c"),
    "diff_pressure": ("noise_density_pa_rt_hz", "window_s", "offset_sigma_pa"),
    "mag": ("noise_density_apm_rt_hz", "window_s"),
}
_POSITIVE = {"window_s", "bias_corr_time_s"}


class GradeError(ValueError):
    """A grade file is missing or invalid (the message names the file and key)."""


@dataclass(frozen=True)
class Grade:
    name: str
    description: str
    gyro: Mapping[str, float]
    accel: Mapping[str, float]
    pressure: Mapping[str, float]
    diff_pressure: Mapping[str, float]
    mag: Mapping[str, float]
    source: str = ""

    @property
    def error_free(self) -> bool:
        """Every error figure is 0 (the ``perfect`` grade): the board then gets ideal supplies
        too, so the wire carries the truth (up to the parts' quantisation)."""
        return all(v == 0 for sec in SECTIONS for k, v in getattr(self, sec).items()
                   if k not in _POSITIVE)


def builtin_grades() -> list[str]:
    return builtin_stems(GRADES_DIR)


def resolve_grade_path(name_or_path: str | Path) -> Path:
    return resolve_named_toml(name_or_path, GRADES_DIR, "sensor grade", GradeError)


def parse_grade(data: dict, source: str = "<grade>", default_name: str = "grade") -> Grade:
    extra = sorted(set(data) - set(SECTIONS) - {"name", "description"})
    if extra:
        raise GradeError(f"{source}: unknown key(s) {', '.join(map(repr, extra))}")
    sections: dict[str, Mapping[str, float]] = {}
    for sec, keys in SECTIONS.items():
        table = data.get(sec)
        if not isinstance(table, dict):
            raise GradeError(f"{source}: missing [{sec}] table")
        unknown = sorted(set(table) - set(keys))
        if unknown:
            raise GradeError(f"{source}: {sec}: unknown key(s) {', '.join(map(repr, unknown))} "
                             f"(allowed: {', '.join(keys)})")
        vals: dict[str, float] = {}
        for k in keys:
            if k not in table:
                raise GradeError(f"{source}: {sec}.{k}: missing")
            v = table[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise GradeError(f"{source}: {sec}.{k}: expected a finite number >= 0, got {v!r}")
            if k in _POSITIVE and v <= 0:
                raise GradeError(f"{source}: {sec}.{k}: must be > 0")
            if k == "window_s" and not 0.001 <= v <= 10.0:
                raise GradeError(f"{source}: {sec}.{k}: {v} out of range [0.001, 10]")
            vals[k] = float(v)
        sections[sec] = MappingProxyType(vals)
    name = data.get("name", default_name)
    desc = data.get("description", "")
    if not isinstance(name, str) or not isinstance(desc, str):
        raise GradeError(f"{source}: 'name' and 'description' must be strings")
    return Grade(name=name, description=desc, source=source, **sections)  # type: ignore[arg-type]


def load_grade(name_or_path: str | Path | Grade = DEFAULT_GRADE) -> Grade:
    """A built-in grade by name, a grade TOML file by path, or a Grade (returned as is)."""
    if isinstance(name_or_path, Grade):
        return name_or_path
    path = resolve_grade_path(name_or_path)
    data = read_toml(path, GradeError)
    return parse_grade(data, source=str(path), default_name=path.stem)
