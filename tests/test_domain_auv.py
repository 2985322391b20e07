"""The ``auv`` domain: sensors in hand-made situations, episode ends, drift, calibration."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs

from samuel.cps.evaluate import evaluate
from samuel.cps.rng import episode_seeds, episode_states, integer
from samuel.cps.trace import FAILURE, RUNNING, SUCCESS, TIMEOUT
from samuel.domains import auv as A
from samuel.domains import make, names
from samuel.errors import DomainError
from samuel.lang.parse import load_plan, parse_plan
from samuel.lang.rule import Plan, general_rule
from samuel.lang.sensors import INF, CyclicSensor, LinearSensor

TURN0 = A.TURN_SETTINGS.index(0)


def rng(seed: int = 7) -> np.ndarray:
    return episode_states(episode_seeds(seed, 0, 0, 1))[0].copy()


@pytest.fixture(scope="module")
def exact():
    """No noise, 3 mines, a wide field tile (no repeated mine images nearby)."""
    return A.AUVDomain(cfg={"field_w": 5000.0}, mines=3, noise=0.0)


def placed(dom, x=0.0, y=0.0, heading=90.0, goal=(0.0, 1400.0), mines=(), speed=20.0):
    """A state with the AUV at (x, y), the goal, and mines (others parked far away)."""
    st = np.zeros(dom.state_size)
    st[A.S_X], st[A.S_Y], st[A.S_HEADING], st[A.S_SPEED] = x, y, heading, speed
    st[A.S_GX], st[A.S_GEX] = goal[0], goal[0]
    st[A.S_GY], st[A.S_GEY] = goal[1], goal[1]
    st[A.S_N_MINES] = dom.mines
    for i in range(dom.mines):
        mx, my = mines[i] if i < len(mines) else (0.0, -5000.0 - 100.0 * i)
        st[A.S_MINES + 2 * i] = mx
        st[A.S_MINES + 2 * i + 1] = my
    return st


def sense(dom, st, r=None) -> np.ndarray:
    out = np.full(len(dom.sensors), -1, dtype=np.int64)
    A.world_sense(dom.params(), st, rng() if r is None else r, out)
    return out


def act(dom, turn: int, speed: int) -> np.ndarray:
    return np.array([dom.controls[0].index(turn), dom.controls[1].index(speed)],
                    dtype=np.int64)


def value(dom, readings, name):
    i = dom.sensor_index(name)
    return dom.sensors[i].value(int(readings[i]))


def test_registry_and_layout():
    assert "auv" in names()
    dom = make("auv")
    assert isinstance(dom, A.AUVDomain)
    assert [s.name for s in dom.sensors] == list(A.SENSOR_NAMES)
    s = {x.name: x for x in dom.sensors}
    assert s["last-turn"].values == tuple(range(-60, 61, 10))
    assert s["time"].values == tuple(range(0, dom.steps + 1))
    assert s["range"].values == tuple(range(0, 1501, 100)) and s["range"].n_values == 16
    assert isinstance(s["bearing"], CyclicSensor) and s["bearing"].values == tuple(range(1, 13))
    assert s["speed"].values == tuple(range(0, 41, 5))
    for k in range(1, 8):
        sonar = s[f"asonar{k}"]
        assert isinstance(sonar, LinearSensor) and sonar.none_value
        assert sonar.values == tuple(range(0, 201, 10)) and sonar.n_values == 22
        assert sonar.index(INF) == A.SONAR_NONE
    assert [c.name for c in dom.controls] == ["turn", "speed"]
    assert dom.controls[0].settings == tuple(range(-30, 31, 5))
    assert dom.controls[1].settings == tuple(range(0, 41, 5))
    assert dom.state_size == A.S_MINES + 2 * 25 and dom.max_steps == dom.steps + 2
    assert make("auv", mines=50).state_size == A.S_MINES + 100
    assert make("auv", mines=0).state_size == A.S_MINES
    p = dom.params()
    assert p.dtype == np.float64 and p.shape == (A.N_PARAMS,)
    assert p[A.P_MINES] == 25 and p[A.P_DRIFT] == 0.0 and p[A.P_RADIUS] == 10.0
    assert dom.initial_plan_path() is not None and dom.initial_plan_path().exists()
    for section in ("Description", "Sensors", "Controls", "Payoff", "Starting state",
                    "Episode end", "Arguments", "Parameters chosen", "Calibration"):
        assert section in (A.AUVDomain.__doc__ or "")


def test_options():
    d = make("auv", mines=50, drift=7, noise=0.5)
    assert d.mines == 50 and d.drift == 7.0 and d.noise == 0.5
    for bad in ({"mines": 501}, {"mines": -1}, {"drift": -1.0}, {"noise": 6.0}, {"mine": 3}):
        with pytest.raises(DomainError):
            make("auv", **bad)
    with pytest.raises(KeyError):
        A.AUVDomain(cfg={"no_such": 1.0})


def test_bearing_clock(exact):
    st = placed(exact, goal=(0.0, 1000.0))
    assert value(exact, sense(exact, st), "bearing") == 12
    assert value(exact, sense(exact, placed(exact, goal=(800.0, 0.0))), "bearing") == 3
    assert value(exact, sense(exact, placed(exact, goal=(-800.0, 0.0))), "bearing") == 9
    assert value(exact, sense(exact, placed(exact, goal=(0.0, -800.0))), "bearing") == 6
    # 40 degrees to the right of the heading is "1 o'clock"; heading matters
    g = (800 * math.sin(math.radians(40)), 800 * math.cos(math.radians(40)))
    assert value(exact, sense(exact, placed(exact, goal=g)), "bearing") == 1
    assert value(exact, sense(exact, placed(exact, heading=0.0, goal=(800.0, 0.0))),
                 "bearing") == 12
    r = sense(exact, placed(exact, goal=(0.0, 1000.0)))
    assert value(exact, r, "range") == 1000
    assert value(exact, sense(exact, placed(exact, goal=(0.0, 2400.0))), "range") == 1500


def test_sonar_cells(exact):
    # nothing in range: every cell reads "nothing sensed" (the last index)
    r = sense(exact, placed(exact))
    assert list(r[A.R_SONAR:]) == [A.SONAR_NONE] * 7
    assert value(exact, r, "asonar4") == INF
    # a mine 100 ahead reads 100 in the centre cell; its 10-unit disc (+-5.7 degrees) just
    # reaches into cells 3 and 5; at 200 (+-2.9 degrees) only the centre cell sees it
    r = sense(exact, placed(exact, mines=[(0.0, 100.0)]))
    assert value(exact, r, "asonar4") == 100
    assert [value(exact, r, f"asonar{k}") for k in range(1, 8)] == \
        [INF, INF, 100, 100, 100, INF, INF]
    r = sense(exact, placed(exact, mines=[(0.0, 200.0)]))
    assert [value(exact, r, f"asonar{k}") for k in range(1, 8)] == [INF] * 3 + [200] + [INF] * 3
    # 20 degrees to the left at 150 -> asonar2 (asonar1 is the leftmost cell)
    m = (-150 * math.sin(math.radians(20)), 150 * math.cos(math.radians(20)))
    r = sense(exact, placed(exact, mines=[m]))
    assert value(exact, r, "asonar2") == 150 and value(exact, r, "asonar4") == INF
    # 30 degrees to the right -> asonar7; out of the 70-degree cone -> nothing
    m = (150 * math.sin(math.radians(30)), 150 * math.cos(math.radians(30)))
    assert value(exact, sense(exact, placed(exact, mines=[m])), "asonar7") == 150
    m = (150 * math.sin(math.radians(60)), 150 * math.cos(math.radians(60)))
    assert list(sense(exact, placed(exact, mines=[m]))[A.R_SONAR:]) == [A.SONAR_NONE] * 7
    # beyond 200 -> nothing; the nearer of two mines in a cell
    assert sense(exact, placed(exact, mines=[(0.0, 260.0)]))[A.R_SONAR + 3] == A.SONAR_NONE
    r = sense(exact, placed(exact, mines=[(0.0, 180.0), (0.0, 60.0)]))
    assert value(exact, r, "asonar4") == 60
    # a close mine's disc covers several cells
    r = sense(exact, placed(exact, mines=[(0.0, 20.0)]))
    assert [value(exact, r, f"asonar{k}") for k in range(1, 8)] == [20] * 7


def test_field_repeats_sideways():
    dom = make("auv", mines=1, noise=0.0)
    w = dom.cfg["field_w"]
    # a mine one tile over is also dead ahead, for the sonar and for collisions
    assert value(dom, sense(dom, placed(dom, mines=[(w, 100.0)])), "asonar4") == 100
    assert value(dom, sense(dom, placed(dom, x=-2 * w, mines=[(0.0, 100.0)])),
                 "asonar4") == 100
    st = placed(dom, mines=[(-w, 25.0)])
    assert A.world_step(dom.params(), st, act(dom, 0, 40), rng()) == FAILURE


def test_sonar_noise_roughly_right():
    dom = make("auv", mines=1)
    st = placed(dom, mines=[(0.0, 100.0)])
    r = rng(3)
    vals = [value(dom, sense(dom, st, r), "asonar4") for _ in range(400)]
    hits = [v for v in vals if v != INF]
    assert 0.85 < len(hits) / len(vals) < 0.999  # misses (5 %) happen, not often
    assert abs(np.median(hits) - 100) <= 10


def test_goal_reached_pays_one(exact):
    st = placed(exact, goal=(0.0, 85.0))
    p = exact.params()
    status = A.world_step(p, st, act(exact, 0, 40), rng())
    assert status == SUCCESS
    assert st[A.S_Y] == pytest.approx(35.0)  # stopped where it entered the 50-unit circle
    assert A.world_payoff(p, st, status) == 1.0


def test_collision_ends_with_partial_payoff(exact):
    st = placed(exact, goal=(0.0, 1000.0), mines=[(0.0, 24.0)])
    p = exact.params()
    status = A.world_step(p, st, act(exact, 0, 30), rng())
    assert status == FAILURE
    assert st[A.S_Y] == pytest.approx(14.0)  # the contact point, not the segment's end
    assert A.world_payoff(p, st, status) == pytest.approx(50.0 / (50.0 + 986.0))
    assert A.world_payoff(p, st, status) < 0.5


def test_fast_auv_does_not_jump_over_a_mine(exact):
    # speed is units per decision, half in each tick: the start (0, 0) and the tick end
    # points (0, 20) and (0, 40) are all > 10 from the mine; the path is not
    st = placed(exact, mines=[(3.0, 10.0)])
    assert math.hypot(3.0, 10.0) > 10.0
    assert A.world_step(exact.params(), st, act(exact, 0, 40), rng()) == FAILURE
    # the same move beside it is safe
    st = placed(exact, mines=[(14.0, 10.0)])
    assert A.world_step(exact.params(), st, act(exact, 0, 40), rng()) == RUNNING
    assert st[A.S_Y] == pytest.approx(40.0)  # two ticks of 20


def _naive_step(dom, st, action) -> int:
    """The world step's collision test as its docstring states it: every mine, and its
    images one tile to either side, against each tick's whole segment."""
    p = dom.params()
    turn, speed = dom.controls[0].settings[action[0]], dom.controls[1].settings[action[1]]
    x, y, h = st[A.S_X], st[A.S_Y], st[A.S_HEADING]
    w, step = p[A.P_FIELD_W], speed * p[A.P_SPEED_SCALE] / A.TICKS
    for _tick in range(A.TICKS):
        h += turn
        vx, vy = step * math.cos(math.radians(h)), step * math.sin(math.radians(h))
        hits = [A._first_contact(x, y, vx, vy, x + A._wrap(st[A.S_MINES + 2 * i] - x, w)
                                 + k * w, st[A.S_MINES + 2 * i + 1], p[A.P_RADIUS])
                for i in range(dom.mines) for k in (-1, 0, 1)]
        t_hit = min(hits, default=2.0)
        t_goal = A._first_contact(x, y, vx, vy, st[A.S_GX], st[A.S_GY], p[A.P_GOAL_RADIUS])
        if t_goal <= 1.0 and t_goal <= t_hit:
            return SUCCESS
        if t_hit <= 1.0:
            return FAILURE
        x, y = x + vx, y + vy
    return RUNNING


