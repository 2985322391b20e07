"""The rule-modification operators: the paper's examples, each operator's definition, and
properties over random legal plans and traces (legal output, identity, input untouched)."""

from __future__ import annotations

import copy
import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from samuel.cps.trace import FAILURE, SUCCESS, TIMEOUT, Trace
from samuel.lang.rule import (
    ANY,
    ControlStats,
    Members,
    Pattern,
    Plan,
    Range,
    Rule,
    general_rule,
)
from samuel.lang.semantics import (
    action_mask,
    check_rule,
    condition_mask,
    matches,
    pattern_bits,
)
from samuel.lang.sensors import (
    INF,
    Control,
    CyclicSensor,
    LinearSensor,
    PatternSensor,
    StructuredSensor,
    grid,
)
from samuel.learn.operators import (
    CREATIVE,
    OpContext,
    creep,
    delete,
    generality,
    generalize,
    merge,
    mutation,
    specialize,
)
from samuel.learn.settings import LearnSettings

HIERARCHY = {
    "thing": ["mineral", "living"],
    "mineral": ["rock", "coral"],
    "living": ["plant", "animal"],
    "plant": ["tree", "grass"],
    "animal": ["dog", "coral"],  # coral has two parents
}


class FakeDomain:
    sensors = (
        LinearSensor("range", grid(0, 1500, 100)),
        LinearSensor("time", grid(0, 19, 1)),
        CyclicSensor("bearing", grid(1, 12, 1)),
        LinearSensor("asonar4", grid(0, 200, 10), none_value=True),
        StructuredSensor.of("object", HIERARCHY),
        PatternSensor("bits", 4),
    )
    controls = (Control("turn", grid(-30, 30, 5)), Control("speed", ("low", "medium", "high")))
    payoff_range = (0.0, 1.0)

    def initial_mean(self) -> float:
        return 0.5


DOM = FakeDomain()
SENSORS = {s.name: s for s in DOM.sensors}
CONTROLS = {c.name: c for c in DOM.controls}
S_INDEX = {s.name: i for i, s in enumerate(DOM.sensors)}
OBJECT = SENSORS["object"]


def ctx_for(plan: Plan, generation: int = 7, **changes) -> OpContext:
    counter = itertools.count(plan.max_id() + 1)
    base = dict(max_rules=64, delete_trigger=4, min_age=2, specialize_sensors=1.0)  # the paper's
    base.update(changes)
    return OpContext(DOM, generation, LearnSettings(**base), lambda: next(counter))


def rule(conds=None, actions=None, mean=0.5, var=0.0, rid=1, born=0, fired=1) -> Rule:
    actions = actions if actions is not None else {"turn": ANY, "speed": ANY}
    stats = {}
    for c in actions:
        s = ControlStats.fresh(mean, 0.1, var)
        s.fired = fired
        stats[c] = s
    return Rule(conditions=dict(conds or {}), actions=dict(actions), stats=stats, id=rid,
                born=born)


def readings_of(**values) -> list[int]:
    """Reading indices in domain order; unspecified sensors read index 0."""
    out = [0] * len(DOM.sensors)
    for name, v in values.items():
        s = SENSORS[name]
        out[S_INDEX[name]] = v if isinstance(s, PatternSensor) else s.index(v)
    return out


def one_step_trace(readings, turn=-15, speed="medium", payoff=0.9, status=SUCCESS,
                   winner=0, partial=False) -> Trace:
    acts = [CONTROLS["turn"].index(turn), CONTROLS["speed"].index(speed)]
    return Trace(
        payoffs=np.array([payoff]),
        status=np.array([status]),
        steps=np.array([1]),
        readings=np.array([[readings]], dtype=np.int64),
        actions=np.array([[acts]], dtype=np.int64),
        winners=np.array([[[winner, winner]]], dtype=np.int64),
        partial=np.array([[partial]]),
    )


def outcomes(op, plan, trace, item, n=200):
    """The set of values ``item(new_rule)`` takes over n seeds (None results skipped)."""
    seen = set()
    for seed in range(n):
        r = op(plan, trace, np.random.default_rng(seed), ctx_for(plan))
        if r is not None:
            seen.add(item(r))
    return seen


EMPTY_TRACE = one_step_trace(readings_of(), status=FAILURE)


# --------------------------------------------------------------------------------------
# SPECIALIZE
# --------------------------------------------------------------------------------------

def test_specialize_paper_example():
    plan = Plan([general_rule(["turn", "speed"])])
    plan.rules[0].id = 1
    reads = readings_of(range=500, time=4, bearing=6, asonar4=INF, bits=0b1010)
    reads[S_INDEX["object"]] = OBJECT.index("dog")
    trace = one_step_trace(reads, turn=-15, speed="medium", payoff=0.9)
    ctx = ctx_for(plan, generation=3)
    new = specialize(plan, trace, np.random.default_rng(0), ctx)
    assert new is not None
    assert new.conditions["range"] == Range(300, 1000)
    assert new.conditions["time"] == Range(2, 11)
    assert new.conditions["bearing"] == Range(3, 9)
    assert new.conditions["asonar4"] == Range(110, INF)
    assert new.conditions["object"] == Members(("animal",))
    bits = new.conditions["bits"].text
    assert bits.count("#") == 2 and all(c in ("#", b) for c, b in zip(bits, "1010", strict=True))
    assert new.actions == {"turn": Members((-15,)), "speed": Members(("medium",))}
    for s in new.stats.values():
        assert (s.mean, s.var, s.strength, s.fired) == (0.9, 0.0, 0.9, 0)
    assert (new.id, new.parents, new.born) == (2, (1,), 3)
    assert matches(DOM, new, reads) == len(DOM.sensors)
    check_rule(DOM, new)


