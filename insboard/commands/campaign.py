"""``insboard campaign CAMPAIGN.toml``: a grid of rehearsals on Dask (docs/campaigns.md)."""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

HELP = "a grid of rehearsals (scenarios × grades × GPS × faults × hosts × seeds) on Dask"


def _int_in(lo: int, hi: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"must be in {lo}..{hi}: {text!r}")
        return v

    return parse


def _seconds(text: str) -> float:
    from insboard.commands.rehearse import _positive

    return _positive(text)


def _scheduler(text: str) -> str:
    from insboard.campaign.engine import check_scheduler_address

    try:
        return check_scheduler_address(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("campaign", metavar="CAMPAIGN.toml", help="the campaign file")
    parser.add_argument("--out", default="campaign", metavar="DIR",
                        help="output folder (./campaign): runs.csv, summary.json, report.md, plots")
    engine = parser.add_mutually_exclusive_group()
    engine.add_argument("--workers", type=_int_in(1, 4096), metavar="N",
                        help="LocalCluster worker processes (default: sized to this machine)")
    engine.add_argument("--scheduler", type=_scheduler, metavar="tcp://HOST:PORT",
                        help="submit to an existing Dask scheduler instead of a LocalCluster")
    parser.add_argument("--retries", type=_int_in(0, 20), default=0,
                        help="Dask retries of a failed run (0)")
    parser.add_argument("--timeout", type=_seconds, metavar="S",
                        help="per-run wall-clock limit (default: 600 s + 20 × the duration)")
    parser.add_argument("--prune", action="store_true",
                        help="after each run keep only its metrics, scored.csv, report and logs "
                             "(drop the recording, truth and estimate CSVs)")
    parser.add_argument("--dry-run", action="store_true",
                        help="validate the file and print each run's command; run nothing")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def run(args: argparse.Namespace) -> int:
    from insboard.campaign.grid import check_supported, runs, standalone_command
    from insboard.campaign.spec import CampaignError, load_campaign

    try:
        c = load_campaign(args.campaign)
        check_supported(c)
    except CampaignError as exc:
        print(f"insboard campaign: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    out = Path(args.out)
    all_runs = runs(c)
    if args.dry_run:
        for r in all_runs:
            print(f"{r.run_id}\t{standalone_command(r, (out / 'runs' / r.run_id).resolve())}")
        return 0
    from insboard.paths import PathError, check_output_dir

    try:
        check_output_dir(out, "--out")
    except PathError as exc:
        print(f"insboard campaign: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    from insboard.campaign.engine import EngineError
    from insboard.campaign.run import CampaignOptions, run_campaign

    opts = CampaignOptions(out=out, workers=args.workers, scheduler=args.scheduler,
                           retries=args.retries, timeout_s=args.timeout, prune=args.prune,
                           progress=not args.no_progress)
    print(f"campaign {c.name}: {len(all_runs)} runs in {len(all_runs) // len(c.seeds)} cells "
          f"→ {out}/", file=sys.stderr)
    try:
        doc = run_campaign(c, opts)
    except KeyboardInterrupt as exc:
        # exit now (stop within 2 s); a graceful LocalCluster shutdown would wait for the
        # running rehearsals, which stop on their own (see insboard/campaign/run.py)
        from insboard.cli import Terminated

        how = "terminated" if isinstance(exc, Terminated) else "interrupted"
        print(f"insboard campaign: {how}; wrote {out}/runs.csv and summary.json for the runs "
              "that finished", file=sys.stderr)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(128 + signal.SIGTERM if isinstance(exc, Terminated) else 130)
    except EngineError as exc:
        print(f"insboard campaign: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"insboard campaign: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    for cell in doc["cells"]:
        mean = (cell.get("estimate_mean_m") or {}).get("mean")
        print(f"{cell['cell']}: n={cell['n']} failed={cell['n_failed']} "
              f"causal mean {mean if mean is None else round(mean, 3)} m, "
              f"ANEES {cell.get('anees')} band {cell.get('anees_band')} "
              f"in band {cell.get('anees_in_band_share')}")
    print(f"wrote {out}/runs.csv, summary.json, report.md, plots/ "
          f"({doc['n_ok']} ok, {doc['n_failed']} failed)")
    return 0 if doc["n_ok"] > 0 else 1
