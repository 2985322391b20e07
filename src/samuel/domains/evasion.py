"""Evasion: turn a plane so that a pursuing missile misses or runs out of speed.

Description
    The missile evasion problem of the paper's section 3.2 (Grefenstette, Ramsey and
    Schultz 1990). A plane flying at a constant 333 m/s detects a missile approaching from
    a random direction. The missile is faster but less manoeuvrable: each integration tick
    it steers towards the plane's anticipated position (where the plane would be after the
    missile's time-to-go if it flew straight on), turning at most ``missile_rate`` degrees
    per second, and it loses speed to drag and, in proportion to how hard it turns, to
    manoeuvring. When its speed drops below ``drop_speed`` it drops out of the sky. The
    plane sets only its turn rate; it escapes if it is not hit before the missile drops or
    20 seconds have passed. 2-D, metres and seconds; compass headings (0 = north,
    clockwise); one decision per second, ``ticks`` integration ticks per decision.

Sensors (in this order; all structured, a reading is always a leaf; node indices follow
``sensor.nodes``; hierarchies in ``samuel.domains.aircraft`` and below)
    ==  =========  ===========================================================================
    #   name       leaves (bins) and hierarchy
    ==  =========  ===========================================================================
    0   last-turn  the plane's executed turn over the last second (noise included):
                   hard-left (< -112.5), soft-left, straight (|t| < 22.5), soft-right,
                   hard-right (>= 112.5). any-turn -> turning-left {hard-left, soft-left},
                   gentle {soft-left, straight, soft-right}, turning-right {soft-right,
                   hard-right}.
    1   time       seconds since detection: very-early 0-1, early 2-4, middle 5-8, late 9-13,
                   very-late 14+. any-time -> opening {very-early, early, middle},
                   closing {middle, late, very-late}.
    2   range      missile distance, m: very-close < 300, close 300-600, low 600-1000,
                   medium 1000-1600, high 1600-2400, very-high >= 2400. any-range ->
                   near {very-close, close, low}, mid-range {low, medium},
                   far {medium, high, very-high}.
    3   bearing    direction from the plane to the missile relative to the plane's heading,
                   8 sectors of 45 degrees: directly-ahead (+-22.5), ahead-right, hard-right,
                   behind-right, directly-behind, behind-left, hard-left, ahead-left.
                   all-around -> ahead {ahead-left, directly-ahead, ahead-right},
                   right {ahead-right, hard-right, behind-right}, behind {...}, left {...}:
                   each diagonal sector has two parents.
    4   heading    the missile's heading minus the plane's, 8 sectors of 45 degrees:
                   same-way (+-22.5), angled-right, crossing-right, oncoming-right,
                   opposite-way, oncoming-left, crossing-left, angled-left. any-heading ->
                   with-me, rightward, against-me, leftward (diagonals have two parents).
    5   speed      the missile's ground speed, m/s: stalling < 400, slow 400-500, fast
                   500-600, very-fast >= 600. any-speed -> slower {stalling, slow},
                   cruising {slow, fast}, faster {fast, very-fast}.
    ==  =========  ===========================================================================

    Noise (times ``noise``): range x (1 + 0.05 N(0,1)); bearing and heading + 5 N(0,1)
    degrees; speed + 20 N(0,1) m/s; last-turn and time are exact.

Controls
    ``turn``: -180, -135, ..., 180 (9 settings, index k = (turn + 180) / 45), the heading
    change in degrees over the next second, flown at a constant rate; positive = right
    (clockwise). Effector noise: the executed turn is the setting + 5 N(0,1) degrees
    (times ``noise``).

Payoff
    1000 if the plane escapes; 10 t if it is hit during second t (t = 1..20), as in the
    paper. ``payoff_range`` = (0, 1000).

Starting state
    Plane at the origin heading north, last turn 0. Missile at a distance uniform in
    [min_range, max_range] (1000..3000 m) in a uniformly random direction, heading straight
    at the plane, speed uniform in [min_speed, max_speed] (500..700 m/s). These are SPEC's
    ranges (later SAMUEL); the paper's footnote 2 starts the missile "at a fixed distance
    ..., traveling toward the plane at a fixed speed", from a random direction: set
    ``min_range = max_range`` and ``min_speed = max_speed`` for that (e.g. 2000 m and 600
    m/s; the paper gives no numbers).

Episode end
    FAILURE (2) when the missile passes within ``hit_radius`` of the plane (closest approach
    along each tick's straight-line relative motion, so a fast missile cannot jump through
    the plane). SUCCESS (1, "escaped") when the missile's speed falls below ``drop_speed``,
    or when 20 decisions have passed without a hit (the missile is spent; with the chosen
    drag a 700 m/s missile flying straight reaches 300 m/s at 20 s). TIMEOUT never occurs;
    ``max_steps`` = 22.

Arguments (``--set KEY=VALUE``)
    ``noise`` (float, 1.0, 0..10): scale of all sensor and effector noise (0 = exact).
    ``min_range``, ``max_range`` (float, 1000, 3000 m, 100..20000): detection range (SPEC:
              later SAMUEL).
    ``min_speed``, ``max_speed`` (float, 500, 700 m/s, above 300 up to 3000): initial
              missile speed (SPEC); a missile at or below ``drop_speed`` (300) would drop
              in the first tick, every episode an escape.
    Each pair: min <= max (equal: a fixed value, the paper's footnote 2).

Parameters chosen (``CHOSEN``; ``EvasionDomain(cfg={...})`` overrides them for studies)
    ``plane_speed`` 333 m/s: SPEC (later SAMUEL).
    ``steps`` 20 decisions of 1 s: the paper's missile hits between 1 and 20 s.
    ``ticks`` 10 per decision: a 700 m/s missile moves 70 m per tick, and the hit test runs
    on each tick's segment; with 20 ticks the calibrated missile rate moved only from
    54.5 to 55.9 deg/s.
    ``missile_rate`` 55 deg/s: **calibrated** (see below) so a random walk escapes about
    31% of the time. Its turn radius at 600 m/s is 625 m, the plane's at 180 deg/s is
    106 m: the plane is the more manoeuvrable, as the paper says.
    ``drag`` 20 m/s^2: (700 - 300) / 20, so the fastest missile flying straight lasts 20 s
    (recalibrated, 15 gave the hand-written plan below 86% and 25 gave it 70%).
    ``turn_loss`` 0.1 (m/s^2 per deg/s of turn): turning at its limit costs the missile
    another 5.5 m/s^2. Larger values (0.2, 0.3), recalibrated, made the hand-written plan
    below weaker (75%, 55%).
    ``drop_speed`` 300 m/s: below the plane's speed, where the missile could no longer
    catch a plane flying away anyway.
    ``hit_radius`` 50 m: a proximity-fuse lethal radius; 30 m and 70 m (recalibrated)
    gave lower ceilings for the hand-written plan (64%, 79%).
    ``lead`` 1.0, ``lead_max`` 3 s: the missile anticipates the plane's full straight-line
    motion over its time-to-go (range / missile speed), at most 3 s ahead; halving the
    lead or capping it at 1.5 s made the good plan weaker (55-76%).
    ``range_sd`` 0.05, ``angle_sd`` 5 deg, ``speed_sd`` 20 m/s, ``turn_sd`` 5 deg: noise
    small against the bins (a range bin is at least 300 m wide, a sector 45 degrees), so
    readings are mostly right but can be wrong at the edges.
    Bins: the range edges put the break-off decision (near = under 1000 m, 1-2 s before
    impact) on a node of its own; the speed edges split 400..700 m/s in 100 m/s steps.

Calibration (``python -m samuel.domains.evasion``; 1000 episodes, seed 0)
    ===========================  =======  ========  =======
    plan                         success  payoff    hit
    ===========================  =======  ========  =======
    random walk                  0.330    363.5     0.670
    EXPERT_PLAN (9 rules)        0.850    860.8     0.150
    ===========================  =======  ========  =======

    Random walk over 3000 episodes as ``missile_rate`` varies (turn_loss 0.1): 45 deg/s
    42.4%, 50: 36.9%, 55: 31.8%, 60: 26.9%, 65: 23.9% (paper: 31%). A table over (range,
    bearing) leaves found by coordinate search escapes 93-95% of test episodes, so
    reactive rules over these sensors can do much better than the random walk; the best
    range-only table escapes 74%.
    Learning (``aircraft.learning_check``, adaptive initialization, 20 episodes per
    evaluation, best plan tested on 200 episodes; learner of commit 7d3306c): population
    50, generations 0/5/10/15/20/25: seed 1 0.36 0.45 0.56 0.42 0.52 0.61, seed 2 0.32
    0.55 0.64 0.61 0.69 0.76. Population 100, generation 50: 0.74, 0.59, 0.76 (seeds
    1-3; the curves peak at 0.77-0.79 on the way), below the paper's 82%. The same with
    ``noise`` 0: 0.69, 0.84, 0.77.

State layout (float64[10])
    ``[px, py, ph, turn, mx, my, mh, mv, time, closest]``: plane position (m) and heading
    (deg), its last executed turn (deg), missile position, heading and speed, decisions
    taken, closest approach so far (m).

Params layout (float64)
    ``[noise, range_lo, range_hi, mspeed_lo, mspeed_hi, plane_speed, steps, ticks,
    missile_rate, drag, turn_loss, drop_speed, hit_radius, lead, lead_max, range_sd,
    angle_sd, speed_sd, turn_sd]``, then 6 offsets and the sensors' bin tables
    (``aircraft.Binning.pack``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from samuel.cps.jit import JIT
from samuel.cps.rng import normal as _rand_normal
from samuel.cps.rng import uniform as _rand_uniform
from samuel.cps.trace import FAILURE, RUNNING, SUCCESS
from samuel.domains import aircraft as A
from samuel.domains.base import Domain, Option
from samuel.lang.sensors import Control, StructuredSensor, grid

# -- fixed layout ---------------------------------------------------------------------------

(P_NOISE, P_RANGE_LO, P_RANGE_HI, P_MSPEED_LO, P_MSPEED_HI, P_PSPEED, P_STEPS, P_TICKS,
 P_M_RATE, P_DRAG, P_TURN_LOSS, P_DROP_SPEED, P_HIT_RADIUS, P_LEAD, P_LEAD_MAX,
 P_RANGE_SD, P_ANGLE_SD, P_SPEED_SD, P_TURN_SD) = range(19)
P_BINS = 19
"""``params[P_BINS + s]`` is the offset (from ``P_TABLES``) of sensor s's bin table."""
P_TABLES = P_BINS + 6

