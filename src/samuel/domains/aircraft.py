"""Shared parts of the three aircraft domains (evasion, dogfight, tracking).

Everything here is plain Python: the structured-sensor hierarchies, the binning of a raw
measurement into a hierarchy leaf, and how a binning is packed into a world model's float64
``params`` vector. The compiled world functions live in each domain's own module, so that
numba's per-file cache and the kernel hash of ``samuel.cps.runner`` (which watches the world
module's file) see every change to the code they run; the bin tables travel in ``params``.

Geometry conventions of the three worlds: positions in metres on a flat plane, ``x`` east,
``y`` north; a heading is a compass angle in degrees, 0 = north, 90 = east, clockwise; a
*relative* angle lies in [-180, 180) and is positive to the right (clockwise). A turn
setting is a heading change in degrees per decision step, positive to the right.

The six sensors of the paper's section 3.2, in this order, from the point of view of the
aircraft that senses (the "other" is the missile, the adversary or the prey):

- ``last-turn``: the aircraft's own turn over the last decision step;
- ``time``: decision steps since the episode began;
- ``range``: distance to the other;
- ``bearing``: direction from the aircraft to the other, relative to its own heading;
- ``heading``: the other's heading relative to the aircraft's own heading (where the other
  is going, seen from the aircraft's frame);
- ``speed``: the other's ground speed.

Every reading is a leaf of its hierarchy; inner nodes exist so conditions can generalize.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from samuel.lang.sensors import StructuredSensor

SENSOR_NAMES = ("last-turn", "time", "range", "bearing", "heading", "speed")
R_LAST_TURN, R_TIME, R_RANGE, R_BEARING, R_HEADING, R_SPEED = range(6)

ADAPTIVE_LEARN_DEFAULTS = {"specialize_sensors": 0.5, "baseline_sd": 0.0}
"""``learn_defaults`` of evasion and the dogfight, which learn from adaptive initialization:
SPECIALIZE narrows half the sensors, and only plans above the mean payoff breed. At
generation 50 over 48 fresh seeds, +0.047 (evasion) and +0.022 (dogfight), each of three
sets of 16 up; each setting alone did not hold in evasion (docs/learning.md). Evasion adds
``blame_decay`` 0.3 (+0.035 at generation 50 over 32 seeds); the dogfight lost with it."""

# -- hierarchies ----------------------------------------------------------------------------

TURN_TREE: dict[str, list[str]] = {
    "any-turn": ["turning-left", "gentle", "turning-right"],
    "turning-left": ["hard-left", "soft-left"],
    "gentle": ["soft-left", "straight", "soft-right"],
    "turning-right": ["soft-right", "hard-right"],
}
"""``last-turn``: a DAG, ``soft-left`` and ``soft-right`` are both turning and gentle."""

TIME_TREE: dict[str, list[str]] = {
    "any-time": ["opening", "closing"],
    "opening": ["very-early", "early", "middle"],
    "closing": ["middle", "late", "very-late"],
}
"""``time``: ``middle`` belongs to both halves."""

BEARING_TREE: dict[str, list[str]] = {
    "all-around": ["ahead", "right", "behind", "left"],
    "ahead": ["ahead-left", "directly-ahead", "ahead-right"],
    "right": ["ahead-right", "hard-right", "behind-right"],
    "behind": ["behind-right", "directly-behind", "behind-left"],
    "left": ["behind-left", "hard-left", "ahead-left"],
}
"""``bearing``: eight sectors; each diagonal sector has two parents (ahead and right...)."""

BEARING_SECTORS = ("directly-ahead", "ahead-right", "hard-right", "behind-right",
                   "directly-behind", "behind-left", "hard-left", "ahead-left")
"""The bearing leaves clockwise from dead ahead."""

HEADING_TREE: dict[str, list[str]] = {
    "any-heading": ["with-me", "rightward", "against-me", "leftward"],
    "with-me": ["angled-left", "same-way", "angled-right"],
    "rightward": ["angled-right", "crossing-right", "oncoming-right"],
    "against-me": ["oncoming-right", "opposite-way", "oncoming-left"],
    "leftward": ["oncoming-left", "crossing-left", "angled-left"],
}
"""``heading``: the other's heading minus one's own; ``crossing-right`` = it flies
towards one's right-hand side, ``opposite-way`` = it flies against one's own course."""

HEADING_SECTORS = ("same-way", "angled-right", "crossing-right", "oncoming-right",
                   "opposite-way", "oncoming-left", "crossing-left", "angled-left")
"""The heading leaves clockwise from "same way as me"."""


def scale_tree(root: str, leaves: Sequence[str], groups: dict[str, Sequence[str]]
               ) -> dict[str, list[str]]:
    """A hierarchy over an ordered scale: ``root`` -> the groups -> their leaves."""
    tree = {root: list(groups)}
    for g, kids in groups.items():
        tree[g] = list(kids)
    covered = {k for kids in groups.values() for k in kids}
    assert covered == set(leaves), (covered, leaves)
    return tree


# -- binning ---------------------------------------------------------------------------------


def _g(x: float) -> str:
    """A bin edge as ``samuel domains`` says it: ``300``, ``22.5``, ``5.33``."""
    return f"{round(x, 2):g}"



@dataclass(frozen=True)
class Binning:
    """How a raw measurement becomes a leaf of a structured sensor.

    ``edges`` are increasing; bin ``k`` holds ``edges[k-1] <= x < edges[k]`` (bin 0
    everything below ``edges[0]``, the last bin everything from ``edges[-1]`` up), and
    ``leaves[k]`` is its leaf. For an angle the measurement is first wrapped into
    [-180, 180); a leaf may own two bins (``directly-behind`` owns both ends).
    """

    sensor: StructuredSensor
    edges: tuple[float, ...]
    leaves: tuple[str, ...]

    def __post_init__(self) -> None:
        if len(self.leaves) != len(self.edges) + 1:
            raise ValueError(f"{self.sensor.name}: one leaf per bin")
        if list(self.edges) != sorted(self.edges):
            raise ValueError(f"{self.sensor.name}: edges must increase")
        if set(self.leaves) != set(self.sensor.leaves()):
            raise ValueError(f"{self.sensor.name}: bins must name every leaf and only leaves")

    @property
    def n_bins(self) -> int:
        return len(self.leaves)

    def nodes(self) -> np.ndarray:
        return np.array([self.sensor.index(leaf) for leaf in self.leaves], dtype=np.float64)

    def pack(self) -> np.ndarray:
        """``[n_bins, edges..., node index of each bin...]`` (what the world reads)."""
        return np.concatenate([[float(self.n_bins)], np.asarray(self.edges, float),
                               self.nodes()])

    def leaf(self, x: float) -> str:
        """Python reference of the compiled binning (for tests)."""
        k = int(np.searchsorted(np.asarray(self.edges), x, side="right"))
        return self.leaves[k]

    def angle_leaf(self, a: float) -> str:
        return self.leaf((a + 180.0) % 360.0 - 180.0)

    def bins_text(self, whole: bool = False) -> str:
        """Each leaf with the measurements it takes, as ``samuel domains`` says them:
        ``close < 100, low 100 .. 200, high >= 350`` (``a .. b``: from a, below b); an
        angle's (its rear leaf owns both ends) clockwise from the front leaf,
        ``directly-ahead +-22.5, ..., directly-behind beyond +-157.5``. ``whole``: the
        measurement is a whole number (time), so ``early 2 .. 4`` includes both ends."""
        e = self.edges
        n = self.n_bins

        def span(lo: float | None, hi: float | None) -> str:
            if whole:
                top = None if hi is None else math.ceil(hi) - 1
                if lo is None:
                    return f"0 .. {top}" if top is not None and top > 0 else f"{top}"
                start = math.ceil(lo)
                if top is None:
                    return f"{start}+"
                return f"{start}" if top == start else f"{start} .. {top}"
            if lo is None:
                return f"< {_g(hi)}"
            if hi is None:
                return f">= {_g(lo)}"
            if lo == -hi:
                return f"+-{_g(hi)}"
            return f"{_g(lo)} .. {_g(hi)}"

        spans = [(leaf, None if k == 0 else e[k - 1], None if k == n - 1 else e[k])
                 for k, leaf in enumerate(self.leaves)]
        if n > 2 and self.leaves[0] == self.leaves[-1]:  # an angle: the rear owns both ends
            front = spans[1:-1]
            at = next((i for i, (_, lo, hi) in enumerate(front)
                       if lo is not None and hi is not None and lo <= 0.0 < hi), 0)
            rear = f"beyond +-{_g(e[-1])}" if e[0] == -e[-1] else \
                f"< {_g(e[0])} or >= {_g(e[-1])}"
            parts = [f"{leaf} {span(lo, hi)}" for leaf, lo, hi in front[at:]]
            return ", ".join(parts[:1] + parts[1:] + [f"{self.leaves[0]} {rear}"]
                             + [f"{leaf} {span(lo, hi)}" for leaf, lo, hi in front[:at]])
        return ", ".join(f"{leaf} {span(lo, hi)}" for leaf, lo, hi in spans)


def sector_binning(name: str, tree: dict[str, list[str]], sectors: Sequence[str],
                   half_widths: Sequence[float]) -> Binning:
    """Angle bins, left-right symmetric: ``sectors`` are the n leaves clockwise from the
    front one (centred on 0); ``half_widths`` the n/2 + 1 half-widths of the front sector,
    the right-hand sectors and the rear one (centred on 180), which must tile the circle.
    Sector ``n - i`` mirrors sector ``i``.
    """
    n = len(sectors)
    assert n % 2 == 0 and len(half_widths) == n // 2 + 1
    right = [float(half_widths[0])]
    for i in range(1, n // 2):
        right.append(right[-1] + 2.0 * half_widths[i])
    if abs(right[-1] + half_widths[n // 2] - 180.0) > 1e-9:
        raise ValueError(f"{name}: sectors do not tile the circle")
    left = [-e for e in reversed(right)]
    rear = sectors[n // 2]
    leaves = ((rear,) + tuple(sectors[n // 2 + 1:]) + (sectors[0],)
              + tuple(sectors[1: n // 2]) + (rear,))
    return Binning(StructuredSensor.of(name, tree), tuple(left + right), leaves)


def equal_sectors(name: str, tree: dict[str, list[str]], sectors: Sequence[str]
                  ) -> Binning:
    half = 180.0 / len(sectors)
    return sector_binning(name, tree, sectors, [half] * (len(sectors) // 2 + 1))


def pack_binnings(binnings: Sequence[Binning]) -> tuple[np.ndarray, np.ndarray]:
    """Concatenated bin tables and the offset of each sensor's table within them."""
    offsets, blocks, at = [], [], 0
    for b in binnings:
        block = b.pack()
        offsets.append(at)
        blocks.append(block)
        at += len(block)
    return np.asarray(offsets, dtype=np.float64), np.concatenate(blocks)


