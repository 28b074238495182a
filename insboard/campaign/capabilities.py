"""What this installation's ``insboard rehearse`` accepts, asked from its own argument parser.

A campaign refuses an axis the rehearsal cannot take (``fault_files`` before ``--faults``
exists, ``host_cmds`` before ``--host-cmd``) with a clear message instead of failing every run.
"""

from __future__ import annotations

import argparse
import contextlib
import io
from functools import lru_cache


class _Raising(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise ValueError(message)


def _parser() -> _Raising:
    from insboard.commands import rehearse

    p = _Raising(prog="insboard rehearse", add_help=False)
    rehearse.add_arguments(p)
    return p


@lru_cache(maxsize=None)
def rehearse_options() -> frozenset[str]:
    """Every option string ``insboard rehearse`` takes (``--seed``, ``--faults``, …)."""
    return frozenset(s for a in _parser()._actions for s in a.option_strings)


def has_option(option: str) -> bool:
    return option in rehearse_options()


def check_rehearse_args(args: list[str]) -> str | None:
    """``None`` when rehearse's parser accepts ``args``, else its one-line complaint."""
    try:
        with contextlib.redirect_stderr(io.StringIO()):
            ns, extra = _parser().parse_known_args(args)
    except ValueError as exc:
        return str(exc)
    except SystemExit:  # an action that exits (never expected without --help)
        return "rejected by insboard rehearse"
    if extra:
        return f"not an option of insboard rehearse: {' '.join(extra)}"
    return None