_NEAR = hs.tuples(hs.floats(-60.0, 60.0), hs.floats(-20.0, 110.0))


@settings(max_examples=300, deadline=None)
@given(mines=hs.lists(_NEAR, min_size=1, max_size=6), heading=hs.floats(-180.0, 180.0),
       turn=hs.sampled_from(A.TURN_SETTINGS), speed=hs.sampled_from(A.SPEED_SETTINGS),
       x=hs.floats(-300.0, 300.0))
def test_collisions_equal_checking_every_mine(mines, heading, turn, speed, x):
    """The world step skips mines out of a tick's reach; it ends episodes exactly as the
    check of every mine and image does (mines near the path, a 128-wide tile)."""
    dom = A.AUVDomain(mines=6, noise=0.0)
    st = placed(dom, x=x, heading=heading, goal=(x + 40.0, 120.0),
                mines=[(x + mx, my) for mx, my in mines])
    want = _naive_step(dom, st, act(dom, turn, speed))
    assert A.world_step(dom.params(), st, act(dom, turn, speed), rng()) == want


def _naive_sonar(dom, st) -> list[int]:
    """The sonar readings as the docstring states them (exact sensors): every mine and
    image within reach entered into the cells its disc overlaps."""
    p = dom.params()
    best = np.full(A.N_CELLS, np.inf)
    w, smax, radius = p[A.P_FIELD_W], p[A.P_SONAR_RANGE], p[A.P_RADIUS]
    reach = smax + radius
    for i in range(dom.mines):
        for k in range(-3, 4):
            mx = A._wrap(st[A.S_MINES + 2 * i] - st[A.S_X], w) + k * w
            my = st[A.S_MINES + 2 * i + 1] - st[A.S_Y]
            d = math.sqrt(mx * mx + my * my)
            if d <= reach:
                A._sonar_return(best, rng(), A._clockwise(st[A.S_HEADING], mx, my), d,
                                radius, 0.0, 0.0, smax)
    return [A.SONAR_NONE if b == np.inf else min(int(max(b, 0.0) / 10.0 + 0.5),
                                                A.SONAR_BINS - 1) for b in best]


