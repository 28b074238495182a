"""Helpers for CLI tests with real subprocesses: start ``insboard …``, wait for a line, signal it,
time its exit; a TCP board stand-in that streams known bytes."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "host_app"))
from hostapp_synth import synthetic_stream  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SYNC = b"\x00"          # a COBS delimiter: the decoder skips it; sent until the host is reading


class Proc:
    """``python -m insboard.cli ARGS`` with stdout/stderr collected on threads."""

    def __init__(self, args: list[str], *, stdin: int | None = subprocess.DEVNULL,
                 cwd: Path | None = None) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        env.pop("INSBOARD_TRACEBACK", None)
        self.p = subprocess.Popen([sys.executable, "-m", "insboard.cli", *args], cwd=cwd or REPO,
                                  stdin=stdin, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  env=env)
        self.out: list[str] = []
        self.err: list[str] = []
        self._threads = [threading.Thread(target=self._drain, args=(s, buf), daemon=True)
                         for s, buf in ((self.p.stdout, self.out), (self.p.stderr, self.err))]
        for t in self._threads:
            t.start()

    @staticmethod
    def _drain(stream, buf: list[str]) -> None:
        for raw in stream:
            buf.append(raw.decode(errors="replace"))

    def wait_for(self, needle: str, timeout_s: float = 60.0) -> None:
        """Until ``needle`` appears in stdout or stderr (fails if the process ends first)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if any(needle in ln for ln in self.out + self.err):
                return
            if self.p.poll() is not None:
                time.sleep(0.2)
                if any(needle in ln for ln in self.out + self.err):
                    return
                raise AssertionError(f"exited {self.p.returncode} before {needle!r}: "
                                     f"{self.text()[-2000:]}")
            time.sleep(0.02)
        raise AssertionError(f"no {needle!r} within {timeout_s} s: {self.text()[-2000:]}")

    def signal_and_time(self, sig: int, limit_s: float = 30.0) -> float:
        """Send ``sig``; the wall seconds until the process exited."""
        t0 = time.monotonic()
        self.p.send_signal(sig)
        try:
            self.p.wait(limit_s)
        finally:
            if self.p.poll() is None:
                self.p.kill()
                self.p.wait()
        dt = time.monotonic() - t0
        for t in self._threads:
            t.join(5)
        return dt

    def finish(self, timeout_s: float = 60.0) -> int:
        try:
            return self.p.wait(timeout_s)
        finally:
            for t in self._threads:
                t.join(5)

    def text(self) -> str:
        return "".join(self.out) + "".join(self.err)


class TcpBoard(threading.Thread):
    """A one-client TCP server: after accept it sends SYNC bytes until ``reading()`` says the
    host has started recording, then ``payload`` in ``chunk``-byte pieces (``pause_s`` apart),
    then stays connected (``repeat``: sends the payload again and again) until ``close()``."""

    def __init__(self, payload: bytes, *, reading=None, chunk: int = 1024,
                 pause_s: float = 0.002, repeat: bool = False) -> None:
        super().__init__(daemon=True)
        self.srv = socket.socket()
        self.srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.srv.bind(("127.0.0.1", 0))
        self.srv.listen(1)
        self.port = self.srv.getsockname()[1]
        self.payload, self.reading, self.chunk = payload, reading, chunk
        self.pause_s, self.repeat = pause_s, repeat
        self.done = threading.Event()
        self._closed = threading.Event()

    @property
    def url(self) -> str:
        return f"socket://127.0.0.1:{self.port}"

    def run(self) -> None:
        self.srv.settimeout(60)
        try:
            conn, _ = self.srv.accept()
        except OSError:
            return
        try:
            while self.reading is not None and not self.reading() and not self._closed.is_set():
                conn.sendall(SYNC)
                time.sleep(0.02)
            while not self._closed.is_set():
                for i in range(0, len(self.payload), self.chunk):
                    if self._closed.is_set():
                        break
                    conn.sendall(self.payload[i:i + self.chunk])
                    time.sleep(self.pause_s)
                self.done.set()
                if not self.repeat:
                    break
            self._closed.wait(120)
        except OSError:
            pass
        finally:
            conn.close()

    def close(self) -> None:
        self._closed.set()
        self.srv.close()


def stream(duration_s: float) -> bytes:
    return synthetic_stream(duration_s)
