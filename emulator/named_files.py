"""Built-in TOML files chosen by name, or any TOML file by path (scenarios, grades, presets)."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any


def builtin_stems(directory: Path) -> list[str]:
    """The names of the built-in ``*.toml`` files in ``directory``."""
    return sorted(p.stem for p in directory.glob("*.toml"))


def resolve_named_toml(name_or_path: str | Path, directory: Path, kind: str,
                       error: type[Exception]) -> Path:
    """``name_or_path`` as a file: a ``.toml`` path or existing file, else the built-in
    ``directory/<name>.toml``; raises ``error`` with a one-line message naming ``kind``."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise error(f"{p}: no such {kind} file")
        return p
    q = directory / f"{name_or_path}.toml"
    if not q.is_file():
        raise error(f"unknown {kind} {str(name_or_path)!r} "
                    f"(built-ins: {', '.join(builtin_stems(directory))})")
    return q


MAX_TOML_BYTES = 16 << 20     # a configuration file; anything bigger is a wrong path


def read_text(path: Path, error: type[Exception], what: str = "file") -> str:
    """``path`` as UTF-8 text; a directory, unreadable, huge or non-UTF-8 file raises ``error``
    with one line naming the file and what was expected (never an OSError/UnicodeDecodeError)."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            data = fh.read(MAX_TOML_BYTES + 1)
    except IsADirectoryError:
        raise error(f"{path}: is a directory, expected a {what}") from None
    except OSError as exc:
        raise error(f"{path}: cannot read {what}: {exc.strerror or exc}") from None
    if len(data) > MAX_TOML_BYTES:
        raise error(f"{path}: larger than {MAX_TOML_BYTES >> 20} MiB, expected a {what}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not UTF-8 text (byte {exc.start}: 0x{data[exc.start]:02x}), "
                    f"expected a {what}") from None


def read_toml(path: Path, error: type[Exception], what: str = "TOML file") -> dict[str, Any]:
    """``path`` parsed as TOML; unreadable, non-UTF-8 or invalid files raise ``error`` with one
    line naming the file (the one reader for scenarios, grades, presets and fault files)."""
    text = read_text(path, error, what)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: invalid TOML: {exc}") from None
