"""Tasks in threads take turns at Python and run the compiled loop side by side.

The thread backend (``samuel.run.backends.ThreadBackend``) runs a generation's tasks in
threads of this process, on the population's own plans: nothing is pickled or written
back. The compiled episode loop releases the GIL (``samuel.cps.jit``), so one task's
loop runs while another task does its Python (compiling plans, the operators). A task
holds ``TURN`` for all its Python and lets go of it only around the compiled loop
(``compiled_section``), so the caches that plans, rules and operators share (bodies,
memo tables, the compiled rule table) are only ever touched by one task at a time, as
in one thread; Python runs one thread at a time anyway. A generation submitted ahead,
while the observers of the one before read the plans, holds its write-back at a
``WriteGate``.
"""

from __future__ import annotations

import threading
import weakref
from collections.abc import Iterator
from contextlib import contextmanager

from samuel.errors import SamuelError

TURN = threading.Lock()
_state = threading.local()


@contextmanager
def python_turn() -> Iterator[None]:
    """Hold the turn for a task's Python (the thread backend wraps each task in it)."""
    TURN.acquire()
    _state.held = True
    try:
        yield
    finally:
        _state.held = False
        TURN.release()


@contextmanager
def compiled_section() -> Iterator[None]:
    """Around a call of compiled code that releases the GIL: give the turn to another
    task meanwhile, if this thread holds it (otherwise nothing happens)."""
    if not getattr(_state, "held", False):
        yield
        return
    _state.held = False
    TURN.release()
    try:
        yield
    finally:
        TURN.acquire()
        _state.held = True


def try_turn() -> bool:
    """Take the turn if it is free (the thread backend's lanes, ``run_held``)."""
    if TURN.acquire(blocking=False):
        _state.held = True
        return True
    return False


def release_turn() -> None:
    _state.held = False
    TURN.release()


_CLOSED: weakref.WeakSet = weakref.WeakSet()


def gates_closed() -> bool:
    """Whether some tasks may be waiting at a closed ``WriteGate``, holding their threads:
    the thread backend then runs new tasks in the caller's thread (an observer that tests
    a plan while the next generation waits for it)."""
    return len(_CLOSED) > 0


class Discarded(SamuelError):
    """A generation submitted ahead was not wanted: its tasks stop before writing."""


class WriteGate:
    """Holds the statistics' write-back of tasks submitted ahead (``Learner._prefetch``)
    until ``open``: their compiled loops run while the observers of the generation
    before read the plans, which stay as they are until then. ``discard`` makes the
    waiting tasks raise ``Discarded`` instead: the plans are never touched."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self.discarded = False

    def submitted(self) -> None:
        """Its tasks are submitted: until it opens, new tasks run in the caller's thread
        (``gates_closed``)."""
        if not self._event.is_set():
            _CLOSED.add(self)

    def open(self) -> None:
        self._event.set()
        _CLOSED.discard(self)

    def discard(self) -> None:
        self.discarded = True
        self.open()

    def wait(self) -> None:
        """Called by a task between its compiled loop and its write-back, turn given away."""
        self._event.wait()
        if self.discarded:
            raise Discarded("a generation submitted ahead was discarded")
