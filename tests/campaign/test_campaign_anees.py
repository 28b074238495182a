"""ANEES over runs: hand-computed cases, the χ²₃ₙ/N band, and a consistent-filter simulation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from emulator.seeding import rng
from insboard.campaign.anees import AneesAccumulator, RunNees, band, run_nees


def test_band_matches_chi_square_tables():
    # χ²(3) 2.5 % / 97.5 % points 0.2158 / 9.3484; χ²(6): 1.2373 / 14.4494 (standard tables)
    assert band(1) == pytest.approx((0.21580, 9.34840), abs=1e-4)
    lo, hi = band(2)
    assert (lo, hi) == pytest.approx((1.23734 / 2, 14.44938 / 2), abs=1e-4)
    # χ²(300) quantiles / 100 tighten about 3 (Wilson–Hilferty: 300 ± 1.96·√600 ≈ 253.9, 349.9)
    lo, hi = band(100)
    assert 2.5 < lo < 2.56 and 3.47 < hi < 3.52
    assert all(math.isnan(x) for x in band(0))


def test_run_nees_keeps_the_last_finite_row_per_step_and_first_convergence():
    t = np.array([0.0, 0.04, 0.1, 0.2, 0.21, 0.3, 0.4])
    v = np.array([9.0, 1.0, 2.0, 3.0, np.nan, 4.0, 5.0])
    c = np.array([0, 0, 0, 1, 1, 0, 1], bool)
    r = run_nees(t, v, c, step_s=0.1)
    # 0.0 and 0.04 both round to step 0 → the later one (1.0); 0.21's NaN is dropped
    assert r.steps.tolist() == [0, 1, 2, 3, 4]
    assert r.nees.tolist() == [1.0, 2.0, 3.0, 4.0, 5.0]
    assert r.converged_step == 2
    assert run_nees(t, v, np.zeros(7, bool)).converged_step is None


def _run(steps, vals, conv):
    return RunNees(np.asarray(steps, dtype=np.int64), np.asarray(vals, dtype=float), conv)


def test_hand_computed_two_runs():
    acc = AneesAccumulator(step_s=0.1)
    acc.add(_run([0, 1, 2, 3, 4], [20.0, 1.0, 3.0, 0.1, 16.0], conv=1))
    acc.add(_run([1, 2, 3, 4, 5], [2.0, 5.0, 0.3, 2.0, 4.0], conv=2))
    a = acc.result()
    assert a.n_runs == 2
    # steps where both runs have a NEES: 1..4; averages 1.5, 4.0, 0.2, 9.0
    assert a.t_s.tolist() == pytest.approx([0.1, 0.2, 0.3, 0.4])
    assert a.anees_t.tolist() == pytest.approx([1.5, 4.0, 0.2, 9.0])
    # after the later convergence (step 2): 4.0, 0.2, 9.0; band for N=2 is 0.6187..7.2247
    assert a.from_t_s == pytest.approx(0.2)
    assert a.n_steps == 3
    assert a.anees == pytest.approx((4.0 + 0.2 + 9.0) / 3)
    assert a.in_band_share == pytest.approx(1 / 3)
    assert a.band == pytest.approx((0.61867, 7.22469), abs=1e-4)


def test_a_run_that_never_converged_leaves_no_in_band_share():
    acc = AneesAccumulator()
    acc.add(_run([0, 1], [3.0, 3.0], conv=0))
    acc.add(_run([0, 1], [3.0, 3.0], conv=None))
    a = acc.result()
    assert a.anees_t.tolist() == [3.0, 3.0]
    assert math.isnan(a.anees) and math.isnan(a.in_band_share) and a.n_steps == 0


def test_runs_without_nees_do_not_take_part():
    acc = AneesAccumulator()
    acc.add(_run([], [], conv=None))
    assert acc.result().n_runs == 0 and math.isnan(acc.result().anees)
    acc.add(_run([0], [2.0], conv=0))
    a = acc.result()
    assert a.n_runs == 1 and a.anees == 2.0 and a.in_band_share == 1.0


def _consistent_runs(n_runs, n_steps, scale, seed):
    g = rng(seed, "test-anees")
    for _ in range(n_runs):
        e = g.standard_normal((n_steps, 3)) * scale
        yield _run(np.arange(n_steps), np.einsum("ij,ij->i", e, e), conv=0)


def test_consistent_filter_is_in_band_about_95_percent_and_biased_one_is_not():
    acc = AneesAccumulator()
    for r in _consistent_runs(20, 2000, 1.0, seed=5):
        acc.add(r)
    a = acc.result()
    assert a.anees == pytest.approx(3.0, abs=0.05)
    assert 0.93 <= a.in_band_share <= 0.97
    over = AneesAccumulator()
    for r in _consistent_runs(20, 2000, 1.3, seed=5):   # errors 30 % larger than the σ claims
        over.add(r)
    assert over.result().anees > 4.5 and over.result().in_band_share < 0.3


@given(n=st.integers(1, 6), steps=st.integers(1, 30), seed=st.integers(0, 1000))
def test_property_accumulation_equals_the_direct_average(n, steps, seed):
    g = rng(seed, "test-anees-prop")
    mats = g.chisquare(3, size=(n, steps))
    convs = g.integers(0, steps, size=n)
    acc = AneesAccumulator()
    for i in g.permutation(n):           # order of completion must not matter
        acc.add(_run(np.arange(steps), mats[i], int(convs[i])))
    a = acc.result()
    direct = mats.mean(axis=0)
    assert a.anees_t == pytest.approx(direct)
    sel = direct[int(convs.max()):]
    assert a.anees == pytest.approx(sel.mean())
    lo, hi = band(n)
    assert a.in_band_share == pytest.approx(np.mean((sel >= lo) & (sel <= hi)))
