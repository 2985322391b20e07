"""Rule bodies: made once, shared by copies, pickled once and reused by a process."""

import pickle

from samuel.lang.rule import ControlStats, Members, Range, Rule, key_of


def rule() -> Rule:
    return Rule({"range": Range(100, 500), "bearing": Range(11, 1)}, {"turn": Members((0,))},
                {"turn": ControlStats(0.7, 0.01, 0.69, 12, 5, 3)}, id=7, parents=(2, 3),
                born=4)


def test_a_pickled_rule_comes_back_equal_with_its_statistics():
    r = rule()
    back = pickle.loads(pickle.dumps(r))
    assert back == r
    assert back.stats["turn"] == r.stats["turn"]
    assert back.stats["turn"] is not r.stats["turn"]


def test_rules_unpickled_from_one_body_share_it():
    r = rule()
    a, b = pickle.loads(pickle.dumps(r)), pickle.loads(pickle.dumps(r.copy()))
    assert a.body is b.body
    assert a.conditions is b.conditions
    a.stats["turn"].mean = 0.1  # statistics stay each rule's own
    assert b.stats["turn"].mean == 0.7


def test_a_copy_shares_the_body_not_the_statistics():
    r = rule()
    c = r.copy()
    assert c.body is r.body and c == r
    c.stats["turn"].strength = 0.0
    assert r.stats["turn"].strength == 0.69


def test_keys_are_one_per_content_and_follow_a_replaced_dict():
    r = rule()
    assert key_of(r.conditions) is key_of(dict(r.conditions)) is r.body.ckey
    assert key_of({"a": 1}) is not key_of({"a": 2})
    assert key_of({"a": 1}) != key_of({"a": 2})
    old = r.body
    r.conditions = {"range": Range(0, 100)}
    assert r.body is not old
    assert r.body.ckey is key_of({"range": Range(0, 100)})


def test_a_pickled_plan_comes_back_rule_for_rule_and_shares_bodies():
    from samuel.lang.rule import Plan

    r = rule()
    two = Rule({}, {"turn": Members((1,)), "speed": Members((2, 3))},
               {"turn": ControlStats(0.2, 0.0, 0.2, 1, 0, 0),
                "speed": ControlStats(0.9, 0.5, 0.8, 10**12, 7, 2)}, id=9, parents=(7,), born=5)
    plan = Plan([r, two, r.copy()])
    back = pickle.loads(pickle.dumps(plan))
    assert back == plan
    for a, b in zip(back.rules, plan.rules, strict=True):
        assert (a.id, a.parents, a.born, a.stats) == (b.id, b.parents, b.born, b.stats)
        assert list(a.stats) == list(b.stats)  # the controls' order too
        assert isinstance(a.stats["turn"].matched, int)
    assert back.rules[0].body is back.rules[2].body  # one body, unpickled once
    assert back.rules[0].stats["turn"] is not back.rules[2].stats["turn"]
    assert pickle.loads(pickle.dumps(Plan([]))) == Plan([])


def test_unpickling_gives_a_control_without_statistics_fresh_ones_as_init_does():
    from samuel.lang.rule import Plan

    r = rule()
    r.actions = {"turn": Members((0,)), "speed": Members((1,))}  # speed has no stats
    del r.stats["turn"]
    for back in (pickle.loads(pickle.dumps(r)), pickle.loads(pickle.dumps(Plan([r]))).rules[0]):
        assert set(back.stats) == {"turn", "speed"}
        assert back.stats["speed"] == ControlStats()


def test_rules_made_apart_with_equal_conditions_share_their_keys():
    """Keys are interned: the memos then find a rule's entries by identity."""
    a, b = rule(), rule()
    assert a.body is not b.body
    assert a.body.ckey is b.body.ckey and a.body.akey is b.body.akey
    other = Rule({"x": Range(0, 2)}, {"go": Members((1,))})
    assert other.body.ckey is not a.body.ckey and other.body.ckey != a.body.ckey
