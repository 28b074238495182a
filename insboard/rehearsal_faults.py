"""The rehearsal's fault part (``insboard rehearse --faults FILE``): check the file at once, and
after the run score every fault from the emulator's fault log, the per-row errors and the host's
flags (host/fault_scoring.py, host/health_flags.py); a fault table and an error plot with the
fault intervals shaded go into the report."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def check_fault_file(path: str, scenario: str) -> None:
    """Raise ValueError (one line) for a bad fault file or one that does not fit the scenario."""
    from emulator.faults import load_faults
    from emulator.world.scenario import load_scenario

    try:
        end_s: float | None = float(load_scenario(scenario).duration_s)
    except Exception:  # noqa: BLE001 - a bad scenario is the emulator's error to report
        end_s = None
    load_faults(path, end_s)


def host_flags(out: Path, est: dict[str, Any]) -> list[tuple[float, str]]:
    """The built-in host's flags for this run (from its recording + estimates), written to
    ``OUT/flags.csv`` (the same file an own host may write)."""
    from host.health_flags import flags_for_run, write_flags
    from host.record import RAW_NAME

    raw_path = out / "recording" / RAW_NAME
    raw = raw_path.read_bytes() if raw_path.exists() else b""
    flags = flags_for_run(raw, est)
    write_flags(out / "flags.csv", flags)
    return flags


def score_run_faults(out: Path, truth_path: Path, est: dict[str, Any], truth: Any,
                     flags: list[tuple[float, str]] | None = None) -> list[dict[str, Any]]:
    """Metrics ``faults`` for one rehearsal; also writes ``faults.png`` and the report section."""
    from emulator.faults import fault_log_path
    from host.fault_scoring import read_fault_log, score_faults
    from host.scoring import position_errors

    log = fault_log_path(truth_path)
    records = read_fault_log(log) if log.exists() else []
    t = np.asarray(est.get("t_s", ()), dtype=float)
    if t.size:
        err = np.linalg.norm(position_errors(t, np.asarray(est["pos_e_m"], float), truth), axis=1)
    else:
        err = np.zeros(0)
    if flags is None:
        flags = host_flags(out, est)
    rows = score_faults(records, t, err, flags)
    if t.size and rows:
        _plot(out / "faults.png", t, err, rows)
    return rows


def _plot(path: Path, t: np.ndarray, err: np.ndarray, rows: list[dict[str, Any]]) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from host.fault_scoring import window

    fig, ax = plt.subplots(figsize=(10, 4))
    ax.plot(t, err, "-", lw=0.9, color="tab:blue", label="Kalman 3-D error")
    top = float(np.nanmax(err)) if np.isfinite(err).any() else 1.0
    for i, r in enumerate(rows):
        a, b = window(r)
        ax.axvspan(a, b, color="tab:red" if r["applied"] else "grey", alpha=0.15, lw=0)
        ax.text(a, top * (0.95 - 0.06 * (i % 6)), r["kind"], fontsize=6, rotation=0)
    ax.set(xlabel="board time [s]", ylabel="3-D position error [m]",
           title="Position error with the fault intervals (red: applied, grey: not applied)")
    ax.set_yscale("symlog", linthresh=5.0)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def append_report(report: Path, rows: list[dict[str, Any]]) -> None:
    """Add the fault table (and the shaded error plot) to ``report.md``."""
    from host.fault_scoring import fault_table_md

    n_bad = sum(not r["applied"] for r in rows)
    lines = ["", "## Faults", "",
             f"{len(rows)} faults from the fault file; {len(rows) - n_bad} applied"
             + (f", **{n_bad} not applied** (their effect never happened: see the evidence)"
                if n_bad else "") + ". Detection is the first host flag of the fault's kind "
             "(flags.csv) after its onset; errors are the Kalman 3-D position errors.", "",
             fault_table_md(rows)]
    if (report.parent / "faults.png").exists():
        lines += ["![faults](faults.png)", ""]
    with report.open("a", encoding="utf-8") as fh:
        fh.write("\n".join(lines))
