"""CROSSOVER with rules as units, clustered by temporal association (paper 2.3.2.4).

Each rule of two parents goes to one of two children. With clustering, the rules that
fired in one successful episode of a parent (drawn at random among its successes) form a
cluster that goes to one child whole, so behaviour patterns that worked travel together.
"""

from __future__ import annotations

import numpy as np

from samuel.cps.trace import Trace
from samuel.lang.rule import Plan, Rule


def clusters(plan: Plan, trace: Trace | None, rng: np.random.Generator,
             clustering: bool = True) -> list[list[Rule]]:
    """The plan's rules grouped into units: one cluster (if any) and singletons.

    Draws one successful episode at random when clustering applies.
    """
    n = len(plan.rules)
    grouped: list[int] = []
    if clustering and trace is not None and trace.winners is not None:
        wins = trace.successes
        if len(wins):
            e = int(wins[rng.integers(len(wins))])
            fired = trace.winners[e, : trace.steps[e]].ravel()
            grouped = sorted({int(r) for r in fired if 0 <= r < n})
    units = [[plan.rules[i] for i in grouped]] if len(grouped) > 1 else []
    taken = set(grouped) if len(grouped) > 1 else set()
    units += [[plan.rules[i]] for i in range(n) if i not in taken]
    return units


def _unique(rules: list[Rule]) -> list[Rule]:
    """Copies of the rules, one per id (the stronger copy when both parents carry it)."""
    best: dict[int, Rule] = {}
    for r in rules:
        if r.id not in best or r.strength() > best[r.id].strength():
            best[r.id] = r
    return [r.copy() for r in best.values()]


def crossover(a: Plan, trace_a: Trace | None, b: Plan, trace_b: Trace | None,
              rng: np.random.Generator, clustering: bool = True) -> tuple[Plan, Plan]:
    """Two children sharing the parents' rule units at random, neither of them empty.

    Draws one coin per unit (and the clusters' episodes); redraws when a child would be
    empty, and falls back to copies of the parents when there is only one unit.
    """
    units = clusters(a, trace_a, rng, clustering) + clusters(b, trace_b, rng, clustering)
    if len(units) < 2:
        return a.copy(), b.copy()
    while True:
        coins = rng.random(len(units)) < 0.5
        if coins.any() and not coins.all():
            break
    left = [r for u, c in zip(units, coins, strict=True) if c for r in u]
    right = [r for u, c in zip(units, coins, strict=True) if not c for r in u]
    return Plan(_unique(left)), Plan(_unique(right))
