"""A small synthetic clean stream for the fuzzer's tests (the codec's Encoder, no emulator)."""

from __future__ import annotations

from protocol_spec.codec import Encoder

NMEA = (b"$GPGGA,100001.00,5103.26351,N,00343.04189,E,1,08,1.0,49.6,M,0.0,M,,*6A\r\n"
        b"$GPRMC,100001.00,A,5103.26351,N,00343.04189,E,0.0,0.0,010107,,,A*5D\r\n")
UBX = bytes([0xB5, 0x62, 0x01, 0x06, 52, 0]) + bytes(52) + b"\x00\x00"


def synthetic_stream(n_imu: int = 20) -> bytes:
    """hello, then imu/adc pairs every 10 ms, a GPS chunk (NMEA + UBX) and a PPS."""
    enc = Encoder()
    out = [enc.encode("hello", {"protocol_version": 1, "fw_major": 1, "fw_minor": 0, "fw_patch": 0,
                                "board_rev": 1, "reset_cause": 0, "selftest": 0x1FF, "imu_rate_hz": 100,
                                "adc_rate_hz": 100, "status_rate_hz": 1, "stream_mask": 0x3F,
                                "gps_baud": 9600}, t_us=1000)]
    for k in range(n_imu):
        t = 10_000 * (k + 1)
        out.append(enc.encode("imu_raw", {"gyro_x_raw": k, "gyro_y_raw": -k, "gyro_z_raw": 3,
                                          "accel_x_raw": 0, "accel_y_raw": 0, "accel_z_raw": -1024,
                                          "gyro_x_temp_raw": 0, "gyro_y_temp_raw": 0,
                                          "gyro_z_temp_raw": 0}, t_us=t))
        out.append(enc.encode("adc_raw", {"mag_x_adc": 2048, "mag_y_adc": 2000, "mag_z_adc": 1900,
                                          "diff_pressure_adc": 10}, t_us=t + 100))
        if k == n_imu // 2:
            out.append(enc.encode("gps_pps", {"pulse_count": 1}, t_us=t + 200))
            out.append(enc.encode("gps_bytes", {"data": NMEA}, t_us=t + 300))
            out.append(enc.encode("gps_bytes", {"data": UBX}, t_us=t + 400))
    return b"".join(out)


def clean_stream():
    from insboard.fuzz.stream import CleanStream
    return CleanStream(synthetic_stream())
