"""The ``tracking`` domain: Figure 3 against the sensors, sensing, capture and payoff on
hand-made situations, calibration and a small learning run seeded with Figure 3.

Learning budget (population 50, 20 episodes, 20 generations, Figure 3 seeded): measured
when written (learner of commit 7d3306c), the best plan's success on 500 fresh episodes was
0.54, 0.72, 0.62, 0.83 for seeds 1-4, from Figure 3 at 0.20-0.26, and the population's
training success rose 1.7-2.5 times. Asserted for seed 1: >= 0.45 and 1.4x.
"""

from __future__ import annotations

import numpy as np
import pytest

from samuel.cps.evaluate import evaluate
from samuel.cps.rng import episode_seeds, episode_states
from samuel.cps.trace import FAILURE, RUNNING, SUCCESS, TIMEOUT
from samuel.domains import make, names
from samuel.domains import tracking as T
from samuel.domains.aircraft import SENSOR_NAMES, random_walk_plan, run_plan
from samuel.lang.parse import load_plan, parse_plan
from samuel.lang.rule import Members
from samuel.lang.sensors import StructuredSensor
from samuel.learn.loop import Learner, initial_population
from samuel.learn.settings import LearnSettings


def rngs(n: int, seed: int = 3) -> np.ndarray:
    return episode_states(episode_seeds(seed, 0, 0, n))


def rng(seed: int = 3) -> np.ndarray:
    return rngs(1, seed)[0].copy()


@pytest.fixture(scope="module")
def dom():
    return make("tracking", noise=0.0)


def situation(tx=0.0, ty=0.0, th=0.0, tturn=0.0, tv=10.0, px=0.0, py=300.0, ph=0.0, pv=5.0,
              time=0.0, range_sum=0.0) -> np.ndarray:
    s = np.zeros(T.STATE_SIZE)
    s[[T.S_TX, T.S_TY, T.S_TH, T.S_TTURN, T.S_TV, T.S_PX, T.S_PY, T.S_PH, T.S_PV, T.S_TIME,
       T.S_RANGE_SUM]] = [tx, ty, th, tturn, tv, px, py, ph, pv, time, range_sum]
    return s


def sense(dom, state) -> dict[str, str]:
    out = np.full(6, -1, dtype=np.int64)
    T.world_sense(dom.params(), state, rng(), out)
    return {s.name: s.value(int(r)) for s, r in zip(dom.sensors, out, strict=True)}


def step(dom, state, turn: str, speed: str, r=None) -> int:
    a = np.array([dom.controls[0].index(turn), dom.controls[1].index(speed)], dtype=np.int64)
    return T.world_step(dom.params(), state, a, rng() if r is None else r)


def test_registry_and_layout(dom):
    assert "tracking" in names()
    assert isinstance(dom, T.TrackingDomain)
    assert tuple(s.name for s in dom.sensors) == SENSOR_NAMES
    assert all(isinstance(s, StructuredSensor) for s in dom.sensors)
    assert [c.name for c in dom.controls] == ["turn", "speed"]
    assert dom.controls[0].settings == ("hard-left", "soft-left", "straight", "soft-right",
                                        "hard-right")
    assert dom.controls[1].settings == ("low", "medium", "high")
    assert dom.payoff_range == (0.0, 1.0) and dom.success_label == "tracked"
    assert dom.initial_plan == "tracking_initial.plan" and dom.max_steps == 102
    doc = T.TrackingDomain.__doc__ or ""
    for section in ("Description", "Sensors", "Controls", "Payoff", "Starting state",
                    "Episode end", "Arguments", "Parameters chosen", "Calibration"):
        assert section in doc
    assert "CALIBRATION_TABLE" not in doc


def test_figure_3_parses_against_the_domain(dom):
    plan = load_plan(dom.initial_plan_path(), dom)
    assert len(plan.rules) == 5
    assert plan.rules[3].conditions["bearing"] == Members(("hard-left", "behind-left"))
    assert plan.rules[4].conditions["range"] == Members(("close", "low", "medium"))
    by = {s.name: s for s in dom.sensors}
    assert set(by["range"].leaves()) == {"close", "low", "medium", "high"}
    assert set(by["speed"].leaves()) == {"low", "medium", "high"}
    assert set(by["bearing"].parents("behind-left")) == {"behind", "left"}


@pytest.mark.parametrize("where,want", [
    (dict(px=0.0, py=50.0, ph=180.0, pv=11.0),
     dict(range="close", bearing="directly-ahead", heading="opposite-way", speed="high")),
    (dict(px=150.0, py=0.0, ph=90.0, pv=7.0),
     dict(range="low", bearing="hard-right", heading="crossing-right", speed="medium")),
    (dict(px=-200.0, py=-200.0, ph=45.0, pv=3.0),
     dict(range="medium", bearing="behind-left", heading="angled-right", speed="low")),
    (dict(th=-90.0, px=0.0, py=900.0, ph=0.0, pv=3.0),
     dict(range="high", bearing="hard-right", heading="crossing-right", speed="low")),
])
def test_sensors(dom, where, want):
    got = sense(dom, situation(**where))
    for k, v in want.items():
        assert got[k] == v, k


