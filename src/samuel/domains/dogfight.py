"""Dogfight: out-turn and shoot down a plane that flies by fixed rules.

Description
    The dog fighting domain of the paper's section 3.3. Two planes with the same sensors
    and the same turn control: the learner and an adversary that follows the fixed rules
    of ``plans/dogfight_adversary.plan`` (it does not learn). Each plane's speed is a
    deterministic function of its turn rate: flying straight it makes ``v_straight``, at
    the hardest turn ``v_hard``, linearly in between, so a hard turn buys angle with speed.
    A plane destroys the other when, at a decision instant, the other lies within
    ``gun_range`` and within ``gun_cone`` degrees of its nose. 2-D, metres and seconds,
    compass headings (0 = north, clockwise); one decision per second, ``ticks``
    integration ticks per decision.

    The adversary runs inside the compiled world: ``setup`` compiles its plan with
    ``samuel.cps.compile.compile_plans`` and packs the arrays into ``params``; each step
    ``adversary_choice`` makes one CPS decision over the adversary's own six readings
    (same semantics as ``samuel.cps.decide.decide`` with greedy bids: best-scoring rules
    naming ``turn``, each setting bid the strength of its strongest recommender, ties drawn
    uniformly). The shipped adversary is a *lazy pursuer*: it holds its course while the
    learner is within 75 degrees of its nose, turns gently (45) towards a learner abeam,
    and breaks hard (135) towards a learner behind it (to the right when dead astern).

Sensors (in this order; all structured, a reading is always a leaf; node indices follow
``sensor.nodes``), from the point of view of the plane that senses
    ==  =========  ===========================================================================
    #   name       leaves (bins) and hierarchy
    ==  =========  ===========================================================================
    0   last-turn  own executed turn last second, as in evasion: hard-left (< -112.5),
                   soft-left, straight (|t| < 22.5), soft-right, hard-right; any-turn ->
                   turning-left, gentle, turning-right (soft turns have two parents).
    1   time       decisions so far: very-early 0-2, early 3-7, middle 8-14, late 15-22,
                   very-late 23+; any-time -> opening, closing (middle in both).
    2   range      distance to the other plane, m: very-close < 300, close 300-600 (so
                   {very-close, close} = within gun range), low 600-1000, medium 1000-1600,
                   high 1600-2400, very-high >= 2400; any-range -> near {very-close, close,
                   low}, mid-range {low, medium}, far {medium, high, very-high}.
    3   bearing    direction to the other relative to own heading: directly-ahead (+-15 =
                   the gun cone), ahead-right 15-75, hard-right 75-120, behind-right
                   120-165, directly-behind (165-195), and mirrored on the left;
                   all-around -> ahead, right, behind, left (diagonals have two parents).
    4   heading    the other's heading minus one's own, 8 sectors of 45 degrees, as in
                   evasion (same-way, angled-right, crossing-right, oncoming-right,
                   opposite-way, ...).
    5   speed      the other's speed, m/s, one leaf per |turn| setting: very-slow (150, a
                   180 turn), slow (175), medium (200), fast (225), very-fast (250,
                   straight); any-speed -> slower {very-slow, slow, medium}, faster
                   {medium, fast, very-fast}.
    ==  =========  ===========================================================================

    Noise (times ``noise``), independently for each plane's readings: range x (1 + 0.05
    N(0,1)); bearing, heading + 5 N(0,1) deg; speed + 5 N(0,1) m/s.

Controls
    ``turn``: -180, -135, ..., 180 (9 settings, index k = (turn + 180) / 45): heading change
    over the next second, positive = right. Effector noise: + 5 N(0,1) deg (times
    ``noise``) for both planes; the speed follows the executed turn.

Payoff
    1.0 when the adversary is destroyed (a kill), 0.5 for a draw (time runs out with both
    flying), 0.0 when the learner is destroyed, including a mutual kill (both guns bear at
    the same instant).

Starting state
    Learner at the origin heading north; adversary at a distance uniform in
    [min_range, max_range] (1000..2500 m) in a uniformly random direction, with a uniformly
    random heading; both last turns 0.

Episode end
    At each decision instant, after both planes moved: FAILURE (2) if the adversary's gun
    bears on the learner (whether or not the learner's bears too), else SUCCESS (1,
    "kill") if the learner's gun bears on the adversary; TIMEOUT (3, a draw) after
    ``steps`` = 25 decisions. ``max_steps`` = 27.

Arguments (``--set KEY=VALUE``)
    ``noise`` (float, 1.0, 0..10): scale of all sensor and effector noise.
    ``min_range``, ``max_range`` (float, 1000, 2500 m, above 0 up to 20000): starting
              distance; min_range <= max_range (equal: a fixed distance). 0 would start
              the planes on top of each other.
    (Python only: ``DogfightDomain(adversary=PATH)`` flies another adversary plan file,
    checked against the domain; ``cfg={...}`` overrides the chosen parameters.)

Parameters chosen (``CHOSEN``)
    ``steps`` 25: **calibrated** so the random walk wins about 40% (20 steps: 34%,
    30 steps: 48%, over 3000 episodes); it leaves room for several passes (the planes
    close at up to 500 m/s from at most 2500 m).
    ``ticks`` 10 per decision.
    ``v_straight`` 250, ``v_hard`` 150 m/s: a 180 deg/s turn at 150 m/s has a 48 m radius,
    a 45 deg/s turn at 225 m/s 286 m: the hard turner wins the turning fight but is slow.
    ``gun_range`` 600 m, ``gun_cone`` 15 deg: a gun that needs the nose on the target; the
    bearing and range bins are cut at the same values, so "directly-ahead and close or
    very-close" means "my gun bears". With a 12 deg cone the random walk won 43% but a
    searched (range, bearing) table only 74% (83% with 15 deg); with 400 m it won 37%
    and drew 36%.
    ``draw`` 0.5: the paper's "partial payoff for a draw", half a kill.
    ``range_sd`` 0.05, ``angle_sd`` 5 deg, ``speed_sd`` 5 m/s, ``turn_sd`` 5 deg: small
    against the bins, as in evasion.
    The adversary's rules: among 36 rule variants tried, those that also turn towards a
    learner ahead-left or ahead-right left the random walk only 14-18% wins; those that
    hold course there left it 26-54%, depending on how hard they turn abeam and behind.
    The shipped lazy pursuer leaves the random walk about 40% and is beaten by a plain
    hard-turning pursuit (``EXPERT_PLAN``, below), so learning has something to find.
    Speed bin edges: half-way between the five speeds the turn settings give.

Calibration (``python -m samuel.domains.dogfight``; 1000 episodes, seed 0)
    ===========================  =======  ======  =========  =====
    plan                         success  payoff  destroyed  draw
    ===========================  =======  ======  =========  =====
    random walk                  0.425    0.573   0.279      0.296
    EXPERT_PLAN (15 rules)       0.875    0.888   0.098      0.027
    the adversary's own rules    0.169    0.484   0.201      0.630
    ===========================  =======  ======  =========  =====

    Random walk over 3000 episodes: 41.9% wins at 25 steps (paper: 40%). A pure pursuer
    adversary (gentle turns towards the learner in every sector) let it win only 14-18%.
    Learning (adaptive initialization, 20 episodes per evaluation, best plan tested on
    200 episodes; learner of commit 7d3306c): population 50, generations 0/5/10/15/20/
    25: seed 1 0.40 0.64 0.68 0.63 0.68 0.80, seed 2 0.41 0.50 0.70 0.65 0.64 0.67.
    Population 100, generations 0/10/20/30/40/50: seed 1 0.40 0.61 0.67 0.82 0.77 0.74,
    seed 2 0.41 0.57 0.63 0.78 0.69 0.71, seed 3 0.47 0.64 0.74 0.63 0.79 0.76; paper 83%
    at generation 50.

State layout (float64[11])
    ``[lx, ly, lh, lturn, ax, ay, ah, aturn, time, lshot, ashot]``: learner position (m),
    heading (deg) and last executed turn; the same for the adversary; decisions taken;
    1.0 where a plane's gun bore at the last decision instant.

Params layout (float64)
    ``[noise, range_lo, range_hi, steps, ticks, v_straight, v_hard, gun_range, gun_cone,
    draw, range_sd, angle_sd, speed_sd, turn_sd, adv_rules, adv_values, adv_cond,
    adv_act, adv_strength]``, 6 bin-table offsets, then from ``P_TABLES`` the bin tables
    and the adversary's compiled plan: ``cond[s, v, r]`` (0/1, sensors x values x rules,
    row-major, at offset ``adv_cond``), each rule's ``turn`` setting bits (``adv_act``) and
    its ``turn`` strength (``adv_strength``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numba import njit

from samuel.cps.jit import JIT
from samuel.cps.rng import integer as _rand_int
from samuel.cps.rng import normal as _rand_normal
from samuel.cps.rng import uniform as _rand_uniform
from samuel.cps.trace import FAILURE, RUNNING, SUCCESS, TIMEOUT
from samuel.domains import aircraft as A
from samuel.domains.base import Domain, Option
from samuel.lang.sensors import Control, StructuredSensor, grid

# -- fixed layout ---------------------------------------------------------------------------

(P_NOISE, P_RANGE_LO, P_RANGE_HI, P_STEPS, P_TICKS, P_V_STRAIGHT, P_V_HARD, P_GUN_RANGE,
 P_GUN_CONE, P_DRAW, P_RANGE_SD, P_ANGLE_SD, P_SPEED_SD, P_TURN_SD, P_ADV_RULES,
 P_ADV_VALUES, P_ADV_COND, P_ADV_ACT, P_ADV_STRENGTH) = range(19)
P_BINS = 19
"""``params[P_BINS + s]`` is the offset (from ``P_TABLES``) of sensor s's bin table; the
adversary's compiled rules follow the tables, at the offsets ``P_ADV_*`` give."""
P_TABLES = P_BINS + 6

