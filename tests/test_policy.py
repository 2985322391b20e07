"""A plan as a policy (samuel.Policy): the CPS decision of decide.py, one observation at a time."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest

import samuel
from samuel import domains
from samuel.cps.evaluate import evaluate
from samuel.cps.rng import episode_seeds
from samuel.domains.gym_env import SamuelEnv, readings_to_obs
from samuel.lang.parse import parse_plan
from samuel.lang.semantics import action_mask, matches
from samuel.policy import Policy

# About 55 % success on reach (size 9): the two diagonal-ish rules tie between two good
# settings, the weak general rule makes every other decision a five-way random draw.
HALF = """IF bearing is [1 .. 3] THEN move is [north, east]
IF bearing is [5 .. 7] THEN move is [south, west]
THEN move is ANY
STATS move mean 0.3 var 0.0 strength 0.3
"""

MIXED = """IF bearing is [1 .. 3] AND walls is "1###" THEN move is [east]
STATS move mean 0.7 var 0.0 strength 0.7
IF zone is [near] THEN move is [north, east, south, west]
STATS move mean 0.6 var 0.01 strength 0.59
IF distance is [0 .. 4] AND time is [0 .. 10] THEN move is [stay, west]
STATS move mean 0.4 var 0.0 strength 0.4
IF bearing is [5 .. 1] THEN move is [south]
STATS move mean 0.2 var 0.0 strength 0.2
"""


def test_exported_from_the_package() -> None:
    assert samuel.Policy is Policy


def test_explain_is_the_cps_decision() -> None:
    d = domains.make("reach")
    plan = parse_plan(MIXED, d)
    policy = Policy(plan, d, seed=3)
    rng = np.random.default_rng(0)
    n_values = [s.n_values for s in d.sensors]
    for _ in range(300):
        readings = np.array([rng.integers(n) for n in n_values])
        obs = readings_to_obs(d, readings)
        ex = policy.explain(obs)
        scores = [matches(d, r, readings) for r in plan.rules]
        assert list(ex.scores) == scores
        best = max(scores)
        assert ex.match_set == [i for i, s in enumerate(scores) if s == best]
        assert ex.full_match == (best == len(d.sensors))
        (cb,) = ex.controls
        masks = [action_mask(d.controls[0], r.actions["move"]) for r in plan.rules]
        assert cb.candidates == ex.match_set  # every rule names the one control
        for k, setting in enumerate(d.controls[0].settings):
            bids = [plan.rules[r].stats["move"].strength for r in cb.candidates if masks[r][k]]
            assert cb.bids.get(setting, -math.inf) == max(bids, default=-math.inf)
        top = max(cb.bids.values())
        assert cb.bids[cb.choice] == top  # greedy
        assert cb.winner in cb.active and plan.rules[cb.winner].stats["move"].strength == \
            max(plan.rules[r].stats["move"].strength for r in cb.active)
        action = policy(obs)
        assert list(action) == list(ex.action)  # explain does not advance the generator
        assert d.controls[0].settings[int(action[0])] == cb.choice
    assert "match set" in str(ex)
    # the text names rules by their RULE ids, as samuel explain and the plan file do
    assert ex.ids == [r.id for r in plan.rules] and ex.ids != list(range(len(plan.rules)))
    assert f"(rule {plan.rules[cb.winner].id})" in str(ex)
    assert "rules [" + ", ".join(str(plan.rules[i].id) for i in ex.match_set) + "]" in str(ex)


def test_ties_are_broken_at_random_with_the_policy_seed() -> None:
    d = domains.make("reach")
    plan = parse_plan(HALF, d)
    obs = readings_to_obs(d, np.array([0, 3, 0, d.sensors[3].index("middle"), 0]))
    draws = [int(Policy(plan, d, seed=s)(obs)[0]) for s in range(40)]
    assert set(draws) == {0, 1}  # north or east, both with the top bid
    a, b = Policy(plan, d, seed=7), Policy(plan, d, seed=7)
    assert [int(a(obs)[0]) for _ in range(30)] == [int(b(obs)[0]) for _ in range(30)]
    a.reset(7)
    first = [int(a(obs)[0]) for _ in range(30)]
    a.reset()
    assert [int(a(obs)[0]) for _ in range(30)] == first


def test_a_plan_no_rule_of_names_a_control_draws_uniformly() -> None:
    d = domains.make("reach")
    from samuel.lang.rule import Plan

    policy = Policy(Plan([]), d, seed=1)
    obs = readings_to_obs(d, np.array([0, 3, 0, d.sensors[3].index("middle"), 0]))
    draws = {int(policy(obs)[0]) for _ in range(200)}
    assert draws == set(range(5))
    ex = policy.explain(obs)
    assert ex.controls[0].winner == -1 and ex.controls[0].candidates == []
    assert "(drawn at random)" in str(ex)


def test_rollouts_through_gymnasium_match_evaluate() -> None:
    """400 episodes each way; the success rates agree within sampling error."""
    env = gymnasium.make("samuel/Reach-v0")
    d = env.unwrapped.domain
    plan = parse_plan(HALF, d)
    n = 400
    seeds = episode_seeds(11, 0, 0, n, stream=9)
    kernel = evaluate(d, [plan.copy()], seeds[None], learn=False, record=False)[0]
    policy = Policy(plan, d, seed=11)
    wins = 0
    for s in seeds:
        obs, _ = env.reset(seed=int(s))
        done = False
        while not done:
            obs, r, term, trunc, info = env.step(policy(obs))
            done = term or trunc
        wins += info["status"] == "success"
    p_env, p_kernel = wins / n, kernel.success_rate()
    assert 0.45 <= p_kernel <= 0.65
    sd = math.sqrt(2 * 0.25 / n)  # of a difference of two rates near 1/2
    assert abs(p_env - p_kernel) < 3.5 * sd, (p_env, p_kernel)


def test_policy_on_a_gym_domain_takes_environment_actions() -> None:
    d = domains.make("gym:CartPole-v1")
    plan = parse_plan("IF pole_velocity is [0.2 .. 2.0] THEN push is [right]\n"
                      "IF pole_velocity is [-2.0 .. 0.0] THEN push is [left]\n", d)
    policy = Policy(plan, d)
    env = gymnasium.make("CartPole-v1")
    obs, _ = env.reset(seed=0)
    ret, done = 0.0, False
    while not done:
        a = policy(obs)
        assert a in (0, 1)
        obs, r, term, trunc, _ = env.step(a)
        ret += r
        done = term or trunc
    assert ret > 60  # a crude but real controller (random: about 22)
    ex = policy.explain(np.array([0.0, 0.0, 0.0, 1.1], dtype=np.float32))
    assert ex.readings["pole_velocity"] == 1.0 and ex.action == 1


def test_bad_readings_are_rejected() -> None:
    d = domains.make("reach")
    policy = Policy(parse_plan(HALF, d), d)
    with pytest.raises(ValueError, match="5 sensor readings"):
        policy(np.array([1, 2]))
    assert policy(np.array([0, 3, 0, 7, 0])).shape == (1,)
    assert isinstance(SamuelEnv("reach").action_space.sample(), np.ndarray)


def test_inf_on_a_sonar_cell_is_nothing_sensed_for_policy_and_explain() -> None:
    """A hand-built AUV Dict with ``inf`` on asonar4 decides as with 210 (its "nothing
    sensed" value): the ``[180 .. INF]`` rule, not the mine-ahead one."""
    d = domains.make("auv")
    plan = parse_plan("IF asonar4 is [180 .. INF]\nTHEN turn is [0]\n"
                      "IF asonar4 is [0 .. 170]\nTHEN turn is [30]\n"
                      "IF\nTHEN speed is [10]\n", d)
    policy = Policy(plan, d)
    obs = readings_to_obs(d, np.zeros(len(d.sensors), dtype=np.int64))
    sensed = []
    for v in (210.0, np.array([np.inf], dtype=np.float32), float("inf")):
        o = {**obs, "asonar4": v}
        ex = policy.explain(o)
        assert ex.readings["asonar4"] == "INF"
        assert ex.controls[0].winner == 0 and ex.controls[0].choice == 0
        assert list(ex.action) == list(policy(o))
        sensed.append(list(ex.action))
    assert sensed[0] == sensed[1] == sensed[2] == [d.controls[0].index(0),
                                                   d.controls[1].index(10)]
    for v in (float("nan"), "INF"):
        with pytest.raises(ValueError, match="sensor asonar4 reads a number"):
            policy({**obs, "asonar4": v})
        with pytest.raises(ValueError, match="sensor asonar4 reads a number"):
            policy.explain({**obs, "asonar4": v})


def test_a_plan_that_does_not_fit_the_domain_is_refused() -> None:
    """A plan parsed without its domain is checked by Policy: a condition on a sensor the
    domain lacks would otherwise drop out silently, a wrong control leave it random."""
    from samuel.errors import RuleSyntaxError

    d = domains.make("reach")
    for text, words in (("IF foo is [1 .. 2]\nTHEN move is [north]\n", "unknown sensor 'foo'"),
                        ("IF\nTHEN action is [1]\n", "unknown control 'action'"),
                        ("IF distance is [0 .. 99]\nTHEN move is [north]\n", "out of range")):
        with pytest.raises(RuleSyntaxError, match=words):
            Policy(parse_plan(text), d)


def test_readings_must_be_value_indices_of_their_sensors() -> None:
    d = domains.make("reach")
    policy = Policy(parse_plan("IF\nTHEN move is [north]\n", d), d)
    good = np.array([0, 3, 0, d.sensors[3].index("middle"), 0])
    assert list(policy(good)) == [0]
    for bad, words in (([999, 3, 0, 0, 0], "reading 999 of sensor bearing"),
                       ([-5, 3, 0, 0, 0], "reading -5 of sensor bearing"),
                       ([0, 30, 0, 0, 0], "reading 30 of sensor distance"),
                       ([2.7, 3, 0, 0, 0], "whole numbers"),
                       ([1, 2, 3], "expected 5 sensor readings")):
        with pytest.raises(ValueError, match=words):
            policy(np.array(bad))
        with pytest.raises(ValueError, match=words):
            policy.explain(np.array(bad))
    obs = readings_to_obs(d, good)  # the Dict of samuel's environments: checked alike
    assert list(policy(obs)) == [0]
    with pytest.raises(ValueError, match="reading 99 of sensor zone"):
        policy({**obs, "zone": np.int64(99)})
    with pytest.raises(ValueError, match="reading 99 of sensor zone"):
        policy.explain({**obs, "zone": np.int64(99)})
    with pytest.raises(ValueError, match="walls reads 4 bits, got 7"):
        policy({**obs, "walls": np.zeros(7, dtype=np.int8)})
    cart = domains.make("gym:CartPole-v1")
    push = Policy(parse_plan(f"IF\nTHEN {cart.controls[0].name} is ANY\n", cart), cart)
    with pytest.raises(ValueError, match=r"shape \(4,\) for gym:CartPole-v1, got shape"):
        push(np.zeros(3))
    one = np.full((1, 4), 0.01, dtype=np.float32)  # a batch of one reads as the one
    assert list(push.readings(one)) == list(push.readings(one[0]))
