"""The grid: cells (one per combination of the axes) × seeds → runs, and each run's command."""

from __future__ import annotations

import itertools
import shlex
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from insboard.campaign.spec import Campaign, CampaignError

AXES = ("scenario", "grade", "gps_preset", "fault_file", "host_cmd")


@dataclass(frozen=True)
class Cell:
    index: int
    scenario: str
    grade: str
    gps_preset: str
    fault_file: str | None
    host_cmd: str | None

    @property
    def cell_id(self) -> str:
        return f"c{self.index:03d}"

    def axes(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in AXES}


@dataclass(frozen=True)
class Run:
    cell: Cell
    seed: int
    duration_s: float | None
    rehearse_args: tuple[str, ...] = ()
    index: int = 0          # position in the campaign's run list (runs.csv order)

    @property
    def run_id(self) -> str:
        return f"{self.cell.cell_id}-s{self.seed}"

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["cell"] = asdict(self.cell)
        return d


def cells(c: Campaign) -> list[Cell]:
    """Every combination of the axes, in file order (the last axis varies fastest)."""
    combos = itertools.product(c.scenarios, c.grades, c.gps_presets, c.fault_files, c.host_cmds)
    return [Cell(i, *combo) for i, combo in enumerate(combos)]


def runs(c: Campaign) -> list[Run]:
    """Cells × seeds, cell-major (all seeds of cell 0 first)."""
    pairs = [(cell, seed) for cell in cells(c) for seed in c.seeds]
    return [Run(cell, seed, c.duration_s, c.rehearse_args, i) for i, (cell, seed) in enumerate(pairs)]


def rehearse_args(r: Run, out_dir: Path) -> list[str]:
    """The ``insboard rehearse`` arguments of one run (after the subcommand name)."""
    a = ["--scenario", r.cell.scenario, "--grade", r.cell.grade, "--gps-preset", r.cell.gps_preset,
         "--seed", str(r.seed)]
    if r.duration_s is not None:
        a += ["--duration", repr(float(r.duration_s))]
    if r.cell.fault_file is not None:
        a += ["--faults", r.cell.fault_file]
    if r.cell.host_cmd is not None:
        a += ["--host-cmd", r.cell.host_cmd]
    return a + list(r.rehearse_args) + ["--out", str(out_dir), "--no-progress"]


def standalone_command(r: Run, out_dir: Path) -> str:
    """The shell command that reproduces the run alone (what runs.csv records)."""
    return shlex.join(["insboard", "rehearse", *rehearse_args(r, out_dir)])


def check_supported(c: Campaign) -> None:
    """Refuse axes this installation's rehearse cannot take (CampaignError, one line)."""
    from insboard.campaign.capabilities import has_option

    if any(f is not None for f in c.fault_files) and not has_option("--faults"):
        raise CampaignError("'fault_files': this insboard's rehearse has no --faults option yet; "
                            "use fault_files = [\"none\"] or leave the key out")
    if any(h is not None for h in c.host_cmds) and not has_option("--host-cmd"):
        raise CampaignError("'host_cmds': this insboard's rehearse has no --host-cmd option yet; "
                            "leave the key out to use the built-in host")
