"""Apply the rule-level operators to one evaluated plan (paper section 2.3.2.4).

All operators but DELETE are creative: each adds a modified copy and keeps the original.
At most ``max_new_rules`` rules are added per plan per generation, the operators drawn by
their relative rates, and never beyond ``max_rules``; DELETE then prunes a plan that has
grown past its size trigger.
"""

from __future__ import annotations

from bisect import bisect_right

import numpy as np

from samuel.cps.trace import Trace
from samuel.lang.rule import Plan, Rule
from samuel.learn.operators import CREATIVE, OpContext, _behaviour_key, delete, facts_of

_ATTEMPTS_PER_RULE = 4


def operator_rates(ctx: OpContext) -> tuple[list[str], np.ndarray]:
    s = ctx.settings
    names = list(CREATIVE)
    rates = np.array([getattr(s, f"rate_{n}") for n in names], dtype=float)
    return names, rates


def modify(plan: Plan, trace: Trace, rng: np.random.Generator, ctx: OpContext) -> Plan:
    """The plan with up to ``max_new_rules`` new rules added, then DELETE applied.

    Draws an operator by rate for each attempt; an operator with nothing to act on (for
    example SPECIALIZE without a successful episode) uses up one attempt.
    """
    names, rates = operator_rates(ctx)
    out = Plan(list(plan.rules))
    room = ctx.settings.max_rules - len(out.rules)
    want = min(ctx.settings.max_new_rules, max(room, 0))
    if rates.sum() > 0 and want > 0:
        cdf = choice_cdf(rates / rates.sum())
        added = 0
        for _ in range(want * _ATTEMPTS_PER_RULE):
            op = CREATIVE[names[bisect_right(cdf, rng.random())]]  # = rng.choice(n, p=p)
            rule = op(plan, trace, rng, ctx)
            if rule is None or _repeats(rule, plan, out, ctx):
                continue
            out.rules.append(rule)
            added += 1
            if added >= want:
                break
    return delete(out, ctx, trace)


def choice_cdf(p: np.ndarray) -> list[float]:
    """What ``Generator.choice(len(p), p=p)`` searches: ``bisect_right(cdf, rng.random())``
    then draws the same index from the same one double, without the checks of ``p`` that
    cost more than the operator a draw picks in most calls."""
    cdf = np.cumsum(p)
    cdf /= cdf[-1]
    return cdf.tolist()


def _repeats(rule: Rule, plan: Plan, out: Plan, ctx: OpContext) -> bool:
    """Whether ``out`` (``plan`` and the rules added so far) holds a rule with the same
    conditions and actions as ``rule``. Equal dicts have equal behaviour keys, so the
    plan's rules are only compared when the key is among theirs (never, for a rule that
    ``_finish`` made against this plan)."""
    n = len(plan.rules)
    if any(rule.same_behaviour(r) for r in out.rules[n:]):
        return True
    key = _behaviour_key(ctx.domain, rule.conditions, rule.actions, rule.body)
    return key in facts_of(plan, ctx).behaviours and \
        any(rule.same_behaviour(r) for r in out.rules[:n])
