"""Evaluation backends behind one interface: ``map(function, tasks) -> results in order``.

``SerialBackend`` runs in this process; ``PoolBackend`` uses a process pool whose workers
live for the whole run (numba kernels load once per worker). Results never depend on the
backend: every task carries its own episode seeds.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from typing import Any


class SerialBackend:
    """Run every task here, in order."""

    workers = 1

    def map(self, fn: Callable[[Any], Any], tasks: Iterable[Any]) -> list[Any]:
        return [fn(t) for t in tasks]

    def close(self) -> None:
        pass


class PoolBackend:
    """A process pool (spawned workers, reused across generations), chunked."""

    def __init__(self, workers: int | None = None) -> None:
        self.workers = workers or os.cpu_count() or 1
        self._pool: ProcessPoolExecutor | None = None

    def _executor(self) -> ProcessPoolExecutor:
        if self._pool is None:
            ctx = multiprocessing.get_context("spawn")
            self._pool = ProcessPoolExecutor(self.workers, mp_context=ctx)
        return self._pool

    def map(self, fn: Callable[[Any], Any], tasks: Iterable[Any]) -> list[Any]:
        tasks = list(tasks)
        chunk = max(1, len(tasks) // (4 * self.workers))
        return list(self._executor().map(fn, tasks, chunksize=chunk))

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None


def make_backend(workers: int | None) -> SerialBackend | PoolBackend:
    """Serial for one worker, a process pool otherwise (``None``: every core)."""
    n = workers if workers is not None else (os.cpu_count() or 1)
    return SerialBackend() if n <= 1 else PoolBackend(n)
