"""Compiled tests between rules' value sets, for the operators (MERGE, DELETE).

A rule is a row of booleans over the segments of ``operators._layout``: per sensor the
values its condition admits. Between every two rules of a plan these ask whether in every
segment the two sets meet (MERGE's overlap) or whether one holds the other (DELETE's
subsumption). Rows are packed 64 values a word first, so a pair costs a few word
operations. Against the float32 matrix products that did the same (random AUV-shaped
rows, 12 segments): the overlap 108 against 351 us for 40 rules and
the same 590 us for 100; subsumption 22 against 47 us for 40 rules
and 224 against 448 us for 100. ``delete_survivors`` is DELETE's pass over its
candidates, which tests subsumption against the rules still alive at each step.
"""

from __future__ import annotations

import numpy as np
from numba import njit, uint64


@njit(cache=True)
def _packed(m: np.ndarray) -> np.ndarray:
    """bool (n, width) to uint64 (n, ceil(width / 64)): value v is bit v % 64 of word v // 64."""
    n, width = m.shape
    words = np.zeros((n, max((width + 63) // 64, 1)), dtype=np.uint64)
    for i in range(n):
        for v in range(width):
            if m[i, v]:
                words[i, v >> 6] |= uint64(1) << uint64(v & 63)
    return words


@njit(cache=True)
def _segment_masks(bounds: np.ndarray, n_w: int) -> np.ndarray:
    """The values of each segment ``bounds[g]:bounds[g + 1]``, packed as ``_packed``."""
    n_g = bounds.shape[0] - 1
    masks = np.zeros((n_g, n_w), dtype=np.uint64)
    for g in range(n_g):
        for v in range(bounds[g], bounds[g + 1]):
            masks[g, v >> 6] |= uint64(1) << uint64(v & 63)
    return masks


@njit(cache=True)
def _meet(words: np.ndarray, i: int, j: int, masks: np.ndarray, both: np.ndarray) -> bool:
    """Rows i and j share a value in every segment (``both`` is scratch)."""
    n_w = words.shape[1]
    for w in range(n_w):
        both[w] = words[i, w] & words[j, w]
    for g in range(masks.shape[0]):
        hit = False
        for w in range(n_w):
            if both[w] & masks[g, w]:
                hit = True
                break
        if not hit:
            return False
    return True


@njit(cache=True)
def _within(words: np.ndarray, i: int, j: int) -> bool:
    """Row j admits every value row i admits."""
    for w in range(words.shape[1]):
        if words[i, w] & ~words[j, w]:
            return False
    return True


@njit(cache=True)
def overlaps(m: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """ovl[i, j]: in every segment ``bounds[g]:bounds[g + 1]`` rows i and j share a value."""
    words = _packed(m)
    n, n_w = words.shape
    masks = _segment_masks(bounds, n_w)
    both = np.zeros(n_w, dtype=np.uint64)
    ovl = np.zeros((n, n), dtype=np.bool_)
    for i in range(n):
        for j in range(i, n):
            meet = _meet(words, i, j, masks, both)
            ovl[i, j] = meet
            ovl[j, i] = meet
    return ovl


@njit(cache=True)
def overlapping_pairs(m: np.ndarray, bounds: np.ndarray, rows: np.ndarray,
                      starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pairs of ``overlaps`` within groups, in one pass: group ``k`` is
    ``rows[starts[k]:starts[k + 1]]`` (indices into ``m``); its pairs (a, b), a before b in
    the group, come group by group, then by a, then by b (``np.nonzero`` of the upper
    triangle of each group's ``overlaps``). MERGE asks this of every plan it modifies: a
    group at a time it cost about 70 us a group, most of it numpy's per-call work."""
    words = _packed(m)
    n_w = words.shape[1]
    masks = _segment_masks(bounds, n_w)
    total = 0
    for k in range(starts.shape[0] - 1):
        size = starts[k + 1] - starts[k]
        total += size * (size - 1) // 2
    first = np.empty(total, dtype=np.int64)
    second = np.empty(total, dtype=np.int64)
    both = np.zeros(n_w, dtype=np.uint64)
    found = 0
    for k in range(starts.shape[0] - 1):
        for a in range(starts[k], starts[k + 1]):
            for b in range(a + 1, starts[k + 1]):
                if _meet(words, rows[a], rows[b], masks, both):
                    first[found] = rows[a]
                    second[found] = rows[b]
                    found += 1
    return first[:found], second[:found]


@njit(cache=True)
def supersets(m: np.ndarray) -> np.ndarray:
    """sup[j, i]: row j admits every value row i admits."""
    words = _packed(m)
    n = words.shape[0]
    sup = np.ones((n, n), dtype=np.bool_)
    for j in range(n):
        for i in range(n):
            sup[j, i] = _within(words, i, j)
    return sup


@njit(cache=True)
def delete_survivors(m: np.ndarray, group: np.ndarray, strength: np.ndarray,
                     order: np.ndarray, young: np.ndarray, unwanted: np.ndarray,
                     keep: int) -> np.ndarray:
    """DELETE's pass: rules in ``order`` go while more than ``keep`` are alive, skipping
    the ``young``; a rule goes if ``unwanted`` or if a rule still alive covers it. Rule j
    covers rule i when j is not i, in the same action ``group``, at least as strong (the
    paper: "higher strength"; that strict reading lost a little on the AUV, see
    docs/learning.md), and its row admits every value row i admits; tested as the pass
    goes, for the few pairs it asks about (a whole cover matrix from ``supersets`` was half
    of DELETE's time). Returns the alive flags."""
    words = _packed(m)
    n = words.shape[0]
    alive = np.ones(n, dtype=np.bool_)
    count = n
    for i in order:
        if count <= keep:
            break
        if young[i]:
            continue
        gone = unwanted[i]
        if not gone:
            for j in range(n):
                if j == i or not alive[j] or group[j] != group[i] or \
                        not strength[j] >= strength[i]:
                    continue
                if _within(words, i, j):
                    gone = True
                    break
        if gone:
            alive[i] = False
            count -= 1
    return alive
