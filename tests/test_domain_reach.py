"""The built-in ``reach`` domain: its world functions driven directly from Python."""

from __future__ import annotations

import numpy as np
import pytest

from samuel.cps.rng import episode_seeds, episode_states, integer
from samuel.cps.trace import RUNNING, SUCCESS
from samuel.domains import make, names
from samuel.domains import reach as R
from samuel.errors import DomainError
from samuel.lang.sensors import CyclicSensor, LinearSensor, PatternSensor, StructuredSensor

NORTH, EAST, SOUTH, WEST, STAY = range(5)


def rngs(n: int, seed: int = 7) -> np.ndarray:
    return episode_states(episode_seeds(seed, 0, 0, n))


def rng(seed: int = 7) -> np.ndarray:
    return rngs(1, seed)[0].copy()


@pytest.fixture(scope="module")
def dom():
    return make("reach")


def placed(ax, ay, gx, gy, time=0.0) -> np.ndarray:
    return np.array([ax, ay, gx, gy, time], dtype=np.float64)


def sense(dom, state) -> np.ndarray:
    out = np.full(len(dom.sensors), -1, dtype=np.int64)
    R.world_sense(dom.params(), state, rng(), out)
    return out


def step(dom, state, move, r=None) -> int:
    return R.world_step(dom.params(), state, np.array([move], dtype=np.int64),
                        rng() if r is None else r)


def test_registry_and_layout(dom):
    assert "reach" in names()
    assert isinstance(dom, R.ReachDomain)
    assert [s.name for s in dom.sensors] == ["bearing", "distance", "walls", "zone", "time"]
    kinds = [type(s) for s in dom.sensors]
    assert kinds == [CyclicSensor, LinearSensor, PatternSensor, StructuredSensor, LinearSensor]
    assert dom.sensors[0].values == tuple(range(1, 9))
    assert dom.sensors[1].values == tuple(range(0, 9))
    assert dom.sensors[2].length == 4
    assert dom.sensors[4].values == tuple(range(0, dom.steps + 1))
    assert dom.controls[0].name == "move"
    assert dom.controls[0].settings == ("north", "east", "south", "west", "stay")
    assert dom.steps == 41 and dom.max_steps == dom.steps + 2
    assert dom.state_size == 5
    p = dom.params()
    assert p.dtype == np.float64 and list(p) == [9.0, 41.0, 0.0, 3.0]
    assert dom.summary and "Calibration" in (R.ReachDomain.__doc__ or "")


def test_options():
    d = make("reach", size=5, steps=30, noise=0.25)
    assert d.steps == 30 and d.sensors[1].n_values == 5 and d.sensors[4].n_values == 31
    assert make("reach", size=25).steps == 313
    with pytest.raises(DomainError):
        make("reach", size=4)
    with pytest.raises(DomainError):
        make("reach", noise=1.5)
    with pytest.raises(DomainError):
        make("reach", sise=9)


def test_zone_is_a_dag():
    z = R.ZONE_SENSOR
    assert set(z.leaves()) == {"corner", "side", "middle", "border-near", "inside-near"}
    assert set(z.parents("border-near")) == {"border", "near"}
    assert set(z.parents("inside-near")) == {"inside", "near"}
    assert z.roots() == ("anywhere",)
    assert (R.Z_CORNER, R.Z_SIDE, R.Z_BORDER_NEAR, R.Z_MIDDLE, R.Z_INSIDE_NEAR) == \
        tuple(z.index(n) for n in ("corner", "side", "border-near", "middle", "inside-near"))