def test_specialize_halves_a_partial_cyclic_arc_and_a_named_range():
    src = rule({"bearing": Range(11, 5), "range": Range(200, 900)}, rid=4, mean=0.2)
    reads = readings_of(bearing=2, range=700)
    new = specialize(Plan([src]), one_step_trace(reads), np.random.default_rng(1),
                     ctx_for(Plan([src])))
    # arc 11,12,1,..,5 around reading 2: 3 steps each side -> halved (rounded towards it)
    assert new.conditions["bearing"] == Range(1, 3)
    assert new.conditions["range"] == Range(500, 800)


def test_specialize_covers_a_reading_the_condition_misses():
    src = rule({"range": Range(200, 400), "object": Members(("plant",))}, mean=0.2)
    reads = readings_of(range=1000)
    reads[S_INDEX["object"]] = OBJECT.index("dog")
    new = specialize(Plan([src]), one_step_trace(reads), np.random.default_rng(0),
                     ctx_for(Plan([src])))
    assert new.conditions["range"] == Range(600, 1000)
    assert new.conditions["object"] == Members(("dog",))
    assert matches(DOM, new, reads) == len(DOM.sensors)


def test_specialize_narrows_each_sensor_with_the_set_probability():
    """``specialize_sensors`` p: each sensor narrowed with probability p, else the winner's."""
    src = rule({"range": Range(200, 900)}, rid=4, mean=0.2)
    reads = readings_of(range=700, time=4, bearing=6, asonar4=20)
    plan = Plan([src])
    full = specialize(plan, one_step_trace(reads), np.random.default_rng(3), ctx_for(plan))
    kept = specialize(plan, one_step_trace(reads), np.random.default_rng(3),
                      ctx_for(plan, specialize_sensors=0.0))
    assert kept.conditions == src.conditions  # nothing narrowed: the winner's conditions
    assert kept.actions == full.actions
    counts = []
    for seed in range(200):
        new = specialize(plan, one_step_trace(reads), np.random.default_rng(seed),
                         ctx_for(plan, specialize_sensors=0.25))
        assert matches(DOM, new, reads) == len(DOM.sensors)
        counts.append(sum(new.conditions.get(s.name) != src.conditions.get(s.name)
                          for s in DOM.sensors))
    narrowed = len([s for s in DOM.sensors
                    if full.conditions.get(s.name) != src.conditions.get(s.name)])
    assert abs(np.mean(counts) / narrowed - 0.25) < 0.05


def test_specialize_only_general_rules():
    """The paper specializes general rules: a rule already narrow on most sensors is not."""
    narrow = rule({"range": Range(200, 400), "time": Range(2, 5), "bearing": Range(3, 5),
                   "asonar4": Range(10, 50)}, mean=0.2)
    broad = rule({"range": Range(200, 400)}, mean=0.2)
    reads = readings_of(range=300, time=3, bearing=4, asonar4=20)
    rng = np.random.default_rng(0)
    assert generality(DOM, broad) > 0.75 > generality(DOM, narrow)
    gate = {"specialize_generality": 0.75}
    assert specialize(Plan([narrow]), one_step_trace(reads), rng,
                      ctx_for(Plan([narrow]), **gate)) is None
    assert specialize(Plan([narrow]), one_step_trace(reads), rng,
                      ctx_for(Plan([narrow]))) is not None  # the gate is off by default
    assert specialize(Plan([broad]), one_step_trace(reads), rng,
                      ctx_for(Plan([broad]), **gate)) is not None


def test_specialize_needs_success_and_low_strength():
    plan = Plan([rule(mean=0.5)])
    reads = readings_of(range=500)
    rng = np.random.default_rng(0)
    assert specialize(plan, one_step_trace(reads, status=FAILURE), rng, ctx_for(plan)) is None
    assert specialize(plan, one_step_trace(reads, status=TIMEOUT), rng, ctx_for(plan)) is None
    assert specialize(plan, one_step_trace(reads, payoff=0.5), rng, ctx_for(plan)) is None
    assert specialize(plan, one_step_trace(reads, winner=-1), rng, ctx_for(plan)) is None
    no_steps = one_step_trace(reads)
    no_steps.steps[:] = 0
    assert specialize(plan, no_steps, rng, ctx_for(plan)) is None
    unrecorded = Trace(np.array([0.9]), np.array([SUCCESS]), np.array([1]))
    assert specialize(plan, unrecorded, rng, ctx_for(plan)) is None
    assert specialize(plan, one_step_trace(reads, payoff=0.6), rng, ctx_for(plan)) is not None


def test_specialize_refuses_a_duplicate():
    plan = Plan([rule(mean=0.1)])
    trace = one_step_trace(readings_of(range=500, bits=0b0110))
    first = specialize(plan, trace, np.random.default_rng(5), ctx_for(plan))
    grown = Plan(plan.rules + [first])
    assert specialize(grown, trace, np.random.default_rng(5), ctx_for(grown)) is None


def test_specialize_omits_conditions_that_stay_full():
    tiny = LinearSensor("one", (7,))

    class Tiny(FakeDomain):
        sensors = (tiny, CyclicSensor("flip", (0, 1)))

    plan = Plan([rule(mean=0.0)])
    counter = itertools.count(10)
    ctx = OpContext(Tiny(), 0, LearnSettings(), lambda: next(counter))
    trace = one_step_trace([0, 1])
    new = specialize(plan, trace, np.random.default_rng(0), ctx)
    assert "one" not in new.conditions
    assert new.conditions["flip"] == Range(1, 1)


