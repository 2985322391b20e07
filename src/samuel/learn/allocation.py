"""Fewer garbage collections while a generation runs.

A generation allocates a few hundred thousand small objects (rules, their statistics,
step logs) and keeps tens of thousands of them (the next population). With Python's
default thresholds that triggers a full collection every other generation, which scans
every live rule: about 0.1 s of a 0.5 s generation, all of it in the main process, where
it caps what more workers can gain. Rules and plans hold no reference cycles, so the
collector frees almost nothing; reference counting frees them. ``few_collections`` raises
the first threshold for the duration of a block and then restores the caller's settings
(a process-wide setting: meant for the one thread that runs a generation).
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager

THRESHOLD = 100_000
"""Allocations between young collections inside the block (Python's default: 700)."""


def raise_threshold() -> tuple[int, int, int]:
    """Raise the first threshold to ``THRESHOLD`` and return the thresholds before; a
    collector turned off (first threshold 0) stays off. Pool workers call it once, as
    they run only generations (``samuel.run.backends``)."""
    old = gc.get_threshold()
    if old[0]:
        gc.set_threshold(max(old[0], THRESHOLD), *old[1:])
    return old


@contextmanager
def few_collections() -> Iterator[None]:
    old = raise_threshold()
    try:
        yield
    finally:
        gc.set_threshold(*old)