R_LAST_TURN, R_TIME, R_RANGE, R_BEARING, R_HEADING, R_SPEED = range(6)
N_SENSORS = 6
assert A.SENSOR_NAMES[R_SPEED] == "speed" and A.R_SPEED == R_SPEED

(S_LX, S_LY, S_LH, S_LTURN, S_AX, S_AY, S_AH, S_ATURN, S_TIME, S_LSHOT, S_ASHOT) = range(11)
STATE_SIZE = 11

TURN_SETTINGS = grid(-180, 180, 45)
N_TURNS = len(TURN_SETTINGS)
ADVERSARY_PLAN = "dogfight_adversary.plan"

CHOSEN: dict[str, float] = {
    "steps": 25,
    "ticks": 10,
    "v_straight": 250.0,
    "v_hard": 150.0,
    "gun_range": 600.0,
    "gun_cone": 15.0,
    "draw": 0.5,
    "range_sd": 0.05,
    "angle_sd": 5.0,
    "speed_sd": 5.0,
    "turn_sd": 5.0,
}

RANGE_TREE = A.scale_tree("any-range", ("very-close", "close", "low", "medium", "high",
                                        "very-high"),
                          {"near": ("very-close", "close", "low"),
                           "mid-range": ("low", "medium"),
                           "far": ("medium", "high", "very-high")})