def _mine_at(heading: float, angle: float, dist: float) -> tuple[float, float]:
    """A mine ``dist`` from an AUV at (3, 0), ``angle`` degrees clockwise off its heading."""
    rad = math.radians(heading - angle)
    return 3.0 + dist * math.cos(rad), dist * math.sin(rad)


def test_sonar_equals_entering_a_mine_anywhere_near():
    """One mine on a polar grid around the cells' edges: world_sense's cone tests skip no
    mine that enters a cell."""
    dom = A.AUVDomain(mines=1, noise=0.0)
    for heading in (90.0, 17.0):
        for angle in np.arange(-80.0, 80.5, 1.0):
            for dist in np.arange(0.5, 231.0, 1.5):
                st = placed(dom, x=3.0, heading=heading,
                            mines=[_mine_at(heading, angle, dist)])
                got = sense(dom, st)[A.R_SONAR: A.R_SONAR + A.N_CELLS]
                assert list(got) == _naive_sonar(dom, st), (heading, angle, dist)


_AROUND = hs.tuples(hs.floats(-80.0, 80.0), hs.floats(0.0, 230.0))


@settings(max_examples=400, deadline=None)
@given(mines=hs.lists(_AROUND, min_size=1, max_size=8), heading=hs.floats(-180.0, 180.0))
def test_sonar_equals_entering_every_mine(mines, heading):
    """world_sense skips the mines its cone tests rule out; the readings are those of
    entering every mine and image (exact sensors, a 128-wide tile)."""
    dom = A.AUVDomain(mines=8, noise=0.0)
    st = placed(dom, x=3.0, heading=heading, mines=[_mine_at(heading, a, d) for a, d in mines])
    got = sense(dom, st)[A.R_SONAR: A.R_SONAR + A.N_CELLS]
    assert list(got) == _naive_sonar(dom, st)


