"""Verdicts on a target run: crash and hang findings, and their de-duplication signature.

* **crash**: the program exited non-zero or died by a signal while its stream was still being
  delivered (:data:`ALWAYS_CRASH` signals count even after the link closed);
* **hang**: it stopped reading (its backlog did not drain) for ``hang_s`` while bytes were pending;
* **check**: the user's ``--check`` command failed on the program's output.

How a program ends after its link has closed is not a finding (a host that waits for its board to
come back is not wrong), except a death by SIGSEGV, SIGABRT or SIGBUS.
"""

from __future__ import annotations

import re
import signal
from dataclasses import dataclass

ALWAYS_CRASH = frozenset({signal.SIGSEGV, signal.SIGABRT, signal.SIGBUS})
_NUM = re.compile(r"0x[0-9a-fA-F]+|\d+(\.\d+)?")
_PATHISH = re.compile(r"/[^\s:'\"]+")


@dataclass(frozen=True)
class Verdict:
    kind: str                # crash | hang | check
    exit_status: int | None
    stderr_tail: str

    @property
    def signature(self) -> str:
        return signature(self.kind, self.exit_status, self.stderr_tail)


def crash_after_close(exit_status: int | None) -> bool:
    """A death after the link closed that is still a finding (SIGSEGV/SIGABRT/SIGBUS)."""
    return exit_status is not None and exit_status < 0 and -exit_status in ALWAYS_CRASH


def crash_while_delivering(exit_status: int | None) -> bool:
    """An ending while the stream is still being delivered that is a crash finding."""
    return exit_status is not None and exit_status != 0


def signature(kind: str, exit_status: int | None, stderr_tail: str) -> str:
    """What two findings must share to be one: kind, how the program ended (exit status class)
    and its last stderr line with numbers, hex and paths blanked out."""
    last = stderr_tail.split(" | ")[-1] if stderr_tail else ""
    last = _NUM.sub("N", _PATHISH.sub("PATH", last)).strip()
    if kind == "hang":
        return "hang"
    end = "none" if exit_status is None else (f"signal {-exit_status}" if exit_status < 0 else "exit")
    return f"{kind}|{end}|{last}"
