"""Prune a plan to the rules that decide: drop every action that never won (SPEC section 2).

A learned plan carries many rules that never set anything: a table-1 AUV plan of 65 rules
decided every setting of 1,000 episodes with 11 of them. ``prune`` runs the plan with
frozen strengths (``evaluate(..., record=True)``), keeps each rule's action for a control
only if the rule was that control's *winner* at some decision (the strongest active rule,
the one the trace records), and drops rules left with no action. Identities, parents and
statistics of what is kept stay as they were.

Why the pruned plan decides as the plan did on those episodes, with the default greedy
selection (``bid_bias`` infinite): a control's candidates are the top-scoring rules naming
it, and its winner is one of them, so dropping other candidates leaves the top score and
the winner's bid; a dropped rule never made the highest bid of the setting taken (it
would have been the winner). The one way a decision changes is a tie: a dropped rule
that made a losing setting's bid equal to the chosen one's changes the random tie-break.
So ``Pruning`` measures the plan and the pruned plan on the same episodes and on as many
fresh ones, and a situation those episodes never met may still need a dropped rule.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from samuel.cps.evaluate import evaluate
from samuel.cps.trace import Trace
from samuel.domains.base import Domain
from samuel.lang.rule import Plan, Rule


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


def prune(domain: Domain, plan: Plan, seeds: np.ndarray,
          fresh: np.ndarray | None = None) -> Pruning:
    """Prune ``plan`` to its winners over the episodes ``seeds`` (one row), and score both
    plans there and, with ``fresh``, on those other episodes."""
    trace = evaluate(domain, [plan.copy()], seeds, learn=False, record=True)[0]
    pruned = keep_winners(plan, domain, winners(trace, len(domain.controls)))
    after = evaluate(domain, [pruned.copy()], seeds, learn=False, record=False)[0]
    fresh_before = fresh_after = None
    if fresh is not None:
        a, b = evaluate(domain, [plan.copy(), pruned.copy()], np.concatenate([fresh, fresh]),
                        learn=False, record=False)
        fresh_before, fresh_after = Score.of(a), Score.of(b)
    n_actions = sum(len(r.actions) for r in plan.rules)
    return Pruning(pruned, (len(pruned.rules), len(plan.rules)),
                   (sum(len(r.actions) for r in pruned.rules), n_actions),
                   int(seeds.shape[1]), Score.of(trace), Score.of(after), fresh_before,
                   fresh_after)
