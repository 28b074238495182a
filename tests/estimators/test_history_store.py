"""host.estimators.history_store: the packed history behaves as the list it replaces."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st

from host.estimators.history_store import PackedRows
from host.estimators.smoother import rts_smooth

finite = st.floats(-1e9, 1e9, allow_nan=False, width=64)
vec3 = st.lists(finite, min_size=3, max_size=3).map(np.array)
sym4 = st.lists(finite, min_size=16, max_size=16).map(lambda v: np.reshape(v, (4, 4))).map(
    lambda a: a + a.T)
row = st.recursive(st.one_of(st.none(), finite, vec3, sym4),
                   lambda inner: st.tuples(inner, inner), max_leaves=4)


def _same(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    if isinstance(a, tuple):
        return isinstance(b, tuple) and len(a) == len(b) and all(map(_same, a, b))
    return np.array_equal(np.asarray(a, float), np.asarray(b, float))


@settings(max_examples=60, deadline=None)
@given(ops=st.lists(st.tuples(st.booleans(), st.integers(-50, 50), row), max_size=80),
       symmetric=st.booleans(), chunk=st.sampled_from([1, 7, 64]),
       tail=st.sampled_from([0, 1, 3, 64]))
def test_packed_rows_equal_a_list(ops, symmetric, chunk, tail):
    packed, ref = PackedRows(symmetric=symmetric, chunk_values=chunk, tail=tail), []
    for rewrite, k, x in ops:
        if rewrite and ref:
            k %= len(ref)
            packed[k] = x
            ref[k] = x
        else:
            packed.append(x)
            ref.append(x)
    assert len(packed) == len(ref)
    assert all(_same(a, b) for a, b in zip(packed, ref))
    assert all(_same(packed[-i], ref[-i]) for i in range(1, len(ref) + 1))
    if ref:                                   # rows are copies: changing one leaves the store
        got = packed[0]
        if isinstance(got, np.ndarray):
            got += 1.0
            assert _same(packed[0], ref[0])
    assert packed.nbytes >= 0
    bulk = packed.as_array((3,))            # the bulk read: the 3-vectors, NaN for the others
    assert bulk.shape == (len(ref), 3)
    for got, want in zip(bulk, ref):
        if isinstance(want, np.ndarray) and want.shape == (3,):
            assert np.array_equal(got, want)
        else:
            assert np.isnan(got).all()
    pairs = packed.as_array((2,))           # flat float tuples read in bulk too
    for got, want in zip(pairs, ref):
        if isinstance(want, tuple) and all(isinstance(e, float) for e in want):
            assert np.array_equal(got, np.array(want))
        else:
            assert np.isnan(got).all()



def test_index_out_of_range():
    packed = PackedRows()
    packed.append(np.zeros(3))
    for k in (1, -2):
        try:
            packed[k]
        except IndexError:
            continue
        raise AssertionError(f"index {k} did not raise")


def test_pos_cov_only_smoother_equals_the_full_one():
    """The compact output (navigator's smoothed()) is the full smoother's, position block only."""
    rng = np.random.default_rng(5)
    n, m = 60, 9
    phi = [None] + [np.eye(m) + 0.01 * rng.normal(size=(m, m)) for _ in range(n - 1)]
    qd = [None] + [0.01 * np.eye(m) for _ in range(n - 1)]
    p = []
    for _ in range(n):
        a = rng.normal(size=(m, m))
        p.append(a @ a.T + m * np.eye(m))
    dx = [rng.normal(size=m) if k % 5 == 0 else None for k in range(n)]
    pos = [rng.normal(size=3) for _ in range(n)]
    vel = [rng.normal(size=3) for _ in range(n)]
    mats = [np.eye(3)] * n
    valid = [True] * n
    full = rts_smooth(valid, pos, vel, mats, p, phi, qd, dx)
    compact = rts_smooth(valid, pos, vel, mats, p, phi, qd, dx, pos_cov_only=True)
    for k in range(n):
        np.testing.assert_array_equal(compact[0][k], full[0][k])
        np.testing.assert_array_equal(compact[1][k], full[1][k])
        np.testing.assert_array_equal(compact[2][k], full[2][k])
        np.testing.assert_array_equal(compact[3][k], full[3][k][:3, :3])