def test_turn_and_speed_settings(dom):
    s = situation(px=0.0, py=300.0, ph=0.0, pv=0.0)
    p = dom.params()
    p[T.P_PREY_CHANGE] = 0.0
    a = np.array([dom.controls[0].index("hard-right"), dom.controls[1].index("high")])
    assert T.world_step(p, s, a, rng()) == RUNNING
    assert s[T.S_TH] == pytest.approx(60.0) and s[T.S_TV] == 15.0 and s[T.S_TTURN] == 60.0
    assert sense(dom, s)["last-turn"] == "hard-right"
    s = situation()
    a = np.array([dom.controls[0].index("soft-left"), dom.controls[1].index("low")])
    T.world_step(p, s, a, rng())
    assert s[T.S_TH] == pytest.approx(-20.0) and s[T.S_TV] == 5.0
    assert sense(dom, s)["last-turn"] == "soft-left"


def test_capture_grows_with_closeness_and_speed(dom):
    p = dom.params()
    p[T.P_PREY_CHANGE] = 0.0
    p[T.P_PREY_JITTER] = 0.0

    def captured(dist: float, speed: str) -> float:
        n = 0
        for r in rngs(400, seed=int(dist)):
            s = situation(px=0.0, py=dist, ph=0.0, pv=0.0)
            a = np.array([dom.controls[0].index("straight"), dom.controls[1].index(speed)])
            s[T.S_TH] = 180.0  # away from a still prey: range after the move = dist + v
            n += T.world_step(p, s, a, r) == FAILURE
        return n / 400

    assert captured(150.0, "high") == 0.0  # outside the prey's sensors
    near_fast, near_slow, far_fast = captured(20.0, "high"), captured(20.0, "low"), \
        captured(70.0, "high")
    # p = 0.5 (1 - r / 100) v / 15, r = 20 + 15 and 20 + 5
    assert near_fast == pytest.approx(0.5 * (1 - 35 / 100), abs=0.08)
    assert near_slow == pytest.approx(0.5 * (1 - 25 / 100) / 3, abs=0.06)
    assert near_fast > far_fast > 0.0 and near_fast > near_slow


def test_payoff_and_episode_end(dom):
    p = dom.params()
    s = situation(time=99.0, range_sum=99 * 200.0)
    assert step(dom, s, "straight", "low") == SUCCESS
    assert T.world_payoff(p, s, SUCCESS) == 1.0
    s = situation(px=0.0, py=520.0, time=99.0, range_sum=99 * 520.0)
    assert step(dom, s, "straight", "low") == TIMEOUT
    mean = s[T.S_RANGE_SUM] / 100
    assert T.world_payoff(p, s, TIMEOUT) == pytest.approx(0.5 * 260.0 / mean)
    s[T.S_CAPTURED] = 1.0
    assert T.world_payoff(p, s, FAILURE) == 0.0


def test_readings_are_leaves_and_episodes_are_deterministic():
    d = make("tracking")
    fig3 = load_plan(d.initial_plan_path(), d)
    seeds = episode_seeds(4, 0, 0, 30)[None]
    a = evaluate(d, [fig3.copy()], seeds, learn=False, record=True)[0]
    b = evaluate(d, [fig3.copy()], seeds, learn=False, record=True)[0]
    assert np.array_equal(a.payoffs, b.payoffs) and np.array_equal(a.readings, b.readings)
    for e in range(30):
        for si, s in enumerate(d.sensors):
            ok = {s.index(x) for x in s.leaves()}
            assert set(a.readings[e, : a.steps[e], si].tolist()) <= ok
    assert ((a.payoffs >= 0.0) & (a.payoffs <= 1.0)).all()
    assert (a.payoffs[a.status == SUCCESS] == 1.0).all()
    assert (a.payoffs[a.status == TIMEOUT] < 0.5).all()


def test_calibration_band():
    d = make("tracking")
    fig3 = run_plan(d, load_plan(d.initial_plan_path(), d), 300, seed=5)
    assert 0.12 <= fig3.success_rate() <= 0.32
    assert run_plan(d, random_walk_plan(d), 300, seed=5).success_rate() <= 0.16
    expert = run_plan(d, parse_plan(T.EXPERT_PLAN, d), 300, seed=5)
    assert expert.success_rate() >= 0.8


def test_learning_from_figure_3():
    """Three small runs (one alone is too noisy to judge): learning lifts them on average."""
    d = make("tracking")
    fig3 = load_plan(d.initial_plan_path(), d)
    finals, first, last = [], [], []
    for seed in (1, 2, 3):
        s = LearnSettings(population=50, episodes=20, generations=20, test_interval=20,
                          test_episodes=100, seed=seed)
        learner = Learner(d, s, initial_population(d, s, fig3))
        best = learner.run()
        finals.append(learner.test_plan(best, 500, stream=7).success_rate())
        first.append(learner.history[0]["success_rate"])
        last.append(learner.history[-1]["success_rate"])
    assert max(first) <= 0.32
    assert np.mean(finals) >= 0.45
    assert np.mean(last) >= 1.4 * np.mean(first)