SPEED_TREE = A.scale_tree("any-speed", ("very-slow", "slow", "medium", "fast", "very-fast"),
                          {"slower": ("very-slow", "slow", "medium"),
                           "faster": ("medium", "fast", "very-fast")})


def binnings(cfg: dict[str, float]) -> tuple[A.Binning, ...]:
    v0, v1 = cfg["v_straight"], cfg["v_hard"]
    dv = (v0 - v1) / 4.0  # speeds of |turn| 180, 135, 90, 45, 0 are v1, v1 + dv, ...
    cone = cfg["gun_cone"]
    gun = cfg["gun_range"]
    return (
        A.turn_binning(112.5, 22.5),
        A.time_binning((3, 8, 15, 23)),
        A.Binning(StructuredSensor.of("range", RANGE_TREE),
                  (0.5 * gun, gun, 1000.0, 1600.0, 2400.0),
                  ("very-close", "close", "low", "medium", "high", "very-high")),
        A.sector_binning("bearing", A.BEARING_TREE, A.BEARING_SECTORS,
                         (cone, 0.5 * (75.0 - cone), 22.5, 22.5, 15.0)),
        A.equal_sectors("heading", A.HEADING_TREE, A.HEADING_SECTORS),
        A.Binning(StructuredSensor.of("speed", SPEED_TREE),
                  tuple(v1 + (k + 0.5) * dv for k in range(4)),
                  ("very-slow", "slow", "medium", "fast", "very-fast")),
    )


