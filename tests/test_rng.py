"""The compiled seeding gives numpy's SeedSequence numbers exactly (samuel.cps.rng)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from samuel.cps.rng import episode_seeds, episode_states

WORD = st.integers(0, 2**64 - 1)
SMALL = st.integers(0, 2**40)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**63 - 1), SMALL, SMALL, SMALL, st.integers(0, 12))
def test_episode_seeds_are_seed_sequence_words(run, generation, plan, stream, n):
    want = [np.random.SeedSequence([run, stream, generation, plan, e])
            .generate_state(1, dtype=np.uint64)[0] for e in range(n)]
    got = episode_seeds(run, generation, plan, n, stream)
    assert got.dtype == np.uint64
    assert got.tolist() == [int(w) for w in want]


@settings(max_examples=200, deadline=None)
@given(st.lists(WORD, max_size=8))
def test_episode_states_are_seed_sequence_states(words):
    seeds = np.array(words + [0, 1, 2**32 - 1, 2**32, 2**64 - 1], dtype=np.uint64)
    want = np.array([np.random.SeedSequence(int(s)).generate_state(4, dtype=np.uint64)
                     for s in seeds])
    assert np.array_equal(episode_states(seeds), want)
