"""insboard.own_host.Relay: every byte reaches a slow program, in order; the board is held back
meanwhile (never dropped); a stopped main loop releases the held reader."""

from __future__ import annotations

import threading
import time

import serial

from insboard import own_host
from insboard.own_host import Relay


class _Board:
    def __init__(self) -> None:
        self.written = bytearray()

    def write(self, data: bytes) -> None:
        self.written += data


def test_slow_reader_gets_everything_and_holds_the_board(monkeypatch) -> None:
    monkeypatch.setattr(own_host, "HIGH_WATER_BYTES", 4096)
    relay = Relay("pty")
    board = _Board()
    relay.start(board, lambda: True)
    got = bytearray()
    port = serial.serial_for_url(relay.url, timeout=0.05)

    def slow_client() -> None:
        port.write(b"cmd")
        while True:
            try:
                chunk = port.read(512)
            except serial.SerialException:
                return
            got.extend(chunk)
            time.sleep(0.002)

    t = threading.Thread(target=slow_client, daemon=True)
    t.start()
    data = bytes(range(256)) * 200                  # 51 200 bytes in 1 KiB pieces
    for i in range(0, len(data), 1024):
        relay.heartbeat()
        relay.forward(data[i:i + 1024])
    relay.close(drain_s=10.0)
    t.join(5.0)
    port.close()
    assert bytes(got) == data and relay.bytes_not_relayed == 0
    assert bytes(board.written) == b"cmd" and relay.bytes_to_board == 3


def test_a_stopped_main_loop_releases_the_reader(monkeypatch) -> None:
    monkeypatch.setattr(own_host, "HIGH_WATER_BYTES", 1024)
    monkeypatch.setattr(own_host, "BEAT_S", 0.2)
    relay = Relay("tcp")
    relay.start(_Board(), lambda: True)
    sock = serial.serial_for_url(relay.url, timeout=0.05)   # connects, never reads
    time.sleep(0.3)                                   # the client is accepted and ready
    relay.heartbeat()
    t0 = time.monotonic()
    for _ in range(12):                               # more than loopback socket buffers take
        relay.forward(b"x" * 500_000)
    # held once until the heartbeat went stale, then queued without holding
    assert 0.15 < time.monotonic() - t0 < 2.5 and not relay.holding
    assert relay.link.pending_bytes() > 0 and relay.bytes_not_relayed == 0   # kept, not dropped
    relay.abandon()
    relay.close(0.0)
    sock.close()