@pytest.mark.parametrize("size", [5, 9, 25])
def test_reset_places_legally(size):
    d = make("reach", size=size)
    p = d.params()
    state = np.zeros(d.state_size)
    seen_agents = set()
    for r in rngs(300, seed=size):
        R.world_reset(p, state, r)
        ax, ay, gx, gy, t = state
        assert t == 0.0
        for v in (ax, ay, gx, gy):
            assert v == int(v) and 0 <= v < size
        assert max(abs(ax - gx), abs(ay - gy)) >= 3
        seen_agents.add((ax, ay))
    assert len(seen_agents) > min(size * size // 2, 100)


@pytest.mark.parametrize("goal,bearing", [
    ((4, 0), 1), ((8, 0), 2), ((8, 4), 3), ((8, 8), 4),
    ((4, 8), 5), ((0, 8), 6), ((0, 4), 7), ((0, 0), 8),
    ((5, 0), 1), ((7, 2), 2),
])
def test_bearing(dom, goal, bearing):
    # agent in the centre (4, 4); y grows southward
    r = sense(dom, placed(4, 4, *goal))
    assert dom.sensors[0].value(int(r[0])) == bearing


def test_distance_walls_zone_time(dom):
    z = R.ZONE_SENSOR
    r = sense(dom, placed(0, 0, 5, 3, time=7))
    assert r[1] == 5
    assert r[2] == 0b1001 and dom.sensors[2].text(int(r[2])) == "1001"
    assert z.value(int(r[3])) == "corner"
    assert r[4] == 7
    r = sense(dom, placed(8, 8, 2, 2))
    assert r[2] == 0b0110 and z.value(int(r[3])) == "corner"
    r = sense(dom, placed(8, 0, 2, 2))
    assert r[2] == 0b1100
    r = sense(dom, placed(0, 8, 2, 2))
    assert r[2] == 0b0011
    r = sense(dom, placed(0, 4, 8, 4))
    assert r[2] == 0b0001 and z.value(int(r[3])) == "side" and r[1] == 8
    r = sense(dom, placed(4, 4, 0, 0))
    assert r[2] == 0 and z.value(int(r[3])) == "middle"
    r = sense(dom, placed(4, 4, 5, 5))
    assert r[1] == 1 and z.value(int(r[3])) == "inside-near"
    r = sense(dom, placed(0, 0, 1, 1))
    assert z.value(int(r[3])) == "border-near"
    r = sense(dom, placed(3, 0, 3, 1))
    assert z.value(int(r[3])) == "border-near" and r[2] == 0b1000


def test_step_moves_and_walls(dom):
    s = placed(4, 4, 0, 0)
    moves = [(NORTH, (4, 3)), (EAST, (5, 3)), (SOUTH, (5, 4)), (WEST, (4, 4)), (STAY, (4, 4))]
    for t, (move, where) in enumerate(moves, 1):
        assert step(dom, s, move) == RUNNING
        assert tuple(s[:2]) == where and s[4] == t
    s = placed(0, 0, 8, 8)
    for move in (NORTH, WEST):
        assert step(dom, s, move) == RUNNING and tuple(s[:2]) == (0, 0)
    s = placed(8, 8, 0, 0)
    for move in (SOUTH, EAST):
        assert step(dom, s, move) == RUNNING and tuple(s[:2]) == (8, 8)


def test_success_and_timeout_payoffs(dom):
    p = dom.params()
    s = placed(4, 5, 4, 4)
    status = step(dom, s, NORTH)
    assert status == SUCCESS and R.world_payoff(p, s, status) == 1.0
    s = placed(0, 0, 8, 8, time=dom.steps - 1)
    status = step(dom, s, STAY)
    assert status not in (RUNNING, SUCCESS)
    assert R.world_payoff(p, s, status) == pytest.approx(0.0)
    s = placed(4, 4, 6, 4, time=dom.steps - 1)
    status = step(dom, s, STAY)
    assert status not in (RUNNING, SUCCESS)
    assert R.world_payoff(p, s, status) == pytest.approx(0.5 * (1 - 2 / 8))
    s = placed(4, 4, 5, 4, time=dom.steps - 1)
    status = step(dom, s, STAY)
    assert 0.0 < R.world_payoff(p, s, status) < 0.5


def test_noise_scatters_moves():
    d = make("reach", noise=1.0)
    r = rng(3)
    ends = set()
    for _ in range(200):
        s = placed(4, 4, 0, 0)
        step(d, s, STAY, r)
        ends.add(tuple(s[:2]))
    assert ends == {(4, 3), (5, 4), (4, 5), (3, 4)}
    d = make("reach", noise=0.0)
    s = placed(4, 4, 0, 0)
    step(d, s, STAY, r)
    assert tuple(s[:2]) == (4, 4)


def run_episode(d, r, policy):
    """One episode from Python; returns (status, payoff, readings list)."""
    p = d.params()
    state = np.zeros(d.state_size)
    readings = np.zeros(len(d.sensors), dtype=np.int64)
    action = np.zeros(1, dtype=np.int64)
    R.world_reset(p, state, r)
    seen = []
    status = RUNNING
    for _ in range(d.max_steps):
        R.world_sense(p, state, r, readings)
        seen.append(readings.copy())
        action[0] = policy(readings, r)
        status = R.world_step(p, state, action, r)
        if status != RUNNING:
            break
    return status, R.world_payoff(p, state, status), seen


def random_policy(readings, r):
    return integer(r, 5)


def greedy_policy(readings, r):
    # bearing index 0..7 (N, NE, E, ...): go north/east/south/west, diagonal -> either axis
    return (NORTH, EAST, EAST, SOUTH, SOUTH, WEST, WEST, NORTH)[readings[0]]


def test_determinism():
    d = make("reach", noise=0.3)
    a = run_episode(d, rng(11), random_policy)
    b = run_episode(d, rng(11), random_policy)
    c = run_episode(d, rng(12), random_policy)
    assert a[0] == b[0] and a[1] == b[1]
    assert np.array_equal(np.array(a[2]), np.array(b[2]))
    same = len(a[2]) == len(c[2]) and np.array_equal(np.array(a[2]), np.array(c[2]))
    assert not same


@pytest.mark.parametrize("size,noise", [(5, 0.0), (9, 0.2), (13, 0.0)])
def test_readings_in_range_and_greedy_succeeds(size, noise):
    d = make("reach", size=size, noise=noise)
    n_values = np.array([s.n_values for s in d.sensors])
    leaves = {R.ZONE_SENSOR.index(n) for n in R.ZONE_SENSOR.leaves()}
    for policy in (random_policy, greedy_policy):
        wins = 0
        for r in rngs(60, seed=size):
            status, payoff, seen = run_episode(d, r, policy)
            assert status != RUNNING and len(seen) <= d.steps
            assert 0.0 <= payoff <= 1.0 and (payoff == 1.0) == (status == SUCCESS)
            for x in seen:
                assert ((x >= 0) & (x < n_values)).all()
                assert int(x[3]) in leaves
            wins += status == SUCCESS
        if policy is greedy_policy and noise == 0.0:
            assert wins == 60


def test_random_walk_calibration():
    """Uniform random walk at the defaults: measured 11.3 % (20000 episodes); band 7-16 %."""
    d = make("reach")
    results = [run_episode(d, r, random_policy) for r in rngs(2000, seed=1)]
    rate = np.mean([s == SUCCESS for s, _, _ in results])
    assert 0.07 <= rate <= 0.16
    mean = np.mean([p for _, p, _ in results])
    assert 0.2 < mean < 0.4