def test_turn_sign_last_turn_and_speed(exact):
    p = exact.params()
    st = placed(exact)
    assert A.world_step(p, st, act(exact, -30, 20), rng()) == RUNNING
    assert st[A.S_HEADING] == pytest.approx(30.0)  # negative turn = clockwise = right
    assert st[A.S_X] > 0.0
    r = sense(exact, st)
    assert value(exact, r, "last-turn") == -60 and value(exact, r, "speed") == 20
    st = placed(exact)
    A.world_step(p, st, act(exact, 15, 0), rng())
    assert st[A.S_HEADING] == pytest.approx(120.0) and st[A.S_X] == 0.0  # turns on the spot
    r = sense(exact, st)
    assert value(exact, r, "last-turn") == 30 and value(exact, r, "speed") == 0
    assert value(exact, sense(exact, placed(exact)), "last-turn") == 0


def test_time_out(exact):
    p = exact.params()
    st = placed(exact, goal=(0.0, 1000.0))
    r = rng()
    status = RUNNING
    for t in range(exact.steps):
        assert value(exact, sense(exact, st, r), "time") == t
        status = A.world_step(p, st, act(exact, 0, 0), r)
        if status != RUNNING:
            break
    assert status == TIMEOUT and st[A.S_TIME] == exact.steps
    assert A.world_payoff(p, st, status) == pytest.approx(50.0 / 1050.0)


