"""The rehearsal's short Markdown report and console table (thesis table-1 layout)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from host.scoring import THESIS_TABLE1


def _pct(frac: Any) -> float | None:
    return None if frac is None else 100.0 * float(frac)


def _f(x: Any, digits: int = 4) -> str:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return "–"
    return "–" if not math.isfinite(v) else f"{v:.{digits}f}"


def table_rows(m: Mapping[str, Any]) -> list[tuple[str, str, str]]:
    """(quantity, this run, thesis) rows shared by the report and the console table."""
    t = THESIS_TABLE1
    rows = []
    if m.get("host_cmd"):
        rows.append(("Host program (exit status, how it ended, wall time)",
                     f"`{m['host_cmd']}` ({m.get('host_exit_status')}, {m.get('host_ending')}, "
                     f"{_f(m.get('host_wall_s'), 1)} s)", "–"))
    rows += [
        ("Estimates mean / max / p95 error, all scored rows [m]",
         f"{_f(m.get('estimate_mean_m'))} / {_f(m.get('estimate_max_m'))} / "
         f"{_f(m.get('estimate_p95_m'))}", "–"),
        ("Estimates max error when converged (nav_mode or own σ) [m]",
         _f(m.get("estimate_max_converged_m")), "–"),
        ("Estimate rows scored / read (bad time, out of order, outside truth)",
         f"{m.get('estimate_n', '–')} / {m.get('estimate_rows', '–')} "
         f"({m.get('estimate_rows_bad_time', '–')}, {m.get('estimate_rows_out_of_order', '–')}, "
         f"{m.get('estimate_rows_outside_truth', '–')})", "–"),
        ("GPS mean error [m]", _f(m.get("gps_mean_m")), _f(t["gps_mean_m"])),
        ("GPS max error [m]", _f(m.get("gps_max_m")), _f(t["gps_max_m"])),
        ("Kalman mean error, whole run [m]", _f(m.get("kalman_mean_m")), _f(t["kalman_mean_m"])),
        ("Kalman max error, whole run (incl. initial convergence) [m]", _f(m.get("kalman_max_m")),
         _f(t["kalman_max_m"])),
        (f"Kalman mean / max after {_f(m.get('settle_s'), 0)} s settling (time rule) [m]",
         f"{_f(m.get('kalman_mean_settled_m'))} / {_f(m.get('kalman_max_settled_m'))}", "–"),
        ("Kalman mean / max in navigation mode (the filter's own σ under its threshold, no "
         "truth) [m]",
         f"{_f(m.get('kalman_mean_converged_m'))} / {_f(m.get('kalman_max_converged_m'))}", "–"),
        ("Smoothed mean error [m]", _f(m.get("smoothed_mean_m")), "–"),
        ("Smoothed max error [m]", _f(m.get("smoothed_max_m")), "–"),
        ("Position NEES mean, 3 dof (95 % band if samples were independent) / share of "
         "samples in 0.216–9.348",
         f"{_f(m.get('nees_pos_mean'), 3)} ({_f(m.get('nees_band_lo'), 3)}–"
         f"{_f(m.get('nees_band_hi'), 3)}) / {_f(_pct(m.get('nees_in_band_frac')), 1)} %",
         "–"),
        ("Heading error mean / max (settled max) [deg]",
         f"{_f(m.get('heading_err_mean_deg'), 2)} / {_f(m.get('heading_err_max_deg'), 2)} "
         f"({_f(m.get('heading_err_max_settled_deg'), 2)})", "–"),
        ("Altitude error (Kalman) mean / max [m]",
         f"{_f(m.get('alt_err_mean_m'), 2)} / {_f(m.get('alt_err_max_m'), 2)}", "–"),
        ("Altitude error (baro) mean / max [m]",
         f"{_f(m.get('baro_alt_err_mean_m'), 2)} / {_f(m.get('baro_alt_err_max_m'), 2)}", "–"),
        ("Frames received", str(m.get("frames", "–")), "–"),
        ("Frames lost", str(m.get("frames_lost", "–")), "–"),
    ]
    if m.get("outages"):
        rows.append(("Outage drift, horizontal at end [m]",
                     ", ".join(_f(o["horizontal_end_m"], 2) for o in m["outages"]), "–"))
    return rows


def write_report(path: str | Path, metrics: Mapping[str, Any], plots: Mapping[str, Path],
                 title: str = "insboard rehearsal") -> Path:
    """Write ``report.md`` with the table and links to the plots (relative to the report)."""
    path = Path(path)
    lines = [f"# {title}", ""]
    run = metrics.get("run", {})
    if run:
        lines += ["Run: " + ", ".join(f"{k} = `{v}`" for k, v in run.items()), ""]
    lines += ["| Quantity | This run | Thesis (table 1) |", "|---|---:|---:|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in table_rows(metrics)]
    lines += ["", "The thesis's numbers come from a simulated trajectory with deliberately noisy "
              "GPS (its table 1); this run's come from the emulated board over a real link, "
              "scored against the emulator's truth. GPS errors are scored at the epochs' PPS "
              "times, Kalman and smoothed errors at the 10 Hz estimate times. The whole-run "
              "Kalman figures include the initial convergence from the first fix; the settled "
              "ones drop a fixed time after it; the converged ones keep only the rows where the "
              "filter's own 3-D position σ is under its convergence threshold (the filter's "
              "criterion, never the truth). The NEES band shown is that of the run's samples "
              "taken as independent; consecutive 10 Hz errors are strongly correlated, so the "
              "consistency test is the mean NEES over seeds (benchmarks/bench_rehearse.py).", ""]
    for name, p in plots.items():
        rel = Path(p).name if Path(p).parent == path.parent else str(p)
        lines += [f"## {name.capitalize()}", "", f"![{name}]({rel})", ""]
    path.write_text("\n".join(lines))
    return path


def print_table(metrics: Mapping[str, Any], console: Any | None = None) -> None:
    """The same table on the terminal (rich)."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title="insboard rehearsal")
    table.add_column("Quantity")
    table.add_column("This run", justify="right")
    table.add_column("Thesis", justify="right")
    for a, b, c in table_rows(metrics):
        table.add_row(a, b, c)
    (console or Console()).print(table)
