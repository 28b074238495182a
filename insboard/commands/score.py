"""``insboard score ESTIMATES TRUTH``: score any host's estimates file against a truth file."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HELP = "score an estimates file (docs/estimates.md) against a truth CSV: the rehearsal's figures"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("estimates", metavar="ESTIMATES",
                        help="estimates CSV or JSON lines (docs/estimates.md)")
    parser.add_argument("truth", metavar="TRUTH",
                        help="truth CSV (insboard emulate --truth; <stem>_gps.csv beside it is "
                             "used when present)")
    parser.add_argument("--json", metavar="PATH", help="write the metrics JSON here")
    parser.add_argument("--out", metavar="DIR",
                        help="write scored.csv, metrics.json, report.md and plots here")


def run(args: argparse.Namespace) -> int:
    from host.estimates_io import EstimatesFormatError, read_estimates
    from host.report import print_table
    from host.truth import gps_truth_path, load_gps_truth, load_truth
    from insboard.commands.rehearse import output_problem

    problem = output_problem(args.out, args.json)
    if problem:
        print(f"insboard score: error: {problem}", file=sys.stderr)
        return 2
    try:
        table = read_estimates(args.estimates)
        truth = load_truth(args.truth)
        gp = gps_truth_path(args.truth)
        gps_truth = load_gps_truth(gp) if gp.exists() else None
    except (EstimatesFormatError, ValueError, OSError) as exc:
        print(f"insboard score: error: {exc}", file=sys.stderr)
        return 2
    m = score_files(table, truth, gps_truth, Path(args.out) if args.out else None)
    print_table(m)
    text = json.dumps(_finite(m), indent=2, sort_keys=True) + "\n"
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(text)
    if not m.get("estimate_n"):
        print(f"insboard score: error: no estimate row to score ({table.rows_read} rows read, "
              f"{m.get('estimate_rows_outside_truth')} outside the truth's time span)",
              file=sys.stderr)
        return 1
    return 0


def score_files(table, truth, gps_truth, out: Path | None) -> dict:
    """The rehearsal's estimate figures (and, with ``out``, its files) for one table."""
    from host.scoring import Scores, position_errors, score_table, write_scored_csv

    import numpy as np

    m, rows = score_table(table, truth)
    if gps_truth is not None and gps_truth.has_fix.any():
        m["gps_receiver_mean_m"] = float(np.mean(np.linalg.norm(
            gps_truth.err_e_m[gps_truth.has_fix], axis=1)))
    m["run"] = {"estimates": table.path}
    if out is not None:
        from host.plots import write_plots
        from host.report import write_report

        out.mkdir(parents=True, exist_ok=True)
        write_scored_csv(out / "scored.csv", rows)
        err = np.linalg.norm(position_errors(table.t_s, table.pos_e_m, truth), axis=1)
        est = {"t_s": table.t_s, "pos_e_m": table.pos_e_m, **table.attitude_deg}
        plots = write_plots(out, est, truth, Scores(m, {"kalman_err_m": err}), label="estimate") \
            if len(table.t_s) else {}
        write_report(out / "report.md", m, plots, title="insboard score")
        (out / "metrics.json").write_text(json.dumps(_finite(m), indent=2, sort_keys=True) + "\n")
    return m


def _finite(x):
    from insboard.rehearsal import _finite as finite

    return finite(x)