R_LAST_TURN, R_TIME, R_RANGE, R_BEARING, R_HEADING, R_SPEED = range(6)
assert A.SENSOR_NAMES[R_SPEED] == "speed" and A.R_SPEED == R_SPEED

S_PX, S_PY, S_PH, S_TURN, S_MX, S_MY, S_MH, S_MV, S_TIME, S_CLOSEST = range(10)
STATE_SIZE = 10

TURN_SETTINGS = grid(-180, 180, 45)

CHOSEN: dict[str, float] = {
    "plane_speed": 333.0,  # m/s, SPEC (later SAMUEL)
    "steps": 20,  # decisions of 1 s; the missile is spent by then (paper: hit within 20 s)
    "ticks": 10,  # integration ticks per decision
    "missile_rate": 55.0,  # deg/s, the missile's largest turn rate
    "drag": 20.0,  # m/s^2 speed loss flying straight
    "turn_loss": 0.1,  # m/s^2 more per deg/s of turn
    "drop_speed": 300.0,  # m/s: slower than this the missile drops
    "hit_radius": 50.0,  # m
    "lead": 1.0,  # fraction of the plane's motion over time-to-go the missile anticipates
    "lead_max": 3.0,  # s, longest time-to-go it anticipates
    "range_sd": 0.05,  # relative sd of the range reading
    "angle_sd": 5.0,  # deg, sd of bearing and heading readings
    "speed_sd": 20.0,  # m/s, sd of the speed reading
    "turn_sd": 5.0,  # deg, sd of the executed turn about the chosen setting
}

