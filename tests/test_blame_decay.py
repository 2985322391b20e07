"""``blame_decay``: after a failure, the rules that acted just before it take the blame."""

from __future__ import annotations

import numpy as np
import pytest

from samuel import domains
from samuel.cps.decide import credit, credit_decayed
from samuel.cps.evaluate import CPSSettings, evaluate
from samuel.cps.rng import episode_seeds
from samuel.cps.trace import FAILURE
from samuel.lang.parse import parse_plan
from samuel.lang.rule import Plan, general_rule
from samuel.lang.semantics import action_mask
from samuel.learn.operators import _admits
from samuel.learn.settings import LearnSettings
from samuel.learn.worker import cps_settings


def _stats(n_r: int, n_c: int):
    rng = np.random.default_rng(1)
    mean = rng.uniform(0.2, 0.8, (1, n_r, n_c))
    var = rng.uniform(0.0, 0.1, (1, n_r, n_c))
    return mean, var, mean - 0.1 * np.sqrt(var), np.zeros((1, n_r, n_c), dtype=np.int64)


def test_credit_decayed_moves_each_rule_by_its_age() -> None:
    # active_ep holds each rule's last active decision + 1 (0: not active); 10 decisions
    active = np.array([[10, 0], [7, 10], [0, 3]])
    mean, var, strength, fired = _stats(3, 2)
    m0, v0 = mean.copy(), var.copy()
    credit_decayed(0, active, 10, 3, 0.2, mean, var, strength, fired, 0.1, 0.1, 0.5)
    for r in range(3):
        for c in range(2):
            if not active[r, c]:
                assert mean[0, r, c] == m0[0, r, c] and fired[0, r, c] == 0
                continue
            a = 0.1 * 0.5 ** (10 - active[r, c])
            assert mean[0, r, c] == pytest.approx((1 - a) * m0[0, r, c] + a * 0.2)
            assert var[0, r, c] == pytest.approx((1 - a) * v0[0, r, c]
                                                 + a * (m0[0, r, c] - 0.2) ** 2)
            assert strength[0, r, c] == pytest.approx(mean[0, r, c] - 0.1 * np.sqrt(var[0, r, c]))
            assert fired[0, r, c] == 1
    # decay 1 is SPEC's profit sharing, bit for bit
    a1 = _stats(3, 2)
    a2 = _stats(3, 2)
    credit_decayed(0, active, 10, 3, 0.2, *a1, 0.1, 0.1, 1.0)
    credit(0, active, 3, 0.2, *a2, 0.1, 0.1)
    for x, y in zip(a1, a2, strict=True):
        assert np.array_equal(x, y)


AUV_PLAN = """\
IF time is [0 .. 0]
THEN turn is [0]
IF time is [1 .. 160]
THEN turn is [0]
IF
THEN speed is [40]
"""


@pytest.mark.parametrize("mines", [25, 0])
def test_the_kernel_blames_by_the_decisions_since_a_rule_acted(mines: int) -> None:
    """AUV, straight ahead at full speed: rule 0 acts at the first decision only, rules 1
    and 2 until the end; a collision (25 mines: every episode) moves rule 0 by psp_rate *
    decay ** (steps - 1), a success or time-out (no mines) every rule by psp_rate."""
    domain = domains.make("auv", noise=0.0, mines=mines)
    plan = parse_plan(AUV_PLAN, domain)
    seeds = episode_seeds(3, 0, 0, 12)[None]
    tr = evaluate(domain, [plan], seeds, settings=CPSSettings(psp_rate=0.1, blame_decay=0.5))[0]
    assert ((tr.status == FAILURE) == (mines > 0)).all()
    mean = [0.5, 0.5, 0.5]
    for pay, st, steps in zip(tr.payoffs, tr.status, tr.steps, strict=True):
        ages = [steps - 1, 0, 0] if st == FAILURE else [0, 0, 0]
        for r in range(3):
            if r == 1 and steps == 1:
                continue  # rule 1 never acted
            a = 0.1 * 0.5 ** ages[r]
            mean[r] = (1 - a) * mean[r] + a * pay
    got = [plan.rules[0].stats["turn"].mean, plan.rules[1].stats["turn"].mean,
           plan.rules[2].stats["speed"].mean]
    assert got == pytest.approx(mean)
    plain = parse_plan(AUV_PLAN, domain)  # the decay off: every active rule alike (SPEC)
    evaluate(domain, [plain], seeds, settings=CPSSettings(psp_rate=0.1))
    assert plain.rules[1].stats["turn"].mean == pytest.approx(mean[1])
    assert (plain.rules[0].stats["turn"].mean == pytest.approx(mean[0])) == (mines == 0)


def test_the_python_loop_blames_only_the_last_decision_at_decay_0() -> None:
    """Gymnasium domains: at ``blame_decay`` 0 a failed episode moves only the rules
    active at its last decision (read off the trace's last readings and action)."""
    domain = domains.make("gym:CartPole-v1")
    text = ("IF pole_velocity is [0.2 .. 2.0] THEN push is [right]\n"
            "IF pole_velocity is [-2.0 .. 0.0] THEN push is [left]\n")
    sensor = {s.name: s for s in domain.sensors}["pole_velocity"]
    control = domain.controls[0]
    checked = 0
    for e in range(6):
        plan = Plan([general_rule(["push"]), *parse_plan(text, domain).rules])
        seeds = episode_seeds(9, 0, e, 1)[None]
        tr = evaluate(domain, [plan], seeds, settings=CPSSettings(psp_rate=0.1, blame_decay=0.0))[0]
        if tr.status[0] != FAILURE:
            continue
        last = int(tr.steps[0]) - 1
        reading = int(tr.readings[0, last, domain.sensors.index(sensor)])
        k = int(tr.actions[0, last, 0])
        moved = 0.5 + 0.1 * (tr.payoffs[0] - 0.5)
        for r, rule in enumerate(plan.rules):
            st = rule.stats["push"]
            if not tr.active[0, r, 0]:
                assert st.mean == 0.5
                continue
            cond = rule.conditions.get("pole_velocity")
            recommends = bool(action_mask(control, rule.actions["push"])[k])
            acts_last = _admits(sensor, cond, reading) and recommends
            assert st.mean == pytest.approx(moved if acts_last else 0.5)
            checked += 1
    assert checked >= 6


def test_the_setting_reaches_the_performance_module() -> None:
    s = LearnSettings(blame_decay=0.3)
    assert cps_settings(s).blame_decay == 0.3 and cps_settings(LearnSettings()).blame_decay == 1
    assert LearnSettings.from_dict(s.to_dict()) == s
