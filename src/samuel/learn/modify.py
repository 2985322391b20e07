"""Apply the rule-level operators to one evaluated plan (paper section 2.3.2.4).

All operators but DELETE are creative: each adds a modified copy and keeps the original.
At most ``max_new_rules`` rules are added per plan per generation, the operators drawn by
their relative rates, and never beyond ``max_rules``; DELETE then prunes a plan that has
grown past its size trigger.
"""

from __future__ import annotations

import numpy as np

from samuel.cps.trace import Trace
from samuel.lang.rule import Plan
from samuel.learn.operators import CREATIVE, OpContext, delete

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
        p = rates / rates.sum()
        added = 0
        for _ in range(want * _ATTEMPTS_PER_RULE):
            op = CREATIVE[names[int(rng.choice(len(names), p=p))]]
            rule = op(plan, trace, rng, ctx)
            if rule is None or any(rule.same_behaviour(r) for r in out.rules):
                continue
            out.rules.append(rule)
            added += 1
            if added >= want:
                break
    return delete(out, ctx, trace)
