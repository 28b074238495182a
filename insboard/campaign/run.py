"""A whole campaign: expand the grid, run it on the engine with a progress bar, write the
outputs as runs finish (``runs.jsonl`` at once; ``runs.csv`` and ``summary.json`` at least every
``REWRITE_S``) and at the end (plus ``report.md`` and the plots)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from insboard.campaign import engine as eng
from insboard.campaign.grid import Run, cells, runs
from insboard.campaign.results import (CellStats, RunRow, append_jsonl, summary_doc,
                                       write_json, write_runs_csv)
from insboard.campaign.spec import Campaign

REWRITE_S = 30.0


@dataclass
class CampaignOptions:
    out: Path
    workers: int | None = None
    scheduler: str | None = None
    retries: int = 0
    timeout_s: float | None = None     # per run; default from the duration
    prune: bool = False
    progress: bool = True


class _Progress:
    """rich progress bar: runs done / failed / ETA (stderr)."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.enabled = enabled
        if not enabled:
            return
        from rich.console import Console
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                                   TimeElapsedColumn, TimeRemainingColumn)

        self.p = Progress(TextColumn("[bold]campaign"), BarColumn(), MofNCompleteColumn(),
                          TextColumn("runs, {task.fields[failed]} failed"), TimeElapsedColumn(),
                          TextColumn("ETA"), TimeRemainingColumn(),
                          console=Console(stderr=True))
        self.task = self.p.add_task("runs", total=total, failed=0)

    def __enter__(self) -> "_Progress":
        if self.enabled:
            self.p.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.enabled:
            self.p.stop()

    def advance(self, failed: int) -> None:
        if self.enabled:
            self.p.update(self.task, advance=1, failed=failed)


class _Outputs:
    def __init__(self, c: Campaign, out: Path, n_runs: int, extra: dict[str, Any]) -> None:
        self.c, self.out, self.n_runs, self.extra = c, out, n_runs, extra
        self.cells = {cell.index: CellStats(cell) for cell in cells(c)}
        self.rows: list[RunRow] = []
        self.failed = 0
        self.last_write = time.monotonic()
        self.t0 = time.monotonic()

    def on_row(self, row: RunRow, result: dict[str, Any] | None) -> None:
        from insboard.campaign.task import nees_of

        self.rows.append(row)
        self.failed += row.status != "ok"
        self.cells[row.run.cell.index].add(row, nees_of(result) if result else None,
                                           result.get("err_1s_m") if result else None)
        append_jsonl(self.out / "runs.jsonl", row)
        if time.monotonic() - self.last_write >= REWRITE_S:
            self.write()

    def summary(self) -> dict[str, Any]:
        return summary_doc(self.c.name, self.c.source, list(self.cells.values()), self.n_runs,
                           {**self.extra, "wall_s": round(time.monotonic() - self.t0, 1)})

    def write(self) -> dict[str, Any]:
        write_runs_csv(self.out / "runs.csv", self.rows)
        doc = self.summary()
        write_json(self.out / "summary.json", doc)
        self.last_write = time.monotonic()
        return doc

    def finish(self) -> dict[str, Any]:
        from insboard.campaign.report import write_cell_plots, write_report

        doc = self.write()
        plots = {cid: write_cell_plots(self.out / "plots", s) for cid, s in
                 ((s.cell.cell_id, s) for s in self.cells.values())}
        failures = [(r.run.run_id, r.error, r.command) for r in self.rows if r.status != "ok"]
        write_report(self.out / "report.md", doc, plots, failures)
        return doc


def run_campaign(c: Campaign, o: CampaignOptions) -> dict[str, Any]:
    """Run every cell × seed; returns the summary document (also written to ``o.out``).
    KeyboardInterrupt (or SIGTERM) stops the runs and still writes ``runs.csv`` and
    ``summary.json`` for what finished."""
    all_runs: list[Run] = runs(c)
    o.out.mkdir(parents=True, exist_ok=True)
    import scipy.stats  # noqa: F401 - the ANEES band needs it; seconds on a loaded machine,
    #                     so paid now rather than when an interrupt must be answered at once
    (o.out / "runs.jsonl").unlink(missing_ok=True)
    engine = eng.start_engine(o.workers, o.scheduler)
    extra = {"engine": engine.description, "workers": engine.n_workers,
             "started_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
             "duration_s": c.duration_s, "retries": o.retries}
    outputs = _Outputs(c, o.out, len(all_runs), extra)

    def timeout(r: Run) -> float:
        if o.timeout_s is not None:
            return o.timeout_s
        from insboard.rehearsal import _scenario_duration

        return eng.run_timeout_s(r.duration_s if r.duration_s is not None
                                 else _scenario_duration(r.cell.scenario))

    def on_row(row: RunRow, result: dict[str, Any] | None) -> None:
        outputs.on_row(row, result)
        bar.advance(outputs.failed)

    try:
        with _Progress(len(all_runs), o.progress) as bar:
            eng.execute(engine, all_runs, o.out / "runs", timeout_s=timeout,
                        retries=o.retries, prune=o.prune, on_row=on_row)
    except KeyboardInterrupt:
        # the tasks were told to stop their rehearsals (an Event). A LocalCluster is not closed
        # gracefully (that waits for the running tasks): the caller exits at once, the worker
        # processes exit with their parent, and each rehearsal gets SIGINT when its worker
        # dies (PR_SET_PDEATHSIG) and stops its emulator.
        outputs.extra["interrupted"] = True
        outputs.write()
        if engine.cluster is None:
            engine.close(timeout_s=1.0)
        raise
    engine.close()
    return outputs.finish()