def test_drift_moves_mines():
    dom = make("auv", mines=3, drift=7.0, noise=0.0)
    st = placed(dom, mines=[(0.0, 500.0), (50.0, 600.0), (-40.0, 700.0)])
    before = st[A.S_MINES:].reshape(-1, 2).copy()
    A.world_step(dom.params(), st, act(dom, 0, 0), rng())
    moved = np.hypot(*(st[A.S_MINES:].reshape(-1, 2) - before).T)
    # two ticks of 3.5 units, each in a fresh direction
    assert np.all((moved > 0.0) & (moved <= 7.0 + 1e-9))
    r = rng(4)
    steps = []
    for _ in range(300):
        before = st[A.S_MINES:].reshape(-1, 2).copy()
        A.world_step(dom.params(), st, act(dom, 0, 0), r)
        steps.append(np.hypot(*(st[A.S_MINES:].reshape(-1, 2) - before).T))
    rms = math.sqrt(np.mean(np.square(steps)))
    assert rms == pytest.approx(7.0 / math.sqrt(2.0), rel=0.1)  # random walk, 7 a decision
    once = A.AUVDomain(cfg={"drift_ticks": 0.0}, mines=3, drift=7.0, noise=0.0)
    st = placed(once, mines=[(0.0, 500.0), (50.0, 600.0), (-40.0, 700.0)])
    before = st[A.S_MINES:].reshape(-1, 2).copy()
    A.world_step(once.params(), st, act(once, 0, 0), rng())
    moved = np.hypot(*(st[A.S_MINES:].reshape(-1, 2) - before).T)
    assert moved == pytest.approx([7.0, 7.0, 7.0])
    still = make("auv", mines=3, noise=0.0)
    st = placed(still, mines=[(0.0, 500.0)])
    before = st.copy()
    A.world_step(still.params(), st, act(still, 0, 0), rng())
    assert np.array_equal(st[A.S_MINES:], before[A.S_MINES:])


def test_drift_has_no_direction():
    """A drifting mine walks in no preferred direction: not up the field, not sideways,
    not towards the AUV (which stops at the origin)."""
    n = 100
    dom = make("auv", mines=n, drift=7.0, noise=0.0)
    rs = np.random.default_rng(8)
    st = placed(dom, mines=list(zip(rs.uniform(-60, 60, n).tolist(),
                                    rs.uniform(300, 1300, n).tolist(), strict=True)))
    r = rng(9)
    moves, towards = [], []
    for _ in range(200):
        before = st[A.S_MINES:].reshape(-1, 2).copy()
        A.world_step(dom.params(), st, act(dom, 0, 0), r)
        move = st[A.S_MINES:].reshape(-1, 2) - before
        moves.append(move)
        towards.append(-(move * before).sum(axis=1) / np.hypot(*before.T))
    d = np.concatenate(moves)  # 20,000 moves; per axis sd 3.5, so the mean's se is 0.025
    assert np.all(np.abs(d.mean(axis=0)) < 0.15)
    assert abs(np.mean(towards)) < 0.15  # the component along the line to the AUV
    counts = np.histogram(np.arctan2(d[:, 1], d[:, 0]), bins=8, range=(-np.pi, np.pi))[0]
    assert np.all(np.abs(counts - len(d) / 8) < 0.1 * len(d) / 8)