def test_specialize_structured_middle_depth():
    src = rule({"object": Members(("living",))}, mean=0.0)
    reads = readings_of()
    reads[S_INDEX["object"]] = OBJECT.index("tree")
    new = specialize(Plan([src]), one_step_trace(reads), np.random.default_rng(0),
                     ctx_for(Plan([src])))
    # living (depth 1) .. tree (depth 3): middle depth 2 -> plant
    assert new.conditions["object"] == Members(("plant",))


# --------------------------------------------------------------------------------------
# CREEP and MUTATION
# --------------------------------------------------------------------------------------

def only(cond_or_action: dict, *, controls=False):
    """A plan of one rule that has exactly this one condition (or these actions)."""
    if controls:
        return Plan([rule({}, cond_or_action, rid=3)])
    return Plan([rule(cond_or_action, {}, rid=3)])


def test_creep_paper_example():
    plan = only({"asonar4": Range(150, 200)})
    seen = outcomes(creep, plan, EMPTY_TRACE, lambda r: r.conditions["asonar4"])
    assert seen == {Range(140, 200), Range(160, 200), Range(150, 190), Range(150, INF)}


def test_creep_keeps_linear_ranges_legal():
    plan = only({"range": Range(0, 0)})
    assert outcomes(creep, plan, EMPTY_TRACE, lambda r: r.conditions["range"]) == {
        Range(0, 100)}
    plan = only({"asonar4": Range(200, INF)})
    assert outcomes(creep, plan, EMPTY_TRACE, lambda r: r.conditions["asonar4"]) == {
        Range(190, INF), Range(200, 200)}


def test_creep_cyclic_wraps():
    plan = only({"bearing": Range(12, 2)})
    seen = outcomes(creep, plan, EMPTY_TRACE, lambda r: r.conditions["bearing"])
    assert seen == {Range(11, 2), Range(1, 2), Range(12, 3), Range(12, 1)}


def test_creep_structured_swaps_for_a_sibling():
    plan = only({"object": Members(("coral",))})
    seen = outcomes(creep, plan, EMPTY_TRACE, lambda r: r.conditions["object"])
    assert seen == {Members(("rock",)), Members(("dog",))}


def test_creep_pattern_moves_one_char_through_hash():
    plan = only({"bits": Pattern("10#1")})
    seen = outcomes(creep, plan, EMPTY_TRACE, lambda r: r.conditions["bits"].text)
    assert seen == {"#0#1", "1##1", "1001", "1011", "10##"}


def test_creep_actions_move_to_a_neighbouring_setting():
    plan = only({"turn": Members((-15,)), "speed": Members(("medium",))}, controls=True)
    seen = outcomes(creep, plan, EMPTY_TRACE, lambda r: (r.actions["turn"], r.actions["speed"]))
    assert seen == {(Members((-20,)), Members(("medium",))),
                    (Members((-10,)), Members(("medium",))),
                    (Members((-15,)), Members(("low",))),
                    (Members((-15,)), Members(("high",)))}


def test_mutation_linear_bound_gets_a_random_grid_value():
    plan = only({"asonar4": Range(150, 200)})
    seen = outcomes(mutation, plan, EMPTY_TRACE, lambda r: r.conditions.get("asonar4", ANY),
                    n=600)
    for cond in seen:  # one bound changed (the other may have swapped places)
        assert cond != Range(150, 200) and {cond.lo, cond.hi} & {150, 200}
        check_rule(DOM, rule({"asonar4": cond}))
    assert Range(10, 200) in seen and Range(150, INF) in seen  # the paper's example


def test_mutation_action_any_becomes_one_setting():
    plan = only({"speed": ANY}, controls=True)
    seen = outcomes(mutation, plan, EMPTY_TRACE, lambda r: r.actions["speed"])
    assert seen == {Members(("low",)), Members(("medium",)), Members(("high",))}


def test_mutation_pattern_and_structured():
    plan = only({"bits": Pattern("1111")})
    seen = outcomes(mutation, plan, EMPTY_TRACE, lambda r: r.conditions["bits"].text)
    assert len(seen) == 8 and all(sum(a != b for a, b in zip(t, "1111", strict=True)) == 1
                                  for t in seen)
    plan = only({"object": Members(("dog",))})
    seen = outcomes(mutation, plan, EMPTY_TRACE, lambda r: r.conditions.get("object"))
    assert None in seen  # "thing" admits everything: omitted
    assert {m.values[0] for m in seen if m} == set(OBJECT.nodes) - {"dog", "thing"}


def test_mutation_inherits_statistics():
    src = rule({"range": Range(100, 500)}, mean=0.7, var=0.04, rid=9)
    src.stats["turn"].matched = 5
    new = mutation(Plan([src]), EMPTY_TRACE, np.random.default_rng(3), ctx_for(Plan([src])))
    for s in new.stats.values():
        assert s.mean == 0.7 and s.var == 0.04 and s.matched == s.active == s.fired == 0
        assert s.strength == pytest.approx(0.7 - 0.1 * 0.2)
    assert new.parents == (9,) and new.id == 10


# --------------------------------------------------------------------------------------
# GENERALIZE
# --------------------------------------------------------------------------------------

