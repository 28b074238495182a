"""A link that records the board's output to a file (for ``insboard decode``); no input.

Writes are buffered by Python's file object and never block on a reader; the buffer is pushed
to the OS at least every ``flush_interval_s`` of wall time (0.2 s by default) so that a reader
following the file, or a killed emulator, is at most that far behind. ``pending_bytes()`` is
always 0 and ``wait_writable`` always True.
"""

from __future__ import annotations

import os
import time

from emulator.links.base import BufferedLink


class FileLink(BufferedLink):
    def __init__(self, path: str | os.PathLike[str], *, flush_interval_s: float = 0.2) -> None:
        super().__init__(0)
        self.path = os.fspath(path)
        self._fh = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        self.description = f"file:{self.path}"
        self.counters.clients_seen = 1
        self.flush_interval_s = flush_interval_s
        self._last_flush = float("-inf")        # the first write goes out at once

    def _send(self, data: memoryview) -> int:
        n = self._fh.write(data)
        now = time.monotonic()
        if now - self._last_flush >= self.flush_interval_s:
            self._fh.flush()
            self._last_flush = now
        return n

    def close(self) -> None:
        if not self.closed:
            self._fh.close()
        super().close()