def turn_binning(half_soft: float, half_straight: float) -> Binning:
    """``last-turn`` leaves: straight within +-half_straight, soft up to +-half_soft, hard
    beyond (degrees per decision step)."""
    return Binning(StructuredSensor.of("last-turn", TURN_TREE),
                   (-half_soft, -half_straight, half_straight, half_soft),
                   ("hard-left", "soft-left", "straight", "soft-right", "hard-right"))


def time_binning(edges: Sequence[float]) -> Binning:
    """``time`` leaves very-early .. very-late split at the four ``edges`` (steps)."""
    return Binning(StructuredSensor.of("time", TIME_TREE), tuple(float(e) for e in edges),
                   ("very-early", "early", "middle", "late", "very-late"))


def binned_meanings(binnings: Sequence[Binning], own: str, other: str) -> dict[str, str]:
    """``Domain.sensor_meanings`` of the six sensors, from the point of view of ``own``
    (the plane, the tracker) sensing ``other`` (the missile, the other plane, the prey),
    with the leaves' bins as the domain's ``binnings`` cut them."""
    what = {
        "last-turn": f"{own}'s executed turn over the last decision in degrees, + = right "
                     f"(clockwise)",
        "time": "decisions since the episode began",
        "range": f"distance to the {other} in m",
        "bearing": f"direction to the {other} in degrees clockwise from {own}'s nose, + = "
                   f"right, - = left",
        "heading": f"the {other}'s course minus {own}'s in degrees (same-way: the same "
                   f"course; crossing-right: it flies towards {own}'s right; opposite-way: "
                   f"against {own}'s course)",
        "speed": f"the {other}'s speed in m/s",
    }
    return {b.sensor.name: f"{what[b.sensor.name]}: "
                           f"{b.bins_text(whole=b.sensor.name == 'time')}"
            for b in binnings}