def test_generalize_widens_failing_conditions_just_enough():
    src = rule({
        "range": Range(300, 600),
        "time": Range(0, 10),
        "bearing": Range(2, 4),
        "asonar4": Range(10, 100),
        "object": Members(("plant",)),
        "bits": Pattern("11##"),
    }, mean=0.8, var=0.01, rid=5)
    reads = readings_of(range=800, time=5, bearing=6, asonar4=INF, bits=0b0110)
    reads[S_INDEX["object"]] = OBJECT.index("dog")
    plan = Plan([src])
    trace = one_step_trace(reads, partial=True)
    new = generalize(plan, trace, np.random.default_rng(0), ctx_for(plan))
    assert new.conditions == {
        "range": Range(300, 800),
        "time": Range(0, 10),
        "bearing": Range(2, 6),
        "asonar4": Range(10, INF),
        "object": Members(("plant", "dog")),
        "bits": Pattern("#1##"),
    }
    assert new.actions == src.actions and new.parents == (5,)
    assert all(s.mean == 0.8 and s.var == 0.01 for s in new.stats.values())
    assert matches(DOM, new, reads) == len(DOM.sensors)


def test_generalize_cyclic_extends_the_nearer_side():
    src = rule({"bearing": Range(2, 4)}, rid=5)
    plan = Plan([src])
    trace = one_step_trace(readings_of(bearing=12), partial=True)
    new = generalize(plan, trace, np.random.default_rng(0), ctx_for(plan))
    assert new.conditions["bearing"] == Range(12, 4)


def test_generalize_needs_a_partial_match_in_a_success():
    """Partial per control: the winner itself does not match the step's readings."""
    plan = Plan([rule({"range": Range(300, 600)})])
    reads = readings_of(range=800)
    rng = np.random.default_rng(0)
    full = one_step_trace(readings_of(range=500), partial=False)
    assert generalize(plan, full, rng, ctx_for(plan)) is None
    # another control's rule may have matched fully at that step: still a partial win
    assert generalize(plan, one_step_trace(reads, partial=False), rng, ctx_for(plan)) \
        is not None
    assert generalize(plan, one_step_trace(reads, partial=True, status=FAILURE), rng,
                      ctx_for(plan)) is None


# --------------------------------------------------------------------------------------
# MERGE
# --------------------------------------------------------------------------------------

def covers(big: Rule, small: Rule) -> bool:
    for s in DOM.sensors:
        a, b = big.conditions.get(s.name), small.conditions.get(s.name)
        if a is None:
            continue
        if isinstance(s, PatternSensor):
            ca, ba = pattern_bits(s, a)
            cb, bb = pattern_bits(s, b) if b is not None else (0, 0)
            if ca & ~cb or (bb & ca) != ba:
                return False
        else:
            ma = condition_mask(s, a)
            mb = condition_mask(s, b) if b is not None else np.ones_like(ma)
            if (mb & ~ma).any():
                return False
    return True


def test_merge_hull_covers_both():
    acts = {"turn": Members((5,))}
    a = rule({"range": Range(300, 600), "bearing": Range(11, 2), "object": Members(("animal",)),
              "bits": Pattern("1#0#")}, acts, mean=0.8, var=0.01, rid=1)
    b = rule({"range": Range(500, 900), "bearing": Range(1, 4),
              "object": Members(("dog", "plant")),
              "bits": Pattern("110#"), "time": Range(3, 5)}, acts, mean=0.6, var=0.04, rid=2)
    weak = rule({"range": Range(0, 100)}, acts, mean=0.1, rid=3)
    plan = Plan([a, b, weak])
    new = merge(plan, EMPTY_TRACE, np.random.default_rng(0), ctx_for(plan))
    assert new.conditions == {"range": Range(300, 900), "bearing": Range(11, 4),
                              "object": Members(("animal", "dog", "plant")),
                              "bits": Pattern("1#0#")}
    assert set(new.parents) == {1, 2} and new.actions == acts
    assert new.stats["turn"].mean == pytest.approx(0.7) and new.stats["turn"].var == 0.04
    assert covers(new, a) and covers(new, b)


def test_merge_needs_equal_actions_overlap_and_strength():
    a = rule({"range": Range(300, 600)}, {"turn": Members((5,))}, mean=0.8, rid=1)
    b = rule({"range": Range(800, 900)}, {"turn": Members((5,))}, mean=0.8, rid=2)
    plan = Plan([a, b])
    rng = np.random.default_rng(0)
    assert merge(plan, EMPTY_TRACE, rng, ctx_for(plan)) is None  # disjoint ranges
    c = rule({"range": Range(500, 900)}, {"turn": Members((10,))}, mean=0.8, rid=3)
    assert merge(Plan([a, c]), EMPTY_TRACE, rng, ctx_for(plan)) is None  # other action
    d = rule({"range": Range(500, 900)}, {"turn": Members((5,))}, mean=0.1, rid=4)
    strong = rule({"time": Range(0, 3)}, {"speed": ANY}, mean=0.9, rid=5)
    assert merge(Plan([a, d, strong]), EMPTY_TRACE, rng, ctx_for(plan)) is None  # d is weak
    e = rule({"range": Range(500, 900)}, {"turn": Members((5,))}, mean=0.8, rid=4)
    assert merge(Plan([a, e, strong]), EMPTY_TRACE, rng, ctx_for(plan)) is not None
    nested = rule({"range": Range(400, 500)}, {"turn": Members((5,))}, mean=0.8, rid=6)
    assert merge(Plan([a, nested]), EMPTY_TRACE, rng, ctx_for(plan)) is None  # hull == a


