"""Paths checked before any long work: a command that will write a file or folder at the end of
a run checks at the start that it can, so a typo costs a one-line error, not the run.

``check_output_file(path, "--vcd")``, ``check_output_dir(path, "--record")`` and
``check_input_file(path, "recording")`` raise :class:`PathError` (a ValueError) with one line
naming the option, the path and what is wrong; they create nothing.
"""

from __future__ import annotations

import os
from pathlib import Path


class PathError(ValueError):
    """A path that cannot be written (or read) (one line, names the option and the path)."""


def _shown(path: str | os.PathLike[str], what: str) -> str:
    """The path as text; PathError for one no file system accepts (empty, a NUL byte)."""
    shown = os.fspath(path)
    if isinstance(shown, bytes):
        shown = os.fsdecode(shown)
    if not shown:
        raise PathError(f"{what}: empty path")
    if "\x00" in shown:
        raise PathError(f"{what} {shown!r}: a path cannot contain a NUL byte")
    return shown


def _nearest_existing(p: Path) -> Path:
    q = p
    while not q.exists() and q != q.parent:
        q = q.parent
    return q


def _check_folder_chain(p: Path, what: str, shown: str) -> None:
    """The folder ``p`` will be made in (or is): its nearest existing ancestor must be a
    writable folder."""
    base = _nearest_existing(p)
    if not base.is_dir():
        raise PathError(f"{what} {shown}: {base} is a file, not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise PathError(f"{what} {shown}: folder {base} is not writable")


def check_output_file(path: str | os.PathLike[str], what: str, *, make_parents: bool = False) -> None:
    """``path`` can be written as a file: not a folder, its folder exists (or, with
    ``make_parents``, can be made) and is writable, an existing file is writable."""
    shown = _shown(path, what)
    p = Path(shown).absolute()
    if p.is_dir():
        raise PathError(f"{what} {shown}: is a folder, expected a file name")
    parent = p.parent
    if make_parents:
        _check_folder_chain(parent, what, shown)
    elif not parent.exists():
        raise PathError(f"{what} {shown}: folder {parent} does not exist")
    elif not parent.is_dir():
        raise PathError(f"{what} {shown}: {parent} is a file, not a folder")
    elif not os.access(parent, os.W_OK | os.X_OK):
        raise PathError(f"{what} {shown}: folder {parent} is not writable")
    if p.exists() and not os.access(p, os.W_OK):
        raise PathError(f"{what} {shown}: file is not writable")


def check_output_dir(path: str | os.PathLike[str], what: str) -> None:
    """``path`` is, or can be made as, a writable folder (missing parents are made too)."""
    shown = _shown(path, what)
    p = Path(shown).absolute()
    if p.exists() and not p.is_dir():
        raise PathError(f"{what} {shown}: is a file, expected a folder")
    _check_folder_chain(p, what, shown)


def check_input_file(path: str | os.PathLike[str], what: str) -> None:
    """``path`` is an existing, readable regular file (else PathError naming it)."""
    shown = _shown(path, what)
    p = Path(shown)
    if not p.exists():
        raise PathError(f"{what} {shown}: no such file")
    if p.is_dir():
        raise PathError(f"{what} {shown}: is a folder, expected a file")
    if not os.access(p, os.R_OK):
        raise PathError(f"{what} {shown}: file is not readable")
