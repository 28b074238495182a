"""Planted bug: converts gyro words with a 12-bit lookup table, trusting the part's range
(±2047), so a CRC-valid frame with a larger value indexes past the table."""

from _common import events, port_arg

from protocol_spec.codec import Frame

RATE_DPS = [0.2439 * (k - 2048) for k in range(4096)]

for ev in events(port_arg()):
    if isinstance(ev, Frame) and ev.name == "imu_raw":
        total = sum(RATE_DPS[ev.fields[f"gyro_{a}_raw"] + 2048] for a in "xyz")