def test_merge_pattern_overlap_and_cyclic_smaller_arc():
    acts = {"speed": Members(("low",))}
    a = rule({"bits": Pattern("10##")}, acts, rid=1)
    b = rule({"bits": Pattern("11##")}, acts, rid=2)
    assert merge(Plan([a, b]), EMPTY_TRACE, np.random.default_rng(0), ctx_for(Plan([a]))) is None
    c = rule({"bits": Pattern("1#1#"), "bearing": Range(1, 2)}, acts, rid=3)
    d = rule({"bits": Pattern("1##0"), "bearing": Range(10, 12)}, acts, rid=4)
    new = merge(Plan([c, d]), EMPTY_TRACE, np.random.default_rng(0), ctx_for(Plan([c, d])))
    assert new is None  # bearing arcs do not overlap
    d = rule({"bits": Pattern("1##0"), "bearing": Range(10, 1)}, acts, rid=4)
    new = merge(Plan([c, d]), EMPTY_TRACE, np.random.default_rng(0), ctx_for(Plan([c, d])))
    assert new.conditions == {"bits": Pattern("1###"), "bearing": Range(10, 2)}


# --------------------------------------------------------------------------------------
# DELETE
# --------------------------------------------------------------------------------------

def test_delete_below_trigger_keeps_everything():
    rules = [rule(mean=0.0, fired=0, rid=i) for i in range(1, 5)]
    out = delete(Plan(rules), ctx_for(Plan(rules), delete_trigger=4))
    assert [r.id for r in out.rules] == [1, 2, 3, 4]


def test_delete_respects_age_and_goes_weakest_first():
    acts = {"turn": Members((0,))}
    rules = [
        rule({"range": Range(0, 100)}, acts, mean=0.05, rid=1, born=7),   # weak but young
        rule({"range": Range(0, 200)}, acts, mean=0.06, rid=2, born=0),   # weak
        rule({"range": Range(0, 300)}, acts, mean=0.9, rid=3, born=0, fired=0),  # inactive
        rule({"range": Range(0, 400)}, acts, mean=0.07, rid=4, born=0),   # weak
        rule({"time": Range(0, 5)}, acts, mean=0.8, rid=5, born=0),       # fine
        rule({"time": Range(1, 2)}, acts, mean=0.6, rid=6, born=0),       # subsumed by 5
    ]
    plan = Plan(rules)
    before = copy.deepcopy(plan)
    out = delete(plan, ctx_for(plan, generation=8, delete_trigger=4, min_age=2))
    assert [r.id for r in out.rules] == [1, 3, 5, 6]
    out = delete(plan, ctx_for(plan, generation=8, delete_trigger=2, min_age=2))
    assert [r.id for r in out.rules] == [1, 5]
    assert plan == before


def test_delete_counts_rules_idle_in_the_latest_evaluation_as_inactive():
    """'Has not fired recently': a rule that fired long ago but not in the last evaluation."""
    rules = [rule({"range": Range(0, 100 * k)}, {"turn": Members((5 * k,))}, mean=0.8, rid=k,
                  born=0, fired=9) for k in (1, 2, 3)]
    plan = Plan(rules)
    active = np.zeros((4, 3, 2), dtype=bool)
    active[:, 0, 0] = active[1, 2, 0] = True  # rule 2 idle in every episode
    trace = Trace(np.zeros(4), np.zeros(4, dtype=np.int64), np.ones(4, dtype=np.int64),
                  active=active)
    out = delete(plan, ctx_for(plan, generation=10, delete_trigger=2), trace)
    assert [r.id for r in out.rules] == [1, 3]
    assert len(delete(plan, ctx_for(plan, generation=10, delete_trigger=2))) == 3


def test_delete_never_empties_and_keeps_a_subsumer():
    twins = [rule({"time": Range(0, 5)}, mean=0.8, rid=i) for i in (1, 2, 3)]
    out = delete(Plan(twins), ctx_for(Plan(twins), generation=10, delete_trigger=1))
    assert [r.id for r in out.rules] == [3]
    dead = [rule(mean=0.0, fired=0, rid=i) for i in (1, 2)]
    out = delete(Plan(dead), ctx_for(Plan(dead), generation=10, delete_trigger=1))
    assert len(out) == 1


# --------------------------------------------------------------------------------------
# Properties over random legal plans and traces
# --------------------------------------------------------------------------------------

@st.composite
def conditions(draw, sensor):
    if draw(st.integers(0, 9)) == 0:
        return ANY
    if isinstance(sensor, PatternSensor):
        return Pattern(draw(st.text("01#", min_size=sensor.length, max_size=sensor.length)))
    if isinstance(sensor, StructuredSensor):
        nodes = draw(st.lists(st.sampled_from(sensor.nodes), min_size=1, max_size=3,
                              unique=True))
        return Members(tuple(nodes))
    n = sensor.n_values
    if draw(st.integers(0, 5)) == 0:
        idx = draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=3, unique=True))
        return Members(tuple(sensor.value(i) for i in idx))
    if isinstance(sensor, LinearSensor):
        lo = draw(st.integers(0, len(sensor.values) - 1))
        hi = draw(st.integers(lo, n - 1))
    else:
        lo, hi = draw(st.integers(0, n - 1)), draw(st.integers(0, n - 1))
    return Range(sensor.value(lo), sensor.value(hi))


@st.composite
def actions(draw, control):
    kind = draw(st.integers(0, 2))
    n = control.n_settings
    if kind == 0:
        return ANY
    if kind == 1 and control.numeric:
        lo = draw(st.integers(0, n - 1))
        hi = draw(st.integers(lo, n - 1))
        return Range(control.settings[lo], control.settings[hi])
    idx = draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=3, unique=True))
    return Members(tuple(control.settings[i] for i in idx))


