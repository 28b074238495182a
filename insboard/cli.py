"""The ``insboard`` command: one entry point, one module per subcommand.

insboard emulates a low-cost INS/GPS sensor board (a 2007 thesis's dsPIC board: MEMS gyros and
accelerometer, pressure, magnetometers, pitot, GPS, flash log) -- hardware and firmware -- and
ships the host software that reads it, so navigation code can be tested end to end before and
beside the real board: ``insboard emulate`` serves the board on a pty or TCP port for your own
program, ``insboard host`` reads a board (emulated or real), ``insboard rehearse`` runs both
over a real pty and scores the estimates against the world's truth.

Each subcommand lives in ``insboard/commands/<name>.py`` and defines ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``. Modules are imported only when their
subcommand runs, so ``insboard --help`` stays fast and a broken optional part cannot take the
whole CLI down. This package and the rehearsal are the only code that joins the emulator side
(emulator + firmware) and the host side, and they join them as a user would: over a link.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import os
import signal
import sys
from collections.abc import Sequence

from insboard import __version__

# name -> one-line help (kept here so --help needs no imports); the module is insboard.commands.<name>
SUBCOMMANDS: dict[str, str] = {
    "emulate": "run the emulated board (hardware + firmware) on a pty, TCP port or file",
    "host": "connect to a board (any pyserial URL), decode, estimate, display and record",
    "rehearse": "emulator + host over a real pty, scored against truth (the main job)",
    "campaign": "a grid of rehearsals (scenarios × grades × GPS × faults × hosts × seeds) on Dask",
    "score": "score an estimates file (docs/estimates.md) against a truth CSV: the rehearsal's figures",
    "export": "write a rehearsal or recording as MCAP: GPS, estimates and truth as LocationFix, IMU, frames",
    "replay": "re-run the host estimators on a recording, bit-exact (optionally smoothed)",
    "decode": "decode a raw link byte stream (file or -) to JSON lines",
    "trace": "record the SPI bus transactions of an emulated run and export them as VCD",
    "scenarios": "list the built-in scenarios (or show one)",
    "calibrate": "compass or IMU calibration from a compass-spin or static recording",
    "fuzz": "fuzz a host program with mutated board streams, or the firmware with hostile commands",
    "doctor": "check the installation (dependencies, crcmod C extension, pty support)",
}


class _Parser(argparse.ArgumentParser):
    """argparse that exits with status 2 and a one-line error, never a traceback."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so every command stops the same way, writing what it has."""


EXIT_INTERNAL = 70      # EX_SOFTWARE: an exception no check caught -- a bug, said in one line


def _on_sigterm(_signum: int, _frame: object) -> None:
    raise Terminated()


def _command_module(name: str):
    module_name = name.replace("-", "_")
    return importlib.import_module(f"insboard.commands.{module_name}")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The top-level parser; subcommand arguments are added for ``only`` (the one being run)."""
    parser = _Parser(prog="insboard", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="store_true", help="print versions and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, help_line in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_line, description=help_line)
        if name == only:
            _command_module(name).add_arguments(p)
    return parser


def version_text() -> str:
    from protocol_spec import crc_backend, spec_version  # light imports only

    return (f"insboard {__version__} (protocol v{spec_version()}, "
            f"crcmod {crc_backend()})")


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``insboard ARGV`` (default: the program's own arguments); returns the exit status."""
    if argv is None:
        try:
            return _main(sys.argv[1:])
        finally:
            # the process is about to exit: a last cyclic-GC pass over the board's and the
            # navigator's object graphs costs ~0.6 s of a 2 s signal budget and frees nothing
            # the OS would not; keep them out of it (in-process callers pass argv: unaffected)
            gc.freeze()
    return _main(list(argv))


def _main(argv: list[str]) -> int:
    chosen = next((a for a in argv if not a.startswith("-")), None)
    chosen = chosen if chosen in SUBCOMMANDS else None
    parser = build_parser(only=chosen)
    args = parser.parse_args(argv)
    if args.version:
        print(version_text())
        return 0
    if args.command is None:
        parser.print_help()
        return 2
    old_term = signal.getsignal(signal.SIGTERM)
    try:
        signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:              # not the main thread (in-process callers): leave it
        old_term = None
    try:
        return _run(args)
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)


def _run(args: argparse.Namespace) -> int:
    """The chosen subcommand's ``run``, every way out of it mapped to an exit status."""
    try:
        return int(_command_module(args.command).run(args) or 0)
    except Terminated:
        print(f"insboard {args.command}: terminated", file=sys.stderr)
        return 128 + signal.SIGTERM
    except KeyboardInterrupt:
        print(f"insboard {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except Exception as exc:  # noqa: BLE001 - the last net: one line, never a traceback
        if os.environ.get("INSBOARD_TRACEBACK"):
            raise
        where = exc.__traceback__
        while where is not None and where.tb_next is not None:
            where = where.tb_next
        at = (f" at {os.path.basename(where.tb_frame.f_code.co_filename)}:{where.tb_lineno}"
              if where is not None else "")
        print(f"insboard {args.command}: internal error: {type(exc).__name__}: {exc}{at} "
              f"(a bug; INSBOARD_TRACEBACK=1 shows the traceback)", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
