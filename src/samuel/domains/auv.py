"""AUV: steer an underwater vehicle through a mine field to a rendezvous point (paper 2.1).

Description
    A 2-D autonomous underwater vehicle starts centred in front of a random mine field and
    must reach a stationary rendezvous point on the far side without hitting a mine and
    before its fuel (time) runs out. Each decision it sets a turning rate and a speed; it
    senses its last turn, the time, range and bearing to the goal, its speed and seven
    active sonar cells.

    Coordinates: ``x`` to the right (east), ``y`` up the field (north); the AUV starts at
    the origin heading up the field (+y). Headings are degrees counter-clockwise from +x
    (90 = up the field). Bearings and sonar angles are measured clockwise from the heading,
    as on a clock face.

    Turn sign: a POSITIVE ``turn`` turns the AUV counter-clockwise, to its LEFT; a negative
    turn turns it to the right. This is what makes the paper's initial rules sensible: the
    goal on the right (bearing 2..6) gives ``turn -30`` (turn right, towards it), the goal
    on the left (bearing 6..10) gives ``turn 30``, and an object dead ahead gives ``turn 30``
    (swerve left).

    The mine field is a band across the field, ``field_w`` = 128 units wide, and it repeats
    sideways: the world is an endless strip of copies of that one tile holding ``mines``
    mines (the AUV's ``x`` is not folded, the mines' are, both for sonar and for collision).
    So there is no way round the band, and ``mines`` sets the density of the field, which is
    what the paper's "density of 25 mines" says.

Sensors (in this order; a reading is the index of its value)
    ====  =========  ======  =========================================================
    #     name       kind    values
    ====  =========  ======  =========================================================
    0     last-turn  linear  -60..60 step 10 (13): the heading change over the last
                             decision step, in degrees, positive = to the left. A
                             decision is two simulation ticks and ``turn`` is the
                             change per tick, so the reading is exactly 2 x the last
                             ``turn`` setting (turn -30 -> -60); 0 at the start. Its
                             index equals the index of the last turn setting.
    1     time       linear  0..steps step 1: decisions taken so far (the fuel used).
    2     range      linear  0..1500 step 100 (16): estimated distance to the goal,
                             nearest bin, capped at 1500.
    3     bearing    cyclic  1..12 (clock): the estimated direction of the goal, 12 =
                             dead ahead (within +-15 degrees), 3 = to the right, 6 =
                             behind, 9 = to the left; index = value - 1.
    4     speed      linear  0..40 step 5 (9): the current speed (the last ``speed``
                             setting; 20 at the start).
    5-11  asonar1..  linear  0..200 step 10 (21) plus "nothing sensed" (index 21, INF in
          asonar7            rules): the range to the nearest mine seen by the cell.
                             Seven cells of 10 degrees cover 70 degrees ahead:
                             ``asonar1`` is the leftmost (-35..-25 degrees), ``asonar4``
                             the centre (-5..5), ``asonar7`` the rightmost (25..35).
                             A cell sees a mine when the mine's disc (collision
                             radius) overlaps the cell's sector within sonar range; the
                             reported range is that of the mine's centre, so a mine on
                             the heading line at distance d reads d in ``asonar4``.
    ====  =========  ======  =========================================================

    Noise (all scaled by the ``noise`` option; 0 gives exact sensors):

    - the goal position is known with a gaussian error (sd ``goal_sd`` per axis, drawn
      once per episode) and the AUV's own position with a fresh gaussian error each
      decision (sd ``pos_sd`` per axis); range and bearing come from these estimates;
    - each sonar return (a mine in a cell) is missed with probability ``miss``, and its
      range has gaussian noise (sd ``sonar_sd``); a return whose noisy range exceeds 200
      is not reported;
    - each cell, each decision, reads a ghost object with probability ``ghost``, at a
      range uniform in 0..200 (the cell reports the nearer of ghost and real returns).

Controls
    ``turn``: -30..30 step 5 (13), degrees of heading change per tick, positive = left.
    ``speed``: 0..40 step 5 (9), units moved per decision (half of it in each tick;
    ``speed_scale`` 1). Both take effect at once; the AUV can stop, and turns on the
    spot at speed 0.

Payoff
    1.0 on success; otherwise 50 / (50 + range), the TRUE range to the goal where the AUV
    was lost (where it touched the mine, or where it was when the time ran out): always
    below 0.5.

Starting state
    AUV at (0, 0), heading 90 (up the field), speed 20, last turn 0, time 0. Mines uniform
    in the tile x in [-64, 64), y in [100, 1400]. Goal uniform in x in [-65, 65], y
    in [1430, 1490] (so 1430..1492 from the start, within the range sensor's 1500;
    redrawn if farther than 1500, which this geometry never is), beyond the band.

Episode end
    Each decision is two ticks; in each tick the mines drift (option ``drift``: each
    moves drift/2 in a fresh random direction), then the heading changes by ``turn`` and
    the AUV moves ``speed``/2 along the new heading. The segment it moves along is checked
    against every mine (collision radius 10) and the goal (radius 50), so a fast AUV
    never jumps over a mine; the first contact along the segment ends the episode there:

    - SUCCESS (1): within 50 units of the goal;
    - FAILURE (2): within 10 units of a mine's centre (a drifting mine that moves onto a
      stopped AUV counts);
    - TIMEOUT (3): ``time`` reaches ``steps`` = 160 decisions (fuel). ``max_steps`` is
      ``steps + 2`` so the runner's own cap never bites first.

Arguments (``--set KEY=VALUE``)
    ``mines`` (int, 25, 0..500): mines per field tile (the paper's 25; 50 doubles the
              density). ``state_size`` grows with it.
    ``drift`` (float, 0.0, 0..50): the mines' random-walk speed, units per decision,
              the unit of the AUV's ``speed``: each tick each mine moves drift/2 in a
              fresh uniformly random direction (the paper's "drifting mines" are 7, a
              mine as fast as the AUV at speed 7).
    ``noise`` (float, 1.0, 0..5): scale of every noise level below (sds and
              probabilities); 0 = exact sensors (used by tests).

Parameters chosen (SPEC leaves them open; ``CHOSEN``)
    ``field_w`` 128, ``band_y0`` 100, ``band_y1`` 1400, ``radius`` 10, ``steps`` 160,
    ``speed_scale`` 1 (speed = units per decision), ``drift_ticks`` 1 (drift per tick)
    and the noise levels were calibrated together (see Calibration). Why these values:

    - collision radius 10: SPEC's "about 10 units" (combined size of AUV and mine);
    - rendezvous radius 50, sonar range 200, range 0..1500: the paper;
    - speed = units per decision (40 units a decision at speed 40, so the sonar's 200
      is 5 decisions at full speed): the paper's units are arbitrary, and this is the
      plain reading of "speed ... between 0 and 40". It makes the mines' "speed of
      seven units" the AUV's own unit: a drifting mine moves as far in a decision as the
      AUV at speed 7. (Until 2026-12-18 speed was units per tick, 80 units a decision
      at speed 40, with the drift still 7 units a decision: mines at half the AUV's
      speed 7. That world, 145 wide and 80 decisions, gave the initial rules 10.6 / 0.4
      / 8.9 / 0.1 % in the four conditions below; this one gives 7 to 10 / 0 / 4 / 0,
      nearer the paper's 8 / 1 / 1 / 0. docs/learning.md, "Speed in units per
      decision", has the measurements of both.);
    - band 100..1400: "a few hundred units ahead" is not possible as deep as this, but
      the initial rules' success depends on how many mines lie across their path, and a
      deep band lets the density be lower for the same 8-10 %; the goal stays 30..90
      beyond the band and inside the range sensor's 1500;
    - tile width 128 (repeating): brings the initial rules to 8.6 % over the 4,000
      episodes of ``calibrate(1000, seed=S)``, S = 0..3 (6.8, 9.8, 8.9, 8.9 %; width 125:
      6.9 %, 130: 11.0 %) with the band above. Repeating it sideways keeps learned plans
      from simply going round a narrow band;
    - goal 1430..1490 up the field, x within [-65, 65]: always beyond the band, at most
      1492 away, inside the range sensor's 1500;
    - steps 160: a direct course at middle speed (20 units a decision) needs at most 75
      decisions, so there is 113 % room to spare; careful plans crawl near mines and use
      it (the reference plan times out in 13 % of the 50-mine episodes);
    - two ticks per decision, ``turn`` per tick: gives ``last-turn`` its -60..60 range;
    - start speed 20 (middle speed): only the ``speed`` sensor's first reading;
    - sonar: a cell sees a mine whose disc overlaps its 10-degree sector, so the centre
      cell alone sees every mine on the heading line, at any range; range = centre's;
    - ``pos_sd`` 10 (fresh each decision), ``goal_sd`` 10 (per episode): the goal is
      found reliably (error well inside the 50-unit rendezvous radius), bearings flicker
      near the goal;
    - ``sonar_sd`` 5 (half a sonar bin), ``miss`` 0.05, ``ghost`` 0.01: "a small
      probability" of missing a mine and of a ghost; a mine is missed for a whole step
      only if every cell that covers it misses. More noise lowers every plan and hardly
      moves the initial rules (in the world of speed per tick, at 180..200 wide tiles,
      ghost 0.05, miss 0.15 or pos_sd 30 changed them by at most 3 points), so the
      noise stays small and the field does the calibrating;
    - drift: "random walks at a speed of seven units" = 7 units per decision step (the
      AUV's speed unit), in a fresh random direction every tick (3.5 units a tick). A
      fresh direction only once a decision (7 units at once) is also a reading; it is
      harsher (rms displacement 7 instead of 4.9 per decision): an earlier reference
      plan fell from 57 % to 40 % at 25 drifting mines in an older geometry.

Calibration
    ``python -m samuel.domains.auv`` (``calibrate()``: 1000 episodes per row, seeds
    ``episode_seeds(0, 0, 0, 1000)``, frozen strengths, 25 mines unless said):

    ==============  ===========  =======  ======  ======  ======
    plan            condition    success  mine    fuel    payoff
    ==============  ===========  =======  ======  ======  ======
    initial rules   25 mines       0.068   0.932   0.000   0.125
    initial rules   50 mines       0.000   1.000   0.000   0.041
    initial rules   25 drifting    0.039   0.961   0.000   0.094
    initial rules   50 drifting    0.000   1.000   0.000   0.040
    random walk     25 mines       0.000   0.768   0.232   0.035
    random walk     50 mines       0.000   0.781   0.219   0.034
    random walk     25 drifting    0.000   0.779   0.221   0.035
    random walk     50 drifting    0.000   0.813   0.187   0.035
    reference plan  25 mines       0.989   0.003   0.008   0.990
    reference plan  50 mines       0.761   0.109   0.130   0.790
    reference plan  25 drifting    0.774   0.225   0.001   0.792
    reference plan  50 drifting    0.238   0.712   0.050   0.296
    ==============  ===========  =======  ======  ======  ======

    ("mine" = collision, "fuel" = time-out; "drifting" = ``drift=7``.) Over other seeds
    (1, 2, 3) the initial rules score 9.8, 8.9 and 8.9 % at 25 mines and the reference
    plan 98.2, 98.5 and 98.6 %; the random walk never succeeds (it dithers near the
    start: the goal is ~1450 away).

    Paper (Table 1): initial rules 8 % / 1 % (50 mines) / 1 % (25 drifting) / 0 % (50
    drifting); learned 96 / 46 / 91 / 41 %. The initial rules die on mines (about 93 % of
    episodes): they only look at the centre cell, swerve 60 degrees per decision (left only)
    into water the sonar has not seen, and fly at random speed. The random walk never gets
    near the goal. ``REFERENCE_PLAN`` (``plans/auv_reference.plan``: gentle turns away from
    the nearer side, slow near mines, fast in clear water; rule strengths fix the
    priorities; thresholds, turns and speeds hill-climbed over all four conditions, again in
    this world on 600 episodes of each, ``python bench/hill_reference.py --table1 --episodes
    600``; before, 0.956 / 0.603 / 0.733 / 0.176 here) shows what a reactive plan can reach.
    It is NOT up to the paper's learned plan under drift (hill-climbed among drifting mines
    alone it makes 0.83 there, docs/learning.md): at the density where the initial rules
    make ~8 %, a plan must crawl close past mines, and a random-walking mine closes that
    margin. Lower densities (wider tiles) let a plan keep 95 % with 25 drifting mines
    (measured in a world before speed per tick: tile 200, 98.5 / 78 / 95 / 54 %) but the
    initial rules then succeed 39 %, and none of sonar noise, ghosts, misses, position noise
    or speed per decision pulls them back to 8 % without pulling good plans down as much.
    Nor does a shorter time limit: the initial rules reach the goal quickly or die on a
    mine, so they kept 37 to 38 % at tile 200 with 60 or 50 decisions, while the reference
    plan fell from 95 to 94 and 77 % (500 episodes, ``calibrate(500, cfg={"speed_scale": 2,
    "field_w": 200, "steps": 60})``).

State layout (float64[11 + 2 * mines])
    ``[x, y, heading, speed, last_turn, time, gx, gy, gex, gey, n_mines, m1x, m1y, ...]``:
    AUV position, heading (degrees CCW from +x), speed, heading change over the last
    decision, decisions taken, true goal, estimated goal (per-episode error), number of
    mines, then the mines' centres (``S_MINES + 2 i``, ``+1``). Mine x is folded into the
    tile only where it is used, so drifting mines may leave [-64, 64).

Params layout (float64[22])
    ``[mines, drift, steps, noise, radius, goal_radius, sonar_range, pos_sd, goal_sd,
    sonar_sd, miss, ghost, field_w, band_y0, band_y1, goal_w, goal_y0, goal_y1,
    max_range, start_speed, speed_scale, drift_ticks]`` (``P_*`` constants).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numba import njit

from samuel.cps.jit import JIT
from samuel.cps.rng import normal as _rand_normal
from samuel.cps.rng import uniform as _rand_uniform
from samuel.cps.trace import FAILURE, RUNNING, SUCCESS, TIMEOUT
from samuel.domains.base import Domain, Option
from samuel.lang.sensors import Control, CyclicSensor, LinearSensor, grid

# -- fixed layout ---------------------------------------------------------------------------

(P_MINES, P_DRIFT, P_STEPS, P_NOISE, P_RADIUS, P_GOAL_RADIUS, P_SONAR_RANGE, P_POS_SD,
 P_GOAL_SD, P_SONAR_SD, P_MISS, P_GHOST, P_FIELD_W, P_BAND_Y0, P_BAND_Y1, P_GOAL_W,
 P_GOAL_Y0, P_GOAL_Y1, P_MAX_RANGE, P_START_SPEED, P_SPEED_SCALE, P_DRIFT_TICKS) = range(22)
N_PARAMS = 22

(S_X, S_Y, S_HEADING, S_SPEED, S_LAST_TURN, S_TIME, S_GX, S_GY, S_GEX, S_GEY,
 S_N_MINES) = range(11)
S_MINES = 11
"""Mine ``i`` is at ``state[S_MINES + 2 i]`` (x), ``state[S_MINES + 2 i + 1]`` (y)."""

SENSOR_NAMES = ("last-turn", "time", "range", "bearing", "speed", "asonar1", "asonar2",
                "asonar3", "asonar4", "asonar5", "asonar6", "asonar7")
R_LAST_TURN, R_TIME, R_RANGE, R_BEARING, R_SPEED, R_SONAR = 0, 1, 2, 3, 4, 5
"""Reading indices; sonar cell k (1..7) is ``R_SONAR + k - 1``."""

N_CELLS = 7
CELL_DEG = 10.0
# world_sense's cone tests (the cells span 35 degrees either side of the heading): the
# forward test's bound sits a little below cos(35 + 30 degrees) = 0.4226, so rounding
# never skips a mine that enters a cell
COS_65 = math.cos(math.radians(0.5 * N_CELLS * CELL_DEG + 30.0)) - 0.002
COS_35 = math.cos(math.radians(0.5 * N_CELLS * CELL_DEG))
SIN_35 = math.sin(math.radians(0.5 * N_CELLS * CELL_DEG))
SONAR_BINS = 21
"""Sonar values 0, 10, ..., 200 are indices 0..20; index 21 is "nothing sensed" (INF)."""
SONAR_NONE = SONAR_BINS
RANGE_BINS = 16
TICKS = 2
"""Simulation ticks per decision step; ``turn`` is the heading change per tick."""

TURN_SETTINGS = grid(-30, 30, 5)
SPEED_SETTINGS = grid(0, 40, 5)

# -- chosen parameters (see the docstring's "Parameters chosen") ------------------------------

CHOSEN: dict[str, float] = {
    "steps": 160,  # decision (fuel) limit
    "radius": 10.0,  # collision radius of a mine (SPEC: about 10)
    "goal_radius": 50.0,  # rendezvous radius (paper)
    "sonar_range": 200.0,  # sonar maximum range (paper: 0..200)
    "pos_sd": 10.0,  # per-axis sd of the AUV's own position estimate, fresh each decision
    "goal_sd": 10.0,  # per-axis sd of the goal position estimate, drawn once per episode
    "sonar_sd": 5.0,  # sd of a sonar return's range
    "miss": 0.05,  # probability that a cell misses a mine it covers
    "ghost": 0.01,  # probability per cell and decision of a ghost return
    "field_w": 128.0,  # width of the mine-field tile; the field repeats sideways
    "band_y0": 100.0,  # the mine band runs from y0 ...
    "band_y1": 1400.0,  # ... to y1
    "goal_w": 130.0,  # goal x uniform in [-w/2, w/2]
    "goal_y0": 1430.0,  # goal y uniform in [y0, y1]
    "goal_y1": 1490.0,
    "max_range": 1500.0,  # goal within this distance of the start (redrawn otherwise)
    "start_speed": 20.0,  # speed at the start
    "speed_scale": 1.0,  # units moved per decision per unit of speed
    "drift_ticks": 1.0,  # 1: drift/TICKS per tick, fresh direction; 0: one step per decision
}


# -- world model (numba) --------------------------------------------------------------------


@njit(**JIT)
def world_reset(params, state, rng):
    n = int(params[P_MINES])
    state[S_X] = 0.0
    state[S_Y] = 0.0
    state[S_HEADING] = 90.0
    state[S_SPEED] = params[P_START_SPEED]
    state[S_LAST_TURN] = 0.0
    state[S_TIME] = 0.0
    while True:
        gx = (_rand_uniform(rng) - 0.5) * params[P_GOAL_W]
        gy = params[P_GOAL_Y0] + _rand_uniform(rng) * (params[P_GOAL_Y1] - params[P_GOAL_Y0])
        if gx * gx + gy * gy <= params[P_MAX_RANGE] ** 2:
            break
    state[S_GX] = gx
    state[S_GY] = gy
    sd = params[P_GOAL_SD] * params[P_NOISE]
    state[S_GEX] = gx
    state[S_GEY] = gy
    if sd > 0.0:
        state[S_GEX] += sd * _rand_normal(rng)
        state[S_GEY] += sd * _rand_normal(rng)
    state[S_N_MINES] = n
    w = params[P_FIELD_W]
    y0 = params[P_BAND_Y0]
    depth = params[P_BAND_Y1] - y0
    for i in range(n):
        state[S_MINES + 2 * i] = (_rand_uniform(rng) - 0.5) * w
        state[S_MINES + 2 * i + 1] = y0 + _rand_uniform(rng) * depth


@njit(**JIT)
def _clockwise(heading, dx, dy):
    """Direction of (dx, dy) seen from ``heading``: degrees clockwise, in [-180, 180)."""
    rel = heading - math.degrees(math.atan2(dy, dx))
    return (rel + 180.0) % 360.0 - 180.0


@njit(**JIT)
def _wrap(dx, w):
    """``dx`` folded into [-w/2, w/2): the mine field repeats sideways every ``w``."""
    return (dx + 0.5 * w) % w - 0.5 * w


@njit(**JIT)
def _sonar_return(best, rng, rel, d, radius, ssd, miss, smax):
    """Enter a mine at direction ``rel`` (clockwise), distance ``d`` into the cells it covers."""
    half = 0.5 * N_CELLS * CELL_DEG
    hw = math.degrees(math.asin(min(1.0, radius / d))) if d > 0.0 else 90.0
    if rel + hw < -half or rel - hw >= half:
        return
    c0 = max(0, int(math.floor((rel - hw + half) / CELL_DEG)))
    c1 = min(N_CELLS - 1, int(math.floor((rel + hw + half) / CELL_DEG)))
    for c in range(c0, c1 + 1):
        if miss > 0.0 and _rand_uniform(rng) < miss:
            continue
        dn = d
        if ssd > 0.0:
            dn += ssd * _rand_normal(rng)
        if dn <= smax and dn < best[c]:
            best[c] = dn


@njit(**JIT)
def world_sense(params, state, rng, readings):
    noise = params[P_NOISE]
    x = state[S_X]
    y = state[S_Y]
    h = state[S_HEADING]
    readings[R_LAST_TURN] = min(max(int(round(state[S_LAST_TURN] / 10.0)) + 6, 0), 12)
    readings[R_TIME] = min(int(state[S_TIME]), int(params[P_STEPS]))
    readings[R_SPEED] = min(max(int(round(state[S_SPEED] / 5.0)), 0), 8)
    # range and bearing, from the estimated positions of AUV and goal
    sd = params[P_POS_SD] * noise
    ex = x
    ey = y
    if sd > 0.0:
        ex += sd * _rand_normal(rng)
        ey += sd * _rand_normal(rng)
    dx = state[S_GEX] - ex
    dy = state[S_GEY] - ey
    dist = math.sqrt(dx * dx + dy * dy)
    readings[R_RANGE] = min(int(dist / 100.0 + 0.5), RANGE_BINS - 1)
    sector = 0
    if dist > 0.0:
        sector = int(math.floor((_clockwise(h, dx, dy) + 15.0) / 30.0)) % 12
    readings[R_BEARING] = 11 if sector == 0 else sector - 1
    # sonar
    best = np.full(N_CELLS, np.inf)
    smax = params[P_SONAR_RANGE]
    radius = params[P_RADIUS]
    ssd = params[P_SONAR_SD] * noise
    miss = params[P_MISS] * noise
    ghost = params[P_GHOST] * noise
    reach = smax + 4.0 * ssd + radius
    w = params[P_FIELD_W]
    images = int(math.ceil(reach / w))
    n = int(state[S_N_MINES])
    # Cheap tests skip the mines that enter no cell before their angles are computed (no
    # random draws are lost). A mine at d > 2 radii subtends hw < 30 degrees and enters a
    # cell (35 degrees either side of the heading) only if its angle off the heading is
    # under 35 + hw: so within 65 degrees (forward part over cos 65 = 0.4226 of d), and
    # no farther than a radius from the cone's edge on its side (d sin(angle - 35)).
    edge = radius + 0.01
    ch = math.cos(math.radians(h))
    sh = math.sin(math.radians(h))
    for i in range(n):
        my = state[S_MINES + 2 * i + 1] - y
        if abs(my) > reach:
            continue
        mx0 = _wrap(state[S_MINES + 2 * i] - x, w)
        for k in range(-images, images + 1):
            mx = mx0 + k * w
            if abs(mx) > reach:
                continue
            d = math.sqrt(mx * mx + my * my)
            if d > reach:
                continue
            if d > 2.0 * radius:
                fwd = mx * ch + my * sh
                if fwd < COS_65 * d or abs(my * ch - mx * sh) * COS_35 - fwd * SIN_35 > edge:
                    continue
            _sonar_return(best, rng, _clockwise(h, mx, my), d, radius, ssd, miss, smax)
    for c in range(N_CELLS):
        if ghost > 0.0 and _rand_uniform(rng) < ghost:
            dg = _rand_uniform(rng) * smax
            if dg < best[c]:
                best[c] = dg
        if best[c] == np.inf:
            readings[R_SONAR + c] = SONAR_NONE
        else:
            readings[R_SONAR + c] = min(int(max(best[c], 0.0) / 10.0 + 0.5), SONAR_BINS - 1)


@njit(**JIT)
def _first_contact(x0, y0, vx, vy, cx, cy, r):
    """Smallest t in [0, 1] with |(x0, y0) + t (vx, vy) - (cx, cy)| <= r, else 2.0."""
    fx = x0 - cx
    fy = y0 - cy
    c = fx * fx + fy * fy - r * r
    if c <= 0.0:
        return 0.0
    a = vx * vx + vy * vy
    b = fx * vx + fy * vy
    if a <= 0.0 or b >= 0.0:
        return 2.0
    disc = b * b - a * c
    if disc < 0.0:
        return 2.0
    t = (-b - math.sqrt(disc)) / a
    return t if t <= 1.0 else 2.0


@njit(**JIT)
def _drift(state, n, dist, rng):
    """Every mine moves ``dist`` in a fresh uniformly random direction."""
    for i in range(n):
        a = 2.0 * math.pi * _rand_uniform(rng)
        state[S_MINES + 2 * i] += dist * math.cos(a)
        state[S_MINES + 2 * i + 1] += dist * math.sin(a)


@njit(**JIT)
def world_step(params, state, action, rng):
    turn = -30.0 + 5.0 * action[0]
    speed = 5.0 * action[1]
    n = int(state[S_N_MINES])
    drift = params[P_DRIFT]
    per_tick = params[P_DRIFT_TICKS] > 0.0
    if drift > 0.0 and not per_tick:
        _drift(state, n, drift, rng)
    r = params[P_RADIUS]
    w = params[P_FIELD_W]
    rg = params[P_GOAL_RADIUS]
    gx = state[S_GX]
    gy = state[S_GY]
    x = state[S_X]
    y = state[S_Y]
    h0 = state[S_HEADING]
    h = h0
    step = speed * params[P_SPEED_SCALE] / TICKS
    status = RUNNING
    for _tick in range(TICKS):
        if drift > 0.0 and per_tick:
            _drift(state, n, drift / TICKS, rng)
        h += turn
        rad = math.radians(h)
        vx = step * math.cos(rad)
        vy = step * math.sin(rad)
        t_hit = 2.0
        # only mines within reach of this tick's segment can be touched: a margin of one
        # unit beyond the radius skips just those _first_contact would miss anyway
        near = r + 1.0
        y_lo = min(y, y + vy) - near
        y_hi = max(y, y + vy) + near
        x_lo = min(0.0, vx) - near
        x_hi = max(0.0, vx) + near
        for i in range(n):
            cy = state[S_MINES + 2 * i + 1]
            if cy < y_lo or cy > y_hi:
                continue
            dx = _wrap(state[S_MINES + 2 * i] - x, w)
            cx = x + dx
            for k in range(-1, 2):
                ox = dx + k * w
                if ox < x_lo or ox > x_hi:
                    continue
                t = _first_contact(x, y, vx, vy, cx + k * w, cy, r)
                if t < t_hit:
                    t_hit = t
        t_goal = _first_contact(x, y, vx, vy, gx, gy, rg)
        if t_goal <= 1.0 and t_goal <= t_hit:
            x += t_goal * vx
            y += t_goal * vy
            status = SUCCESS
            break
        if t_hit <= 1.0:
            x += t_hit * vx
            y += t_hit * vy
            status = FAILURE
            break
        x += vx
        y += vy
    state[S_X] = x
    state[S_Y] = y
    state[S_HEADING] = (h + 180.0) % 360.0 - 180.0
    state[S_SPEED] = speed
    state[S_LAST_TURN] = h - h0
    state[S_TIME] += 1.0
    if status == RUNNING and state[S_TIME] >= params[P_STEPS]:
        status = TIMEOUT
    return status


@njit(**JIT)
def world_payoff(params, state, status):
    if status == SUCCESS:
        return 1.0
    dx = state[S_GX] - state[S_X]
    dy = state[S_GY] - state[S_Y]
    return 50.0 / (50.0 + math.sqrt(dx * dx + dy * dy))


# -- the domain -----------------------------------------------------------------------------


class AUVDomain(Domain):
    __doc__ = __doc__

    name = "auv"
    summary = "steer an AUV through a mine field to a rendezvous point (paper section 2.1)"
    world_module = "samuel.domains.auv"
    payoff_range = (0.0, 1.0)
    success_label = "rendezvous"
    failure_label = "hit a mine"
    timeout_label = "out of fuel"
    initial_plan = "auv_initial.plan"
    learn_defaults = {"specialize_sensors": 0.02, "blame_decay": 0.3}  # docs/learning.md
    OPTIONS = {
        "mines": Option(25, "mines per field tile (the paper's density: 25; 50 doubles it)",
                        0, 500),
        "drift": Option(0.0, "each mine's random-walk step per decision (paper: 7)", 0.0, 50.0),
        "noise": Option(1.0, "scale of every sensor noise level (0 = exact sensors)", 0.0, 5.0),
    }
    SENSOR_MEANINGS = {
        "last-turn": "heading change over the last decision, degrees (2 x the last turn "
                     "setting): + = left (counter-clockwise), - = right; 0 at the start",
        "time": "decisions taken so far (the fuel used)",
        "range": "estimated distance to the rendezvous point, nearest 100, capped at 1500",
        "bearing": "direction of the rendezvous point on a clock face: 12 dead ahead "
                   "(within +-15 degrees), 3 right, 6 behind, 9 left",
        "speed": "the AUV's speed: its last speed setting (20 at the start)",
        **{f"asonar{k}": f"range to the nearest mine in sonar cell {k} of 7, "
                         f"{-35 + 10 * (k - 1):+d} .. {-25 + 10 * (k - 1):+d} degrees off "
                         f"the nose, - = left (asonar1 leftmost, asonar7 rightmost); INF: "
                         f"nothing within 200"
           for k in range(1, N_CELLS + 1)},
    }
    CONTROL_MEANINGS = {
        "turn": "heading change per tick, degrees (a decision is 2 ticks): + = left "
                "(counter-clockwise), - = right",
        "speed": "units moved per decision, at once; 0 stops (the AUV then turns on the "
                 "spot)",
    }

    def __init__(self, cfg: dict[str, float] | None = None, **options) -> None:
        """``cfg`` overrides entries of ``CHOSEN`` (calibration experiments only)."""
        unknown = set(cfg or {}) - set(CHOSEN)
        if unknown:
            raise KeyError(f"unknown AUV parameters: {sorted(unknown)}")
        self.cfg = {**CHOSEN, **(cfg or {})}
        super().__init__(**options)

    def setup(self) -> None:
        self.mines = int(self.options["mines"])
        self.drift = float(self.options["drift"])
        self.noise = float(self.options["noise"])
        self.steps = int(self.cfg["steps"])
        sonar = grid(0, 200, 10)
        self.sensors = (
            LinearSensor("last-turn", grid(-60, 60, 10)),
            LinearSensor("time", grid(0, self.steps, 1)),
            LinearSensor("range", grid(0, 1500, 100)),
            CyclicSensor("bearing", grid(1, 12, 1)),
            LinearSensor("speed", grid(0, 40, 5)),
        ) + tuple(LinearSensor(f"asonar{k}", sonar, none_value=True)
                  for k in range(1, N_CELLS + 1))
        self.controls = (Control("turn", TURN_SETTINGS), Control("speed", SPEED_SETTINGS))
        self.state_size = S_MINES + 2 * self.mines
        self.max_steps = self.steps + 2

    def params(self) -> np.ndarray:
        c = self.cfg
        p = np.zeros(N_PARAMS, dtype=np.float64)
        p[P_MINES] = self.mines
        p[P_DRIFT] = self.drift
        p[P_STEPS] = self.steps
        p[P_NOISE] = self.noise
        p[P_RADIUS] = c["radius"]
        p[P_GOAL_RADIUS] = c["goal_radius"]
        p[P_SONAR_RANGE] = c["sonar_range"]
        p[P_POS_SD] = c["pos_sd"]
        p[P_GOAL_SD] = c["goal_sd"]
        p[P_SONAR_SD] = c["sonar_sd"]
        p[P_MISS] = c["miss"]
        p[P_GHOST] = c["ghost"]
        p[P_FIELD_W] = c["field_w"]
        p[P_BAND_Y0] = c["band_y0"]
        p[P_BAND_Y1] = c["band_y1"]
        p[P_GOAL_W] = c["goal_w"]
        p[P_GOAL_Y0] = c["goal_y0"]
        p[P_GOAL_Y1] = c["goal_y1"]
        p[P_MAX_RANGE] = c["max_range"]
        p[P_START_SPEED] = c["start_speed"]
        p[P_SPEED_SCALE] = c["speed_scale"]
        p[P_DRIFT_TICKS] = c["drift_ticks"]
        return p


# -- calibration ----------------------------------------------------------------------------

REFERENCE_PLAN_PATH = Path(__file__).resolve().parent.parent / "plans" / "auv_reference.plan"
REFERENCE_PLAN = REFERENCE_PLAN_PATH.read_text()
"""A hand-written plan for comparison (``auv_reference.plan``, not an initial plan): see
Calibration."""

CONDITIONS: tuple[tuple[str, dict[str, float]], ...] = (
    ("25 mines", {}),
    ("50 mines", {"mines": 50}),
    ("25 drifting", {"drift": 7.0}),
    ("50 drifting", {"mines": 50, "drift": 7.0}),
)


def calibrate(episodes: int = 1000, seed: int = 0, cfg: dict[str, float] | None = None,
              conditions=CONDITIONS) -> list[dict]:
    """Success, collision and time-out rates and mean payoff of the calibration plans.

    Rows for the paper's initial rules, the random walk (the maximally general rule alone)
    and ``REFERENCE_PLAN``, each under ``conditions``; episodes seeded by
    ``episode_seeds(seed, 0, 0, episodes)``, strengths frozen.
    """
    from samuel.cps.evaluate import evaluate
    from samuel.cps.rng import episode_seeds
    from samuel.lang.parse import load_plan, parse_plan
    from samuel.lang.rule import Plan, general_rule

    seeds = episode_seeds(seed, 0, 0, episodes)[None]
    rows = []
    for label, opts in conditions:
        dom = AUVDomain(cfg=cfg, **opts)
        path = dom.initial_plan_path()
        assert path is not None
        plans = {
            "initial rules": load_plan(path, dom, initial_mean=0.5),
            "random walk": Plan([general_rule(["turn", "speed"])]),
            "reference plan": parse_plan(REFERENCE_PLAN, dom, filename="<REFERENCE_PLAN>"),
        }
        for name, plan in plans.items():
            tr = evaluate(dom, [plan], seeds, learn=False, record=False)[0]
            rows.append({
                "plan": name, "condition": label,
                "success": float((tr.status == SUCCESS).mean()),
                "collision": float((tr.status == FAILURE).mean()),
                "timeout": float((tr.status == TIMEOUT).mean()),
                "payoff": float(tr.payoffs.mean()),
            })
    return rows


def format_table(rows: list[dict]) -> str:
    lines = [f"{'plan':<15} {'condition':<12} {'success':>7} {'mine':>6} {'fuel':>6} "
             f"{'payoff':>6}"]
    for r in rows:
        lines.append(f"{r['plan']:<15} {r['condition']:<12} {r['success']:7.3f} "
                     f"{r['collision']:6.3f} {r['timeout']:6.3f} {r['payoff']:6.3f}")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    print(format_table(calibrate()))