@st.composite
def rules(draw, rid):
    names = draw(st.lists(st.sampled_from([s.name for s in DOM.sensors]), unique=True))
    conds = {n: draw(conditions(SENSORS[n])) for n in names}
    cnames = draw(st.lists(st.sampled_from(list(CONTROLS)), min_size=1, unique=True))
    acts = {c: draw(actions(CONTROLS[c])) for c in cnames}
    stats = {}
    for c in cnames:
        mean = draw(st.floats(0, 1))
        var = draw(st.sampled_from([0.0, 0.01, 0.25]))
        s = ControlStats.fresh(mean, 0.1, var)
        s.fired = draw(st.integers(0, 2))
        stats[c] = s
    return Rule(conds, acts, stats, id=rid, born=draw(st.integers(0, 10)))


@st.composite
def plans(draw):
    n = draw(st.integers(1, 7))
    base = draw(st.integers(1, 50))
    out = Plan([draw(rules(base + 3 * i)) for i in range(n)])
    if draw(st.booleans()):  # equal actions make MERGE and subsumption happen
        acts = dict(out.rules[0].actions)
        for r in out.rules:
            r.actions = dict(acts)
            r.stats = {c: r.stats.get(c, ControlStats.fresh(0.5)) for c in acts}
    return out


def random_trace(plan: Plan, seed: int) -> Trace:
    g = np.random.default_rng(seed)
    n_e, n_t = int(g.integers(1, 4)), int(g.integers(1, 5))
    readings = np.stack([g.integers(0, s.n_values, size=(n_e, n_t)) for s in DOM.sensors], -1)
    acts = np.stack([g.integers(0, c.n_settings, size=(n_e, n_t)) for c in DOM.controls], -1)
    return Trace(
        payoffs=g.random(n_e),
        status=g.choice([SUCCESS, SUCCESS, FAILURE, TIMEOUT], size=n_e),
        steps=g.integers(0, n_t + 1, size=n_e),
        readings=readings,
        actions=acts,
        winners=g.integers(-1, len(plan), size=(n_e, n_t, len(DOM.controls))),
        partial=g.random((n_e, n_t)) < 0.5,
    )


PROPERTY = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


def _candidates_reference(plan, trace, facts, partial, low):
    """``_find_candidates`` as a mask over (episode, step, control), then ``argwhere``."""
    from samuel.learn.operators import _strength_table, _won_by_partial_match

    winners = np.asarray(trace.winners)
    n_e, n_t, _ = winners.shape
    ok = (winners >= 0) & (winners < len(plan))
    ok &= (np.asarray(trace.status)[:n_e] == SUCCESS)[:, None, None]
    ok &= (np.arange(n_t)[None, :] < np.asarray(trace.steps)[:n_e, None])[:, :, None]
    if partial and ok.any():
        ok &= _won_by_partial_match(facts.matrix, trace, ok, DOM)
    if low and ok.any():
        table = _strength_table(plan, DOM.controls)
        strength = table[np.clip(winners, 0, max(len(plan) - 1, 0)),
                         np.arange(winners.shape[2])[None, None, :]]
        ok &= strength < np.asarray(trace.payoffs, dtype=float)[:n_e, None, None]
    return np.argwhere(ok)


@PROPERTY
@given(plan=plans(), seed=st.integers(0, 2**32 - 1), logged=st.booleans(),
       small=st.booleans())
def test_candidates_are_the_mask_they_stand_for(plan, seed, logged, small):
    """The compiled scan (``tracescan.candidate_rows``) gives the rows of the candidate
    mask, for every kind, with and without the kernel's full-match log."""
    from samuel.learn.operators import PlanFacts, _find_candidates

    trace = random_trace(plan, seed)
    g = np.random.default_rng(seed + 1)
    if logged:
        trace.full = g.random(np.shape(trace.winners)) < 0.5
    if small:
        trace.winners = np.asarray(trace.winners, dtype=np.int16)
    for partial in (False, True):
        for low in (False, True):
            facts = PlanFacts(DOM, plan.rules)
            got = _find_candidates(plan, trace, facts, partial=partial, low=low)
            want = _candidates_reference(plan, trace, facts, partial, low)
            assert got.shape == want.shape and np.array_equal(got, want), (partial, low)


def test_candidates_read_the_evaluations_strengths_as_the_rules():
    """SPECIALIZE's low-strength candidates from the evaluation's statistics (a winner
    names the control it won) equal those from the rules' own strengths."""
    from samuel import domains
    from samuel.cps.evaluate import evaluate
    from samuel.cps.rng import episode_seeds
    from samuel.lang.parse import load_plan
    from samuel.learn.operators import PlanFacts, _find_candidates

    auv = domains.make("auv")
    plan = load_plan(auv.initial_plan_path(), auv, initial_mean=auv.initial_mean())
    seeds = np.stack([episode_seeds(7, 0, 0, 40)])
    trace = evaluate(auv, [plan], seeds, learn=True, record="successes")[0]
    assert trace.stats is not None and len(trace.successes) > 0
    bare = copy.copy(trace)
    bare.stats = None
    facts = PlanFacts(auv, plan.rules)
    got = _find_candidates(plan, trace, facts, partial=False, low=True)
    want = _find_candidates(plan, bare, facts, partial=False, low=True)
    assert len(want) > 0 and np.array_equal(got, want)


