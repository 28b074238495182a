"""Shared by the deliberately buggy host programs: open the port, decode, yield events.

Each program is a small, plausible host with one planted bug; the fuzzer knows none of them.
They end quietly (exit 0) when the port goes away, as a well-behaved host would.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator

import serial

from protocol_spec.codec import Decoder, Event


def events(port: str) -> Iterator[Event]:
    """Every decoder event from ``port`` until it closes."""
    link = serial.serial_for_url(port, timeout=0.2)
    dec = Decoder()
    while True:
        try:
            data = link.read(4096)
        except (serial.SerialException, OSError):
            return
        if data:
            yield from dec.feed(data)


def port_arg() -> str:
    if len(sys.argv) != 2:
        sys.exit("usage: PROGRAM PORT")
    return sys.argv[1]
