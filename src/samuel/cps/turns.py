"""Tasks in threads take turns at Python and run the compiled loop side by side.

The thread backend (``samuel.run.backends.ThreadBackend``) runs a generation's tasks in
threads of this process, on the population's own plans: nothing is pickled or written
back. The compiled episode loop releases the GIL (``samuel.cps.jit``), so one task's
loop runs while another task does its Python (compiling plans, the operators). A task
holds ``TURN`` for all its Python and lets go of it only around the compiled loop
(``compiled_section``), so the caches that plans, rules and operators share (bodies,
memo tables, the compiled rule table) are only ever touched by one task at a time, as
in one thread; Python runs one thread at a time anyway.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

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
