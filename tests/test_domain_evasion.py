"""The ``evasion`` domain: sensors, dynamics and payoff on hand-made situations, calibration
and a small learning run.

Learning budget (population 50, 20 episodes, 25 generations, adaptive initialization):
measured when written (learner of commit 7d3306c), the best plan's success on 500 fresh
episodes was 0.58, 0.68, 0.56, 0.57 for seeds 1-4, from a random walk at 0.31-0.33, and the
population's training success rose 1.55-1.97 times. Asserted for seed 2: >= 0.50 and 1.4x.
"""

from __future__ import annotations

import numpy as np
import pytest

from samuel.cps.evaluate import evaluate
from samuel.cps.rng import episode_seeds, episode_states
from samuel.cps.trace import FAILURE, RUNNING, SUCCESS
from samuel.domains import evasion as E
from samuel.domains import make, names
from samuel.domains.aircraft import SENSOR_NAMES, random_walk_plan, run_plan
from samuel.errors import DomainError
from samuel.lang.parse import parse_plan
from samuel.lang.sensors import StructuredSensor
from samuel.learn.loop import Learner, initial_population
from samuel.learn.settings import LearnSettings


def rng(seed: int = 3) -> np.ndarray:
    return episode_states(episode_seeds(seed, 0, 0, 1))[0].copy()


@pytest.fixture(scope="module")
def dom():
    return make("evasion", noise=0.0)


def situation(px=0.0, py=0.0, ph=0.0, turn=0.0, mx=0.0, my=1000.0, mh=180.0, mv=600.0,
              time=0.0) -> np.ndarray:
    s = np.zeros(E.STATE_SIZE)
    s[[E.S_PX, E.S_PY, E.S_PH, E.S_TURN, E.S_MX, E.S_MY, E.S_MH, E.S_MV, E.S_TIME]] = \
        [px, py, ph, turn, mx, my, mh, mv, time]
    s[E.S_CLOSEST] = 1e9
    return s


def sense(dom, state) -> dict[str, str]:
    out = np.full(6, -1, dtype=np.int64)
    E.world_sense(dom.params(), state, rng(), out)
    return {s.name: s.value(int(r)) for s, r in zip(dom.sensors, out, strict=True)}


def step(dom, state, turn: int) -> int:
    k = dom.controls[0].index(turn)
    return E.world_step(dom.params(), state, np.array([k], dtype=np.int64), rng())


def test_registry_and_layout(dom):
    assert "evasion" in names()
    assert isinstance(dom, E.EvasionDomain)
    assert tuple(s.name for s in dom.sensors) == SENSOR_NAMES
    assert all(isinstance(s, StructuredSensor) for s in dom.sensors)
    assert dom.controls[0].name == "turn"
    assert dom.controls[0].settings == (-180, -135, -90, -45, 0, 45, 90, 135, 180)
    assert dom.payoff_range == (0.0, 1000.0) and dom.success_label == "escaped"
    assert dom.max_steps == 22 and dom.state_size == E.STATE_SIZE
    doc = E.EvasionDomain.__doc__ or ""
    for section in ("Description", "Sensors", "Controls", "Payoff", "Starting state",
                    "Episode end", "Arguments", "Parameters chosen", "Calibration"):
        assert section in doc
    assert "CALIBRATION_TABLE" not in doc


def test_hierarchies_have_inner_nodes_and_shared_children(dom):
    by = {s.name: s for s in dom.sensors}
    assert set(by["range"].leaves()) == {"very-close", "close", "low", "medium", "high",
                                         "very-high"}
    assert set(by["range"].parents("low")) == {"near", "mid-range"}
    assert set(by["bearing"].parents("ahead-right")) == {"ahead", "right"}
    assert set(by["last-turn"].parents("soft-left")) == {"turning-left", "gentle"}
    for s in dom.sensors:
        assert len(s.roots()) == 1 and max(s.depth(n) for n in s.nodes) == 2


def test_options():
    assert make("evasion", min_range=500, max_range=500).options["min_range"] == 500
    with pytest.raises(DomainError):
        make("evasion", min_range=3000, max_range=1000)
    with pytest.raises(DomainError):
        make("evasion", noise=-1)
    with pytest.raises(DomainError):
        make("evasion", rnage=5)


@pytest.mark.parametrize("where,leaves", [
    (dict(mx=0.0, my=500.0, mh=180.0, mv=650.0),
     dict(range="close", bearing="directly-ahead", heading="opposite-way", speed="very-fast")),
    (dict(mx=1200.0, my=0.0, mh=-135.0, mv=450.0),
     dict(range="medium", bearing="hard-right", heading="oncoming-left", speed="slow")),
    (dict(mx=-100.0, my=-100.0, mh=45.0, mv=350.0),
     dict(range="very-close", bearing="behind-left", heading="angled-right",
          speed="stalling")),
    (dict(ph=90.0, mx=0.0, my=2800.0, mh=90.0, mv=550.0),
     dict(range="very-high", bearing="hard-left", heading="same-way", speed="fast")),
])
def test_sensors(dom, where, leaves):
    got = sense(dom, situation(**where))
    for k, v in leaves.items():
        assert got[k] == v, k


