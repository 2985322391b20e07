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
import re
from typing import Any

import numpy as np

from samuel.cps.rng import episode_seeds, episode_states
from samuel.cps.trace import FAILURE, RUNNING, SUCCESS, TIMEOUT
from samuel.errors import DomainError, indices, one_line
from samuel.lang.format import writable_name

WORLD_FUNCTIONS = ("world_reset", "world_sense", "world_step", "world_payoff")
CHECK_EPISODES = 20
_STATUSES = {RUNNING: "RUNNING", SUCCESS: "SUCCESS", FAILURE: "FAILURE", TIMEOUT: "TIMEOUT"}


def check_world(domain: Any, episodes: int = CHECK_EPISODES, seed: int = 0) -> None:
    """Raise ``DomainError`` for the first breach of the world-model protocol seen in
    ``episodes`` random-walk episodes (settings drawn uniformly, seeded). The first
    episode runs the functions' Python source (``py_func``) first, where an index past
    the end of ``state`` or ``params`` raises, as it does not in compiled code (helpers
    the functions call stay compiled); any other error there is left to the compiled
    run of the same episode, since Python's ``math`` raises where numba gives nan."""
    name = getattr(domain, "name", "") or type(domain).__name__
    params = _check_signature(domain, name)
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
    sizes = [s.n_values for s in domain.sensors]
    n_settings = [c.n_settings for c in domain.controls]
    lo, hi = domain.payoff_range
    states = episode_states(episode_seeds(seed, 0, 0, episodes, 0))
    draws = np.random.default_rng(seed)
    state = np.zeros(domain.state_size, dtype=np.float64)
    readings = np.zeros(len(sizes), dtype=np.int64)
    action = np.zeros(len(n_settings), dtype=np.int64)
    python = {fn: f.py_func for fn, f in funcs.items()}
    e, source = 0, True  # episode 0 from the source first, then compiled
    while e < episodes:
        rng = states[e].copy()
        where = f"episode {e} of its check"
        run = python if source else funcs
        drawn = draws.bit_generator.state
        status = RUNNING
        state[:] = 0.0  # as the kernel hands each reset a zeroed state
        fn, t = "world_reset", -1
        try:
            run[fn](params, state, rng)
            for t in range(domain.max_steps):
                readings[:] = -1
                fn = "world_sense"
                run[fn](params, state, rng, readings)
                for sensor, size, x in zip(domain.sensors, sizes, readings, strict=True):
                    if not 0 <= x < size:
                        raise DomainError(
                            f"domain {name}: world_sense read {int(x)} for sensor "
                            f"{sensor.name}, which has {size} value{'s' * (size != 1)} "
                            f"({indices(size)}; {where}, decision {t})")
                for k, n in enumerate(n_settings):
                    action[k] = draws.integers(n)
                fn = "world_step"
                got = run[fn](params, state, action, rng)
                if got is None:  # a path through it without a return
                    raise DomainError(f"domain {name}: world_step returned None, not a "
                                      f"status: every path through it must return one "
                                      f"({where}, decision {t})")
                status = int(got)
                if status not in _STATUSES:
                    raise DomainError(f"domain {name}: world_step returned {status}, not "
                                      f"one of {sorted(_STATUSES)} ({where}, decision {t})")
                if status != RUNNING:
                    break
            if status == RUNNING:
                raise DomainError(f"domain {name}: an episode ran {domain.max_steps} "
                                  "decisions (max_steps) without ending: world_step must "
                                  f"return TIMEOUT (3) before ({where})")
            fn = "world_payoff"
            payoff = float(run[fn](params, state, status))
        except DomainError:
            raise
        except IndexError as err:  # Python source only: compiled code does not check
            raise DomainError(
                f"domain {name}: {fn} indexes an array out of its bounds ({where}"
                f"{_decision(t)}; state holds state_size = {domain.state_size} values, "
                f"params {len(params)}, readings {len(sizes)}, action {len(n_settings)}): "
                f"{one_line(err)}") from None
        except Exception as err:  # numba's typing errors, the world's own
            if source:  # Python's math raises where numba's gives nan (a sqrt of -1e-17,
                # a log of 0): the compiled episode decides
                draws.bit_generator.state = drawn
                source = False
                continue
            raise DomainError(f"domain {name}: its world model fails in {fn} ({where}"
                              f"{_decision(t)}): {_error_text(err)}") from None
        if not (math.isfinite(payoff) and lo - 1e-9 <= payoff <= hi + 1e-9):
            raise DomainError(f"domain {name}: world_payoff gave {payoff} for a "
                              f"{_STATUSES[status]}, outside payoff_range {lo:g} .. "
                              f"{hi:g} ({where})")
        source = False
        e += 1


