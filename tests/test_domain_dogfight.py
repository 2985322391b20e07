"""The ``dogfight`` domain: the adversary's rules, sensors, guns and payoff on hand-made
situations, calibration and a small learning run.

Learning budget (population 50, 20 episodes, 25 generations, adaptive initialization):
measured when written (learner of commit 7d3306c), the best plan's success on 500 fresh
episodes was 0.74, 0.68, 0.65, 0.77 for seeds 1-4, from a random walk at 0.40-0.44, and the
population's training success rose 1.38-1.55 times. Asserted for seed 1: >= 0.58 and 1.3x.
"""

from __future__ import annotations

import numpy as np
import pytest

from samuel.cps.compile import compile_plans
from samuel.cps.decide import decide
from samuel.cps.evaluate import evaluate
from samuel.cps.rng import episode_seeds, episode_states
from samuel.cps.trace import FAILURE, RUNNING, SUCCESS, TIMEOUT
from samuel.domains import dogfight as D
from samuel.domains import make, names
from samuel.domains.aircraft import SENSOR_NAMES, random_walk_plan, run_plan
from samuel.errors import DomainError, RuleSyntaxError
from samuel.lang.parse import load_plan, parse_plan
from samuel.lang.sensors import StructuredSensor
from samuel.learn.loop import Learner, initial_population
from samuel.learn.settings import LearnSettings


def rng(seed: int = 3) -> np.ndarray:
    return episode_states(episode_seeds(seed, 0, 0, 1))[0].copy()


@pytest.fixture(scope="module")
def dom():
    return make("dogfight", noise=0.0)


def situation(lx=0.0, ly=0.0, lh=0.0, lturn=0.0, ax=0.0, ay=1000.0, ah=180.0, aturn=0.0,
              time=0.0) -> np.ndarray:
    s = np.zeros(D.STATE_SIZE)
    s[[D.S_LX, D.S_LY, D.S_LH, D.S_LTURN, D.S_AX, D.S_AY, D.S_AH, D.S_ATURN, D.S_TIME]] = \
        [lx, ly, lh, lturn, ax, ay, ah, aturn, time]
    return s


def leaves(dom, readings) -> dict[str, str]:
    return {s.name: s.value(int(r)) for s, r in zip(dom.sensors, readings, strict=True)}


def sense(dom, state, adversary=False) -> dict[str, str]:
    out = np.full(6, -1, dtype=np.int64)
    if adversary:
        D._sense(dom.params(), state, D.S_AX, D.S_LX, rng(), out)
    else:
        D.world_sense(dom.params(), state, rng(), out)
    return leaves(dom, out)


def step(dom, state, turn: int, seed: int = 3) -> int:
    k = dom.controls[0].index(turn)
    return D.world_step(dom.params(), state, np.array([k], dtype=np.int64), rng(seed))


def test_registry_and_layout(dom):
    assert "dogfight" in names()
    assert isinstance(dom, D.DogfightDomain)
    assert tuple(s.name for s in dom.sensors) == SENSOR_NAMES
    assert all(isinstance(s, StructuredSensor) for s in dom.sensors)
    assert dom.controls[0].settings == (-180, -135, -90, -45, 0, 45, 90, 135, 180)
    assert dom.payoff_range == (0.0, 1.0) and dom.success_label == "kill"
    assert dom.max_steps == 27
    doc = D.DogfightDomain.__doc__ or ""
    for section in ("Description", "Sensors", "Controls", "Payoff", "Starting state",
                    "Episode end", "Arguments", "Parameters chosen", "Calibration"):
        assert section in doc
    assert "CALIBRATION_TABLE" not in doc
    with pytest.raises(DomainError):
        make("dogfight", min_range=3000, max_range=1000)


def test_adversary_file_parses_and_checks_clean(dom):
    plan = load_plan(D.adversary_plan_path(), dom)
    assert len(plan.rules) >= 5
    assert all(set(r.actions) == {"turn"} for r in plan.rules)
    assert plan == dom.adversary


def test_a_bad_adversary_file_is_refused(tmp_path):
    bad = tmp_path / "bad.plan"
    bad.write_text("IF bearing is [sideways] THEN turn is [0]\n")
    with pytest.raises(RuleSyntaxError):
        D.DogfightDomain(adversary=str(bad))


def test_adversary_decides_as_cps_does(dom):
    """The compiled adversary matcher against samuel.cps.decide on random readings."""
    c = compile_plans([dom.adversary], dom)
    p = dom.params()
    g = np.random.default_rng(0)
    n_r = c.cond.shape[2]
    for trial in range(300):
        readings = np.array([g.integers(s.n_values) for s in dom.sensors], dtype=np.int64)
        mine = D.adversary_choice(p, readings, rng(trial))
        choice = np.zeros(1, dtype=np.int64)
        winners = np.zeros(1, dtype=np.int64)
        decide(0, readings, c.cond, c.care, c.bits, c.slot, c.offset, c.act, c.n_settings,
               c.strength, c.n_rules, np.inf, rng(trial), np.zeros(n_r, dtype=np.int64),
               np.zeros(9), choice, winners, np.zeros((n_r, 1), dtype=np.int64), 1, c.matched,
               c.active, False, c.cbits, c.nbits, c.words())
        assert mine == choice[0], leaves(dom, readings)


