#!/usr/bin/env python3
"""A GPS-only host for the insboard board: its GPS fixes, written as estimates.

    python3 examples/gps_only_host.py PORT OUT
    insboard rehearse --host-cmd 'python3 examples/gps_only_host.py {port} {out}'

PORT is the board's serial port (a device path or a pyserial URL such as
``socket://127.0.0.1:5760``); OUT the estimates CSV it writes (docs/estimates.md). It reads the
GPS passthrough: the receiver's bytes arrive inside the board's ``gps_bytes`` frames and each
epoch's time pulse as a ``gps_pps`` frame (protocol_spec/PROTOCOL.md), so a fix can be put on
the board's clock: the GGA sentence after a pulse refers to that pulse. pynmeagps parses the
NMEA; ``protocol_spec.codec`` unpacks the frames (it is a plain, dependency-free decoder).
The program ends when the port closes (end of the run) or on Ctrl-C.
"""

from __future__ import annotations

import sys

import serial
from pynmeagps import NMEAReader

from protocol_spec.codec import Decoder, Frame

WRAP_US = 1 << 32          # t_us is a u32 microsecond counter: unwrap it


def main(port_url: str, out_path: str) -> int:
    port = serial.serial_for_url(port_url, baudrate=115200, timeout=0.05)
    decoder = Decoder()
    nmea = bytearray()
    last_us, wraps = None, 0
    pps_t_s = None                       # board time of the latest time pulse
    with open(out_path, "w") as out:
        out.write("t_s,lat_deg,lon_deg,alt_m,nav_mode\n")
        while True:
            try:
                data = port.read(4096)
            except (serial.SerialException, OSError):
                break                    # the board's link closed: the run is over
            except KeyboardInterrupt:
                break
            for ev in decoder.feed(data):
                if not isinstance(ev, Frame):
                    continue
                if last_us is not None and ev.t_us < last_us - WRAP_US // 2:
                    wraps += 1
                last_us = ev.t_us
                t_s = (ev.t_us + wraps * WRAP_US) / 1e6
                if ev.name == "gps_pps":
                    pps_t_s = t_s
                elif ev.name == "gps_bytes":
                    nmea += ev.fields["data"]
                    *lines, rest = bytes(nmea).split(b"\n")
                    nmea[:] = rest
                    for line in lines:
                        row = fix_row(line.strip(), pps_t_s)
                        if row:
                            out.write(row)
            out.flush()
    port.close()
    return 0


def fix_row(line: bytes, pps_t_s: float | None) -> str | None:
    """A CSV row from a GGA sentence with a fix (None for anything else). The receiver's
    binary UBX messages share the stream: a sentence starts at the line's last ``$``."""
    line = line[line.rfind(b"$"):]
    if pps_t_s is None or not line.startswith(b"$") or line[3:6] != b"GGA":
        return None
    try:
        msg = NMEAReader.parse(line)
    except Exception:            # noqa: BLE001 - a damaged sentence: skip it, as a receiver would
        return None
    if not msg.quality or msg.lat == "" or msg.alt == "":
        return None
    alt_ellipsoid_m = float(msg.alt) + float(msg.sep or 0.0)   # GGA height is above the geoid
    return f"{pps_t_s!r},{msg.lat!r},{msg.lon!r},{alt_ellipsoid_m!r},navigating\n"


if __name__ == "__main__":
    if len(sys.argv) != 3:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        sys.exit(2)
    sys.exit(main(sys.argv[1], sys.argv[2]))
