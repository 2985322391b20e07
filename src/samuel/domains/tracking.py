"""Tracking: shadow a randomly moving prey at a distance without being caught.

Description
    The tracking domain of the paper's section 3.4. A tracker (the learner) follows a prey
    that keeps a random course and speed, changing both now and then at random (so it can,
    and does, turn straight at the tracker). The tracker sets its turn and its speed. Its
    own sensors always have the prey (they reach further than the prey's); the prey's
    sensors reach ``detect`` metres: inside them the tracker is detected and captured with
    a probability per decision that grows with closeness and with the tracker's speed. The
    critic rewards a small average range over the episode. 2-D, metres and seconds,
    compass headings (0 = north, clockwise); one decision per second, ``ticks``
    integration ticks per decision.

Sensors (in this order; all structured, a reading is always a leaf; node indices follow
``sensor.nodes``), from the tracker's point of view
    ==  =========  ===========================================================================
    #   name       leaves (bins) and hierarchy
    ==  =========  ===========================================================================
    0   last-turn  the tracker's executed turn over the last decision: hard-left (< -40),
                   soft-left, straight (|t| < 10), soft-right, hard-right (>= 40) - the
                   names of the turn settings; any-turn -> turning-left, gentle,
                   turning-right (soft turns have two parents).
    1   time       decisions so far: very-early 0-9, early 10-29, middle 30-54, late 55-79,
                   very-late 80+; any-time -> opening, closing (middle in both).
    2   range      distance to the prey, m: close < 100 (inside the prey's sensors), low
                   100-200, medium 200-350, high >= 350; any-range -> near {close, low},
                   mid-range {low, medium}, far {medium, high}.
    3   bearing    direction to the prey relative to the tracker's heading, 8 sectors of
                   45 degrees: directly-ahead, ahead-right, hard-right, behind-right,
                   directly-behind, behind-left, hard-left, ahead-left; all-around ->
                   ahead, right, behind, left (diagonals have two parents).
    4   heading    the prey's heading minus the tracker's, 8 sectors of 45 degrees:
                   same-way, angled-right, crossing-right, oncoming-right, opposite-way,
                   oncoming-left, crossing-left, angled-left.
    5   speed      the prey's speed, m/s, in thirds of 2..12: low < 5.33, medium, high
                   >= 8.67; any-speed -> slower {low, medium}, faster {medium, high}.
    ==  =========  ===========================================================================

    Figure 3 (``plans/tracking_initial.plan``) uses bearing [directly-ahead],
    [hard-right, behind-right], [directly-behind], [hard-left behind-left] and range
    [high], [close low medium]; the leaves ahead-right and ahead-left are the "..." of the
    paper's list, so with range high and the prey ahead-right no rule matches fully.

    Noise (times ``noise``): range x (1 + 0.05 N(0,1)); bearing, heading + 5 N(0,1) deg;
    speed + 1 N(0,1) m/s.

Controls
    ``turn``: hard-left (-60 deg per decision), soft-left (-20), straight, soft-right (20),
    hard-right (60), indices 0..4. ``speed``: low (5 m/s), medium (10), high (15), indices
    0..2. Effector noise (times ``noise``): turn + 3 N(0,1) deg, speed + 0.5 N(0,1) m/s.

Payoff
    0 if captured. Otherwise, with m the mean range over the episode's decisions
    (measured after each move): 1.0 if m <= ``threshold`` (260 m), else
    ``partial * threshold / m`` = 0.5 * 260 / m - proportionally less, always under 0.5.

Starting state
    Tracker at the origin heading north at medium speed, last turn 0. Prey at a distance
    uniform in [min_range, max_range] (200..500 m) in a uniformly random direction, with a
    uniformly random heading and a speed uniform in 2..12 m/s.

Episode end
    FAILURE (2) when captured: each decision that ends with range r < ``detect`` (100 m),
    with probability ``capture * (1 - r / detect) * v / v_high`` (v the tracker's executed
    speed). After ``steps`` = 100 decisions: SUCCESS (1, "tracked": full payoff) if the
    mean range is within the threshold, else TIMEOUT (3). ``max_steps`` = 102.

Arguments (``--set KEY=VALUE``)
    ``noise`` (float, 1.0, 0..10): scale of all sensor and effector noise.
    ``min_range``, ``max_range`` (float, 200, 500 m, above 0 up to 10000): starting
              distance to the prey; min_range <= max_range (equal: a fixed distance). 0
              would start the tracker on the prey.

Parameters chosen (``CHOSEN``; ``TrackingDomain(cfg={...})`` overrides them)
    ``steps`` 100 decisions: long enough that the prey wanders off from a tracker that
    does not follow it (at 60 decisions and 250 m the random walk succeeded 12%, at 100
    decisions and 260 m 8-9%).
    ``ticks`` 5 per decision.
    ``threshold`` 260 m: **calibrated** so the Figure 3 rules track successfully about 22%
    (250 m: 16%, 260 m: 21%, 265 m: 24%, 280 m: 34%, on 2000 episodes).
    ``detect`` 100 m: the prey's sensor range, the ``close`` bin; the other range edges
    are 2 and 3.5 times it.
    ``capture`` 0.5: at 50 m and high speed a capture has probability 0.25 per decision, at
    low speed a third of that: being close is risky, being close and fast more so.
    ``prey_v_lo``, ``prey_v_hi`` 2, 12 m/s; ``prey_change`` 0.1 (a new random course and
    speed every 10 decisions on average); ``prey_jitter`` 10 deg (uniform +-10 course
    wander each decision otherwise).
    ``v_low``, ``v_medium``, ``v_high`` 5, 10, 15 m/s: high outruns the fastest prey, low
    is slower than most; ``soft`` 20, ``hard`` 60 deg per decision.
    ``range_sd`` 0.05, ``angle_sd`` 5 deg, ``speed_sd`` 1 m/s, ``turn_sd`` 3 deg,
    ``speed_noise`` 0.5 m/s: small against the bins.
    ``partial`` 0.5: the share of full payoff at m = threshold when the threshold is
    missed. With 1.0 (payoff threshold / m, continuous at the threshold) a near miss paid
    about 0.9 and learning from Figure 3 stalled (population 100, 50 generations:
    training success flat at 0.18-0.21); with 0.5, as in the AUV critic whose failures pay
    under 0.5, it rose to 0.59 and the extracted plan tracked 82% of test episodes.

Calibration (``python -m samuel.domains.tracking``; 1000 episodes, seed 0)
    ===========================  =======  ======  ========  =======
    plan                         success  payoff  captured  missed
    ===========================  =======  ======  ========  =======
    Figure 3 (initial plan)      0.207    0.446   0.225     0.568
    random walk                  0.083    0.329   0.102     0.815
    EXPERT_PLAN (17 rules)       0.903    0.905   0.092     0.005
    ===========================  =======  ======  ========  =======

    Figure 3 over 2000 episodes: 21.0% (paper: 22%); "missed" = the mean range exceeded
    the threshold. Learning seeded with Figure 3 (20 episodes per evaluation, best plan
    tested on 200 episodes; learner of commit 7d3306c): population 50, generations
    0/5/10/15/20/25: seed 1 0.26 0.46 0.51 0.52 0.51 0.55, seed 2 0.27 0.63 0.68 0.71
    0.71 0.72. Population 100, generations 0/10/20/30/40/50: seed 1 0.26 0.52 0.71 0.74
    0.90 0.83, seed 2 0.27 0.67 0.64 0.93 0.88 0.96, seed 3 0.18 0.54 0.46 0.85 0.78
    0.79; paper 72% at generation 50.

State layout (float64[12])
    ``[tx, ty, th, tturn, tv, px, py, ph, pv, time, range_sum, captured]``: tracker
    position (m), heading (deg), last executed turn (deg) and speed; prey position,
    heading and speed; decisions taken; sum of the ranges after each decision; 1.0 once
    captured.

Params layout (float64)
    ``[noise, range_lo, range_hi, steps, ticks, threshold, detect, capture, prey_v_lo,
    prey_v_hi, prey_change, prey_jitter, v_low, v_medium, v_high, soft, hard, range_sd,
    angle_sd, speed_sd, turn_sd, speed_noise, partial]``, 6 bin-table offsets, the bin
    tables.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from samuel.cps.jit import JIT
from samuel.cps.rng import normal as _rand_normal
from samuel.cps.rng import uniform as _rand_uniform
from samuel.cps.trace import FAILURE, RUNNING, SUCCESS, TIMEOUT
from samuel.domains import aircraft as A
from samuel.domains.base import Domain, Option
from samuel.lang.sensors import Control, StructuredSensor

# -- fixed layout ---------------------------------------------------------------------------

(P_NOISE, P_RANGE_LO, P_RANGE_HI, P_STEPS, P_TICKS, P_THRESHOLD, P_DETECT, P_CAPTURE,
 P_PREY_V_LO, P_PREY_V_HI, P_PREY_CHANGE, P_PREY_JITTER, P_V_LOW, P_V_MEDIUM, P_V_HIGH,
 P_SOFT, P_HARD, P_RANGE_SD, P_ANGLE_SD, P_SPEED_SD, P_TURN_SD, P_SPEED_NOISE,
 P_PARTIAL) = range(23)
P_BINS = 23
"""``params[P_BINS + s]`` is the offset (from ``P_TABLES``) of sensor s's bin table."""
P_TABLES = P_BINS + 6

