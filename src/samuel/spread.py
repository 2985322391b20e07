"""Spread over runs: the sample standard deviation (n - 1 in the denominator).

The result tables and curves report mean ± sd over a handful of independent runs, which
are a sample of what the protocol gives, so the sd is the sample's; one run has no spread
(0, not NaN, so a ``--runs 1`` table still prints).
"""

from __future__ import annotations

import numpy as np


def sample_sd(values: np.typing.ArrayLike, axis: int | None = None) -> np.ndarray | float:
    """The sample sd of ``values`` (along ``axis``); 0 where there is a single value."""
    a = np.asarray(values, dtype=float)
    n = a.size if axis is None else a.shape[axis]
    if n < 2:
        return 0.0 if axis is None else np.zeros(np.delete(a.shape, axis))
    sd = a.std(axis=axis, ddof=1)
    return float(sd) if axis is None else sd