# -- world model (numba) --------------------------------------------------------------------


@njit(**JIT)
def _wrap(a):
    return (a + 180.0) % 360.0 - 180.0


@njit(**JIT)
def _compass(dx, dy):
    """Compass direction (deg, 0 = north, clockwise) of the vector (dx, dy)."""
    return math.degrees(math.atan2(dx, dy))


@njit(**JIT)
def _leaf(params, s, x):
    """Node index of the leaf whose bin holds x, for sensor s (see ``aircraft.Binning``)."""
    off = P_TABLES + int(params[P_BINS + s])
    n = int(params[off])
    k = 0
    while k < n - 1 and x >= params[off + 1 + k]:
        k += 1
    return int(params[off + n + k])


@njit(**JIT)
def _speed(params, turn):
    """The speed a turn rate allows: v_straight flying straight, v_hard at 180 deg/step."""
    f = min(abs(turn), 180.0) / 180.0
    return params[P_V_STRAIGHT] - f * (params[P_V_STRAIGHT] - params[P_V_HARD])


@njit(**JIT)
def _sense(params, state, me, other, rng, readings):
    """The six readings of the aircraft whose state starts at ``me`` (S_LX or S_AX)."""
    noise = params[P_NOISE]
    dx = state[other] - state[me]
    dy = state[other + 1] - state[me + 1]
    r = math.sqrt(dx * dx + dy * dy)
    bearing = _compass(dx, dy) - state[me + 2]
    heading = state[other + 2] - state[me + 2]
    speed = _speed(params, state[other + 3])
    if noise > 0.0:
        r *= 1.0 + noise * params[P_RANGE_SD] * _rand_normal(rng)
        bearing += noise * params[P_ANGLE_SD] * _rand_normal(rng)
        heading += noise * params[P_ANGLE_SD] * _rand_normal(rng)
        speed += noise * params[P_SPEED_SD] * _rand_normal(rng)
    readings[R_LAST_TURN] = _leaf(params, R_LAST_TURN, state[me + 3])
    readings[R_TIME] = _leaf(params, R_TIME, state[S_TIME])
    readings[R_RANGE] = _leaf(params, R_RANGE, r)
    readings[R_BEARING] = _leaf(params, R_BEARING, _wrap(bearing))
    readings[R_HEADING] = _leaf(params, R_HEADING, _wrap(heading))
    readings[R_SPEED] = _leaf(params, R_SPEED, speed)


@njit(**JIT)
def _score(params, readings, r):
    """Conditions of adversary rule r that the readings satisfy."""
    n_r = int(params[P_ADV_RULES])
    n_v = int(params[P_ADV_VALUES])
    off = P_TABLES + int(params[P_ADV_COND])
    sc = 0
    for s in range(N_SENSORS):
        sc += int(params[off + (s * n_v + readings[s]) * n_r + r])
    return sc


