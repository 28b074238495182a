"""ANEES over a cell's N independent runs (Bar-Shalom, Li & Kirubarajan 2001, §5.4.2).

At each time step k the position NEES ε_k of the N runs is averaged: ε̄_k = (1/N) Σ ε_k,i. For a
consistent filter N·ε̄_k is χ²(3N) (the runs are independent, unlike the samples of one run),
so ε̄_k lies in the two-sided 95 % band [χ²₃ₙ(0.025), χ²₃ₙ(0.975)] / N with probability 0.95.

Time steps: each run's rows (``t_s``, ``nees_pos``, ``converged`` from its ``scored.csv``) are
put on a common grid of ``STEP_S`` (the index ``round(t_s / STEP_S)``), keeping the last row with
a finite NEES in each step. A step counts when every one of the cell's N runs has a NEES there;
``anees_in_band_share`` is the share of counted steps from the latest run's convergence on (its
first ``converged`` row) that lie inside the band, and ``anees`` the mean of ε̄_k over those
same steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

STEP_S = 0.1   # the built-in host writes estimates at 10 Hz
DOF = 3


def band(n_runs: int, prob: float = 0.95, dof: int = DOF) -> tuple[float, float]:
    """Two-sided ``prob`` band of the mean of ``n_runs`` independent χ²(dof) values."""
    if n_runs <= 0:
        return (math.nan, math.nan)
    from scipy.stats import chi2

    a = (1.0 - prob) / 2.0
    return (float(chi2.ppf(a, dof * n_runs) / n_runs),
            float(chi2.ppf(1.0 - a, dof * n_runs) / n_runs))


@dataclass(frozen=True)
class RunNees:
    """One run on the step grid: the steps with a finite NEES, their NEES, its convergence step
    (``None`` when the run never converged)."""

    steps: np.ndarray
    nees: np.ndarray
    converged_step: int | None


def run_nees(t_s: np.ndarray, nees: np.ndarray, converged: np.ndarray,
             step_s: float = STEP_S) -> RunNees:
    """A run's rows → one NEES per step (the last finite one) and its first converged step."""
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(nees, dtype=float)
    c = np.asarray(converged, dtype=bool)
    ok = np.isfinite(t) & np.isfinite(v)
    steps = np.rint(t[ok] / step_s).astype(np.int64)
    vals = v[ok]
    if steps.size:
        order = np.argsort(steps, kind="stable")
        steps, vals = steps[order], vals[order]
        last = np.r_[steps[1:] != steps[:-1], True]
        steps, vals = steps[last], vals[last]
    conv_rows = np.flatnonzero(c & np.isfinite(t))
    conv_step = int(np.rint(t[conv_rows[0]] / step_s)) if conv_rows.size else None
    return RunNees(steps, vals, conv_step)


@dataclass(frozen=True)
class Anees:
    n_runs: int
    band: tuple[float, float]
    t_s: np.ndarray          # steps where all runs have a NEES
    anees_t: np.ndarray      # ε̄_k there
    from_t_s: float          # the latest run's convergence time (nan: some run never converged)
    anees: float             # mean of ε̄_k after convergence
    in_band_share: float     # share of those steps inside the band
    n_steps: int             # how many steps that share is over


class AneesAccumulator:
    """Sums NEES per step over runs as they finish (memory: one float per step, not per run)."""

    def __init__(self, step_s: float = STEP_S) -> None:
        self.step_s = step_s
        self.steps = np.zeros(0, dtype=np.int64)
        self.sum = np.zeros(0)
        self.count = np.zeros(0, dtype=np.int64)
        self.n_runs = 0
        self.latest_conv: int | None = None
        self.all_converged = True

    def add(self, r: RunNees) -> None:
        if r.steps.size == 0:
            return  # a run without covariance has no NEES: it does not take part
        self.n_runs += 1
        merged = np.union1d(self.steps, r.steps)
        s, n = np.zeros(merged.size), np.zeros(merged.size, dtype=np.int64)
        old = np.searchsorted(merged, self.steps)
        s[old] += self.sum
        n[old] += self.count
        new = np.searchsorted(merged, r.steps)
        s[new] += r.nees
        n[new] += 1
        self.steps, self.sum, self.count = merged, s, n
        if r.converged_step is None:
            self.all_converged = False
        else:
            self.latest_conv = max(self.latest_conv if self.latest_conv is not None
                                   else r.converged_step, r.converged_step)

    def result(self) -> Anees:
        n = self.n_runs
        lo, hi = band(n)
        full = (self.count == n) if n else np.zeros(0, bool)
        steps = self.steps[full]
        mean_t = self.sum[full] / n if n else np.zeros(0)
        if n and self.all_converged and self.latest_conv is not None:
            after = steps >= self.latest_conv
            from_t = self.latest_conv * self.step_s
        else:
            after = np.zeros(steps.size, bool)
            from_t = math.nan
        sel = mean_t[after]
        return Anees(n_runs=n, band=(lo, hi), t_s=steps * self.step_s, anees_t=mean_t,
                     from_t_s=from_t, anees=float(sel.mean()) if sel.size else math.nan,
                     in_band_share=float(np.mean((sel >= lo) & (sel <= hi))) if sel.size
                     else math.nan, n_steps=int(sel.size))