RANGE_TREE = A.scale_tree("any-range", ("very-close", "close", "low", "medium", "high",
                                        "very-high"),
                          {"near": ("very-close", "close", "low"),
                           "mid-range": ("low", "medium"),
                           "far": ("medium", "high", "very-high")})
SPEED_TREE = A.scale_tree("any-speed", ("stalling", "slow", "fast", "very-fast"),
                          {"slower": ("stalling", "slow"),
                           "cruising": ("slow", "fast"),
                           "faster": ("fast", "very-fast")})

BINNINGS = (
    A.turn_binning(112.5, 22.5),
    A.time_binning((2, 5, 9, 14)),
    A.Binning(StructuredSensor.of("range", RANGE_TREE), (300.0, 600.0, 1000.0, 1600.0, 2400.0),
              ("very-close", "close", "low", "medium", "high", "very-high")),
    A.equal_sectors("bearing", A.BEARING_TREE, A.BEARING_SECTORS),
    A.equal_sectors("heading", A.HEADING_TREE, A.HEADING_SECTORS),
    A.Binning(StructuredSensor.of("speed", SPEED_TREE), (400.0, 500.0, 600.0),
              ("stalling", "slow", "fast", "very-fast")),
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
def world_reset(params, state, rng):
    state[S_PX] = 0.0
    state[S_PY] = 0.0
    state[S_PH] = 0.0
    state[S_TURN] = 0.0
    r = params[P_RANGE_LO] + _rand_uniform(rng) * (params[P_RANGE_HI] - params[P_RANGE_LO])
    th = 360.0 * _rand_uniform(rng)
    state[S_MX] = r * math.sin(math.radians(th))
    state[S_MY] = r * math.cos(math.radians(th))
    state[S_MH] = _wrap(th + 180.0)
    state[S_MV] = params[P_MSPEED_LO] + _rand_uniform(rng) * (
        params[P_MSPEED_HI] - params[P_MSPEED_LO])
    state[S_TIME] = 0.0
    state[S_CLOSEST] = r


@njit(**JIT)
def world_sense(params, state, rng, readings):
    noise = params[P_NOISE]
    dx = state[S_MX] - state[S_PX]
    dy = state[S_MY] - state[S_PY]
    rng_m = math.sqrt(dx * dx + dy * dy)
    bearing = _compass(dx, dy) - state[S_PH]
    heading = state[S_MH] - state[S_PH]
    speed = state[S_MV]
    if noise > 0.0:
        rng_m *= 1.0 + noise * params[P_RANGE_SD] * _rand_normal(rng)
        bearing += noise * params[P_ANGLE_SD] * _rand_normal(rng)
        heading += noise * params[P_ANGLE_SD] * _rand_normal(rng)
        speed += noise * params[P_SPEED_SD] * _rand_normal(rng)
    readings[R_LAST_TURN] = _leaf(params, R_LAST_TURN, state[S_TURN])
    readings[R_TIME] = _leaf(params, R_TIME, state[S_TIME])
    readings[R_RANGE] = _leaf(params, R_RANGE, rng_m)
    readings[R_BEARING] = _leaf(params, R_BEARING, _wrap(bearing))
    readings[R_HEADING] = _leaf(params, R_HEADING, _wrap(heading))
    readings[R_SPEED] = _leaf(params, R_SPEED, speed)


@njit(**JIT)
def _closest(rx, ry, wx, wy, dt):
    """Least |(rx, ry) + s (wx, wy)| over s in [0, dt]."""
    ww = wx * wx + wy * wy
    s = 0.0
    if ww > 0.0:
        s = min(max(-(rx * wx + ry * wy) / ww, 0.0), dt)
    ex = rx + s * wx
    ey = ry + s * wy
    return math.sqrt(ex * ex + ey * ey)


@njit(**JIT)
def world_step(params, state, action, rng):
    turn = -180.0 + 45.0 * action[0]
    if params[P_NOISE] > 0.0:
        turn += params[P_NOISE] * params[P_TURN_SD] * _rand_normal(rng)
    ticks = int(params[P_TICKS])
    dt = 1.0 / ticks
    vp = params[P_PSPEED]
    px = state[S_PX]
    py = state[S_PY]
    ph = state[S_PH]
    mx = state[S_MX]
    my = state[S_MY]
    mh = state[S_MH]
    mv = state[S_MV]
    closest = state[S_CLOSEST]
    m_step = params[P_M_RATE] * dt
    status = RUNNING
    state[S_TIME] += 1.0
    for _ in range(ticks):
        ph += turn * dt
        pvx = vp * math.sin(math.radians(ph))
        pvy = vp * math.cos(math.radians(ph))
        # the missile steers towards where the plane will be after the time-to-go
        dx = px - mx
        dy = py - my
        d = math.sqrt(dx * dx + dy * dy)
        tgo = min(d / mv, params[P_LEAD_MAX]) * params[P_LEAD]
        err = _wrap(_compass(dx + pvx * tgo, dy + pvy * tgo) - mh)
        dh = min(max(err, -m_step), m_step)
        mh = _wrap(mh + dh)
        mv -= (params[P_DRAG] + params[P_TURN_LOSS] * abs(dh) / dt) * dt
        mvx = mv * math.sin(math.radians(mh))
        mvy = mv * math.cos(math.radians(mh))
        c = _closest(mx - px, my - py, mvx - pvx, mvy - pvy, dt)
        closest = min(closest, c)
        px += pvx * dt
        py += pvy * dt
        mx += mvx * dt
        my += mvy * dt
        if c <= params[P_HIT_RADIUS]:
            status = FAILURE
            break
        if mv < params[P_DROP_SPEED]:
            status = SUCCESS
            break
    state[S_PX] = px
    state[S_PY] = py
    state[S_PH] = _wrap(ph)
    state[S_TURN] = turn
    state[S_MX] = mx
    state[S_MY] = my
    state[S_MH] = mh
    state[S_MV] = mv
    state[S_CLOSEST] = closest
    if status == RUNNING and state[S_TIME] >= params[P_STEPS]:
        status = SUCCESS
    return status


@njit(**JIT)
def world_payoff(params, state, status):
    if status == SUCCESS:
        return 1000.0
    return 10.0 * state[S_TIME]


EXPERT_PLAN = """
# Hand-written: put the missile behind while it is far (make it chase and lose speed),
# break into a tight turn when it is near.
IF range is [near] THEN turn is [180]
IF range is [far] AND bearing is [directly-ahead] THEN turn is [180]
IF range is [far] AND bearing is [ahead-right] THEN turn is [-135]
IF range is [far] AND bearing is [hard-right] THEN turn is [-90]
IF range is [far] AND bearing is [behind-right] THEN turn is [-45]
IF range is [far] AND bearing is [directly-behind] THEN turn is [0]
IF range is [far] AND bearing is [behind-left] THEN turn is [45]
IF range is [far] AND bearing is [hard-left] THEN turn is [90]
IF range is [far] AND bearing is [ahead-left] THEN turn is [135]
"""
"""A plan that escapes far more often than the random walk (the Calibration section)."""


# -- the domain -----------------------------------------------------------------------------


class EvasionDomain(Domain):
    __doc__ = __doc__

    name = "evasion"
    summary = "turn a plane so that a pursuing missile misses or runs out of speed (paper 3.2)"
    world_module = "samuel.domains.evasion"
    payoff_range = (0.0, 1000.0)
    success_label = "escaped"
    failure_label = "hit"
    learn_defaults = {**A.ADAPTIVE_LEARN_DEFAULTS, "blame_decay": 0.3}  # docs/learning.md
    OPTIONS = {
        "noise": Option(1.0, "scale of all sensor and effector noise (0 = exact)", 0.0, 10.0),
        "min_range": Option(1000.0, "least detection range of the missile, m", 100.0, 20000.0),
        "max_range": Option(3000.0, "greatest detection range of the missile, m", 100.0,
                            20000.0),
        "min_speed": Option(500.0, "least initial missile speed, m/s (one at or below the "
                            "drop speed, 300, drops at once)", CHOSEN["drop_speed"],
                            3000.0, above=True),
        "max_speed": Option(700.0, "greatest initial missile speed, m/s",
                            CHOSEN["drop_speed"], 3000.0, above=True),
    }
    ORDERED = (("min_range", "max_range"), ("min_speed", "max_speed"))
    CONTROL_MEANINGS = {
        "turn": "the plane's heading change over the next second, degrees, flown at a "
                "constant rate: + = right (clockwise), - = left",
    }

    def __init__(self, cfg: dict[str, float] | None = None, **options) -> None:
        self.cfg = {**CHOSEN, **(cfg or {})}
        super().__init__(**options)

    def sensor_meanings(self) -> dict[str, str]:
        """The six sensors with their bins (``Domain.sensor_meanings``)."""
        return A.binned_meanings(BINNINGS, "the plane", "missile")

    def setup(self) -> None:
        drop = self.cfg["drop_speed"]
        if self.options["min_speed"] <= drop:  # a cfg= study that raised the drop speed
            from samuel.errors import DomainError

            raise DomainError(f"evasion: min_speed={self.options['min_speed']:g} must be "
                              f"above the drop speed, {drop:g} m/s (cfg): a slower missile "
                              f"drops at once")
        self.steps = int(self.cfg["steps"])
        self.sensors = tuple(b.sensor for b in BINNINGS)
        self.controls = (Control("turn", TURN_SETTINGS),)
        self.state_size = STATE_SIZE
        self.max_steps = self.steps + 2

    def params(self) -> np.ndarray:
        c, o = self.cfg, self.options
        offsets, tables = A.pack_binnings(BINNINGS)
        p = np.zeros(P_TABLES + len(tables), dtype=np.float64)
        p[P_NOISE] = o["noise"]
        p[P_RANGE_LO] = o["min_range"]
        p[P_RANGE_HI] = o["max_range"]
        p[P_MSPEED_LO] = o["min_speed"]
        p[P_MSPEED_HI] = o["max_speed"]
        p[P_PSPEED] = c["plane_speed"]
        p[P_STEPS] = self.steps
        p[P_TICKS] = c["ticks"]
        p[P_M_RATE] = c["missile_rate"]
        p[P_DRAG] = c["drag"]
        p[P_TURN_LOSS] = c["turn_loss"]
        p[P_DROP_SPEED] = c["drop_speed"]
        p[P_HIT_RADIUS] = c["hit_radius"]
        p[P_LEAD] = c["lead"]
        p[P_LEAD_MAX] = c["lead_max"]
        p[P_RANGE_SD] = c["range_sd"]
        p[P_ANGLE_SD] = c["angle_sd"]
        p[P_SPEED_SD] = c["speed_sd"]
        p[P_TURN_SD] = c["turn_sd"]
        p[P_BINS:P_TABLES] = offsets
        p[P_TABLES:] = tables
        return p


# -- calibration ----------------------------------------------------------------------------


def calibrate(episodes: int = 1000, seed: int = 0, **options) -> list[dict]:
    """Success rate and mean payoff of the random walk and of ``EXPERT_PLAN``."""
    from samuel.lang.parse import parse_plan

    dom = EvasionDomain(**options)
    plans = {"random walk": A.random_walk_plan(dom),
             "EXPERT_PLAN": parse_plan(EXPERT_PLAN, dom)}
    return A.calibration_table(dom, plans, episodes, seed)


if __name__ == "__main__":  # pragma: no cover
    print(A.format_table("evasion (1000 episodes, seed 0)", calibrate()))
