"""End-to-end learning on the built-in reach domain: learning must really happen.

Budget: population 50, 20 episodes per evaluation, 40 generations (about 40,000 episodes,
a few seconds each). Measured when written (seeds 1, 2, 3): the extracted plan's test
success at generation 40 was 0.53, 0.70 and 0.76, from a random-walk level of about 0.11.
The stated level asserted below is 0.35 on 500 fresh episodes.
"""

from __future__ import annotations

import numpy as np
import pytest

from samuel import domains
from samuel.lang.format import format_plan
from samuel.learn.loop import Learner, initial_population
from samuel.learn.settings import LearnSettings
from samuel.run.backends import PoolBackend

STATED_LEVEL = 0.35
RANDOM_WALK_MAX = 0.2


def _learner(seed: int, **kw) -> Learner:
    d = domains.make("reach")
    base = dict(population=50, episodes=20, generations=40, test_interval=20,
                test_episodes=200, seed=seed)
    s = LearnSettings(**{**base, **kw})
    return Learner(d, s, initial_population(d, s))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_learning_from_the_general_rule_alone(seed: int) -> None:
    learner = _learner(seed)
    assert [len(p) for p in learner.population] == [1] * 50
    best = learner.run()
    first = learner.history[0]
    assert first["test_success"] <= RANDOM_WALK_MAX  # the random walk of the general rule
    final = learner.test_plan(best, 500, stream=7)
    assert final.success_rate() >= STATED_LEVEL
    assert learner.history[-1]["success_rate"] >= 2 * learner.history[0]["success_rate"]


def test_same_seed_same_run_different_seed_different_run() -> None:
    runs = []
    for seed in (5, 5, 6):
        learner = _learner(seed, population=10, episodes=5, generations=6, test_interval=3,
                           test_episodes=20)
        best = learner.run()
        runs.append((format_plan(best), learner.history))
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]


def test_pool_backend_gives_the_serial_result() -> None:
    kw = dict(population=8, episodes=4, generations=3, test_interval=3, test_episodes=10)
    serial = _learner(9, **kw)
    serial.run()
    backend = PoolBackend(2)
    try:
        pooled = _learner(9, **kw)
        pooled.backend = backend
        pooled.run()
    finally:
        backend.close()
    assert serial.history == pooled.history
    assert [format_plan(p) for p in serial.population] == \
        [format_plan(p) for p in pooled.population]
    assert np.isfinite(serial.history[-1]["mean_payoff"])
