"""Extraction: which plan of a generation is tested (``Learner.extract``)."""

from __future__ import annotations

import numpy as np

from samuel import domains
from samuel.domains.auv import REFERENCE_PLAN
from samuel.lang.format import format_plan
from samuel.lang.parse import parse_plan
from samuel.lang.rule import Plan, general_rule
from samuel.learn.loop import Learner, initial_population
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
