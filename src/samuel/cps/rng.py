"""A small counter-free random generator for compiled code: xoshiro256** (Blackman & Vigna).

Each episode gets its own 4-word state seeded from a ``numpy.random.SeedSequence`` keyed by
(run seed, generation, plan, episode), so an episode's randomness does not depend on which
worker runs it or what ran before (DESIGN: determinism). The functions are numba ``njit``
and take the state array explicitly: no global random state anywhere.
"""

from __future__ import annotations

import numpy as np
from numba import njit, uint64

_M53 = 1.0 / 9007199254740992.0  # 2**-53


def episode_states(seeds: np.ndarray) -> np.ndarray:
    """Initial xoshiro states, shape (n, 4), from n seed words (uint64) via SeedSequence."""
    out = np.empty((len(seeds), 4), dtype=np.uint64)
    for i, s in enumerate(seeds):
        out[i] = np.random.SeedSequence(int(s)).generate_state(4, dtype=np.uint64)
    return out


def episode_seeds(run_seed: int, generation: int, plan: int, n_episodes: int,
                  stream: int = 0) -> np.ndarray:
    """Seed words of ``n_episodes`` episodes, keyed by run seed, stream, generation, plan.

    ``stream`` separates training episodes (0) from test episodes (1) and other uses.
    """
    out = np.empty(n_episodes, dtype=np.uint64)
    for e in range(n_episodes):
        ss = np.random.SeedSequence([run_seed, stream, generation, plan, e])
        out[e] = ss.generate_state(1, dtype=np.uint64)[0]
    return out


@njit(inline="always")
def _rotl(x, k):
    return (x << uint64(k)) | (x >> uint64(64 - k))


@njit(cache=True)
def next_u64(s: np.ndarray) -> np.uint64:
    """The next 64 random bits; advances the state ``s`` (uint64[4]) in place."""
    result = _rotl(s[1] * uint64(5), 7) * uint64(9)
    t = s[1] << uint64(17)
    s[2] ^= s[0]
    s[3] ^= s[1]
    s[1] ^= s[2]
    s[0] ^= s[3]
    s[2] ^= t
    s[3] = _rotl(s[3], 45)
    return result


@njit(cache=True)
def uniform(s: np.ndarray) -> float:
    """A float in [0, 1)."""
    return float(next_u64(s) >> uint64(11)) * _M53


@njit(cache=True)
def integer(s: np.ndarray, n: int) -> int:
    """An integer in [0, n) (n >= 1)."""
    return min(int(uniform(s) * n), n - 1)


@njit(cache=True)
def normal(s: np.ndarray) -> float:
    """A standard normal draw (Box-Muller)."""
    u1 = uniform(s)
    while u1 <= 1e-300:
        u1 = uniform(s)
    u2 = uniform(s)
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)
