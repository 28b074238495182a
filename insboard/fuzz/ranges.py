"""The documented value ranges of telemetry fields, where the parts' word widths give one.

spec.toml gives each field a wire type (its type range); the parts' datasheets, as quoted in
the spec's field docs, give a narrower range of values the board can really send. Structure
mutations use both ends of each, and the values just outside the documented one.
"""

from __future__ import annotations

from protocol_spec.messages import ENUMS, FLAGS, MESSAGES_BY_ID, FieldDesc

_S12 = (-2048, 2047)    # 12-bit two's complement, sign-extended
#: (message, field) -> (min, max) the parts can produce
DOCUMENTED: dict[tuple[str, str], tuple[int, int]] = {
    # imu_raw doc: ADIS16100 12-bit two's-complement rate words, sign-extended
    **{("imu_raw", f"gyro_{a}_raw"): _S12 for a in "xyz"},
    # ADIS16100 temperature channel: 12-bit two's complement (datasheet TEMP output)
    **{("imu_raw", f"gyro_{a}_temp_raw"): _S12 for a in "xyz"},
    # imu_raw doc: LIS3LV02DQ 12-bit right-justified outputs at +-2 g
    **{("imu_raw", f"accel_{a}_raw"): _S12 for a in "xyz"},
    # adc_raw doc: 12-bit ADC counts
    **{("adc_raw", f): (0, 4095) for f in ("mag_x_adc", "mag_y_adc", "mag_z_adc", "diff_pressure_adc")},
    # air_data: SCP1000 19-bit pressure, 14-bit two's-complement temperature
    ("air_data", "pressure_raw"): (0, (1 << 19) - 1),
    ("air_data", "pressure_temp_raw"): (-8192, 8191),
}


def boundary_values(msg_id: int, f: FieldDesc) -> list[int]:
    """Type min/max, 0, and the documented range's ends and the values just outside them;
    for an enum one past its largest member, for a flag set the undefined bits."""
    lo, hi = int(f.min_value), int(f.max_value)
    vals = {lo, hi, 0}
    m = MESSAGES_BY_ID[msg_id]
    doc = DOCUMENTED.get((m.name, f.name))
    if doc is not None:
        vals |= {doc[0], doc[1], doc[0] - 1, doc[1] + 1}
    if f.enum and f.enum in ENUMS:
        vals.add(max(ENUMS[f.enum].values()) + 1)
    if f.flags and f.flags in FLAGS:
        defined = sum(1 << b for b in FLAGS[f.flags].values())
        vals.add(hi & ~defined)
    return sorted(v for v in vals if lo <= v <= hi)
