"""One campaign run as a Dask task: ``insboard rehearse …`` in its own process, to completion.

``run_one`` is what the workers execute. It starts the rehearsal as a subprocess (its own
session, so a timeout can stop it and the emulator it started), waits for it (``os.wait4``, for
its CPU time and peak RSS), then reads the run's ``metrics.json`` and ``scored.csv`` and returns
a small picklable result: the metrics, the run's NEES on the ANEES step grid and its errors at
1 s. A run that fails raises :class:`RunFailed` (so Dask's own ``retries`` apply); the campaign
turns the final exception into a row with the error.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from insboard.campaign.anees import STEP_S, RunNees, run_nees

ERR_STEP_S = 1.0
POLL_S = 0.2
PRUNE = ("recording", "truth.csv", "truth_gps.csv", "truth_faults.jsonl", "estimates.csv",
         "smoothed.csv")


class RunFailed(RuntimeError):
    """The rehearsal did not produce metrics (exit status, timeout, stop); one-line message."""


def _load_libc() -> Any:
    if not sys.platform.startswith("linux"):
        return None
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc if hasattr(libc, "prctl") and hasattr(libc, "signal") else None
    except OSError:
        return None


_LIBC = _load_libc()   # looked up before any fork: the child only makes foreign calls


def _child_setup() -> None:  # pragma: no cover - runs in the child between fork and exec
    """Linux: SIGINT back to its default (a worker may have inherited it ignored, and the
    rehearsal stops its emulator on SIGINT), and the rehearsal gets SIGINT if the worker
    thread that started it dies (PR_SET_PDEATHSIG = 1)."""
    _LIBC.signal(int(signal.SIGINT), 0)   # SIG_DFL
    _LIBC.prctl(1, int(signal.SIGINT))


def _stop_group(proc: subprocess.Popen, pid_done: list[Any]) -> None:
    """SIGINT (the rehearsal stops its emulator), then SIGTERM, then SIGKILL, to its group."""
    for sig, wait_s in ((signal.SIGINT, 10.0), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
        try:
            os.killpg(proc.pid, sig)
        except (ProcessLookupError, PermissionError):
            return
        t_end = time.monotonic() + wait_s
        while time.monotonic() < t_end:
            if _reap(proc, pid_done):
                return
            time.sleep(POLL_S)


def _reap(proc: subprocess.Popen, pid_done: list[Any]) -> bool:
    if pid_done:
        return True
    try:
        pid, status, ru = os.wait4(proc.pid, os.WNOHANG)
    except ChildProcessError:
        pid_done.append((0, None))
        return True
    if pid == 0:
        return False
    proc.returncode = os.waitstatus_to_exitcode(status)
    pid_done.append((status, ru))
    return True


def _stop_requested(event_name: str | None) -> bool:
    if not event_name:
        return False
    try:
        from distributed import Event

        return bool(Event(event_name).is_set())
    except Exception:  # noqa: BLE001 - outside a worker, or the scheduler is gone
        return False


def _tail(path: Path, n: int = 3) -> str:
    try:
        lines = [ln.strip() for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
    except OSError:
        return ""
    return " | ".join(lines[-n:])[-400:]


def _float(text: str) -> float:
    try:
        return float(text) if text.strip() else math.nan
    except ValueError:
        return math.nan


def read_scored(path: Path) -> dict[str, np.ndarray]:
    """``scored.csv`` → arrays (``nees_pos`` NaN where empty, ``converged`` bool)."""
    cols: dict[str, list[Any]] = {k: [] for k in ("t_s", "err_m", "nees_pos", "converged")}
    with path.open(newline="") as fh:
        for row in csv.DictReader(fh):
            cols["t_s"].append(_float(row.get("t_s", "")))
            cols["err_m"].append(_float(row.get("err_m", "")))
            cols["nees_pos"].append(_float(row.get("nees_pos") or ""))
            cols["converged"].append(str(row.get("converged", "")).strip().lower()
                                     in ("1", "true", "yes"))
    return {k: np.asarray(v, dtype=bool if k == "converged" else float) for k, v in cols.items()}


def thin(t_s: np.ndarray, x: np.ndarray, step_s: float) -> np.ndarray:
    """The last finite value of ``x`` in each ``step_s`` step (for pooled error statistics)."""
    r = run_nees(t_s, x, np.zeros(len(t_s), bool), step_s)
    return r.nees


def _bytes_under(d: Path) -> int:
    return sum(p.stat().st_size for p in d.rglob("*") if p.is_file())


def run_one(run_id: str, args: list[str], out_dir: str, timeout_s: float,
            stop_event: str | None = None, prune: bool = False) -> dict[str, Any]:
    """Run ``insboard rehearse ARGS`` (ARGS carry ``--out out_dir``) and collect its results."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for stale in ("metrics.json", "scored.csv"):
        (out / stale).unlink(missing_ok=True)
    log = out / "rehearse.log"
    cmd = [sys.executable, "-m", "insboard.cli", "rehearse", *args]
    t0 = time.monotonic()
    done: list[Any] = []
    with log.open("wb") as fh:
        proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True,
                                preexec_fn=_child_setup if _LIBC is not None else None)
        why = None
        try:
            n = 0
            while not _reap(proc, done):
                time.sleep(POLL_S)
                n += 1
                if time.monotonic() - t0 > timeout_s:
                    why = f"timeout after {timeout_s:g} s"
                elif n % 5 == 0 and _stop_requested(stop_event):
                    why = "stopped (campaign interrupted)"
                if why:
                    _stop_group(proc, done)
                    break
        except BaseException:
            _stop_group(proc, done)
            raise
    wall_s = time.monotonic() - t0
    ru = done[0][1] if done else None
    res: dict[str, Any] = {
        "run_id": run_id, "run_wall_s": round(wall_s, 3),
        "cpu_s": round(ru.ru_utime + ru.ru_stime, 3) if ru else math.nan,
        "max_rss_mb": round(ru.ru_maxrss / 1024.0, 1) if ru else math.nan,
        "worker_host": os.uname().nodename, "exit_status": proc.returncode}
    if why is None and proc.returncode != 0:
        why = f"rehearse exited with status {proc.returncode}: {_tail(log)}"
    metrics_path = out / "metrics.json"
    if why is None and not metrics_path.exists():
        why = f"rehearse wrote no metrics.json: {_tail(log)}"
    if why is not None:
        raise RunFailed(f"{why} [wall {wall_s:.1f} s]")
    res["metrics"] = json.loads(metrics_path.read_text())
    scored = out / "scored.csv"
    if scored.exists():
        s = read_scored(scored)
        r = run_nees(s["t_s"], s["nees_pos"], s["converged"], STEP_S)
        res["nees"] = (r.steps, r.nees, r.converged_step)
        res["err_1s_m"] = thin(s["t_s"], s["err_m"], ERR_STEP_S)
        res["scored"] = "ok"
    else:
        res["nees"], res["err_1s_m"], res["scored"] = None, None, "missing"
    res["out_bytes"] = _bytes_under(out)
    if prune:
        for name in PRUNE:
            p = out / name
            if p.is_dir():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
    return res


def nees_of(result: dict[str, Any]) -> RunNees | None:
    n = result.get("nees")
    return RunNees(np.asarray(n[0]), np.asarray(n[1]), n[2]) if n is not None else None