@pytest.mark.parametrize("name", sorted(CREATIVE))
@PROPERTY
@given(plan=plans(), seed=st.integers(0, 2**32 - 1), generation=st.integers(0, 20))
def test_creative_operators_make_legal_new_rules(name, plan, seed, generation):
    for p in plan.rules:
        check_rule(DOM, p)
    op = CREATIVE[name]
    trace = random_trace(plan, seed)
    before = copy.deepcopy(plan)
    ctx = ctx_for(plan, generation=generation)
    fresh = plan.max_id() + 1
    new = op(plan, trace, np.random.default_rng(seed), ctx)
    assert plan == before
    if new is None:
        return
    check_rule(DOM, new)
    assert new.id == fresh and new.born == generation
    ids = {r.id for r in plan.rules}
    assert set(new.parents) <= ids and len(new.parents) == (2 if name == "merge" else 1)
    assert set(new.stats) == set(new.actions)
    assert all(s.matched == s.active == s.fired == 0 for s in new.stats.values())
    assert not any(new.same_behaviour(r) for r in plan.rules)
    for cname, cond in new.conditions.items():  # full conditions are omitted
        s = SENSORS[cname]
        if isinstance(s, PatternSensor):
            assert pattern_bits(s, cond)[0] != 0
        else:
            assert not condition_mask(s, cond).all()
    if name in ("specialize", "generalize"):  # the new rule matches the step it came from
        steps = [(e, t) for e in range(len(trace.steps)) for t in range(trace.steps[e])]
        assert any(matches(DOM, new, trace.readings[e, t]) == len(DOM.sensors)
                   for e, t in steps)


@PROPERTY
@given(plan=plans(), trigger=st.integers(1, 8), min_age=st.integers(0, 5),
       generation=st.integers(0, 15))
def test_delete_returns_a_legal_nonempty_subplan(plan, trigger, min_age, generation):
    before = copy.deepcopy(plan)
    ctx = ctx_for(plan, generation=generation, delete_trigger=trigger, min_age=min_age)
    out = delete(plan, ctx)
    assert plan == before
    assert 1 <= len(out) <= len(plan)
    assert len(out) >= min(len(plan), trigger)
    kept = {id(r) for r in out.rules}
    assert kept <= {id(r) for r in plan.rules}
    if len(plan) <= trigger:
        assert len(out) == len(plan)
    for r in plan.rules:
        if id(r) not in kept:
            assert generation - r.born >= min_age
    for r in out.rules:
        check_rule(DOM, r)


def _values(sensor) -> range:
    return range(1 << sensor.length) if isinstance(sensor, PatternSensor) else \
        range(sensor.n_values)


@PROPERTY
@given(plan=plans())
def test_rule_vectors_give_the_inclusions_and_overlaps_of_the_sets(plan):
    """DELETE's subsumption and MERGE's overlap, computed on bit vectors, equal the sets."""
    from samuel.learn.operators import _admits, _overlap_matrix, _superset_matrix

    rules = plan.rules
    sup, ovl = _superset_matrix(DOM, rules), _overlap_matrix(DOM, rules)
    for i, a in enumerate(rules):
        for j, b in enumerate(rules):
            admitted = [({v for v in _values(s) if _admits(s, a.conditions.get(s.name), v)},
                         {v for v in _values(s) if _admits(s, b.conditions.get(s.name), v)})
                        for s in DOM.sensors]
            assert sup[j, i] == all(sa <= sb for sa, sb in admitted)
            assert ovl[i, j] == all(sa & sb for sa, sb in admitted)


def test_a_new_rule_that_behaves_like_one_of_the_plan_is_dropped_memo_or_not():
    """``_finish`` remembers a plan's behaviours; one context used on another plan, or on
    the same plan after it changed, must not answer from the old plan."""
    from samuel.learn.operators import _finish

    a = rule({"range": Range(100, 500)}, {"turn": Members((5,))}, rid=1)
    b = rule({"bearing": Range(3, 5)}, {"speed": Members(("low",))}, rid=2)
    plan_a, plan_b = Plan([a]), Plan([b])
    ctx = ctx_for(plan_a)
    # the same sets written another way ([100 .. 500] with an ANY) is the same behaviour
    same_a = {"range": Range(100, 500), "time": ANY}
    assert _finish(plan_a, ctx, same_a, dict(a.actions), {}, (1,)) is None
    assert _finish(plan_b, ctx, same_a, dict(a.actions), {}, (1,)) is not None
    assert _finish(plan_b, ctx, dict(b.conditions), dict(b.actions), {}, (2,)) is None
    plan_b.rules.append(a)  # the plan changed under the same context
    assert _finish(plan_b, ctx, same_a, dict(a.actions), {}, (1,)) is None
    plan_b.rules[1] = rule({"range": Range(0, 100)}, {"turn": Members((5,))}, rid=3)
    assert _finish(plan_b, ctx, same_a, dict(a.actions), {}, (1,)) is not None


def _same_rule(a: Rule | None, b: Rule | None) -> bool:
    if a is None or b is None:
        return a is b
    return (a.conditions, a.actions, a.stats, a.parents, a.born) == \
        (b.conditions, b.actions, b.stats, b.parents, b.born)


@PROPERTY
@given(plan=plans(), seed=st.integers(0, 2**32 - 1),
       picks=st.lists(st.sampled_from(sorted(CREATIVE)), min_size=1, max_size=8))
def test_one_context_for_many_operators_gives_what_fresh_contexts_give(plan, seed, picks):
    """The operators of a ``modify`` call share what they read of the plan (``PlanFacts``,
    on the context): any sequence of them, then DELETE of the plan they grew, gives the
    same rules and draws as when every call has a context of its own."""
    trace = random_trace(plan, seed)
    shared = ctx_for(plan)
    g1, g2 = np.random.default_rng(seed), np.random.default_rng(seed)
    grown = Plan(list(plan.rules))
    for name in picks:
        fresh = ctx_for(plan)
        a = CREATIVE[name](plan, trace, g1, shared)
        b = CREATIVE[name](plan, trace, g2, fresh)
        assert _same_rule(a, b)
        if a is not None:
            grown.rules.append(a)
    assert g1.random() == g2.random()
    kept = delete(grown, shared, trace)
    alone = delete(grown, ctx_for(plan), trace)
    assert [id(r) for r in kept.rules] == [id(r) for r in alone.rules]