@njit(**JIT)
def adversary_choice(params, readings, rng):
    """The adversary's turn setting: one CPS decision (``samuel.cps.decide``, greedy).

    Match: the rules naming ``turn`` with the best score; bid: each setting's bid is the
    strength of its strongest such rule; the highest bid wins, ties drawn uniformly; no
    rule naming ``turn``: a uniform setting.
    """
    n_r = int(params[P_ADV_RULES])
    act = P_TABLES + int(params[P_ADV_ACT])
    stg = P_TABLES + int(params[P_ADV_STRENGTH])
    n_k = N_TURNS
    top = -1
    for r in range(n_r):
        if params[act + r] != 0.0:
            top = max(top, _score(params, readings, r))
    if top < 0:
        return _rand_int(rng, n_k)
    best = -np.inf
    ties = 0
    for k in range(n_k):
        bid = -np.inf
        for r in range(n_r):
            bits = int(params[act + r])
            if (bits >> k) & 1 and _score(params, readings, r) == top:
                bid = max(bid, params[stg + r])
        if bid > best:
            best = bid
            ties = 1
        elif bid == best and bid > -np.inf:
            ties += 1
    pick = _rand_int(rng, ties) if ties > 1 else 0
    for k in range(n_k):
        bid = -np.inf
        for r in range(n_r):
            bits = int(params[act + r])
            if (bits >> k) & 1 and _score(params, readings, r) == top:
                bid = max(bid, params[stg + r])
        if bid == best:
            if pick == 0:
                return k
            pick -= 1
    return 0


@njit(**JIT)
def world_reset(params, state, rng):
    state[S_LX] = 0.0
    state[S_LY] = 0.0
    state[S_LH] = 0.0
    state[S_LTURN] = 0.0
    r = params[P_RANGE_LO] + _rand_uniform(rng) * (params[P_RANGE_HI] - params[P_RANGE_LO])
    th = 360.0 * _rand_uniform(rng)
    state[S_AX] = r * math.sin(math.radians(th))
    state[S_AY] = r * math.cos(math.radians(th))
    state[S_AH] = _wrap(360.0 * _rand_uniform(rng))
    state[S_ATURN] = 0.0
    state[S_TIME] = 0.0
    state[S_LSHOT] = 0.0
    state[S_ASHOT] = 0.0


@njit(**JIT)
def world_sense(params, state, rng, readings):
    _sense(params, state, S_LX, S_AX, rng, readings)


@njit(**JIT)
def _on_target(params, state, me, other):
    dx = state[other] - state[me]
    dy = state[other + 1] - state[me + 1]
    if dx * dx + dy * dy > params[P_GUN_RANGE] ** 2:
        return False
    return abs(_wrap(_compass(dx, dy) - state[me + 2])) <= params[P_GUN_CONE]


@njit(**JIT)
def world_step(params, state, action, rng):
    adv = np.zeros(N_SENSORS, dtype=np.int64)
    _sense(params, state, S_AX, S_LX, rng, adv)
    k_adv = adversary_choice(params, adv, rng)
    noise = params[P_NOISE] * params[P_TURN_SD]
    turn_l = -180.0 + 45.0 * action[0]
    turn_a = -180.0 + 45.0 * k_adv
    if noise > 0.0:
        turn_l += noise * _rand_normal(rng)
        turn_a += noise * _rand_normal(rng)
    ticks = int(params[P_TICKS])
    dt = 1.0 / ticks
    vl = _speed(params, turn_l)
    va = _speed(params, turn_a)
    for _ in range(ticks):
        state[S_LH] += turn_l * dt
        state[S_AH] += turn_a * dt
        state[S_LX] += vl * dt * math.sin(math.radians(state[S_LH]))
        state[S_LY] += vl * dt * math.cos(math.radians(state[S_LH]))
        state[S_AX] += va * dt * math.sin(math.radians(state[S_AH]))
        state[S_AY] += va * dt * math.cos(math.radians(state[S_AH]))
    state[S_LH] = _wrap(state[S_LH])
    state[S_AH] = _wrap(state[S_AH])
    state[S_LTURN] = turn_l
    state[S_ATURN] = turn_a
    state[S_TIME] += 1.0
    l_hits = _on_target(params, state, S_LX, S_AX)
    a_hits = _on_target(params, state, S_AX, S_LX)
    state[S_LSHOT] = 1.0 if l_hits else 0.0
    state[S_ASHOT] = 1.0 if a_hits else 0.0
    if a_hits:
        return FAILURE
    if l_hits:
        return SUCCESS
    if state[S_TIME] >= params[P_STEPS]:
        return TIMEOUT
    return RUNNING


