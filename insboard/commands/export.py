"""``insboard export DIR --mcap FILE``: a rehearsal or recording as MCAP (Foxglove, PlotJuggler)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "write a rehearsal or recording as MCAP: GPS, estimates and truth as LocationFix, IMU, frames"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("directory", metavar="DIR",
                        help="a rehearsal folder (recording/raw.bin, estimates.csv, truth.csv) "
                             "or a recording folder (raw.bin)")
    parser.add_argument("--mcap", metavar="FILE", required=True, help="the MCAP file to write")


def run(args: argparse.Namespace) -> int:
    from insboard.paths import PathError, check_output_file

    try:
        check_output_file(args.mcap, "--mcap", make_parents=True)
        from insboard.export_mcap import find_inputs

        find_inputs(Path(args.directory))
    except (PathError, ValueError) as exc:
        print(f"insboard export: error: {exc}", file=sys.stderr)
        return 2
    from host.estimates_io import EstimatesFormatError
    from insboard.export_mcap import export_mcap

    Path(args.mcap).parent.mkdir(parents=True, exist_ok=True)
    try:
        counts = export_mcap(args.directory, args.mcap)
    except (EstimatesFormatError, ValueError, OSError) as exc:
        print(f"insboard export: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.mcap}: " + ", ".join(f"{t} {n}" for t, n in counts.items()))
    return 0