@PROPERTY
@given(plan=plans(), more=plans())
def test_plan_facts_extended_equal_the_facts_of_the_longer_plan(plan, more):
    from samuel.learn.operators import PlanFacts

    head = PlanFacts(DOM, plan.rules)
    head.strengths, head.matrix, head.behaviours  # made before extending  # noqa: B018
    longer = head.extended(more.rules)
    whole = PlanFacts(DOM, plan.rules + more.rules)
    assert longer.holds(plan.rules + more.rules)
    assert np.array_equal(longer.strengths, whole.strengths)
    assert np.array_equal(longer.matrix, whole.matrix)
    assert longer.akeys == whole.akeys and longer.behaviours == whole.behaviours
    assert whole.strengths.tolist() == [r.strength() for r in whole.rules]


@given(st.lists(st.floats(-2.0, 2.0, allow_nan=False), min_size=1, max_size=90),
       st.integers(0, 3))
@settings(max_examples=300, deadline=None)
def test_median_is_numpys(values, repeat):
    """MERGE's median of strengths (``_median``) equals numpy's, ties included."""
    from samuel.learn.operators import _median

    x = np.array(values * (repeat + 1))
    assert _median(x) == float(np.median(x))


@PROPERTY
@given(plan=plans())
def test_merge_pairs_are_the_strong_overlapping_pairs_of_equal_actions(plan):
    """``_merge_pairs`` against the definition, pair by pair, in MERGE's order."""
    from samuel.learn.operators import PlanFacts, _merge_pairs, _overlap_matrix

    rules = plan.rules
    strength = [r.strength() for r in rules]
    strong = [i for i in range(len(rules)) if strength[i] >= float(np.median(strength))]
    groups: dict[tuple, list[int]] = {}
    for i in strong:
        sets = sorted((k, tuple(action_mask(CONTROLS[k], v).tolist()))
                      for k, v in rules[i].actions.items())  # equal settings, not text
        groups.setdefault(tuple(sets), []).append(i)
    want = []
    for members in groups.values():
        ovl = _overlap_matrix(DOM, [rules[i] for i in members])
        want += [(members[x], members[y]) for x in range(len(members))
                 for y in range(x + 1, len(members)) if ovl[x, y]]
    first, second = _merge_pairs(PlanFacts(DOM, rules))
    assert list(zip(first, second, strict=True)) == want


@PROPERTY
@given(rates=st.lists(st.sampled_from([0.0, 0.25, 1.0, 2.0, 3.7]), min_size=1, max_size=7),
       seed=st.integers(0, 2**32 - 1))
def test_modify_draws_its_operators_as_generator_choice_would(rates, seed):
    """``modify`` picks operators by ``choice_cdf``: the same index from the same double as
    ``Generator.choice(n, p=p)``, and the generator left in the same state."""
    from bisect import bisect_right

    from samuel.learn.modify import choice_cdf

    r = np.array(rates)
    if r.sum() == 0:
        r[0] = 1.0
    p = r / r.sum()
    a, b = np.random.default_rng(seed), np.random.default_rng(seed)
    cdf = choice_cdf(p)
    for _ in range(30):
        assert bisect_right(cdf, a.random()) == int(b.choice(len(p), p=p))
    assert a.bit_generator.state == b.bit_generator.state


def test_the_logged_full_matches_are_the_gathered_ones():
    """An evaluation logs whether each control's winner matched every sensor
    (``trace.full``); GENERALIZE's test reads that log, and it says what the gather over
    the rules' value sets says (AUV, the paper's rules after a few generations)."""
    from samuel import domains
    from samuel.cps.evaluate import evaluate
    from samuel.cps.rng import episode_seeds
    from samuel.lang.parse import load_plan
    from samuel.learn.loop import Learner, initial_population
    from samuel.learn.operators import PlanFacts, _won_by_partial_match

    d = domains.make("auv")
    s = LearnSettings.for_domain(d, population=8, episodes=6, test_episodes=0, seed=5)
    seed_plan = load_plan(d.initial_plan_path(), d, initial_mean=d.initial_mean())
    learner = Learner(d, s, initial_population(d, s, seed_plan))
    for _ in range(3):
        learner.step()
    plans = [p.copy() for p in learner.population]
    # the paper's rules without the general one and one of the bearing rules: then some
    # steps have no full match, and some a full match that does not name speed
    plans.append(Plan([r.copy() for k, r in enumerate(seed_plan.rules)
                       if r.conditions and k != 2]))
    plans[-1].rules.append(Rule(conditions={"range": Range(0, 500)},
                                actions={"speed": Members((10,))}))
    seeds = np.stack([episode_seeds(5, 99, k, 12) for k in range(len(plans))])
    traces = evaluate(d, plans, seeds, record=True)
    partial_wins = 0
    for plan, trace in zip(plans, traces, strict=True):
        assert trace.full is not None and trace.full.shape == trace.winners.shape
        ok = (trace.winners >= 0) & (trace.winners < len(plan))
        n_t = ok.shape[1]
        ok &= (np.arange(n_t)[None, :] < trace.steps[:, None])[:, :, None]  # decisions
        matrix = PlanFacts(d, plan.rules).matrix
        logged = _won_by_partial_match(matrix, trace, ok, d)
        trace.full = None
        gathered = _won_by_partial_match(matrix, trace, ok, d)
        assert np.array_equal(logged, gathered)
        partial_wins += int(gathered.sum())
    assert partial_wins > 0  # the test sees both kinds of winner
