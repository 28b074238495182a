"""Campaign files: a TOML grid of rehearsals (format in ``docs/campaigns.md``).

``load_campaign(path)`` reads and validates a file; ``parse_campaign(data, base_dir)`` does the
same for an already-parsed table. Every problem is a :class:`CampaignError` with a one-line
message naming the key, raised before anything runs.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

NO_FAULTS = "none"
BUILTIN_HOST = "builtin"
MAX_RUNS = 1_000_000

KNOWN_KEYS = ("name", "scenarios", "grades", "gps_presets", "fault_files", "host_cmds", "seeds",
              "runs", "duration_s", "rehearse_args")
# rehearse options the campaign sets itself (per cell / run); not allowed in rehearse_args
CONTROLLED = ("--scenario", "--grade", "--gps-preset", "--seed", "--duration", "--out", "--json",
              "--host-cmd", "--faults", "--no-progress", "--emulator-cmd")


class CampaignError(ValueError):
    """A bad campaign file: the message is one line and names the key."""


@dataclass(frozen=True)
class Campaign:
    name: str
    scenarios: tuple[str, ...]
    grades: tuple[str, ...]
    gps_presets: tuple[str, ...]
    fault_files: tuple[str | None, ...]   # None: no faults
    host_cmds: tuple[str | None, ...]     # None: the built-in host
    seeds: tuple[int, ...]
    duration_s: float | None
    rehearse_args: tuple[str, ...] = ()
    source: str = "<campaign>"


def _str_list(data: Mapping[str, Any], key: str, required: bool) -> list[str] | None:
    if key not in data:
        if required:
            raise CampaignError(f"missing key {key!r} (a list of strings)")
        return None
    v = data[key]
    if not isinstance(v, list) or not v:
        raise CampaignError(f"{key!r} must be a non-empty list of strings")
    for item in v:
        if not isinstance(item, str) or not item.strip():
            raise CampaignError(f"{key!r} must hold non-empty strings, got {item!r}")
    if len(set(v)) != len(v):
        raise CampaignError(f"{key!r} lists an entry twice")
    return list(v)


def _seeds(data: Mapping[str, Any]) -> tuple[int, ...]:
    if ("seeds" in data) == ("runs" in data):
        raise CampaignError("give exactly one of 'seeds' (a list) or 'runs' (seeds 1..N)")
    if "runs" in data:
        n = data["runs"]
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_RUNS:
            raise CampaignError(f"'runs' must be an integer in 1..{MAX_RUNS}, got {n!r}")
        return tuple(range(1, n + 1))
    seeds = data["seeds"]
    if not isinstance(seeds, list) or not seeds:
        raise CampaignError("'seeds' must be a non-empty list of integers")
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s < 2**63:
            raise CampaignError(f"'seeds' must hold integers in 0..2^63-1, got {s!r}")
    if len(set(seeds)) != len(seeds):
        raise CampaignError("'seeds' lists a seed twice")
    if len(seeds) > MAX_RUNS:
        raise CampaignError(f"'seeds' holds more than {MAX_RUNS} seeds")
    return tuple(seeds)


def _duration(data: Mapping[str, Any]) -> float | None:
    if "duration_s" not in data:
        return None
    d = data["duration_s"]
    if isinstance(d, bool) or not isinstance(d, (int, float)) or not (0 < d < math.inf):
        raise CampaignError(f"'duration_s' must be a positive number of seconds, got {d!r}")
    return float(d)


def _expand(entry: str) -> Path:
    """``~`` / ``~user`` expanded; an unknown user (``~nobody``) leaves the path as written."""
    try:
        return Path(entry).expanduser()
    except RuntimeError:
        return Path(entry)


def _local_file(entry: str, base_dir: Path) -> str:
    """A relative path that exists beside the campaign file becomes absolute; names stay."""
    p = _expand(entry)
    cand = p if p.is_absolute() else base_dir / p
    return str(cand.resolve()) if cand.is_file() else entry


def _check_each(key: str, entries: list[str], check: Callable[[str], object]) -> None:
    for e in entries:
        try:
            check(e)
        except Exception as exc:  # noqa: BLE001 - the loaders raise their own ValueError kinds
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise CampaignError(f"{key!r}: {e!r}: {first}") from None


def _default_checks() -> dict[str, Callable[[str], object]]:
    from emulator.gps.presets import load_preset
    from emulator.sensors.grade import load_grade
    from emulator.world.scenario import load_scenario

    return {"scenarios": load_scenario, "grades": load_grade, "gps_presets": load_preset}


def _check_fault_file(path: str) -> None:
    if not Path(path).is_file():
        raise CampaignError(f"'fault_files': no such file {path!r}")
    try:
        with open(path, "rb") as fh:
            tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise CampaignError(f"'fault_files': {path!r}: not valid TOML: {exc}") from None


def _rehearse_args(data: Mapping[str, Any]) -> tuple[str, ...]:
    if "rehearse_args" not in data:
        return ()
    v = data["rehearse_args"]
    if not isinstance(v, list) or not all(isinstance(a, str) for a in v):
        raise CampaignError("'rehearse_args' must be a list of strings (extra rehearse options)")
    for a in v:
        if a.split("=", 1)[0] in CONTROLLED:
            raise CampaignError(f"'rehearse_args': {a!r} is set by the campaign itself")
    from insboard.campaign.capabilities import check_rehearse_args

    problem = check_rehearse_args(list(v))
    if problem:
        raise CampaignError(f"'rehearse_args': {problem}")
    return tuple(v)


def parse_campaign(data: Mapping[str, Any], base_dir: Path = Path("."), source: str = "<campaign>",
                   checks: Mapping[str, Callable[[str], object]] | None = None) -> Campaign:
    """Validate a parsed campaign table. ``checks`` maps ``scenarios``/``grades``/``gps_presets``
    to a loader that raises on an unknown name (the emulator's loaders by default)."""
    if not isinstance(data, Mapping):
        raise CampaignError("a campaign is a TOML table")
    unknown = sorted(set(data) - set(KNOWN_KEYS))
    if unknown:
        raise CampaignError(f"unknown key {unknown[0]!r} (known: {', '.join(KNOWN_KEYS)})")
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        raise CampaignError("'name' must be a non-empty string")
    axes: dict[str, list[str]] = {}
    for key in ("scenarios", "grades", "gps_presets"):
        axes[key] = [_local_file(e, base_dir) for e in _str_list(data, key, required=True) or []]
    checks = _default_checks() if checks is None else checks
    for key, check in checks.items():
        _check_each(key, axes[key], check)
    faults: list[str | None] = [None]
    raw_faults = _str_list(data, "fault_files", required=False)
    if raw_faults is not None:
        faults = []
        for f in raw_faults:
            if f.strip().lower() == NO_FAULTS:
                faults.append(None)
            else:
                p = _expand(f)
                path = str((p if p.is_absolute() else base_dir / p).resolve())
                _check_fault_file(path)
                faults.append(path)
        if len(set(faults)) != len(faults):
            raise CampaignError("'fault_files' lists the same file twice")
    hosts: list[str | None] = [None]
    raw_hosts = _str_list(data, "host_cmds", required=False)
    if raw_hosts is not None:
        hosts = [None if h.strip() == BUILTIN_HOST else h for h in raw_hosts]
    return Campaign(name=name.strip(), scenarios=tuple(axes["scenarios"]),
                    grades=tuple(axes["grades"]), gps_presets=tuple(axes["gps_presets"]),
                    fault_files=tuple(faults), host_cmds=tuple(hosts), seeds=_seeds(data),
                    duration_s=_duration(data), rehearse_args=_rehearse_args(data), source=source)


def load_campaign(path: str | Path) -> Campaign:
    """Read and validate a campaign file (CampaignError with a one-line message when bad)."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise CampaignError(f"no such campaign file: {p}") from None
    except IsADirectoryError:
        raise CampaignError(f"{p} is a directory, not a campaign file") from None
    except OSError as exc:
        raise CampaignError(f"cannot read {p}: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise CampaignError(f"{p}: not valid TOML: {exc}") from None
    try:
        return parse_campaign(data, base_dir=p.resolve().parent, source=str(p))
    except CampaignError as exc:
        raise CampaignError(f"{p}: {exc}") from None
