"""The yardstick of the speed issue: a bare compiled decision loop, with none of samuel in it.

It does what the issue's reference loop does and no more: an AUV among 25 mines senses
seven 10-degree sonar cells (nearest mine within 200, no noise), reads 13 sensors, scores
64 rules (a rule's score is the number of its 13 ranges that hold), takes the actions of
the best-scoring rule (ties to the stronger), moves, and ends on a mine, the goal or the
time limit. Timed in the same run as samuel's whole loop, it turns that figure into a share
of what a plain numba loop does on the machine at that hour (``samuel bench``'s
``bare_loop``), which a noisy shared machine cannot blur: both move together.

What samuel's loop does beyond it: gaussian noise, misses and ghosts on every sensor, bids
per setting for two controls, random tie-breaks, the step log, profit-sharing credit,
and segment-against-disc collision tests. Like samuel's, its mine field (128 wide)
repeats sideways, so episodes end as often on mines as samuel's do.
"""

from __future__ import annotations

import math
import statistics
import time
from typing import Any

import numpy as np
from numba import njit

N_MINES = 25
FIELD_W = 128.0
"""Width of the mine field's tile, which repeats sideways (samuel's AUV: ``field_w``)."""
STEPS = 160
"""The time limit in decisions (samuel's AUV: ``steps``); speed is units per decision."""
_VALUES = np.array([22] * 7 + [16, 12, 9, 13, STEPS + 1, 12], dtype=np.int64)
"""Values per sensor: 7 sonar cells (0..200 step 10, and none), range, bearing, speed,
last turn, time, heading."""


@njit(cache=True, inline="always")
def _across(dx: float) -> float:
    """``dx`` folded into [-FIELD_W/2, FIELD_W/2): the nearest copy of a mine sideways."""
    return (dx + 0.5 * FIELD_W) % FIELD_W - 0.5 * FIELD_W


@njit(cache=True)
def _episodes(n_episodes: int, n_rules: int, seed: int, values: np.ndarray) -> int:
    """Run ``n_episodes`` episodes of one random plan; returns the decision steps taken."""
    np.random.seed(seed)
    n_s = values.shape[0]
    lo = np.zeros((n_rules, n_s), dtype=np.int64)
    hi = np.zeros((n_rules, n_s), dtype=np.int64)
    for r in range(n_rules):
        for s in range(n_s):
            hi[r, s] = values[s] - 1
            if np.random.random() < 0.4:  # the rule names this sensor
                a = np.random.randint(0, values[s])
                b = np.random.randint(0, values[s])
                lo[r, s] = min(a, b)
                hi[r, s] = max(a, b)
    turn = np.random.randint(0, 13, n_rules) * 5.0 - 30.0
    speed = np.random.randint(0, 9, n_rules) * 5.0
    strength = np.random.random(n_rules)
    mines = np.zeros((N_MINES, 2))
    reading = np.zeros(n_s, dtype=np.int64)
    steps = 0
    for _ in range(n_episodes):
        for i in range(N_MINES):
            mines[i, 0] = (np.random.random() - 0.5) * FIELD_W
            mines[i, 1] = 100.0 + np.random.random() * 1300.0
        gx = (np.random.random() - 0.5) * 130.0
        gy = 1430.0 + np.random.random() * 60.0
        x, y, h, v, last = 0.0, 0.0, 90.0, 20.0, 0.0
        for t in range(STEPS):
            for c in range(7):
                reading[c] = 21
            for i in range(N_MINES):
                dx = _across(mines[i, 0] - x)
                dy = mines[i, 1] - y
                d = math.sqrt(dx * dx + dy * dy)
                if d <= 200.0:
                    rel = (h - math.degrees(math.atan2(dy, dx)) + 180.0) % 360.0 - 180.0
                    c = int(math.floor((rel + 35.0) / 10.0))
                    if 0 <= c < 7:
                        reading[c] = min(reading[c], int(d / 10.0 + 0.5))
            dx = gx - x
            dy = gy - y
            dist = math.sqrt(dx * dx + dy * dy)
            rel = (h - math.degrees(math.atan2(dy, dx)) + 360.0) % 360.0
            reading[7] = min(int(dist / 100.0 + 0.5), 15)
            reading[8] = int((rel + 15.0) / 30.0) % 12
            reading[9] = int(v / 5.0)
            reading[10] = int(last / 10.0) + 6
            reading[11] = t
            reading[12] = int((h % 360.0) / 30.0) % 12
            best = 0
            top = -1
            for r in range(n_rules):
                score = 0
                for s in range(n_s):
                    if lo[r, s] <= reading[s] <= hi[r, s]:
                        score += 1
                if score > top or (score == top and strength[r] > strength[best]):
                    top = score
                    best = r
            last = turn[best]
            v = speed[best]
            h += last
            rad = math.radians(h)
            x += v * math.cos(rad)
            y += v * math.sin(rad)
            steps += 1
            if (gx - x) ** 2 + (gy - y) ** 2 <= 2500.0:
                break
            hit = False
            for i in range(N_MINES):
                dx = _across(mines[i, 0] - x)
                if dx * dx + (mines[i, 1] - y) ** 2 <= 100.0:
                    hit = True
            if hit:
                break
    return steps


def bare_rate(n_rules: int = 64, episodes: int = 2000, repeats: int = 5,
              seed: int = 1) -> dict[str, Any]:
    """Median decision steps per second of the bare loop (compiled first, untimed);
    ``mean_episode_steps`` is the last repeat's."""
    _episodes(2, n_rules, seed, _VALUES)
    rates, steps = [], 0
    for k in range(repeats):
        t = time.perf_counter()
        steps = _episodes(episodes, n_rules, seed + k, _VALUES)
        rates.append(steps / (time.perf_counter() - t))
    return {"median": statistics.median(rates), "runs": [round(r) for r in rates],
            "rules": n_rules, "mean_episode_steps": steps / episodes}
