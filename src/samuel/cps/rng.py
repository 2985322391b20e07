"""A small counter-free random generator for compiled code: xoshiro256** (Blackman & Vigna).

Each episode gets its own 4-word state seeded from a ``numpy.random.SeedSequence`` keyed by
(run seed, generation, plan, episode), so an episode's randomness does not depend on which
worker runs it or what ran before (DESIGN: determinism). The functions are numba ``njit``
and take the state array explicitly: no global random state anywhere.
"""

from __future__ import annotations

import numpy as np
from numba import njit, uint64

from samuel.cps.jit import JIT

_M53 = 1.0 / 9007199254740992.0  # 2**-53


# numpy's SeedSequence (O'Neill's seed_seq hash), pool of 4 words, no spawn key: the
# same numbers as ``np.random.SeedSequence(entropy).generate_state(n, np.uint64)``,
# compiled, because a generation needs thousands of them (a test checks the equality).
_INIT_A = 0x43B0D7E5
_MULT_A = 0x931E8875
_INIT_B = 0x8B51F9DD
_MULT_B = 0x58F38DED
_MIX_MULT_L = 0xCA01F9DD
_MIX_MULT_R = 0x4973F715
_MASK32 = 0xFFFFFFFF
_POOL = 4


@njit(**JIT)
def _pool(words: np.ndarray) -> np.ndarray:
    """SeedSequence's entropy pool from the entropy as uint32 words (int64 array)."""
    pool = np.zeros(_POOL, dtype=np.int64)
    h = _INIT_A

    def hashmix(value, h):
        value = (value ^ h) & _MASK32
        h = (h * _MULT_A) & _MASK32
        value = (value * h) & _MASK32
        value ^= value >> 16
        return value, h

    for i in range(_POOL):
        v = words[i] if i < words.shape[0] else 0
        pool[i], h = hashmix(v, h)
    for i_src in range(_POOL):
        for i_dst in range(_POOL):
            if i_src != i_dst:
                v, h = hashmix(pool[i_src], h)
                r = (_MIX_MULT_L * pool[i_dst] - _MIX_MULT_R * v) & _MASK32
                pool[i_dst] = r ^ (r >> 16)
    for i_src in range(_POOL, words.shape[0]):
        for i_dst in range(_POOL):
            v, h = hashmix(words[i_src], h)
            r = (_MIX_MULT_L * pool[i_dst] - _MIX_MULT_R * v) & _MASK32
            pool[i_dst] = r ^ (r >> 16)
    return pool


@njit(**JIT)
def _generate_u64(pool: np.ndarray, out: np.ndarray) -> None:
    """``generate_state(len(out), np.uint64)`` of the pool, into ``out``."""
    h = _INIT_B
    lo = 0
    for i in range(2 * out.shape[0]):
        v = (pool[i % _POOL] ^ h) & _MASK32
        h = (h * _MULT_B) & _MASK32
        v = (v * h) & _MASK32
        v ^= v >> 16
        if i % 2 == 0:
            lo = v
        else:
            out[i // 2] = uint64(lo) | (uint64(v) << uint64(32))


def _words(entropy: list[int]) -> np.ndarray:
    """Non-negative ints as SeedSequence reads them: each as its little-endian uint32
    words, 0 as one word."""
    out: list[int] = []
    for n in entropy:
        n = int(n)
        if n < 0:
            raise ValueError("seed words must be non-negative")
        if n == 0:
            out.append(0)
        while n > 0:
            out.append(n & _MASK32)
            n >>= 32
    return np.array(out, dtype=np.int64)


@njit(**JIT)
def _states(seeds: np.ndarray, out: np.ndarray) -> None:
    words = np.zeros(2, dtype=np.int64)
    for i in range(seeds.shape[0]):
        words[0] = np.int64(seeds[i] & uint64(_MASK32))
        words[1] = np.int64(seeds[i] >> uint64(32))
        _generate_u64(_pool(words[: 1 if words[1] == 0 else 2]), out[i])


def episode_states(seeds: np.ndarray) -> np.ndarray:
    """Initial xoshiro states, shape (n, 4), from n seed words (uint64) via SeedSequence."""
    seeds = np.ascontiguousarray(seeds, dtype=np.uint64)
    out = np.empty((len(seeds), 4), dtype=np.uint64)
    _states(seeds, out)
    return out


@njit(**JIT)
def _episode_seeds(prefix: np.ndarray, n_episodes: int, out: np.ndarray) -> None:
    n = prefix.shape[0]
    words = np.zeros(n + 2, dtype=np.int64)
    words[:n] = prefix
    one = np.zeros(1, dtype=np.uint64)
    for e in range(n_episodes):
        m = n + 1
        if e < (1 << 32):
            words[n] = e
        else:  # pragma: no cover - more than 4 billion episodes
            words[n] = e & _MASK32
            words[n + 1] = e >> 32
            m = n + 2
        _generate_u64(_pool(words[:m]), one)
        out[e] = one[0]


def episode_seeds(run_seed: int, generation: int, plan: int, n_episodes: int,
                  stream: int = 0) -> np.ndarray:
    """Seed words of ``n_episodes`` episodes, keyed by run seed, stream, generation, plan.

    ``stream`` separates training episodes (0) from test episodes (1) and other uses.
    Episode ``e`` gets ``SeedSequence([run_seed, stream, generation, plan, e])``'s first
    64-bit word.
    """
    out = np.empty(n_episodes, dtype=np.uint64)
    _episode_seeds(_words([run_seed, stream, generation, plan]), n_episodes, out)
    return out


@njit(inline="always")
def _rotl(x, k):
    return (x << uint64(k)) | (x >> uint64(64 - k))


@njit(**JIT)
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


@njit(**JIT)
def uniform(s: np.ndarray) -> float:
    """A float in [0, 1)."""
    return float(next_u64(s) >> uint64(11)) * _M53


@njit(**JIT)
def integer(s: np.ndarray, n: int) -> int:
    """An integer in [0, n) (n >= 1)."""
    return min(int(uniform(s) * n), n - 1)


@njit(**JIT)
def normal(s: np.ndarray) -> float:
    """A standard normal draw (Box-Muller)."""
    u1 = uniform(s)
    while u1 <= 1e-300:
        u1 = uniform(s)
    u2 = uniform(s)
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)
