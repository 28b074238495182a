"""The campaign's progress line (cases, findings, rate) on a terminal; silent otherwise."""

from __future__ import annotations

import time
from typing import Any, TextIO


class Progress:
    def __init__(self, stream: TextIO, *, budget_s: float | None, cases: int | None) -> None:
        self.stream = stream
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.budget_s = budget_s
        self.cases = cases
        self._last = 0.0

    def _bar(self, frac: float, width: int = 24) -> str:
        n = int(max(0.0, min(1.0, frac)) * width)
        return "[" + "#" * n + "-" * (width - n) + "]"

    def update(self, camp: Any) -> None:
        if not self.tty or time.monotonic() - self._last < 0.25:
            return
        self._last = time.monotonic()
        st = camp.stats
        t = camp.elapsed_s()
        frac = (t / self.budget_s) if self.budget_s else (st.cases / self.cases if self.cases else 0.0)
        rate = st.mutations / t if t > 0 else 0.0
        self.stream.write(f"\r{self._bar(frac)} {t:6.1f} s  cases {st.cases}  findings "
                          f"{len(camp.findings)}  {rate:7.0f} mut/s ")
        self.stream.flush()

    def update_board(self, camp: Any) -> None:
        """The same line for ``--board`` campaigns (cases, findings, cases/s)."""
        if not self.tty or time.monotonic() - self._last < 0.25:
            return
        self._last = time.monotonic()
        t = camp.elapsed_s()
        frac = (t / self.budget_s) if self.budget_s else (camp.cases / self.cases if self.cases else 0.0)
        self.stream.write(f"\r{self._bar(frac)} {t:6.1f} s  cases {camp.cases}  findings "
                          f"{len(camp.findings)}  {camp.cases / t if t else 0:5.1f} cases/s ")
        self.stream.flush()

    def end_line(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()

    def finding(self, f: Any) -> None:
        if self.tty:
            self.stream.write("\r" + " " * 78 + "\r")
        self.stream.write(f"finding: {f.verdict.kind} at case {f.case} ({len(f.mutations)} mutation(s), "
                          f"{f.minimised} minimised) → {f.stream_path}\n")
        self.stream.flush()

    def done(self, camp: Any) -> None:
        if self.tty:
            self._last = 0.0
            self.update(camp)
            self.stream.write("\n")
            self.stream.flush()
