"""Compiled scans of an evaluation's step log for the operators (SPECIALIZE, GENERALIZE).

``candidate_rows`` is ``np.argwhere`` of the candidate mask ``_find_candidates`` defines,
built in one pass: the mask took a dozen numpy calls over (episodes, steps, controls)
arrays per plan, 0.5 ms a plan for SPECIALIZE's low-strength candidates.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def candidate_rows(winners, success, steps, n_rules, full, use_full, table, payoffs,
                   use_low):
    """(e, t, c) rows, in ``np.argwhere`` order, of the cells where episode e is a success
    (``success[e]``), t < steps[e], a plan rule (0 <= w < n_rules) won control c, and:
    with ``use_full``, it won without matching fully (not ``full[e, t, c]``); with
    ``use_low``, its strength for c, ``table[w, c]``, is below the episode's payoff."""
    n_e, n_t, n_c = winners.shape
    out = np.empty((n_e * n_t * n_c, 3), dtype=np.int64)
    k = 0
    for e in range(n_e):
        if not success[e]:
            continue
        for t in range(min(steps[e], n_t)):
            for c in range(n_c):
                w = winners[e, t, c]
                if w < 0 or w >= n_rules:
                    continue
                if use_full and full[e, t, c]:
                    continue
                if use_low and not table[w, c] < payoffs[e]:
                    continue
                out[k, 0] = e
                out[k, 1] = t
                out[k, 2] = c
                k += 1
    return out[:k]
