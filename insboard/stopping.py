"""Stopping a long command cleanly on Ctrl-C (SIGINT) or SIGTERM.

``with stop_on_signals() as stop:`` installs handlers that only *note* the signal; a loop
checks ``if stop:`` at its next safe point (a slice boundary), writes what it has and returns
``stop.exit_status`` (130 for SIGINT, 143 for SIGTERM). ``on_stop`` callbacks run inside the
handler (e.g. ``Runner.stop``; keep them tiny). Outside the main thread nothing is installed.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager


class StopRequest:
    """Which signal asked to stop (None: none yet)."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self.on_stop: list[Callable[[], None]] = []

    def __bool__(self) -> bool:
        return self.signum is not None

    @property
    def exit_status(self) -> int:
        return 128 + self.signum if self.signum is not None else 0

    def _handle(self, signum: int, _frame: object) -> None:
        self.signum = signum
        for fn in self.on_stop:
            fn()


@contextmanager
def stop_on_signals() -> Iterator[StopRequest]:
    req = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield req
        return
    old = {s: signal.signal(s, req._handle) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield req
    finally:
        for s, h in old.items():
            signal.signal(s, h)
