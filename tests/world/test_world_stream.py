"""The streaming trajectory: bounded blocks, the same truth as the whole grid, exact recomputation."""

import numpy as np
import pytest

from emulator.world.scenario import load_scenario
from emulator.world.stream import StreamingTrajectory
from emulator.world.trajectory import build_trajectory, stream_trajectory
from emulator.world.truth_csv import TruthWriter


def _same(a, b):
    return (np.array_equal(a.pos_e_m, b.pos_e_m) and np.array_equal(a.vel_e_mps, b.vel_e_mps)
            and np.array_equal(a.mat_eb, b.mat_eb) and np.array_equal(a.f_b_mps2, b.f_b_mps2)
            and np.array_equal(a.omega_ib_b_rps, b.omega_ib_b_rps)
            and (a.lat_deg, a.lon_deg, a.alt_m, a.roll_deg, a.pitch_deg, a.yaw_deg, a.gps_visible)
            == (b.lat_deg, b.lon_deg, b.alt_m, b.roll_deg, b.pitch_deg, b.yaw_deg, b.gps_visible))


@pytest.fixture(scope="module")
def flight():
    scn = load_scenario("flight")
    return scn, build_trajectory(scn)


def test_start_makes_one_block_and_memory_stays_bounded(flight):
    scn, _ = flight
    tr = stream_trajectory(scn)
    assert tr.blocks_made == 0
    tr.truth_at(0.0)
    assert tr.blocks_made == 1                      # start-up: only the first block
    for t in np.arange(0.0, tr.duration_s, 0.5):
        tr.truth_at(float(t))
    assert len(tr._cache) <= 3 and tr.blocks_made == tr.n_blocks
    assert tr.n_blocks > 10


def test_stream_equals_whole_grid_forward_and_back(flight):
    scn, grid = flight
    tr = stream_trajectory(scn)
    n = tr.block_rows
    edges = [k * n / tr.rate_hz + d for k in (1, 2, 7) for d in (-1e-3, -4e-4, 0.0, 5e-4)]
    ts = np.sort(np.concatenate([np.random.default_rng(3).uniform(-1.0, tr.duration_s + 1.0, 400), edges]))
    for t in ts:
        assert _same(tr.truth_at(float(t)), grid.truth_at(float(t))), t
    made = tr.blocks_made
    for t in ts[::-7]:                               # far back in time: evicted blocks made again
        assert _same(tr.truth_at(float(t)), grid.truth_at(float(t))), t
    assert tr.blocks_made > made


def test_grid_rows_across_blocks_and_past_the_ends(flight):
    scn, grid = flight
    tr = stream_trajectory(scn)
    n = tr.block_rows
    for j0, k in ((0, 10), (n - 3, 7), (3 * n - 1000, 2500), (-5, 8), (grid.table.shape[0] - 4, 9)):
        want = grid.table[np.clip(np.arange(j0, j0 + k), 0, grid.table.shape[0] - 1)]
        assert np.array_equal(tr.grid_rows(j0, k), want)
        assert np.array_equal(grid.grid_rows(j0, k), want)


def test_truth_writer_batches_match_truth_at(tmp_path, flight):
    scn, grid = flight

    class Plain:                                      # only truth_at: the writer's per-row path
        start_utc, duration_s = grid.start_utc, grid.duration_s

        def truth_at(self, t_s):
            return grid.truth_at(t_s)

    for name, tr in (("stream", stream_trajectory(scn)), ("plain", Plain())):
        with TruthWriter(tmp_path / f"{name}.csv", tr) as w:
            for t in (0.0, 0.004, 3.999, 4.0, 4.0, 9.37, 30.0):
                w.advance(t)
    a = np.loadtxt(tmp_path / "stream.csv", delimiter=",", skiprows=1)
    b = np.loadtxt(tmp_path / "plain.csv", delimiter=",", skiprows=1)
    assert a.shape == b.shape == (3001, 14)
    assert np.allclose(a, b, rtol=0, atol=2e-4)


def test_a_source_is_asked_for_blocks_in_order():
    calls = []

    class Ramp:                                       # state: the running count of blocks
        rate_hz, n_rows, start_utc, environment, name = 1000.0, 10_001, None, None, "ramp"

        def initial_state(self):
            return 0

        def block(self, i0, i1, state):
            calls.append((i0, i1, state))
            tab = np.zeros((i1 - i0 + 1, 28))
            tab[:, 0] = np.arange(i0, i1 + 1)
            return tab, state + 1

    tr = StreamingTrajectory(Ramp(), block_rows=1000, cache_blocks=2)
    assert tr.truth_at(5.5).pos_e_m[0] == 5500.0      # blocks 0..5 made, in order
    assert [c[2] for c in calls] == [0, 1, 2, 3, 4, 5] and calls[-1][:2] == (5000, 6000)
    assert tr.truth_at(0.25).pos_e_m[0] == 250.0      # block 0 again, from its kept start state
    assert calls[-1] == (0, 1000, 0)
    assert tr.truth_at(99.0).pos_e_m[0] == 10_000.0   # held at the end
