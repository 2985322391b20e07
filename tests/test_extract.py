"""Extraction: which plan of a generation is tested (``Learner.extract``)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from samuel import domains
from samuel.domains.auv import REFERENCE_PLAN
from samuel.lang.format import format_plan
from samuel.lang.parse import parse_plan
from samuel.lang.rule import Plan, general_rule
from samuel.learn.loop import VALIDATE_STREAM, Learner, extraction_rounds, initial_population
from samuel.learn.settings import LearnSettings
from samuel.run.checkpoint import learner_from_state, learner_state


def _reach(**kw) -> Learner:
    d = domains.make("reach")
    s = LearnSettings(**{**dict(population=12, episodes=5, generations=6, test_interval=3,
                                test_episodes=20, seed=8), **kw})
    return Learner(d, s, initial_population(d, s))


def test_screen_zero_tests_the_best_training_payoff() -> None:
    learner = _reach(extract_screen=0)
    learner.run(2)
    payoffs = np.arange(len(learner.population), dtype=float)[::-1] % 5
    champion = learner.extract(payoffs)
    best = learner.population[int(payoffs.argmax())]
    assert champion is not best and format_plan(champion) == format_plan(best)


def test_the_plan_that_plays_best_frozen_is_extracted() -> None:
    """A random walk credited with the best training payoff loses to the reference plan
    (about 90 % success against none) once both play frozen episodes."""
    dom = domains.make("auv")
    walk = Plan([general_rule([c.name for c in dom.controls])])
    reference = parse_plan(REFERENCE_PLAN, dom)
    s = LearnSettings(population=4, extract_screen=10, extract_candidates=2,
                      extract_episodes=10, seed=3)
    learner = Learner(dom, s, [walk, walk.copy(), reference, walk.copy()])
    payoffs = np.array([0.9, 0.8, 0.1, 0.7])
    assert format_plan(learner.extract(payoffs)) == format_plan(reference)
    off = Learner(dom, s.replace(extract_screen=0), [walk, walk.copy(), reference])
    assert format_plan(off.extract(payoffs[:3])) == format_plan(walk)


def test_extraction_leaves_the_learning_unchanged() -> None:
    runs = []
    for screen in (0, 10):
        learner = _reach(extract_screen=screen, extract_candidates=3, extract_episodes=10)
        learner.run()
        runs.append(learner)
    test_keys = {"test_success", "test_payoff"}
    for a, b in zip(runs[0].history, runs[1].history, strict=True):
        assert {k: v for k, v in a.items() if k not in test_keys} == \
            {k: v for k, v in b.items() if k not in test_keys}
    assert [format_plan(p) for p in runs[0].population] == \
        [format_plan(p) for p in runs[1].population]


def test_a_checkpoint_from_before_extraction_resumes_without_it() -> None:
    learner = _reach()
    learner.step()
    state = learner_state(learner)
    for key in ("extract_screen", "extract_candidates", "extract_episodes"):
        del state["settings"][key]
    back = learner_from_state(state)
    assert back.settings.extract_screen == 0
    assert back.settings.extract_candidates == LearnSettings().extract_candidates
    assert LearnSettings().extract_screen > 0  # new runs validate the extracted plan


def test_the_rounds_of_the_default_extraction() -> None:
    s = LearnSettings()
    assert extraction_rounds(s.extract_pool, s) == [(40, 20), (13, 50), (5, 125), (2, 312)]
    two = s.replace(extract_pool=0, extract_candidates=5, extract_rounds=1)
    assert extraction_rounds(100, two) == [(100, 20), (5, 50)]
    assert extraction_rounds(3, s) == [(3, 20), (3, 50), (1, 125)]


def _two_rounds(learner: Learner, payoffs: np.ndarray) -> Plan:
    """The extraction samuel had before rounds: every plan, then the best few."""
    s = learner.settings
    order = [int(i) for i in np.argsort(-payoffs, kind="stable")]
    first = learner._frozen_scores([learner.population[i] for i in order],
                                   s.extract_screen, 0)
    rank = sorted(range(len(order)), key=lambda j: (-first[j][0], -first[j][1], j))
    top = rank[: s.extract_candidates]
    if len(top) == 1:
        return learner.population[order[top[0]]]
    second = learner._frozen_scores([learner.population[order[j]] for j in top],
                                    s.extract_episodes, 1)
    n1, n2 = s.extract_screen, s.extract_episodes
    pooled = [((first[j][0] * n1 + second[k][0] * n2) / (n1 + n2),
               (first[j][1] * n1 + second[k][1] * n2) / (n1 + n2))
              for k, j in enumerate(top)]
    return learner.population[order[top[max(range(len(top)), key=lambda k: (pooled[k], -k))]]]


@settings(max_examples=8, deadline=None)
@given(st.integers(1, 4), st.integers(0, 6), st.integers(0, 2**32 - 1))
def test_one_round_after_the_screen_is_the_old_extraction(candidates: int, episodes: int,
                                                          seed: int) -> None:
    """A checkpoint from before the rounds resumes with ``extract_pool`` 0 and
    ``extract_rounds`` 1: the plan it extracts is the one the old code extracted."""
    learner = _reach(extract_pool=0, extract_rounds=1, extract_screen=4,
                     extract_candidates=candidates, extract_episodes=episodes)
    learner.run(3)
    payoffs = np.random.default_rng(seed).integers(0, 3, len(learner.population)) / 2.0
    assert format_plan(learner.extract(payoffs)) == format_plan(_two_rounds(learner, payoffs))


def test_a_plan_outside_the_pool_is_not_extracted() -> None:
    dom = domains.make("auv")
    walk = Plan([general_rule([c.name for c in dom.controls])])
    reference = parse_plan(REFERENCE_PLAN, dom)
    s = LearnSettings(population=4, extract_screen=10, extract_candidates=3,
                      extract_episodes=10, seed=3)
    payoffs = np.array([0.9, 0.8, 0.1, 0.7])
    plans = [walk, walk.copy(), reference, walk.copy()]
    assert format_plan(Learner(dom, s.replace(extract_pool=3), plans).extract(payoffs)) == \
        format_plan(walk)
    assert format_plan(Learner(dom, s.replace(extract_pool=4), plans).extract(payoffs)) == \
        format_plan(reference)


def test_a_checkpoint_from_before_the_rounds_resumes_with_two() -> None:
    learner = _reach()
    learner.step()
    state = learner_state(learner)
    del state["settings"]["extract_pool"], state["settings"]["extract_rounds"]
    back = learner_from_state(state)
    assert (back.settings.extract_pool, back.settings.extract_rounds) == (0, 1)
    assert learner_from_state(learner_state(learner)).settings == learner.settings


def test_validation_pools_the_test_with_episodes_of_its_own() -> None:
    learner = _reach(validate_episodes=30)
    learner.run(2)
    plan = learner.population[0]
    val = learner.test_plan(plan, 30, stream=VALIDATE_STREAM)
    n = learner.settings.test_episodes
    assert learner._validated(plan, (0.5, 0.25)) == \
        ((0.5 * n + val.success_rate() * 30) / (n + 30), (0.25 * n + val.fitness() * 30) / (n + 30))
    assert _reach(validate_episodes=0)._validated(plan, (0.5, 0.25)) == (0.5, 0.25)


def test_the_best_plan_is_the_best_validated_one_and_learning_is_unchanged() -> None:
    runs = {}
    for v in (0, 40):
        scores = []
        learner = _reach(validate_episodes=v)
        validated = learner._validated
        learner._validated = lambda plan, test, f=validated, out=scores: out.append(
            (f(plan, test), test)) or out[-1][0]
        learner.run()
        runs[v] = learner
        assert learner.best_score == max(s for s, _ in scores)
        assert learner.best_test == max(scores, key=lambda x: x[0])[1]
    test_keys = {"test_success", "test_payoff"}
    assert [{k: x for k, x in r.items() if k not in test_keys} for r in runs[0].history] == \
        [{k: x for k, x in r.items() if k not in test_keys} for r in runs[40].history]
    assert runs[0].best_score == runs[0].best_test


def test_a_checkpoint_from_before_validation_keeps_its_tests() -> None:
    learner = _reach(validate_episodes=20)
    learner.run(3)
    state = learner_state(learner)
    assert list(learner.best_score) == state["best_score"]
    del state["settings"]["validate_episodes"], state["best_score"]
    back = learner_from_state(state)
    assert back.settings.validate_episodes == 0 and back.best_score == back.best_test
    assert learner_from_state(learner_state(learner)).best_score == learner.best_score


def test_run_past_the_settings_generations_extends_the_run() -> None:
    """``run(6)`` of a finished 3-generation run tests generation 6 as its last, as
    ``--resume --generations 6`` does (it tested each of 3 .. 6), and learns as a
    6-generation run."""
    short = _reach(generations=3, test_interval=10)
    short.run()
    short.run(6)
    tested = [r["generation"] for r in short.history if "test_success" in r]
    assert tested == [0, 3, 6] and short.settings.generations == 6
    whole = _reach(generations=6, test_interval=10)
    whole.run()
    assert [r["generation"] for r in whole.history if "test_success" in r] == [0, 6]
    keys = ("best_payoff", "mean_payoff", "success_rate", "mean_rules")
    assert [[r[k] for k in keys] for r in short.history] == \
        [[r[k] for k in keys] for r in whole.history]
    piece = _reach(generations=6, test_interval=10)  # fewer: a part of the run
    piece.run(2)
    assert piece.settings.generations == 6 and piece.generation == 3


def test_bad_arguments_to_the_learner_are_said() -> None:
    from samuel.errors import ConfigError

    d = domains.make("reach")
    with pytest.raises(ConfigError, match="needs a population of at least one plan"):
        Learner(d, LearnSettings(population=4), [])
    learner = _reach()
    for episodes in (-3, 0, 2.5, True):
        with pytest.raises(ConfigError, match="episodes must be a whole number of at least 1"):
            learner.test_plan(learner.population[0], episodes)
    assert learner.test_plan(learner.population[0], np.int64(3)).steps.shape == (3,)
    for generations in (2.7, -1, "3", True):
        with pytest.raises(ConfigError, match="generations must be a whole number >= 0"):
            learner.run(generations)