def test_last_turn_and_time(dom):
    for turn, leaf in ((0, "straight"), (45, "soft-right"), (-90, "soft-left"),
                       (135, "hard-right"), (-180, "hard-left")):
        assert sense(dom, situation(turn=turn))["last-turn"] == leaf
    for t, leaf in ((0, "very-early"), (3, "early"), (7, "middle"), (12, "late"),
                    (19, "very-late")):
        assert sense(dom, situation(time=t))["time"] == leaf


def test_turning_and_flying(dom):
    s = situation(mx=5000.0, my=5000.0, mh=0.0)
    assert step(dom, s, 0) == RUNNING
    assert s[E.S_PX] == pytest.approx(0.0, abs=1e-9) and s[E.S_PY] == pytest.approx(333.0)
    assert s[E.S_TIME] == 1.0 and s[E.S_TURN] == 0.0
    s = situation(mx=5000.0, my=5000.0, mh=0.0)
    step(dom, s, 90)
    assert s[E.S_PH] == pytest.approx(90.0) and s[E.S_TURN] == 90.0
    assert s[E.S_PX] > 0 and s[E.S_PY] > 0  # a quarter circle to the right


def test_hit_and_payoff(dom):
    s = situation(mx=0.0, my=900.0, mh=180.0, mv=650.0, time=4.0)
    assert step(dom, s, 0) == FAILURE  # closing at 983 m/s: hit within the second
    assert s[E.S_TIME] == 5.0
    assert E.world_payoff(dom.params(), s, FAILURE) == 50.0


def test_missile_drops_and_time_runs_out(dom):
    s = situation(mx=0.0, my=-3000.0, mh=0.0, mv=305.0)
    assert step(dom, s, 0) == SUCCESS and s[E.S_MV] < 300.0
    assert E.world_payoff(dom.params(), s, SUCCESS) == 1000.0
    s = situation(mx=0.0, my=-5000.0, mh=0.0, mv=650.0, time=19.0)
    assert step(dom, s, 0) == SUCCESS and s[E.S_TIME] == 20.0


def test_missile_steers_and_slows(dom):
    s = situation(mx=2000.0, my=0.0, mh=0.0, mv=600.0)  # flying north, plane to its west
    step(dom, s, 0)
    assert -60.0 <= s[E.S_MH] < -50.0  # turned left at its limit, 55 deg/s
    assert s[E.S_MV] == pytest.approx(600.0 - 20.0 - 0.1 * 55.0)


def test_reset_follows_spec():
    d = make("evasion")
    p = d.params()
    s = np.zeros(d.state_size)
    for r in episode_states(episode_seeds(11, 0, 0, 300)):
        E.world_reset(p, s, r)
        dist = np.hypot(s[E.S_MX], s[E.S_MY])
        assert 1000.0 <= dist <= 3000.0 and 500.0 <= s[E.S_MV] <= 700.0
        to_plane = np.degrees(np.arctan2(-s[E.S_MX], -s[E.S_MY]))
        assert abs((s[E.S_MH] - to_plane + 180.0) % 360.0 - 180.0) < 1e-6


def test_readings_are_leaves_and_episodes_are_deterministic():
    d = make("evasion")
    seeds = episode_seeds(4, 0, 0, 50)[None]
    a = evaluate(d, [random_walk_plan(d)], seeds, learn=False, record=True)[0]
    b = evaluate(d, [random_walk_plan(d)], seeds, learn=False, record=True)[0]
    assert np.array_equal(a.payoffs, b.payoffs) and np.array_equal(a.readings, b.readings)
    for e in range(50):
        for si, s in enumerate(d.sensors):
            leaves = {s.index(x) for x in s.leaves()}
            assert set(a.readings[e, : a.steps[e], si].tolist()) <= leaves
    assert set(np.unique(a.status)) <= {SUCCESS, FAILURE}
    assert all(p == 1000.0 or (p % 10 == 0 and 10 <= p <= 200) for p in a.payoffs)


def test_calibration_band():
    d = make("evasion")
    rw = run_plan(d, random_walk_plan(d), 300, seed=5)
    assert 0.22 <= rw.success_rate() <= 0.42
    expert = run_plan(d, parse_plan(E.EXPERT_PLAN, d), 300, seed=5)
    assert expert.success_rate() >= 0.75


def test_learning_beats_the_random_walk():
    d = make("evasion")
    s = LearnSettings(population=50, episodes=20, generations=25, test_interval=25,
                      test_episodes=100, seed=2)
    learner = Learner(d, s, initial_population(d, s))
    best = learner.run()
    final = learner.test_plan(best, 500, stream=7).success_rate()
    assert learner.history[0]["success_rate"] <= 0.40
    assert final >= 0.50
    assert learner.history[-1]["success_rate"] >= 1.4 * learner.history[0]["success_rate"]
