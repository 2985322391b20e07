"""CROSSOVER with rules as units, clustered by temporal association (paper 2.3.2.4).

Each rule of two parents goes to one of two children. With clustering, the rules that
fired in one successful episode of a parent (drawn at random among its successes) form a
cluster that goes to one child whole, so behaviour patterns that worked travel together.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from samuel.lang.rule import Plan, Rule


def clusters(plan: Plan, successes: Sequence[tuple[int, ...]], rng: np.random.Generator,
             clustering: bool = True) -> list[list[Rule]]:
    """The plan's rules grouped into units: one cluster (if any) and singletons.

    ``successes`` gives, per successful episode of the plan's evaluation, the ids of the
    rules that won a control in it (``samuel.learn.worker.fired_in_successes``). With
    clustering, one of them is drawn at random; its rules still in the plan (matched by
    id: the operators may have deleted some since) form the cluster.
    """
    grouped: list[int] = []
    if clustering and len(successes):
        fired = set(successes[int(rng.integers(len(successes)))])
        grouped = [i for i, r in enumerate(plan.rules) if r.id in fired]
    units = [[plan.rules[i] for i in grouped]] if len(grouped) > 1 else []
    taken = set(grouped) if len(grouped) > 1 else set()
    units += [[plan.rules[i]] for i in range(len(plan.rules)) if i not in taken]
    return units


def _unique(rules: list[Rule], copy: bool) -> list[Rule]:
    """The rules, one per id (the stronger copy when both parents carry it)."""
    best: dict[int, Rule] = {}
    for r in rules:
        if r.id not in best or r.strength() > best[r.id].strength():
            best[r.id] = r
    return [r.copy() for r in best.values()] if copy else list(best.values())


def crossover(a: Plan, successes_a: Sequence[tuple[int, ...]], b: Plan,
              successes_b: Sequence[tuple[int, ...]], rng: np.random.Generator,
              clustering: bool = True, share: bool = True,
              copy: bool = True) -> tuple[Plan, Plan]:
    """Two children sharing the parents' rule units at random, neither of them empty.

    With ``share`` (the default), a rule both parents carry (same id) goes to both
    children, as equal genes do in uniform crossover; only the other rules are dealt
    out, clusters keeping their rules that are not shared together. Without it every copy
    is a unit of its own, and a rule both parents carry is lost to one child in four: in
    a converged population that strips a quarter of each child's rules every generation.
    Draws one coin per unit (and the clusters' episodes); redraws while a child would be
    empty; copies of the parents when there is nothing to deal out.

    With ``copy`` off the children hold the parents' rule objects themselves (a rule both
    parents carry: in both children), for a caller that copies what it reuses
    (``samuel.learn.loop``): most rules of a generation go to one child only.
    """
    units = clusters(a, successes_a, rng, clustering) + clusters(b, successes_b, rng, clustering)
    common = {r.id for r in a.rules} & {r.id for r in b.rules} if share else set()
    both = [r for r in a.rules + b.rules if r.id in common]
    if common:
        units = [kept for u in units if (kept := [r for r in u if r.id not in common])]
    if not units or (len(units) < 2 and not both):
        if copy:
            return a.copy(), b.copy()
        return Plan(list(a.rules)), Plan(list(b.rules))
    while True:
        coins = rng.random(len(units)) < 0.5
        if both or (coins.any() and not coins.all()):
            break
    left = both + [r for u, c in zip(units, coins, strict=True) if c for r in u]
    right = both + [r for u, c in zip(units, coins, strict=True) if not c for r in u]
    return Plan(_unique(left, copy)), Plan(_unique(right, copy))