R_LAST_TURN, R_TIME, R_RANGE, R_BEARING, R_HEADING, R_SPEED = range(6)
assert A.SENSOR_NAMES[R_SPEED] == "speed" and A.R_SPEED == R_SPEED

(S_TX, S_TY, S_TH, S_TTURN, S_TV, S_PX, S_PY, S_PH, S_PV, S_TIME, S_RANGE_SUM,
 S_CAPTURED) = range(12)
STATE_SIZE = 12

TURNS = ("hard-left", "soft-left", "straight", "soft-right", "hard-right")
SPEEDS = ("low", "medium", "high")

CHOSEN: dict[str, float] = {
    "steps": 100,
    "ticks": 5,
    "threshold": 260.0,
    "detect": 100.0,
    "capture": 0.5,
    "prey_v_lo": 2.0,
    "prey_v_hi": 12.0,
    "prey_change": 0.1,
    "prey_jitter": 10.0,
    "v_low": 5.0,
    "v_medium": 10.0,
    "v_high": 15.0,
    "soft": 20.0,
    "hard": 60.0,
    "range_sd": 0.05,
    "angle_sd": 5.0,
    "speed_sd": 1.0,
    "turn_sd": 3.0,
    "speed_noise": 0.5,
    "partial": 0.5,
}