def _decision(t: int) -> str:
    return f", decision {t}" if t >= 0 else ", at reset"


def _error_text(err: BaseException) -> str:
    """``one_line`` of an error; for numba's compile errors, their reason and the source
    line they point at (``file, line N: code``), which its first line does not say."""
    text = str(err)
    lines = [s for s in text.splitlines() if s.strip()]
    if not text.startswith("Failed in ") or len(lines) < 2:
        return one_line(err)
    reason = lines[1].strip()
    at = ""
    found = list(re.finditer(r'File "([^"]+)", line (\d+):', text))
    if found:
        tail = text[found[-1].end():].splitlines()
        caret = next((i for i, s in enumerate(tail) if s.strip() == "^"), None)
        code = tail[caret - 1].strip() if caret else ""
        at = f" ({found[-1][1]}, line {found[-1][2]}" + (f": {code})" if code else ")")
    return f"{type(err).__name__}: {reason}{at}"


_REQUIRED = ("sensors", "controls", "state_size", "max_steps", "payoff_range",
             "world_module")


def _check_signature(domain: Any, name: str) -> np.ndarray:
    """What the kernel reads off the domain, there and of the right kind: sensors and
    controls with names a plan file can write, no two sensors or two controls of one name,
    a state of at least one value,
    params a 1-D float64 array (returned), a payoff range from low to high."""
    missing = [a for a in _REQUIRED if not hasattr(domain, a)]
    if missing:
        raise DomainError(f"domain {name}: it has no {', '.join(missing)} (set in setup(), "
                          f"docs/domains.md)")
    if not getattr(domain, "name", ""):
        raise DomainError(f"domain {type(domain).__name__}: its class sets no name (the "
                          f"name users type, and its entry point's)")
    for kind, items in (("sensor", domain.sensors), ("control", domain.controls)):
        seen: set[str] = set()  # a sensor and a control may share one (the AUV's speed)
        for item in items:
            label = getattr(item, "name", None)
            if not writable_name(label):
                raise DomainError(f"domain {name}: {kind} name {label!r} cannot be written "
                                  f"in a plan file: use letters, digits, _ and -, starting "
                                  f"with a letter or _, and not a keyword (IF, THEN, AND, "
                                  f"ANY, INF, RULE, STATS)")
            if label in seen:
                raise DomainError(f"domain {name}: two {kind}s are named {label!r}: a rule "
                                  f"names each {kind} by its name")
            seen.add(label)
    if not domain.controls:
        raise DomainError(f"domain {name}: it has no controls: a rule's action sets one")
    size = domain.state_size
    if not isinstance(size, (int, np.integer)) or isinstance(size, bool) or size < 1:
        raise DomainError(f"domain {name}: state_size {size!r} is not a whole number of at "
                          f"least 1 (the values of an episode's state array)")
    params = domain.params()
    if not (isinstance(params, np.ndarray) and params.dtype == np.float64
            and params.ndim == 1):
        raise DomainError(f"domain {name}: params() returned {type(params).__name__}"
                          f"{_shape(params)}, not a 1-D float64 numpy array (np.array(..., "
                          f"dtype=np.float64)): the compiled kernel takes nothing else")
    lo, hi = domain.payoff_range
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise DomainError(f"domain {name}: payoff_range ({lo:g}, {hi:g}) must go from low "
                          f"to high, both finite")
    return params


def _shape(x: Any) -> str:
    shape = getattr(x, "shape", None)
    dtype = getattr(x, "dtype", None)
    return f" of shape {shape} and dtype {dtype}" if shape is not None else ""
