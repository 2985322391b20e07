"""The operators' compiled set tests against their definitions, on random value sets."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from samuel.learn.valuesets import (
    delete_survivors,
    overlapping_pairs,
    overlaps,
    supersets,
)


@st.composite
def rows(draw):
    """Random rules as value-set rows over random segments (some wider than 64 values)."""
    sizes = draw(st.lists(st.integers(1, 90), min_size=1, max_size=8))
    n = draw(st.integers(0, 70))
    seed = draw(st.integers(0, 2**32 - 1))
    g = np.random.default_rng(seed)
    density = draw(st.sampled_from([0.1, 0.5, 0.9, 1.0]))
    m = g.random((n, sum(sizes))) < density
    if n > 1 and draw(st.booleans()):
        m[1] = m[0] | m[1]  # a superset of row 0
    bounds = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    return m, bounds


@given(rows())
@settings(max_examples=150, deadline=None)
def test_overlaps_and_supersets_are_their_definitions(case):
    m, bounds = case
    f = m.astype(np.float64)
    want_sup = ((1.0 - f) @ f.T) == 0  # [j, i]: no value of i outside j
    want_ovl = np.ones((len(m), len(m)), dtype=bool)
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        want_ovl &= (f[:, a:b] @ f[:, a:b].T) > 0
    assert np.array_equal(supersets(m), want_sup)
    assert np.array_equal(overlaps(m, bounds), want_ovl)


@given(rows(), st.integers(0, 2**32 - 1))
@settings(max_examples=150, deadline=None)
def test_overlapping_pairs_are_each_groups_upper_triangle(case, seed):
    """Random groups of rows (some empty or of one row): the pairs of every group's
    ``overlaps`` above the diagonal, group by group, in ``np.nonzero`` order."""
    m, bounds = case
    g = np.random.default_rng(seed)
    groups = [np.sort(g.choice(len(m), int(g.integers(0, len(m) + 1)), replace=False))
              for _ in range(int(g.integers(0, 4)))] if len(m) else []
    want_first, want_second = [], []
    for index in groups:
        x, y = np.nonzero(np.triu(overlaps(m[index], bounds), 1))
        want_first += index[x].tolist()
        want_second += index[y].tolist()
    rows = np.concatenate(groups).astype(np.int64) if groups else np.zeros(0, np.int64)
    starts = np.concatenate([[0], np.cumsum([len(i) for i in groups])]).astype(np.int64)
    first, second = overlapping_pairs(m, bounds, rows, starts)
    assert first.tolist() == want_first and second.tolist() == want_second


def _survivors_reference(order, young, unwanted, cover, keep):
    alive = np.ones(len(order), dtype=bool)
    count = len(order)
    for i in order:
        if count <= keep:
            break
        if young[i]:
            continue
        if unwanted[i] or (cover[:, i] & alive).any():
            alive[i] = False
            count -= 1
    return alive


@given(rows(), st.integers(0, 2**32 - 1), st.integers(0, 70))
@settings(max_examples=150, deadline=None)
def test_delete_survivors_is_survivors_of_deletes_cover(case, seed, keep):
    """The pass that tests the cover as it goes keeps the rules the plain pass keeps with
    DELETE's whole cover matrix: same actions, at least as strong, a superset, not itself
    (ties of strength and repeated rows included)."""
    m, _ = case
    n = len(m)
    if n == 0:
        return
    g = np.random.default_rng(seed)
    group = g.integers(0, 3, n)
    strength = np.round(g.random(n), 1)  # ties
    young = g.random(n) < 0.2
    unwanted = g.random(n) < 0.3
    order = np.argsort(strength, kind="stable")
    cover = supersets(m) & (group[:, None] == group[None, :])
    cover &= strength[:, None] >= strength[None, :]
    np.fill_diagonal(cover, False)
    want = _survivors_reference(order, young, unwanted, cover, keep)
    got = delete_survivors(m, group, strength, order, young, unwanted, keep)
    assert np.array_equal(got, want)
