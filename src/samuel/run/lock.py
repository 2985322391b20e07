"""One writer per run folder: ``hold_run(out)`` while a run writes its files.

Two ``samuel train`` processes on one folder (a forgotten run and a ``--resume``, or the
same ``--out`` twice) would interleave their ``log.csv`` rows and overwrite each other's
checkpoint. The run takes an exclusive ``flock`` on ``OUT/.samuel.lock`` (an empty file,
kept) and a second run is refused with one line. The lock goes with the process, however it
ends, so a killed run never leaves a folder locked. Re-entrant within one thread, so the CLI
and the ``train``/``resume`` functions it calls can both hold it; another thread of the
same process is refused like another process. Where ``flock`` is missing (not POSIX) or
the file system does not lock (some network mounts), the run goes on unlocked, as before.
The holder of a lock also removes the temporary files a writer killed mid-write left there
(``samuel.run.checkpoint.remove_temporaries``): the folder is its alone.
"""

from __future__ import annotations

import errno
import os
import threading
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from pathlib import Path

from samuel.errors import SamuelError

try:
    import fcntl
except ImportError:  # not POSIX: no lock
    fcntl = None  # type: ignore[assignment]

LOCK_NAME = ".samuel.lock"
_HELD_BY_OTHERS = {errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES}
_held: dict[tuple[str, int], int] = {}  # (folder, thread) -> nested holds
_guard = threading.Lock()


def hold_existing_run(out: str | os.PathLike[str], checkpoint: str = "checkpoint.json"):
    """``hold_run`` for ``--resume``: only a folder that holds a run's checkpoint, or its
    lock file, is locked (nothing is created elsewhere; the caller reports the missing
    run). A run still in generation 0 has a lock and no checkpoint yet: it is said to be
    held, not to have stopped."""
    folder = Path(out)
    held = (folder / checkpoint).is_file() or (folder / LOCK_NAME).is_file()
    return hold_run(out) if held else nullcontext()


@contextmanager
def hold_run(out: str | os.PathLike[str]) -> Iterator[None]:
    """Hold ``out``'s run lock for the block, creating the folder; ``SamuelError`` if
    another process or thread holds it."""
    folder = Path(out)
    key = (os.path.realpath(folder), threading.get_ident())
    with _guard:
        nested = key in _held
        if nested:
            _held[key] += 1
    if nested:
        try:
            yield
        finally:
            with _guard:
                _held[key] -= 1
        return
    folder.mkdir(parents=True, exist_ok=True)  # OSError as any write there would raise
    fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644) if fcntl else -1
    try:
        if fd >= 0:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as e:
                if e.errno in _HELD_BY_OTHERS:
                    raise SamuelError(f"{folder} is in use by another samuel run (it holds "
                                      f"{folder / LOCK_NAME}); wait for it to end or stop "
                                      "it (a new run can take another --out)") from None
                # a file system that cannot lock: go on without
            else:  # the folder is this run's: clear what a killed writer left
                from samuel.run.checkpoint import remove_temporaries

                remove_temporaries(folder)
        with _guard:
            _held[key] = 1
        try:
            yield
        finally:
            with _guard:
                del _held[key]
    finally:
        if fd >= 0:
            os.close(fd)  # releases the lock
