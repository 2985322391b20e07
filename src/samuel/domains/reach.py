"""Reach: walk a grid to a goal cell, the small built-in test bed of the engine.

Description
    An agent on a square grid of ``size`` x ``size`` cells, walled all round, must reach a
    goal cell. Each decision it moves one cell north, east, south or west, or stays. Moving
    into the border wall leaves it where it is. With ``noise`` > 0 a move may go astray
    (effector noise). The domain exists to exercise every part of the engine quickly: it
    has one sensor of each of the four kinds (cyclic, linear, pattern, structured) plus the
    usual ``time`` sensor, named control settings, and episodes of a few dozen steps.

    Coordinates: ``x`` is the column, 0 (west) .. size-1 (east); ``y`` is the row, 0 (north)
    .. size-1 (south). "North" is therefore ``y - 1``.

Sensors (in this order; a reading is the index of its value)
    ====  ==========  ==========  ======================================================
    #     name        kind        values
    ====  ==========  ==========  ======================================================
    0     bearing     cyclic      1..8: the direction from agent to goal in 8 sectors of
                                  45 degrees, 1 = north, 2 = north-east, ... clockwise,
                                  8 = north-west (index = value - 1). Reads 1 on the goal.
    1     distance    linear      0..size-1 step 1: Chebyshev distance agent-goal.
    2     walls       pattern     4 bits N E S W (N the most significant): 1 = a wall is
                                  directly next to the agent on that side. The north-west
                                  corner reads ``1001`` (9).
    3     zone        structured  where the agent is, a DAG (see ``ZONES``)::

                                      anywhere -> border, inside, near
                                      border   -> corner, side, border-near
                                      inside   -> middle, inside-near
                                      near     -> border-near, inside-near

                                  "near" = Chebyshev distance to the goal <= 1. The reading
                                  is always one of the five leaves: ``corner`` / ``side``
                                  (on the border, not near), ``middle`` (inside, not
                                  near), ``border-near`` and ``inside-near`` (near; each
                                  has two parents). Node indices follow ``sensor.nodes``:
                                  anywhere 0, border 1, inside 2, near 3, corner 4,
                                  side 5, border-near 6, middle 7, inside-near 8.
    4     time        linear      0..steps step 1: decisions taken so far.
    ====  ==========  ==========  ======================================================

    There is no sensor noise.

Controls
    ``move``: ``north`` (index 0), ``east`` (1), ``south`` (2), ``west`` (3), ``stay`` (4).
    These indices are fixed.

Payoff
    1.0 on reaching the goal. Otherwise (time ran out) partial credit
    ``0.5 * (1 - d / (size - 1))`` for the final Chebyshev distance d >= 1, always < 0.5.

Starting state
    Agent and goal on uniformly random cells, drawn together and redrawn until their
    Chebyshev distance is at least 3 (``MIN_START_DISTANCE``): the pair is uniform over
    the legal pairs. ``time`` = 0.

Episode end
    SUCCESS (1) as soon as the agent stands on the goal cell. TIMEOUT (3) when ``time``
    reaches ``steps`` without success. FAILURE is never returned. ``max_steps`` is
    ``steps + 2``, so the runner's own cap never bites first.

Arguments (``--set KEY=VALUE``)
    ``size``  (int, 9, 5..25): side of the grid.
    ``steps`` (int, 0 = auto, 0..2000): the decision limit; auto = ceil(size**2 / 2)
              (41 for size 9), chosen so that the random walk of a rule-less plan succeeds
              only about 7-13 % of the time at every size, while a good plan needs at most
              size-1 steps.
    ``noise`` (float, 0.0, 0..1): probability that a move goes in a uniformly random
              compass direction (N, E, S or W) instead of the chosen setting (a
              chosen ``stay`` can go astray too).

Calibration (random walk: the setting drawn uniformly from the 5 each decision, noise 0)
    Measured with ``python -m samuel.domains.reach`` (``calibrate()``: 20000 episodes per
    size, seed 0), success rate / mean payoff: size 5 (13 steps) 7.4 % / 0.21, size 7 (25)
    9.9 % / 0.27, size 9 (41) 11.3 % / 0.30, size 13 (85) 12.6 % / 0.32, size 17 (145)
    13.2 % / 0.33, size 25 (313) 13.0 % / 0.34. Size 9 with noise 0.3: 12.3 %. (For
    comparison, 3*size = 27 steps at size 9 gives 6.6 %.) A plan that always steps towards
    the goal succeeds every time at noise 0.

State layout (float64[5])
    ``[ax, ay, gx, gy, time]``: agent column and row, goal column and row, decisions taken.

Params layout (float64[4])
    ``[size, steps, noise, min_start_distance]``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from samuel.cps.jit import JIT
from samuel.cps.rng import integer as _rand_int
from samuel.cps.rng import uniform as _rand_uniform
from samuel.cps.trace import RUNNING, SUCCESS, TIMEOUT
from samuel.domains.base import Domain, Option
from samuel.lang.sensors import (
    Control,
    CyclicSensor,
    LinearSensor,
    PatternSensor,
    StructuredSensor,
    grid,
)

# -- fixed layout ---------------------------------------------------------------------------

P_SIZE, P_STEPS, P_NOISE, P_MIN_DIST = 0, 1, 2, 3
N_PARAMS = 4
S_AX, S_AY, S_GX, S_GY, S_TIME = 0, 1, 2, 3, 4
STATE_SIZE = 5

NORTH, EAST, SOUTH, WEST, STAY = 0, 1, 2, 3, 4
MOVES = ("north", "east", "south", "west", "stay")

SENSOR_NAMES = ("bearing", "distance", "walls", "zone", "time")
R_BEARING, R_DISTANCE, R_WALLS, R_ZONE, R_TIME = 0, 1, 2, 3, 4

MIN_START_DISTANCE = 3

ZONES: dict[str, list[str]] = {
    "anywhere": ["border", "inside", "near"],
    "border": ["corner", "side", "border-near"],
    "inside": ["middle", "inside-near"],
    "near": ["border-near", "inside-near"],
}
"""The ``zone`` hierarchy: a DAG, ``border-near`` and ``inside-near`` have two parents."""

ZONE_SENSOR = StructuredSensor.of("zone", ZONES)
Z_CORNER = ZONE_SENSOR.index("corner")
Z_SIDE = ZONE_SENSOR.index("side")
Z_BORDER_NEAR = ZONE_SENSOR.index("border-near")
Z_MIDDLE = ZONE_SENSOR.index("middle")
Z_INSIDE_NEAR = ZONE_SENSOR.index("inside-near")
assert set(ZONE_SENSOR.leaves()) == {"corner", "side", "border-near", "middle", "inside-near"}


def auto_steps(size: int) -> int:
    """The default decision limit for a grid side: ceil(size**2 / 2)."""
    return (size * size + 1) // 2


# -- world model (numba) --------------------------------------------------------------------


@njit(**JIT)
def world_reset(params, state, rng):
    size = int(params[P_SIZE])
    min_dist = int(params[P_MIN_DIST])
    while True:
        ax = _rand_int(rng, size)
        ay = _rand_int(rng, size)
        gx = _rand_int(rng, size)
        gy = _rand_int(rng, size)
        if max(abs(ax - gx), abs(ay - gy)) >= min_dist:
            break
    state[S_AX] = ax
    state[S_AY] = ay
    state[S_GX] = gx
    state[S_GY] = gy
    state[S_TIME] = 0.0


@njit(**JIT)
def world_sense(params, state, rng, readings):
    size = int(params[P_SIZE])
    ax = int(state[S_AX])
    ay = int(state[S_AY])
    dx = int(state[S_GX]) - ax
    dn = ay - int(state[S_GY])  # rows grow southward, so north is positive here
    # bearing: sector of 45 degrees centred on the 8 compass points, 0 = north, clockwise
    if dx == 0 and dn == 0:
        readings[R_BEARING] = 0
    else:
        deg = math.degrees(math.atan2(dx, dn))
        if deg < 0.0:
            deg += 360.0
        readings[R_BEARING] = int((deg + 22.5) / 45.0) % 8
    d = max(abs(dx), abs(dn))
    readings[R_DISTANCE] = d
    n = 1 if ay == 0 else 0
    e = 1 if ax == size - 1 else 0
    s = 1 if ay == size - 1 else 0
    w = 1 if ax == 0 else 0
    readings[R_WALLS] = (n << 3) | (e << 2) | (s << 1) | w
    on_border = n + e + s + w
    if d <= 1:
        readings[R_ZONE] = Z_BORDER_NEAR if on_border > 0 else Z_INSIDE_NEAR
    elif on_border >= 2:
        readings[R_ZONE] = Z_CORNER
    elif on_border == 1:
        readings[R_ZONE] = Z_SIDE
    else:
        readings[R_ZONE] = Z_MIDDLE
    readings[R_TIME] = min(int(state[S_TIME]), int(params[P_STEPS]))


@njit(**JIT)
def world_step(params, state, action, rng):
    size = int(params[P_SIZE])
    move = action[0]
    noise = params[P_NOISE]
    if noise > 0.0 and _rand_uniform(rng) < noise:
        move = _rand_int(rng, 4)
    ax = int(state[S_AX])
    ay = int(state[S_AY])
    if move == NORTH:
        ay = max(ay - 1, 0)
    elif move == EAST:
        ax = min(ax + 1, size - 1)
    elif move == SOUTH:
        ay = min(ay + 1, size - 1)
    elif move == WEST:
        ax = max(ax - 1, 0)
    state[S_AX] = ax
    state[S_AY] = ay
    state[S_TIME] += 1.0
    if ax == int(state[S_GX]) and ay == int(state[S_GY]):
        return SUCCESS
    if state[S_TIME] >= params[P_STEPS]:
        return TIMEOUT
    return RUNNING


@njit(**JIT)
def world_payoff(params, state, status):
    if status == SUCCESS:
        return 1.0
    dmax = params[P_SIZE] - 1.0
    d = max(abs(state[S_AX] - state[S_GX]), abs(state[S_AY] - state[S_GY]))
    return 0.5 * (1.0 - d / dmax)


# -- the domain -----------------------------------------------------------------------------


class ReachDomain(Domain):
    __doc__ = __doc__

    name = "reach"
    summary = "walk a walled grid to a goal cell (test bed: all four sensor kinds)"
    world_module = "samuel.domains.reach"
    payoff_range = (0.0, 1.0)
    success_label = "reached"
    timeout_label = "out of time"
    OPTIONS = {
        "size": Option(9, "side of the square grid, in cells", 5, 25),
        "steps": Option(0, "decision limit; 0 = auto, ceil(size**2 / 2)", 0, 2000),
        "noise": Option(0.0, "probability that a move goes in a random direction", 0.0, 1.0),
    }
    SENSOR_MEANINGS = {
        "bearing": "direction from the agent to the goal, 8 compass sectors of 45 degrees "
                   "clockwise: 1 north (up), 2 north-east, 3 east, 4 "
                   "south-east, 5 south, 6 south-west, 7 west, 8 north-west; 1 on the goal",
        "distance": "Chebyshev distance to the goal, cells: the larger of the column and "
                    "row differences",
        "walls": 'a wall right next to the agent, 4 bits N E S W (leftmost N): "1001" = '
                 'walls north and west, the north-west corner',
        "zone": "where the agent stands, always a leaf: corner, side (on the border), "
                "middle (inside), border-near, inside-near (within 1 of the goal)",
        "time": "decisions taken so far",
    }
    CONTROL_MEANINGS = {
        "move": "one cell north (up), east, south or west, or stay; into the border wall: "
                "no move (with noise, a move may go in a random direction)",
    }

    def setup(self) -> None:
        size = int(self.options["size"])
        steps = int(self.options["steps"]) or auto_steps(size)
        self.size = size
        self.steps = steps
        self.noise = float(self.options["noise"])
        self.sensors = (
            CyclicSensor("bearing", grid(1, 8, 1)),
            LinearSensor("distance", grid(0, size - 1, 1)),
            PatternSensor("walls", 4),
            ZONE_SENSOR,
            LinearSensor("time", grid(0, steps, 1)),
        )
        self.controls = (Control("move", MOVES),)
        self.state_size = STATE_SIZE
        self.max_steps = steps + 2

    def params(self) -> np.ndarray:
        p = np.zeros(N_PARAMS, dtype=np.float64)
        p[P_SIZE] = self.size
        p[P_STEPS] = self.steps
        p[P_NOISE] = self.noise
        p[P_MIN_DIST] = MIN_START_DISTANCE
        return p


# -- calibration ----------------------------------------------------------------------------


@njit(**JIT)
def _random_walk(params, seeds, out_status, out_payoff):
    state = np.zeros(STATE_SIZE, dtype=np.float64)
    readings = np.zeros(5, dtype=np.int64)
    action = np.zeros(1, dtype=np.int64)
    for e in range(seeds.shape[0]):
        rng = seeds[e]
        world_reset(params, state, rng)
        status = RUNNING
        while status == RUNNING:
            world_sense(params, state, rng, readings)
            action[0] = _rand_int(rng, 5)
            status = world_step(params, state, action, rng)
        out_status[e] = status
        out_payoff[e] = world_payoff(params, state, status)


def calibrate(size: int = 9, steps: int = 0, noise: float = 0.0, episodes: int = 20000,
              seed: int = 0) -> tuple[float, float]:
    """Success rate and mean payoff of the uniform random walk (a plan with no rules)."""
    from samuel.cps.rng import episode_seeds, episode_states

    dom = ReachDomain(size=size, steps=steps, noise=noise)
    states = episode_states(episode_seeds(seed, 0, 0, episodes))
    status = np.zeros(episodes, dtype=np.int64)
    payoff = np.zeros(episodes, dtype=np.float64)
    _random_walk(dom.params(), states, status, payoff)
    return float((status == SUCCESS).mean()), float(payoff.mean())


if __name__ == "__main__":  # pragma: no cover
    for _size in (5, 7, 9, 13, 17, 25):
        _rate, _mean = calibrate(_size)
        print(f"size {_size:2d} steps {auto_steps(_size):3d}: "
              f"random-walk success {_rate:.3f}, mean payoff {_mean:.3f}")