def test_adversary_rules_in_the_world(dom):
    # learner abeam right of the adversary (adversary heading north at the origin...)
    s = situation(lx=800.0, ly=0.0, lh=0.0, ax=0.0, ay=0.0, ah=0.0)
    assert sense(dom, s, adversary=True)["bearing"] == "hard-right"
    step(dom, s, 0)
    assert s[D.S_ATURN] == 45.0
    s = situation(lx=0.0, ly=-800.0, lh=0.0, ax=0.0, ay=0.0, ah=0.0)  # dead astern
    step(dom, s, 0)
    assert s[D.S_ATURN] == 135.0
    s = situation(lx=300.0, ly=1500.0, lh=0.0, ax=0.0, ay=0.0, ah=0.0)  # in front
    step(dom, s, 0)
    assert s[D.S_ATURN] == 0.0


@pytest.mark.parametrize("where,want", [
    (dict(ax=0.0, ay=500.0, ah=180.0, aturn=0.0),
     dict(range="close", bearing="directly-ahead", heading="opposite-way",
          speed="very-fast")),
    (dict(ax=250.0, ay=0.0, ah=90.0, aturn=180.0),
     dict(range="very-close", bearing="hard-right", heading="crossing-right",
          speed="very-slow")),
    (dict(lh=90.0, ax=-1000.0, ay=-1000.0, ah=0.0, aturn=-90.0),
     dict(range="medium", bearing="behind-right", heading="crossing-left", speed="medium")),
    (dict(ax=300.0, ay=3000.0, ah=10.0, aturn=45.0),
     dict(range="very-high", bearing="directly-ahead", heading="same-way", speed="fast")),
])
def test_sensors(dom, where, want):
    got = sense(dom, situation(**where))
    for k, v in want.items():
        assert got[k] == v, k


def test_speed_follows_turn_rate(dom):
    p = dom.params()
    assert D._speed(p, 0.0) == 250.0 and D._speed(p, 180.0) == 150.0
    assert D._speed(p, -90.0) == 200.0
    s = situation(ax=5000.0, ay=5000.0, ah=0.0)
    step(dom, s, 0)
    assert s[D.S_LY] == pytest.approx(250.0)


def test_guns_and_payoff(dom):
    p = dom.params()
    assert D._on_target(p, situation(ax=100.0, ay=590.0), D.S_LX, D.S_AX)  # 9.6 deg off
    assert not D._on_target(p, situation(ax=200.0, ay=590.0), D.S_LX, D.S_AX)  # 18.7 deg
    assert not D._on_target(p, situation(ax=0.0, ay=610.0), D.S_LX, D.S_AX)  # out of range
    # the adversary 760 m ahead flying away breaks right (135) and stays in the cone
    s = situation(ax=0.0, ay=760.0, ah=0.0)
    assert step(dom, s, 0) == SUCCESS and D.world_payoff(p, s, SUCCESS) == 1.0
    assert s[D.S_ATURN] == 135.0 and s[D.S_LSHOT] == 1.0 and s[D.S_ASHOT] == 0.0
    # the learner ahead of the adversary, flying away: the adversary shoots
    s = situation(lx=0.0, ly=500.0, lh=0.0, ax=0.0, ay=0.0, ah=0.0)
    assert step(dom, s, 0) == FAILURE and D.world_payoff(p, s, FAILURE) == 0.0
    # head on within range: both guns bear, the learner is destroyed too
    s = situation(ax=0.0, ay=1000.0, ah=180.0)
    assert step(dom, s, 0) == FAILURE and s[D.S_LSHOT] == 1.0 and s[D.S_ASHOT] == 1.0
    # far apart when time runs out: a draw
    s = situation(ax=0.0, ay=-9000.0, ah=180.0, time=24.0)
    assert step(dom, s, 0) == TIMEOUT and D.world_payoff(p, s, TIMEOUT) == 0.5
    s = situation(ax=0.0, ay=-9000.0, ah=180.0, time=3.0)
    assert step(dom, s, 0) == RUNNING


def test_readings_are_leaves_and_episodes_are_deterministic():
    d = make("dogfight")
    seeds = episode_seeds(4, 0, 0, 50)[None]
    a = evaluate(d, [random_walk_plan(d)], seeds, learn=False, record=True)[0]
    b = evaluate(d, [random_walk_plan(d)], seeds, learn=False, record=True)[0]
    assert np.array_equal(a.payoffs, b.payoffs) and np.array_equal(a.readings, b.readings)
    for e in range(50):
        for si, s in enumerate(d.sensors):
            ok = {s.index(x) for x in s.leaves()}
            assert set(a.readings[e, : a.steps[e], si].tolist()) <= ok
    assert set(np.unique(a.payoffs)) <= {0.0, 0.5, 1.0}


def test_calibration_band():
    d = make("dogfight")
    rw = run_plan(d, random_walk_plan(d), 300, seed=5)
    assert 0.30 <= rw.success_rate() <= 0.52
    expert = run_plan(d, parse_plan(D.EXPERT_PLAN, d), 300, seed=5)
    assert expert.success_rate() >= 0.78


def test_learning_beats_the_random_walk():
    d = make("dogfight")
    s = LearnSettings(population=50, episodes=20, generations=25, test_interval=25,
                      test_episodes=100, seed=1)
    learner = Learner(d, s, initial_population(d, s))
    best = learner.run()
    final = learner.test_plan(best, 500, stream=7).success_rate()
    assert learner.history[0]["success_rate"] <= 0.50
    assert final >= 0.58
    assert learner.history[-1]["success_rate"] >= 1.3 * learner.history[0]["success_rate"]