# -- running plans (calibration helpers) -------------------------------------------------------


def run_plan(domain, plan, episodes: int = 1000, seed: int = 0, stream: int = 0):
    """Trace of ``episodes`` frozen-strength episodes of ``plan`` (no step log)."""
    from samuel.cps.evaluate import evaluate
    from samuel.cps.rng import episode_seeds

    seeds = episode_seeds(seed, 0, 0, episodes, stream)[None]
    return evaluate(domain, [plan.copy()], seeds, learn=False, record=False)[0]


def random_walk_plan(domain):
    """The plan of the maximally general rule alone: a uniform random walk."""
    from samuel.lang.rule import Plan, general_rule

    return Plan([general_rule([c.name for c in domain.controls], domain.initial_mean())])


def learning_check(domain, *, seed: int = 1, population: int = 50, episodes: int = 20,
                   generations: int = 20, test_interval: int = 5, test_episodes: int = 200,
                   seed_plan=None, **settings):
    """A short learning run; returns the history (test success every ``test_interval``)."""
    from samuel.learn.loop import Learner, initial_population
    from samuel.learn.settings import LearnSettings

    s = LearnSettings.for_domain(domain, population=population, episodes=episodes,
                                 generations=generations, test_interval=test_interval,
                                 test_episodes=test_episodes, seed=seed, **settings)
    learner = Learner(domain, s, initial_population(domain, s, seed_plan))
    learner.run()
    return learner


def calibration_table(domain, plans: dict, episodes: int = 1000, seed: int = 0
                      ) -> list[dict]:
    """One row per named plan: success rate, mean payoff and how the episodes ended.

    Every plan runs the same ``episodes`` episodes (seeds ``episode_seeds(seed, 0, 0, n)``,
    stream 0) with frozen strengths, through the compiled kernel.
    """
    rows = []
    for name, plan in plans.items():
        tr = run_plan(domain, plan, episodes, seed)
        counts = np.bincount(tr.status, minlength=4)
        rows.append({"plan": name, "episodes": episodes, "success": tr.success_rate(),
                     "payoff": tr.fitness(), "failure": counts[2] / episodes,
                     "timeout": counts[3] / episodes})
    return rows


def format_table(title: str, rows: list[dict]) -> str:
    lines = [title, f"{'plan':<28} {'success':>8} {'payoff':>10} {'failure':>8} {'timeout':>8}"]
    for r in rows:
        lines.append(f"{r['plan']:<28} {r['success']:>8.3f} {r['payoff']:>10.3f} "
                     f"{r['failure']:>8.3f} {r['timeout']:>8.3f}")
    return "\n".join(lines)