def test_reset_and_determinism():
    dom = make("auv")
    p = dom.params()
    a, b = np.zeros(dom.state_size), np.zeros(dom.state_size)
    ra, rb = rng(11), rng(11)
    A.world_reset(p, a, ra)
    A.world_reset(p, b, rb)
    assert np.array_equal(a, b)
    assert (a[A.S_X], a[A.S_Y], a[A.S_HEADING]) == (0.0, 0.0, 90.0)
    c = dom.cfg
    assert c["goal_y0"] <= a[A.S_GY] <= c["goal_y1"] and c["goal_y0"] > c["band_y1"]
    assert math.hypot(a[A.S_GX], a[A.S_GY]) <= 1500
    mines = a[A.S_MINES:].reshape(-1, 2)
    assert np.all((mines[:, 1] >= c["band_y0"]) & (mines[:, 1] <= c["band_y1"]))
    assert np.all(np.abs(mines[:, 0]) <= dom.cfg["field_w"] / 2)
    action = act(dom, 10, 25)
    for _ in range(20):
        assert np.array_equal(sense(dom, a, ra), sense(dom, b, rb))
        assert A.world_step(p, a, action, ra) == A.world_step(p, b, action, rb)
        assert np.array_equal(a, b)
    c = np.zeros(dom.state_size)
    A.world_reset(p, c, rng(12))
    assert not np.array_equal(a[A.S_GX:], c[A.S_GX:])


def test_readings_always_in_range():
    dom = make("auv", mines=50, drift=7.0, noise=2.0)
    p = dom.params()
    limits = np.array([s.n_values for s in dom.sensors])
    st = np.zeros(dom.state_size)
    readings = np.zeros(len(dom.sensors), dtype=np.int64)
    for e in range(20):
        r = rng(100 + e)
        A.world_reset(p, st, r)
        status = RUNNING
        while status == RUNNING:
            A.world_sense(p, st, r, readings)
            assert np.all(readings >= 0) and np.all(readings < limits)
            action = np.array([integer(r, 13), integer(r, 9)], dtype=np.int64)
            status = A.world_step(p, st, action, r)
        pay = A.world_payoff(p, st, status)
        assert 0.0 < pay <= 1.0 and (pay == 1.0) == (status == SUCCESS)


def test_reference_plan_parses_and_beats_the_initial_rules():
    dom = make("auv")
    plan = parse_plan(A.REFERENCE_PLAN, dom)
    assert len(plan) > 10
    assert load_plan(A.REFERENCE_PLAN_PATH, dom) == plan
    seeds = episode_seeds(5, 0, 0, 200)[None]
    good = evaluate(dom, [plan], seeds, learn=False, record=False)[0]
    assert good.success_rate() >= 0.8


def test_calibration_band():
    """The initial rules succeed rarely (7 to 10 % at 1000 episodes), a random walk never, the
    reference plan mostly, also with drifting mines."""
    dom = make("auv")
    path = dom.initial_plan_path()
    assert path is not None
    initial = load_plan(path, dom, initial_mean=0.5)
    walk = Plan([general_rule(["turn", "speed"])])
    seeds = episode_seeds(1, 0, 0, 300)[None]
    t_init, t_walk = (evaluate(dom, [pl], seeds, learn=False, record=False)[0]
                      for pl in (initial, walk))
    assert 0.02 <= t_init.success_rate() <= 0.16
    assert t_walk.success_rate() <= 0.04
    assert t_init.fitness() > t_walk.fitness()
    assert np.all((t_init.payoffs > 0) & (t_init.payoffs <= 1))
    ref = parse_plan(A.REFERENCE_PLAN, dom)
    t_ref = evaluate(dom, [ref], seeds, learn=False, record=False)[0]
    assert 0.82 <= t_ref.success_rate()
    drifting = make("auv", drift=7.0)
    t_init_d, t_ref_d = (evaluate(drifting, [pl], seeds, learn=False, record=False)[0]
                         for pl in (load_plan(path, drifting, initial_mean=0.5),
                                    parse_plan(A.REFERENCE_PLAN, drifting)))
    assert t_init_d.success_rate() <= 0.16
    assert 0.65 <= t_ref_d.success_rate()
