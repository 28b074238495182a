"""Reading a fault file: TOML ``[[fault]]`` tables (or a top-level ``faults = [...]``)."""

from __future__ import annotations

import tomllib
from pathlib import Path

from emulator.faults.catalogue import Fault, FaultFileError, check_fault, check_schedule
from emulator.named_files import read_text


def load_faults(path: str, end_s: float | None = None) -> list[Fault]:
    """Parse and check a fault file (sorted by ``at_s``); with ``end_s`` also the schedule
    (:func:`check_schedule`). Errors: :class:`FaultFileError`, one line naming the entry."""
    text = read_text(Path(path), FaultFileError, "fault file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise FaultFileError(f"fault file {path}: not TOML: {str(exc).splitlines()[0]}") from None
    extra = sorted(set(data) - {"fault", "faults"})
    if extra:
        raise FaultFileError(f"fault file {path}: unknown top-level key(s) {', '.join(extra)} "
                             f"(expected [[fault]] tables)")
    entries = data.get("fault", data.get("faults", []))
    if not isinstance(entries, list):
        raise FaultFileError(f"fault file {path}: expected [[fault]] entries")
    out = [check_fault(e, f"fault file {path}, entry {i + 1}", i + 1) for i, e in enumerate(entries)]
    out.sort(key=lambda f: (f.at_s, f.index))
    if end_s is not None:
        check_schedule(out, end_s, f"fault file {path}")
    return out
