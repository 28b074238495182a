"""Running a campaign's runs on Dask ``distributed``: a LocalCluster, or an existing scheduler.

Dask does the scheduling, the retries (``submit(..., retries=N)``) and the workers; this module
only submits one task per run, gathers them as they complete (``as_completed``), turns a
task's final exception into a failed row, and keeps the outputs written as it goes.
"""

from __future__ import annotations

import logging
import math
import os
import re
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from insboard.campaign.grid import Run, rehearse_args, standalone_command
from insboard.campaign.results import RunRow

SCHEDULER_RE = re.compile(r"^(tcp|tls|inproc|ucx|ws|wss)://[^\s/]+(:\d{1,5})?/?$")
CONNECT_TIMEOUT_S = 15.0
RSS_PER_WORKER_B = 1.0e9      # a rehearsal (emulator + host) peaks near 0.6 GB today


class EngineError(RuntimeError):
    """The engine could not start or connect (one-line message)."""


def default_workers() -> int:
    """Workers for this machine: one per usable CPU, fewer if memory (~1 GB a run) is short."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cpus = os.cpu_count() or 1
    try:
        import psutil

        by_mem = int(psutil.virtual_memory().available // RSS_PER_WORKER_B)
    except Exception:  # noqa: BLE001 - psutil comes with distributed; be safe anyway
        by_mem = cpus
    return max(1, min(cpus, by_mem))


def check_scheduler_address(address: str) -> str:
    if not SCHEDULER_RE.match(address):
        raise ValueError(f"--scheduler must look like tcp://HOST:PORT, got {address!r}")
    return address


@dataclass
class Engine:
    client: Any
    cluster: Any
    description: str
    n_workers: int

    def close(self, timeout_s: float = 10.0) -> None:
        for thing in (self.client, self.cluster):
            if thing is not None:
                try:
                    thing.close(timeout=timeout_s)
                except Exception:  # noqa: BLE001 - closing after an interrupt may race
                    pass


def start_engine(workers: int | None, scheduler: str | None) -> Engine:
    """A client on a new LocalCluster (``workers`` processes, loopback only) or on ``scheduler``."""
    from distributed import Client, LocalCluster

    logging.getLogger("distributed").setLevel(logging.ERROR)
    if scheduler:
        try:
            client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
        except (OSError, TimeoutError) as exc:
            raise EngineError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        n = len(client.scheduler_info().get("workers", {}))
        return Engine(client, None, f"scheduler {scheduler} ({n} workers)", n)
    n = workers or default_workers()
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None, silence_logs=logging.CRITICAL)
    return Engine(Client(cluster), cluster, f"LocalCluster ({n} workers)", n)


def run_timeout_s(duration_s: float | None) -> float:
    """Per-run timeout: generous against today's ~5 s of wall per simulated minute."""
    d = duration_s if duration_s is not None and math.isfinite(duration_s) else 3600.0
    return 600.0 + 20.0 * d


def execute(engine: Engine, runs: list[Run], runs_dir: Path, *, timeout_s: Callable[[Run], float],
            retries: int, prune: bool, on_row: Callable[[RunRow, dict[str, Any] | None], None]
            ) -> None:
    """Submit every run, call ``on_row(row, result)`` as each completes (failed: result None)."""
    from distributed import Event, as_completed

    from insboard.campaign.task import RunFailed, run_one

    token = uuid.uuid4().hex[:10]
    stop = Event(f"insboard-campaign-stop-{token}", client=engine.client)
    by_key: dict[str, tuple[Run, str]] = {}
    futures = []
    for r in runs:
        out = (runs_dir / r.run_id).resolve()
        args = rehearse_args(r, out)
        fut = engine.client.submit(run_one, r.run_id, args, str(out), timeout_s(r), stop.name,
                                   prune, key=f"rehearse-{r.run_id}-{token}", retries=retries,
                                   pure=False)
        by_key[fut.key] = (r, standalone_command(r, out))
        futures.append(fut)
    try:
        for fut in as_completed(futures):
            r, command = by_key[fut.key]
            if fut.status == "finished":
                res = fut.result()
                info = {k: v for k, v in res.items() if k not in ("metrics", "nees", "err_1s_m")}
                on_row(RunRow(r, command, "ok", info=info, metrics=res["metrics"]), res)
            else:
                exc = fut.exception()
                msg = str(exc) if isinstance(exc, RunFailed) else f"{type(exc).__name__}: {exc}"
                on_row(RunRow(r, command, "failed", error=" ".join(msg.split())), None)
            fut.release()
    except BaseException:
        try:
            stop.set()
            engine.client.cancel(futures)
        except Exception:  # noqa: BLE001 - the scheduler may be gone already
            pass
        raise