@njit(**JIT)
def world_payoff(params, state, status):
    if status == SUCCESS:
        return 1.0
    if status == FAILURE:
        return 0.0
    return params[P_DRAW]


EXPERT_PLAN = """
# Hand-written pursuit: nose on the adversary with gentle turns while it is far, with
# the hardest turns once within gun range.
IF bearing is [directly-ahead] THEN turn is [0]
IF range is [very-close, close] AND bearing is [ahead-right] THEN turn is [90]
IF range is [very-close, close] AND bearing is [hard-right] THEN turn is [135]
IF range is [very-close, close] AND bearing is [behind-right, directly-behind]
THEN turn is [180]
IF range is [very-close, close] AND bearing is [ahead-left] THEN turn is [-90]
IF range is [very-close, close] AND bearing is [hard-left] THEN turn is [-135]
IF range is [very-close, close] AND bearing is [behind-left] THEN turn is [-180]
IF range is [low, far] AND bearing is [ahead-right] THEN turn is [45]
IF range is [low, far] AND bearing is [hard-right] THEN turn is [90]
IF range is [low, far] AND bearing is [behind-right] THEN turn is [135]
IF range is [low, far] AND bearing is [directly-behind] THEN turn is [180]
IF range is [low, far] AND bearing is [ahead-left] THEN turn is [-45]
IF range is [low, far] AND bearing is [hard-left] THEN turn is [-90]
IF range is [low, far] AND bearing is [behind-left] THEN turn is [-135]
"""
"""A plan that beats the adversary far more often than the random walk."""


# -- the domain -----------------------------------------------------------------------------


def adversary_plan_path() -> Path:
    return Path(__file__).resolve().parent.parent / "plans" / ADVERSARY_PLAN


