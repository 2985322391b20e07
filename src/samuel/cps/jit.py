"""The numba options of the compiled decision loop: ``@njit(**JIT)``.

``error_model="numpy"``: a division by zero gives inf or nan instead of raising, as in
numpy, so numba leaves out the zero test before every division and modulo. Every division
in the loop's code (``samuel.cps.decide``, ``samuel.cps.rng``, the kernel and the world
models of the shipped domains) is by a constant or a positive parameter, or guarded, and
the numbers are the same bit for bit wherever the checks did not raise: 100 plans x 20
AUV episodes gave identical payoffs, step logs and statistics, and ran in 0.379 s against
0.415 s (medians of 12 rounds alternated in one process).

``nogil=True``: the loop touches no Python object, so it lets the process's other threads
run meanwhile (the progress display's refresh, a caller's own threads).

``cache=True``: compiled once per machine, then loaded from numba's cache.
"""

from __future__ import annotations

JIT = {"cache": True, "error_model": "numpy", "nogil": True}

DECORATOR = "@njit(" + ", ".join(f"{k}={v!r}" for k, v in JIT.items()) + ")"
"""``JIT`` as decorator source, for the generated kernel modules (``samuel.cps.runner``)."""
