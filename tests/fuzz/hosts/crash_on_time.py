"""Planted bug: IMU rate from consecutive t_us without unwrapping or checking the order, so a
t_us that does not increase (a repeat, a step back, a wrap) divides by zero or fails an assert."""

from _common import events, port_arg

from protocol_spec.codec import Frame

last_t_us = None
for ev in events(port_arg()):
    if isinstance(ev, Frame) and ev.name == "imu_raw":
        if last_t_us is not None:
            rate_hz = 1e6 / (ev.t_us - last_t_us)
            assert rate_hz > 0, f"IMU rate {rate_hz} Hz"
        last_t_us = ev.t_us