class DogfightDomain(Domain):
    __doc__ = __doc__

    name = "dogfight"
    summary = "out-turn and shoot down a rule-driven adversary plane (paper section 3.3)"
    world_module = "samuel.domains.dogfight"
    payoff_range = (0.0, 1.0)
    success_label = "kill"
    failure_label = "shot down"
    timeout_label = "draw"
    learn_defaults = dict(A.ADAPTIVE_LEARN_DEFAULTS)
    OPTIONS = {
        "noise": Option(1.0, "scale of all sensor and effector noise (0 = exact)", 0.0, 10.0),
        "min_range": Option(1000.0, "least starting distance between the planes, m", 0.0,
                            20000.0, above=True),
        "max_range": Option(2500.0, "greatest starting distance between the planes, m", 0.0,
                            20000.0, above=True),
    }
    ORDERED = (("min_range", "max_range"),)

    def __init__(self, cfg: dict[str, float] | None = None, adversary: str | None = None,
                 **options) -> None:
        self.cfg = {**CHOSEN, **(cfg or {})}
        self.adversary_path = Path(adversary) if adversary else adversary_plan_path()
        super().__init__(**options)

    def sensor_meanings(self) -> dict[str, str]:
        """The six sensors with their bins (``Domain.sensor_meanings``)."""
        return A.binned_meanings(self.binnings, "the plane", "other plane")

    def control_meanings(self) -> dict[str, str]:
        """The turn's sign and what it costs in speed (``Domain.control_meanings``)."""
        fast, slow = self.cfg["v_straight"], self.cfg["v_hard"]
        return {"turn": f"heading change over the next second, degrees: + = right "
                        f"(clockwise), - = left; the harder the slower: {fast:g} m/s "
                        f"straight, {slow:g} at +-180"}

    def setup(self) -> None:
        from samuel.lang.parse import load_plan

        self.steps = int(self.cfg["steps"])
        self.binnings = binnings(self.cfg)
        self.sensors = tuple(b.sensor for b in self.binnings)
        self.controls = (Control("turn", TURN_SETTINGS),)
        self.state_size = STATE_SIZE
        self.max_steps = self.steps + 2
        self.adversary = load_plan(self.adversary_path, self)
        self._params = self._build_params()

    def _adversary_tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int]:
        from samuel.cps.compile import compile_plans

        c = compile_plans([self.adversary], self)
        n_v = max(s.n_values for s in self.sensors)
        cond = np.zeros((len(self.sensors), n_v, c.cond.shape[2]))  # (S, V, R)
        for i, s in enumerate(self.sensors):
            cond[i, : s.n_values] = c.cond[0, c.offset[i] : c.offset[i] + s.n_values]
        act = c.act[0, 0].astype(np.float64)  # (R,): setting bits of turn
        strength = c.strength[0, :, 0].copy()  # (R,)
        return cond.ravel(), act, strength, cond.shape[2], cond.shape[1]

    def _build_params(self) -> np.ndarray:
        c, o = self.cfg, self.options
        offsets, tables = A.pack_binnings(self.binnings)
        cond, act, strength, n_r, n_v = self._adversary_tables()
        at = len(tables)
        blocks = [tables, cond, act, strength]
        p = np.zeros(P_TABLES + sum(len(b) for b in blocks), dtype=np.float64)
        p[P_NOISE] = o["noise"]
        p[P_RANGE_LO] = o["min_range"]
        p[P_RANGE_HI] = o["max_range"]
        p[P_STEPS] = self.steps
        p[P_TICKS] = c["ticks"]
        p[P_V_STRAIGHT] = c["v_straight"]
        p[P_V_HARD] = c["v_hard"]
        p[P_GUN_RANGE] = c["gun_range"]
        p[P_GUN_CONE] = c["gun_cone"]
        p[P_DRAW] = c["draw"]
        p[P_RANGE_SD] = c["range_sd"]
        p[P_ANGLE_SD] = c["angle_sd"]
        p[P_SPEED_SD] = c["speed_sd"]
        p[P_TURN_SD] = c["turn_sd"]
        p[P_ADV_RULES] = n_r
        p[P_ADV_VALUES] = n_v
        p[P_ADV_COND] = at
        p[P_ADV_ACT] = at + len(cond)
        p[P_ADV_STRENGTH] = at + len(cond) + len(act)
        p[P_BINS:P_TABLES] = offsets
        p[P_TABLES:] = np.concatenate(blocks)
        return p

    def params(self) -> np.ndarray:
        return self._params.copy()


# -- calibration ----------------------------------------------------------------------------


def calibrate(episodes: int = 1000, seed: int = 0, **options) -> list[dict]:
    """Success rate and mean payoff of the random walk, ``EXPERT_PLAN`` and of the
    adversary's own rules flown by the learner."""
    from samuel.lang.parse import parse_plan

    dom = DogfightDomain(**options)
    plans = {"random walk": A.random_walk_plan(dom),
             "EXPERT_PLAN": parse_plan(EXPERT_PLAN, dom),
             "adversary's rules": dom.adversary}
    return A.calibration_table(dom, plans, episodes, seed)


if __name__ == "__main__":  # pragma: no cover
    print(A.format_table("dogfight (1000 episodes, seed 0)", calibrate()))
