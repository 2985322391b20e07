"""One writer per run folder: ``hold_run(out)`` while a run writes its files.

Two ``samuel train`` processes on one folder (a forgotten run and a ``--resume``, or the
same ``--out`` twice) would interleave their ``log.csv`` rows and overwrite each other's
checkpoint. The run takes an exclusive ``flock`` on ``OUT/.samuel.lock`` (an empty file,
kept) and a second run is refused with one line. The lock goes with the process, however it
ends, so a killed run never leaves a folder locked. Re-entrant within one process, so the
CLI and the ``train``/``resume`` functions it calls can both hold it.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from samuel.errors import SamuelError

try:
    import fcntl
except ImportError:  # not POSIX: no lock, as before
    fcntl = None  # type: ignore[assignment]

LOCK_NAME = ".samuel.lock"
_held: dict[str, int] = {}  # folder -> how many holders in this process


@contextmanager
def hold_run(out: str | os.PathLike[str], create: bool = True) -> Iterator[None]:
    """Hold ``out``'s run lock for the block, creating the folder (``create`` False: a
    folder that is not there is not locked, for the caller to report); ``SamuelError`` if
    another process holds it."""
    folder = Path(out)
    key = os.path.abspath(folder)
    if key in _held or fcntl is None or (not create and not folder.is_dir()):
        _held[key] = _held.get(key, 0) + 1
        try:
            yield
        finally:
            _held[key] -= 1
            if not _held[key]:
                del _held[key]
        return
    folder.mkdir(parents=True, exist_ok=True)  # OSError as any write there would raise
    fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise SamuelError(f"{folder} is in use by another samuel run (it holds "
                              f"{folder / LOCK_NAME}); wait for it to end or stop it, or "
                              "choose another --out") from None
        _held[key] = 1
        try:
            yield
        finally:
            del _held[key]
    finally:
        os.close(fd)  # releases the lock