RANGE_TREE = A.scale_tree("any-range", ("close", "low", "medium", "high"),
                          {"near": ("close", "low"),
                           "mid-range": ("low", "medium"),
                           "far": ("medium", "high")})
SPEED_TREE = A.scale_tree("any-speed", ("low", "medium", "high"),
                          {"slower": ("low", "medium"), "faster": ("medium", "high")})


def binnings(cfg: dict[str, float]) -> tuple[A.Binning, ...]:
    steps = cfg["steps"]
    soft, hard = cfg["soft"], cfg["hard"]
    v_lo, v_hi = cfg["prey_v_lo"], cfg["prey_v_hi"]
    third = (v_hi - v_lo) / 3.0
    d = cfg["detect"]
    return (
        A.turn_binning(0.5 * (soft + hard), 0.5 * soft),
        A.time_binning(tuple(round(steps * f) for f in (0.1, 0.3, 0.55, 0.8))),
        A.Binning(StructuredSensor.of("range", RANGE_TREE), (d, 2.0 * d, 3.5 * d),
                  ("close", "low", "medium", "high")),
        A.equal_sectors("bearing", A.BEARING_TREE, A.BEARING_SECTORS),
        A.equal_sectors("heading", A.HEADING_TREE, A.HEADING_SECTORS),
        A.Binning(StructuredSensor.of("speed", SPEED_TREE), (v_lo + third, v_lo + 2 * third),
                  ("low", "medium", "high")),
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
def _range(state):
    dx = state[S_PX] - state[S_TX]
    dy = state[S_PY] - state[S_TY]
    return math.sqrt(dx * dx + dy * dy)


@njit(**JIT)
def world_reset(params, state, rng):
    state[S_TX] = 0.0
    state[S_TY] = 0.0
    state[S_TH] = 0.0
    state[S_TTURN] = 0.0
    state[S_TV] = params[P_V_MEDIUM]
    r = params[P_RANGE_LO] + _rand_uniform(rng) * (params[P_RANGE_HI] - params[P_RANGE_LO])
    th = 360.0 * _rand_uniform(rng)
    state[S_PX] = r * math.sin(math.radians(th))
    state[S_PY] = r * math.cos(math.radians(th))
    state[S_PH] = _wrap(360.0 * _rand_uniform(rng))
    state[S_PV] = params[P_PREY_V_LO] + _rand_uniform(rng) * (
        params[P_PREY_V_HI] - params[P_PREY_V_LO])
    state[S_TIME] = 0.0
    state[S_RANGE_SUM] = 0.0
    state[S_CAPTURED] = 0.0


@njit(**JIT)
def world_sense(params, state, rng, readings):
    noise = params[P_NOISE]
    dx = state[S_PX] - state[S_TX]
    dy = state[S_PY] - state[S_TY]
    r = math.sqrt(dx * dx + dy * dy)
    bearing = _compass(dx, dy) - state[S_TH]
    heading = state[S_PH] - state[S_TH]
    speed = state[S_PV]
    if noise > 0.0:
        r *= 1.0 + noise * params[P_RANGE_SD] * _rand_normal(rng)
        bearing += noise * params[P_ANGLE_SD] * _rand_normal(rng)
        heading += noise * params[P_ANGLE_SD] * _rand_normal(rng)
        speed += noise * params[P_SPEED_SD] * _rand_normal(rng)
    readings[R_LAST_TURN] = _leaf(params, R_LAST_TURN, state[S_TTURN])
    readings[R_TIME] = _leaf(params, R_TIME, state[S_TIME])
    readings[R_RANGE] = _leaf(params, R_RANGE, r)
    readings[R_BEARING] = _leaf(params, R_BEARING, _wrap(bearing))
    readings[R_HEADING] = _leaf(params, R_HEADING, _wrap(heading))
    readings[R_SPEED] = _leaf(params, R_SPEED, speed)


@njit(**JIT)
def world_step(params, state, action, rng):
    noise = params[P_NOISE]
    k = action[0]
    if k == 0:
        turn = -params[P_HARD]
    elif k == 1:
        turn = -params[P_SOFT]
    elif k == 2:
        turn = 0.0
    elif k == 3:
        turn = params[P_SOFT]
    else:
        turn = params[P_HARD]
    s = action[1]
    v = params[P_V_LOW] if s == 0 else params[P_V_MEDIUM] if s == 1 else params[P_V_HIGH]
    if noise > 0.0:
        turn += noise * params[P_TURN_SD] * _rand_normal(rng)
        v = max(0.0, v + noise * params[P_SPEED_NOISE] * _rand_normal(rng))
    # the prey: mostly holds its course with a little jitter, now and then a new course
    # and speed at random
    if _rand_uniform(rng) < params[P_PREY_CHANGE]:
        state[S_PH] = _wrap(360.0 * _rand_uniform(rng))
        state[S_PV] = params[P_PREY_V_LO] + _rand_uniform(rng) * (
            params[P_PREY_V_HI] - params[P_PREY_V_LO])
    else:
        state[S_PH] = _wrap(state[S_PH] + params[P_PREY_JITTER] * (2.0 * _rand_uniform(rng)
                                                                     - 1.0))
    ticks = int(params[P_TICKS])
    dt = 1.0 / ticks
    pv = state[S_PV]
    ph = math.radians(state[S_PH])
    for _ in range(ticks):
        state[S_TH] += turn * dt
        state[S_TX] += v * dt * math.sin(math.radians(state[S_TH]))
        state[S_TY] += v * dt * math.cos(math.radians(state[S_TH]))
        state[S_PX] += pv * dt * math.sin(ph)
        state[S_PY] += pv * dt * math.cos(ph)
    state[S_TH] = _wrap(state[S_TH])
    state[S_TTURN] = turn
    state[S_TV] = v
    state[S_TIME] += 1.0
    r = _range(state)
    state[S_RANGE_SUM] += r
    # inside the prey's sensors the tracker is detected and may be captured
    d = params[P_DETECT]
    if r < d:
        p = params[P_CAPTURE] * (1.0 - r / d) * (v / params[P_V_HIGH])
        if _rand_uniform(rng) < p:
            state[S_CAPTURED] = 1.0
            return FAILURE
    if state[S_TIME] >= params[P_STEPS]:
        if state[S_RANGE_SUM] / state[S_TIME] <= params[P_THRESHOLD]:
            return SUCCESS
        return TIMEOUT
    return RUNNING


@njit(**JIT)
def world_payoff(params, state, status):
    if status == FAILURE or state[S_CAPTURED] > 0.0:
        return 0.0
    if state[S_TIME] <= 0.0:
        return 1.0
    mean = state[S_RANGE_SUM] / state[S_TIME]
    if mean <= params[P_THRESHOLD]:
        return 1.0
    return params[P_PARTIAL] * params[P_THRESHOLD] / mean


EXPERT_PLAN = """
# Hand-written: close in fast while far, follow at matching speed at medium range, turn
# with the prey's course at low range, turn away slowly when inside its sensors.
IF range is [high] AND bearing is [directly-ahead] THEN turn is [straight] AND speed is [high]
IF range is [high] AND bearing is [ahead-right] THEN turn is [soft-right] AND speed is [high]
IF range is [high] AND bearing is [ahead-left] THEN turn is [soft-left] AND speed is [high]
IF range is [high] AND bearing is [hard-right, behind-right, directly-behind]
  THEN turn is [hard-right] AND speed is [high]
IF range is [high] AND bearing is [hard-left, behind-left]
  THEN turn is [hard-left] AND speed is [high]
IF range is [medium] AND bearing is [directly-ahead] THEN turn is [straight] AND speed is [medium]
IF range is [medium] AND bearing is [ahead-right] THEN turn is [soft-right] AND speed is [medium]
IF range is [medium] AND bearing is [ahead-left] THEN turn is [soft-left] AND speed is [medium]
IF range is [medium] AND bearing is [hard-right, behind-right, directly-behind]
  THEN turn is [hard-right] AND speed is [medium]
IF range is [medium] AND bearing is [hard-left, behind-left]
  THEN turn is [hard-left] AND speed is [medium]
IF range is [low] AND heading is [same-way] THEN turn is [straight] AND speed is [low]
IF range is [low] AND heading is [angled-right, crossing-right, oncoming-right]
  THEN turn is [soft-right] AND speed is [low]
IF range is [low] AND heading is [angled-left, crossing-left, oncoming-left]
  THEN turn is [soft-left] AND speed is [low]
IF range is [low] AND heading is [opposite-way] THEN turn is [hard-right] AND speed is [low]
IF range is [close] AND bearing is [ahead-right, directly-ahead, hard-right]
  THEN turn is [hard-left] AND speed is [low]
IF range is [close] AND bearing is [ahead-left, hard-left]
  THEN turn is [hard-right] AND speed is [low]
IF range is [close] AND bearing is [behind] THEN turn is [straight] AND speed is [low]
"""
"""A plan that tracks far more often than Figure 3."""


# -- the domain -----------------------------------------------------------------------------


class TrackingDomain(Domain):
    __doc__ = __doc__

    name = "tracking"
    summary = "shadow a randomly moving prey without being caught (paper section 3.4)"
    world_module = "samuel.domains.tracking"
    payoff_range = (0.0, 1.0)
    success_label = "tracked"
    failure_label = "captured"
    timeout_label = "lost (mean range too large)"
    initial_plan = "tracking_initial.plan"
    OPTIONS = {
        "noise": Option(1.0, "scale of all sensor and effector noise (0 = exact)", 0.0, 10.0),
        "min_range": Option(200.0, "least starting distance to the prey, m", 0.0, 10000.0,
                            above=True),
        "max_range": Option(500.0, "greatest starting distance to the prey, m", 0.0, 10000.0,
                            above=True),
    }
    ORDERED = (("min_range", "max_range"),)

    def __init__(self, cfg: dict[str, float] | None = None, **options) -> None:
        self.cfg = {**CHOSEN, **(cfg or {})}
        super().__init__(**options)

    def sensor_meanings(self) -> dict[str, str]:
        """The six sensors with their bins (``Domain.sensor_meanings``)."""
        return A.binned_meanings(self.binnings, "the tracker", "prey")

    def control_meanings(self) -> dict[str, str]:
        """The turns' and speeds' values (``Domain.control_meanings``)."""
        c = self.cfg
        soft, hard = c["soft"], c["hard"]
        return {"turn": f"heading change over the next decision, degrees: hard-left "
                        f"{-hard:g}, soft-left {-soft:g}, straight 0, soft-right {soft:g}, "
                        f"hard-right {hard:g} (+ = right)",
                "speed": f"the tracker's speed, m/s: low {c['v_low']:g}, medium "
                         f"{c['v_medium']:g}, high {c['v_high']:g}; within {c['detect']:g} m "
                         f"the prey may capture it, the likelier the faster and closer"}

    def setup(self) -> None:
        self.steps = int(self.cfg["steps"])
        self.binnings = binnings(self.cfg)
        self.sensors = tuple(b.sensor for b in self.binnings)
        self.controls = (Control("turn", TURNS), Control("speed", SPEEDS))
        self.state_size = STATE_SIZE
        self.max_steps = self.steps + 2

    def params(self) -> np.ndarray:
        c, o = self.cfg, self.options
        offsets, tables = A.pack_binnings(self.binnings)
        p = np.zeros(P_TABLES + len(tables), dtype=np.float64)
        p[P_NOISE] = o["noise"]
        p[P_RANGE_LO] = o["min_range"]
        p[P_RANGE_HI] = o["max_range"]
        p[P_STEPS] = self.steps
        p[P_TICKS] = c["ticks"]
        p[P_THRESHOLD] = c["threshold"]
        p[P_DETECT] = c["detect"]
        p[P_CAPTURE] = c["capture"]
        p[P_PREY_V_LO] = c["prey_v_lo"]
        p[P_PREY_V_HI] = c["prey_v_hi"]
        p[P_PREY_CHANGE] = c["prey_change"]
        p[P_PREY_JITTER] = c["prey_jitter"]
        p[P_V_LOW] = c["v_low"]
        p[P_V_MEDIUM] = c["v_medium"]
        p[P_V_HIGH] = c["v_high"]
        p[P_SOFT] = c["soft"]
        p[P_HARD] = c["hard"]
        p[P_RANGE_SD] = c["range_sd"]
        p[P_ANGLE_SD] = c["angle_sd"]
        p[P_SPEED_SD] = c["speed_sd"]
        p[P_TURN_SD] = c["turn_sd"]
        p[P_SPEED_NOISE] = c["speed_noise"]
        p[P_PARTIAL] = c["partial"]
        p[P_BINS:P_TABLES] = offsets
        p[P_TABLES:] = tables
        return p


# -- calibration ----------------------------------------------------------------------------


def calibrate(episodes: int = 1000, seed: int = 0, **options) -> list[dict]:
    """Success rate and mean payoff of Figure 3, the random walk and ``EXPERT_PLAN``."""
    from samuel.lang.parse import load_plan, parse_plan

    dom = TrackingDomain(**options)
    plans = {"Figure 3 (initial plan)": load_plan(dom.initial_plan_path(), dom),
             "random walk": A.random_walk_plan(dom),
             "EXPERT_PLAN": parse_plan(EXPERT_PLAN, dom)}
    return A.calibration_table(dom, plans, episodes, seed)


if __name__ == "__main__":  # pragma: no cover
    print(A.format_table("tracking (1000 episodes, seed 0)", calibrate()))
