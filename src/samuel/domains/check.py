"""A first look at a domain of one's own before the kernel runs it (docs/domains.md).

The compiled kernel trusts its world model: a reading beyond a sensor's values indexes
another sensor's rows without a word, and learning then fails far from the cause (an
``IndexError`` inside SPECIALIZE). ``check_world`` plays a few random-walk episodes through
the domain's four world functions, called from Python, and says in one ``DomainError`` what
breaks the protocol of ``samuel.domains.base``: a function missing or not ``@njit``, one
that does not compile, a reading out of range, an unknown status, an episode that outlives
``max_steps``, a payoff outside ``payoff_range``. ``domains.make`` runs it once per
installed package's domain and options; the built-in domains are tested instead.
"""

from __future__ import annotations

import importlib
import math
from typing import Any

import numpy as np

from samuel.cps.rng import episode_seeds, episode_states
from samuel.cps.trace import FAILURE, RUNNING, SUCCESS, TIMEOUT
from samuel.errors import DomainError, one_line

WORLD_FUNCTIONS = ("world_reset", "world_sense", "world_step", "world_payoff")
CHECK_EPISODES = 20
_STATUSES = {RUNNING: "RUNNING", SUCCESS: "SUCCESS", FAILURE: "FAILURE", TIMEOUT: "TIMEOUT"}


def check_world(domain: Any, episodes: int = CHECK_EPISODES, seed: int = 0) -> None:
    """Raise ``DomainError`` for the first breach of the world-model protocol seen in
    ``episodes`` random-walk episodes (settings drawn uniformly, seeded)."""
    name = domain.name
    try:
        module = importlib.import_module(domain.world_module)
    except Exception as e:
        raise DomainError(f"domain {name}: its world_module {domain.world_module!r} cannot "
                          f"be imported: {one_line(e)}") from None
    funcs = {}
    for fn in WORLD_FUNCTIONS:
        f = getattr(module, fn, None)
        if f is None:
            raise DomainError(f"domain {name}: {domain.world_module} has no {fn}")
        if not hasattr(f, "py_func"):
            raise DomainError(f"domain {name}: {domain.world_module}.{fn} is not compiled: "
                              "the world functions must be numba @njit functions")
        funcs[fn] = f
    params = np.ascontiguousarray(domain.params(), dtype=np.float64)
    sizes = [s.n_values for s in domain.sensors]
    n_settings = [c.n_settings for c in domain.controls]
    lo, hi = domain.payoff_range
    states = episode_states(episode_seeds(seed, 0, 0, episodes, 0))
    draws = np.random.default_rng(seed)
    state = np.zeros(domain.state_size, dtype=np.float64)
    readings = np.zeros(len(sizes), dtype=np.int64)
    action = np.zeros(len(n_settings), dtype=np.int64)
    for e in range(episodes):
        rng = states[e].copy()
        where = f"episode {e} of its check"
        status = RUNNING
        state[:] = 0.0  # as the kernel hands each reset a zeroed state
        try:
            funcs["world_reset"](params, state, rng)
            for t in range(domain.max_steps):
                readings[:] = -1
                funcs["world_sense"](params, state, rng, readings)
                for sensor, size, x in zip(domain.sensors, sizes, readings, strict=True):
                    if not 0 <= x < size:
                        raise DomainError(
                            f"domain {name}: world_sense read {int(x)} for sensor "
                            f"{sensor.name}, which has {size} values (indices 0 .. "
                            f"{size - 1}; {where}, decision {t})")
                for k, n in enumerate(n_settings):
                    action[k] = draws.integers(n)
                status = int(funcs["world_step"](params, state, action, rng))
                if status not in _STATUSES:
                    raise DomainError(f"domain {name}: world_step returned {status}, not "
                                      f"one of {sorted(_STATUSES)} ({where}, decision {t})")
                if status != RUNNING:
                    break
            if status == RUNNING:
                raise DomainError(f"domain {name}: an episode ran {domain.max_steps} "
                                  "decisions (max_steps) without ending: world_step must "
                                  f"return TIMEOUT (3) before ({where})")
            payoff = float(funcs["world_payoff"](params, state, status))
        except DomainError:
            raise
        except Exception as e:  # numba's typing errors, the world's own
            raise DomainError(f"domain {name}: its world model fails ({where}): "
                              f"{one_line(e)}") from None
        if not (math.isfinite(payoff) and lo - 1e-9 <= payoff <= hi + 1e-9):
            raise DomainError(f"domain {name}: world_payoff gave {payoff} for a "
                              f"{_STATUSES[status]}, outside payoff_range {lo:g} .. "
                              f"{hi:g} ({where})")
