"""Prune a plan to the rules that decide: drop every action that never won (SPEC section 2).

A learned plan carries many rules that never set anything: a table-1 AUV plan of 65 rules
decided every setting of 1,000 episodes with 12 of them. ``prune`` runs the plan with
frozen strengths (``evaluate(..., record=True)``), keeps each rule's action for a control
only if the rule was that control's *winner* at some decision (the strongest active rule,
the one the trace records), and drops rules left with no action. Identities, parents and
statistics of what is kept stay as they were.

Why the pruned plan can decide as the plan did, with the default greedy selection
(``bid_bias`` infinite): a control's candidates are the top-scoring rules naming it, and
its winner is one of them, so dropping other candidates leaves the top score and the
winner's bid, and lowers no bid it does not remove; a dropped rule never made the highest
bid of the setting taken (it would have been the winner). What can change is a tie: a
dropped rule whose setting tied with the chosen one at the top bid changes the random
tie-break, and the draw it takes shifts the random stream that later decisions (and, in
the compiled domains, the world's noise) draw from. So ``prune`` checks: it runs the
pruned plan on the same episodes, and wherever an episode goes otherwise, it keeps the
rules behind every setting tied at the top bid at the decisions up to there, and checks
again, until the pruned plan takes every decision the plan took (``Pruning.exact``). On
other episodes a situation those never met may still need a dropped rule: ``Pruning``
scores both plans on fresh episodes too.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from samuel.cps.evaluate import evaluate
from samuel.cps.explain import control_bids
from samuel.cps.trace import Trace
from samuel.domains.base import Domain
from samuel.lang.rule import Plan, Rule
from samuel.lang.semantics import matches

CHUNK = 1000
"""Episodes evaluated at once: their step logs are kept, so memory grows with this, not
with the number of episodes (an AUV episode's logs take about 18 KB)."""

MAX_ROUNDS = 50
"""Check-and-restore rounds before ``prune`` gives up on an exact pruned plan."""


@dataclass(frozen=True)
class Score:
    """Success rate and mean payoff of a plan over a set of episodes."""

    success_rate: float
    mean_payoff: float
    mean_return: float | None = None
    """The environment's own mean return (Gymnasium domains; None otherwise)."""

    @staticmethod
    def of(trace: Trace) -> Score:
        return Score(trace.success_rate(), trace.fitness(), trace.mean_return())


@dataclass(frozen=True)
class Pruning:
    """A pruned plan, what was dropped, and both plans scored side by side."""

    plan: Plan
    rules: tuple[int, int]
    """(kept, total) rules."""
    actions: tuple[int, int]
    """(kept, total) actions, one per rule and control named."""
    episodes: int
    before: Score
    after: Score
    """On the episodes the winners were taken from."""
    fresh_before: Score | None
    fresh_after: Score | None
    """On as many other episodes (None when none were given)."""
    exact: bool = True
    """The pruned plan takes every decision the plan took on the pruning episodes."""
    restored: int = 0
    """Actions kept only to keep a tie as it was (they never won)."""


def winners(trace: Trace, n_controls: int) -> set[tuple[int, int]]:
    """(rule index, control index) of every winner at some decision of ``trace``."""
    assert trace.winners is not None, "evaluate with record=True"
    t = trace.winners.shape[1]
    taken = np.arange(t)[None, :] < trace.steps[:, None]  # decisions actually taken
    out: set[tuple[int, int]] = set()
    for c in range(n_controls):
        w = np.unique(trace.winners[:, :, c][taken])
        out.update((int(i), c) for i in w if i >= 0)
    return out


def keep_winners(plan: Plan, domain: Domain, won: set[tuple[int, int]]) -> Plan:
    """``plan`` with only the actions in ``won`` (by rule index and control index)."""
    index = {c.name: k for k, c in enumerate(domain.controls)}
    rules: list[Rule] = []
    for i, rule in enumerate(plan.rules):
        kept = [name for name in rule.actions if (i, index[name]) in won]
        if not kept:
            continue
        if len(kept) == len(rule.actions):
            rules.append(rule.copy())
            continue
        rules.append(Rule(dict(rule.conditions), {k: rule.actions[k] for k in kept},
                          {k: rule.stats[k].copy() for k in kept}, rule.id, rule.parents,
                          rule.born))
    return Plan(rules)


def _chunks(domain: Domain, plan: Plan, seeds: np.ndarray, record: bool) -> Iterator[Trace]:
    for i in range(0, seeds.shape[1], CHUNK):
        yield evaluate(domain, [plan.copy()], seeds[:, i:i + CHUNK], learn=False,
                       record=record)[0]


def _joined(traces: list[Trace]) -> Trace:
    """The episodes of several traces as one (payoffs, status, steps, returns)."""
    returns = None if traces[0].returns is None else np.concatenate([t.returns for t in traces])
    return Trace(np.concatenate([t.payoffs for t in traces]),
                 np.concatenate([t.status for t in traces]),
                 np.concatenate([t.steps for t in traces]), returns=returns)


def _ids(plan: Plan, winners: np.ndarray) -> np.ndarray:
    """Winner indices as rule ids (-1: drawn at random)."""
    ids = np.array([r.id for r in plan.rules] + [-1], dtype=np.int64)
    return ids[np.where(winners >= 0, winners, len(plan.rules))]


def _divergence(a: Trace, b: Trace, ida: np.ndarray, idb: np.ndarray, e: int) -> int | None:
    """The first decision of episode ``e`` at which ``b`` went otherwise than ``a``
    (readings, settings or winners), the number of common decisions when only the end
    differs; None when the episode is the same."""
    m = int(min(a.steps[e], b.steps[e]))
    differs = (a.readings[e, :m] != b.readings[e, :m]).any(axis=1) \
        | (a.actions[e, :m] != b.actions[e, :m]).any(axis=1) \
        | (ida[e, :m] != idb[e, :m]).any(axis=1)
    at = np.flatnonzero(differs)
    if at.size:
        return int(at[0])
    same_end = a.steps[e] == b.steps[e] and a.status[e] == b.status[e] \
        and a.payoffs[e] == b.payoffs[e]
    return None if same_end else m


def _behind(domain: Domain, plan: Plan, raw: list[int]
            ) -> tuple[set[tuple[int, int]], set[tuple[int, int]]]:
    """At a decision with readings ``raw``: (rule index, control index) behind every
    setting tied at the top bid, and of every candidate of every control."""
    score = [matches(domain, r, raw) for r in plan.rules]
    tied: set[tuple[int, int]] = set()
    every: set[tuple[int, int]] = set()
    for c, control in enumerate(domain.controls):
        cands, masks, strength, bids = control_bids(control, plan.rules, score)
        every.update((i, c) for i in cands)
        offered = [b for b in bids if b is not None]
        if offered and sum(b == max(offered) for b in offered) > 1:
            top = max(offered)
            tied.update((i, c) for i in cands if strength[i] == top
                        and any(masks[i][k] for k, b in enumerate(bids) if b == top))
    return tied, every


def _restore(domain: Domain, plan: Plan, seeds: np.ndarray, pruned: Plan,
             won: set[tuple[int, int]]) -> tuple[set[tuple[int, int]], bool]:
    """One round of checking: the actions to add so that the decisions up to each
    divergent episode's first difference keep their ties, and whether none diverged."""
    add: set[tuple[int, int]] = set()
    same = True
    for a, b in zip(_chunks(domain, plan, seeds, record=True),
                    _chunks(domain, pruned, seeds, record=True), strict=True):
        ida, idb = _ids(plan, a.winners), _ids(pruned, b.winners)
        for e in range(len(a.steps)):
            t = _divergence(a, b, ida, idb, e)
            if t is None:
                continue
            same = False
            tied: set[tuple[int, int]] = set()
            every: set[tuple[int, int]] = set()
            for step in range(min(t, int(a.steps[e]) - 1) + 1):
                ties, cands = _behind(domain, plan, [int(x) for x in a.readings[e, step]])
                tied |= ties
                every |= cands
            # no new tie explains it: keep every candidate of those decisions
            add |= (tied if tied - won - add else tied | every) - won
    return add, same


def prune(domain: Domain, plan: Plan, seeds: np.ndarray,
          fresh: np.ndarray | None = None) -> Pruning:
    """Prune ``plan`` to its winners over the episodes ``seeds`` (one row), keeping the
    ties it needs to decide as the plan did there, and score both plans there and, with
    ``fresh``, on those other episodes."""
    for name, rows in (("seeds", seeds), ("fresh", fresh)):
        shape = np.shape(rows) if rows is not None else (1, 1)
        if len(shape) != 2 or shape[0] != 1:
            raise ValueError(f"{name} must be one row of episode seeds, shape (1, episodes), "
                             f"not {shape} (episode_seeds(...)[None])")
    traces: list[Trace] = []
    won: set[tuple[int, int]] = set()
    for tr in _chunks(domain, plan, seeds, record=True):
        won |= winners(tr, len(domain.controls))
        traces.append(Trace(tr.payoffs, tr.status, tr.steps, returns=tr.returns))  # the
        # scores only: the step logs go with the chunk
    first = len(won)
    pruned = keep_winners(plan, domain, won)
    exact = False
    for _ in range(MAX_ROUNDS):
        add, exact = _restore(domain, plan, seeds, pruned, won)
        if exact or not add:
            break
        won |= add
        pruned = keep_winners(plan, domain, won)
    after = _joined(list(_chunks(domain, pruned, seeds, record=False)))
    fresh_before = fresh_after = None
    if fresh is not None:
        fresh_before = Score.of(_joined(list(_chunks(domain, plan, fresh, record=False))))
        fresh_after = Score.of(_joined(list(_chunks(domain, pruned, fresh, record=False))))
    return Pruning(pruned, (len(pruned.rules), len(plan.rules)),
                   (sum(len(r.actions) for r in pruned.rules),
                    sum(len(r.actions) for r in plan.rules)),
                   int(seeds.shape[1]), Score.of(_joined(traces)), Score.of(after),
                   fresh_before, fresh_after, exact, len(won) - first)
