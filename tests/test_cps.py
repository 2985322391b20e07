"""The performance module: compiled masks, decision steps, credit, determinism, bid bias.

Every check compares the compiled kernel with a slow pure-Python reference written here from
the documented semantics (``samuel.cps.decide`` docstring, SPEC sections 2 and 3), never
with the kernel's own helpers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from samuel.cps.compile import compile_plans
from samuel.cps.evaluate import CPSSettings, evaluate
from samuel.cps.rng import episode_seeds
from samuel.cps.trace import SUCCESS, TIMEOUT
from samuel.domains import make
from samuel.lang import semantics
from samuel.lang.rule import ANY, ControlStats, Members, Pattern, Plan, Range, Rule
from samuel.lang.sensors import (
    INF,
    Control,
    CyclicSensor,
    LinearSensor,
    PatternSensor,
    StructuredSensor,
    grid,
)

MOVES = ("north", "east", "south", "west", "stay")


@dataclass
class Sig:
    """A bare domain signature for compile_plans / matches."""

    sensors: tuple
    controls: tuple


@pytest.fixture(scope="module")
def dom():
    return make("reach")


def seeds(plans: int, episodes: int, key: int = 0, stream: int = 5) -> np.ndarray:
    return np.stack([episode_seeds(key, 0, p, episodes, stream) for p in range(plans)])


# =========================================================================================
# 1. masks equal the sets they stand for
# =========================================================================================
#
# Each drawn case is (sensor, condition, reference) where reference(index) -> bool is the
# value-level meaning of the condition, written independently of samuel.lang.semantics.


@st.composite
def linear_case(draw, name):
    lo = draw(st.integers(-5, 5))
    step = draw(st.sampled_from([1, 2, 3, 0.5, 0.25]))
    n = draw(st.integers(1, 9))
    values = grid(lo, lo + step * (n - 1), step)
    none = draw(st.booleans())
    sensor = LinearSensor(name, values, none_value=none)
    names = list(sensor.value_names())

    def val(i):  # the reading's value, INF as +infinity
        return math.inf if names[i] == INF else names[i]

    kind = draw(st.sampled_from(["any", "range", "members"]))
    if kind == "any":
        return sensor, ANY, lambda i: True
    if kind == "range":
        i = draw(st.integers(0, len(values) - 1))
        j = draw(st.integers(i, len(names) - 1))
        lo_v, hi_v = names[i], names[j]
        if draw(st.booleans()) and isinstance(lo_v, int):
            lo_v = float(lo_v)  # 2.0 is the same bound as 2
        cond = Range(lo_v, hi_v)
        lo_f = val(i)
        hi_f = val(j)
        return sensor, cond, lambda k: lo_f <= val(k) <= hi_f
    chosen = draw(st.lists(st.integers(0, len(names) - 1), min_size=1, max_size=4))
    cond = Members(tuple(names[k] for k in chosen))
    return sensor, cond, lambda k: k in set(chosen)


@st.composite
def cyclic_case(draw, name):
    n = draw(st.integers(1, 12))
    start = draw(st.integers(0, 3))
    step = draw(st.sampled_from([1, 15, 45]))
    values = tuple(start + step * i for i in range(n))
    sensor = CyclicSensor(name, values)
    kind = draw(st.sampled_from(["any", "range", "range", "members"]))
    if kind == "any":
        return sensor, ANY, lambda i: True
    if kind == "range":
        i = draw(st.integers(0, n - 1))
        j = draw(st.integers(0, n - 1))
        cond = Range(values[i], values[j])
        if i <= j:
            return sensor, cond, lambda k: i <= k <= j
        return sensor, cond, lambda k: k >= i or k <= j  # wraps round
    chosen = draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=4))
    return sensor, Members(tuple(values[k] for k in chosen)), lambda k: k in set(chosen)


@st.composite
def structured_case(draw, name):
    n = draw(st.integers(1, 9))
    nodes = [f"n{i}" for i in range(n)]
    parents: dict[str, list[str]] = {nodes[0]: []}
    for i in range(1, n):  # a DAG: every node below some earlier node(s)
        ps = draw(st.lists(st.sampled_from(nodes[:i]), min_size=1, max_size=3, unique=True))
        parents[nodes[i]] = ps
    hierarchy: dict[str, list[str]] = {}
    for child, ps in parents.items():
        for p in ps:
            hierarchy.setdefault(p, []).append(child)
    if not hierarchy:
        hierarchy = {nodes[0]: []}
    sensor = StructuredSensor.of(name, hierarchy)
    assert set(sensor.nodes) == set(nodes)

    def ancestors(node):
        out, stack = set(), [node]
        while stack:
            x = stack.pop()
            if x not in out:
                out.add(x)
                stack.extend(parents[x])
        return out

    kind = draw(st.sampled_from(["any", "members", "members"]))
    if kind == "any":
        return sensor, ANY, lambda i: True
    listed = draw(st.lists(st.sampled_from(nodes), min_size=1, max_size=3))
    order = sensor.nodes
    return sensor, Members(tuple(listed)), lambda k: bool(ancestors(order[k]) & set(listed))


@st.composite
def pattern_case(draw, name):
    length = draw(st.one_of(st.integers(1, 7), st.integers(8, 62)))
    sensor = PatternSensor(name, length)
    if draw(st.integers(0, 5)) == 0:
        return sensor, ANY, lambda x: True
    text = "".join(draw(st.lists(st.sampled_from("01#"), min_size=length, max_size=length)))

    def ref(x):
        for i, ch in enumerate(text):
            bit = (x >> (length - 1 - i)) & 1
            if ch != "#" and int(ch) != bit:
                return False
        return True

    return sensor, Pattern(text), ref


def sensor_case(name):
    return st.one_of(linear_case(name), cyclic_case(name), structured_case(name),
                     pattern_case(name))


@st.composite
def control_case(draw, name, max_settings=63):
    n = draw(st.integers(1, max_settings))
    numeric = draw(st.booleans())
    if numeric:
        settings_ = tuple(draw(st.permutations(list(range(0, 2 * n, 2)))))
    else:
        settings_ = tuple(f"s{i}" for i in range(n))
    control = Control(name, settings_)
    kinds = ["any", "members"] + (["range"] if numeric else [])
    kind = draw(st.sampled_from(kinds))
    if kind == "any":
        return control, ANY, [True] * n
    if kind == "members":
        chosen = draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=5))
        return control, Members(tuple(settings_[k] for k in chosen)), \
            [k in set(chosen) for k in range(n)]
    a, b = sorted(draw(st.lists(st.sampled_from(settings_), min_size=2, max_size=2)))
    return control, Range(a, b), [a <= s <= b for s in settings_]


def readings_of(sensor, rnd: np.random.Generator) -> list[int]:
    """Every reading index of a sensor, or a sample (always with 0 and the top) if many."""
    n = sensor.n_values
    if n <= 256:
        return list(range(n))
    sample = {0, n - 1} | {int(rnd.integers(0, n)) for _ in range(64)}
    return sorted(sample)


@st.composite
def mask_problem(draw):
    """A signature (1-4 sensors of any kind, 1-2 controls) and 1-2 plans over it."""
    n_s = draw(st.integers(1, 4))
    sensor_cases = [draw(sensor_case(f"s{i}")) for i in range(n_s)]
    n_c = draw(st.integers(1, 2))
    control_cases = [draw(control_case(f"c{j}")) for j in range(n_c)]
    sensors = tuple(c[0] for c in sensor_cases)
    controls = tuple(c[0] for c in control_cases)
    plans = []
    refs = []  # refs[p][r] = ({sensor index: reference}, {control index: mask})
    for _ in range(draw(st.integers(1, 2))):
        rules, plan_refs = [], []
        for _ in range(draw(st.integers(0, 4))):
            conds, cref = {}, {}
            for i, s in enumerate(sensors):
                if draw(st.booleans()):
                    _, cond, ref = draw(sensor_case_for(s))
                    conds[s.name] = cond
                    cref[i] = ref
            acts, aref = {}, {}
            for j, c in enumerate(controls):
                if draw(st.booleans()):
                    _, act, mask = draw(action_for(c))
                    acts[c.name] = act
                    aref[j] = mask
            stats = {c: ControlStats(mean=draw(st.floats(0, 1)), var=draw(st.floats(0, 1)),
                                     strength=draw(st.floats(-1, 1))) for c in acts}
            rules.append(Rule(conds, acts, stats))
            plan_refs.append((cref, aref))
        plans.append(Plan(rules))
        refs.append(plan_refs)
    return Sig(sensors, controls), plans, refs, draw(st.integers(0, 2**32))


# Conditions for an already drawn sensor, with their reference sets.

def sensor_case_for(sensor):
    return _condition_for(sensor)


@st.composite
def _pattern_cond(draw, sensor):
    length = sensor.length
    text = "".join(draw(st.lists(st.sampled_from("01#"), min_size=length, max_size=length)))

    def ref(x):
        return all(ch == "#" or int(ch) == (x >> (length - 1 - i)) & 1
                   for i, ch in enumerate(text))

    return sensor, Pattern(text), ref


@st.composite
def _condition_for(draw, sensor):
    if draw(st.integers(0, 6)) == 0:
        return sensor, ANY, lambda i: True
    if isinstance(sensor, LinearSensor):
        names = list(sensor.value_names())

        def val(i):
            return math.inf if names[i] == INF else names[i]

        if draw(st.booleans()):
            i = draw(st.integers(0, len(sensor.values) - 1))
            j = draw(st.integers(i, len(names) - 1))
            lo_f, hi_f = val(i), val(j)
            return sensor, Range(names[i], names[j]), lambda k: lo_f <= val(k) <= hi_f
        chosen = set(draw(st.lists(st.integers(0, len(names) - 1), min_size=1, max_size=4)))
        return sensor, Members(tuple(names[k] for k in sorted(chosen))), lambda k: k in chosen
    if isinstance(sensor, CyclicSensor):
        n = sensor.n_values
        i, j = draw(st.integers(0, n - 1)), draw(st.integers(0, n - 1))
        cond = Range(sensor.values[i], sensor.values[j])
        if i <= j:
            return sensor, cond, lambda k: i <= k <= j
        return sensor, cond, lambda k: k >= i or k <= j
    if isinstance(sensor, StructuredSensor):
        listed = draw(st.lists(st.sampled_from(sensor.nodes), min_size=1, max_size=3))
        kids = dict(sensor.children)

        def below(node):
            out, stack = set(), [node]
            while stack:
                x = stack.pop()
                if x not in out:
                    out.add(x)
                    stack.extend(kids.get(x, ()))
            return out

        admitted = set().union(*(below(n) for n in listed))
        order = sensor.nodes
        return sensor, Members(tuple(listed)), lambda k: order[k] in admitted
    return draw(_pattern_cond(sensor))


@st.composite
def action_for(draw, control):
    n = control.n_settings
    if draw(st.integers(0, 4)) == 0:
        return control, ANY, [True] * n
    if control.numeric and draw(st.booleans()):
        a, b = sorted(draw(st.lists(st.sampled_from(control.settings), min_size=2,
                                    max_size=2)))
        return control, Range(a, b), [a <= s <= b for s in control.settings]
    chosen = set(draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=5)))
    return control, Members(tuple(control.settings[k] for k in sorted(chosen))), \
        [k in chosen for k in range(n)]


@given(sensor_case("x"))
@settings(max_examples=300, deadline=None)
def test_condition_reference_agrees_with_semantics(case):
    """The test's own reference sets agree with semantics (sanity for the tests below)."""
    sensor, cond, ref = case
    sig = Sig((sensor,), (Control("c", ("a",)),))
    rule = Rule({sensor.name: cond}, {})
    for x in readings_of(sensor, np.random.default_rng(0)):
        assert bool(semantics.matches(sig, rule, [x])) == ref(x), (sensor, cond, x)


def packed(flags: np.ndarray) -> np.ndarray:
    """Boolean (..., R) as uint64 words (..., ceil(R / 64)), bit r % 64 of word r // 64."""
    n_w = max((flags.shape[-1] + 63) // 64, 1)
    words = np.zeros(flags.shape[:-1] + (n_w,), dtype=np.uint64)
    for r in range(flags.shape[-1]):
        words[..., r // 64] |= flags[..., r].astype(np.uint64) << np.uint64(r % 64)
    return words


@given(mask_problem())
@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_compiled_masks_are_the_condition_sets(problem):
    sig, plans, refs, salt = problem
    rnd = np.random.default_rng(salt)
    cp = compile_plans(plans, sig)
    n_s = len(sig.sensors)
    assert np.array_equal(cp.cbits, packed(cp.cond != 0))
    assert np.array_equal(cp.nbits, packed(cp.act != 0))
    assert cp.n_rules.tolist() == [len(p.rules) for p in plans]
    assert cp.n_settings.tolist() == [c.n_settings for c in sig.controls]
    for p, plan in enumerate(plans):
        for r, rule in enumerate(plan.rules):
            cref, aref = refs[p][r]
            for i, sensor in enumerate(sig.sensors):
                cond = rule.conditions.get(sensor.name)
                single = Rule({} if cond is None else {sensor.name: cond}, {})
                for x in readings_of(sensor, rnd):
                    if cp.slot[i] < 0:
                        compiled = bool(cp.cond[p, cp.offset[i] + x, r])
                    else:
                        j = cp.slot[i]
                        care, bits = int(cp.care[p, j, r]), int(cp.bits[p, j, r])
                        compiled = (x & care) == bits
                    readings = [0] * n_s
                    readings[i] = x
                    held = semantics.matches(sig, single, readings) == n_s
                    want = cref[i](x) if i in cref else True
                    assert compiled == held == want, (sensor, cond, x)
            for j, control in enumerate(sig.controls):
                word = int(cp.act[p, j, r])
                if control.name not in rule.actions:
                    assert word == 0
                    continue
                mask = semantics.action_mask(control, rule.actions[control.name])
                assert mask.tolist() == aref[j]
                assert [bool(word >> k & 1) for k in range(control.n_settings)] == aref[j]
                assert word >> control.n_settings == 0
                st_ = rule.stats[control.name]
                assert cp.mean[p, r, j] == st_.mean
                assert cp.var[p, r, j] == st_.var
                assert cp.strength[p, r, j] == st_.strength
        # the whole-rule score: compiled rows summed == semantics.matches
        for _ in range(10):
            readings = [int(rnd.choice(readings_of(s, rnd))) for s in sig.sensors]
            for r, rule in enumerate(plan.rules):
                score = 0
                for i in range(n_s):
                    if cp.slot[i] < 0:
                        score += int(cp.cond[p, cp.offset[i] + readings[i], r])
                    else:
                        j = cp.slot[i]
                        score += (readings[i] & int(cp.care[p, j, r])) == int(cp.bits[p, j, r])
                assert score == semantics.matches(sig, rule, readings)


def _arrays(cp) -> list[np.ndarray]:
    return [cp.cond, cp.care, cp.bits, cp.act, cp.cbits, cp.nbits, cp.mean, cp.strength]


def test_compiled_rows_are_reused_and_a_full_table_starts_afresh(monkeypatch):
    """A body is compiled once per signature; copies and equal bodies share its row, and
    replacing a full table (or compiling under another signature) changes no array."""
    from samuel.cps import compile as C

    x = LinearSensor("x", (0, 1, 2, 3))
    sig = Sig((x, CyclicSensor("b", tuple(range(1, 7)))), (Control("turn", (-1, 0, 1)),))
    rules = [Rule({"x": Range(1, 2)}, {"turn": Members((1,))}),
             Rule({"b": Range(5, 2)}, {"turn": ANY}),
             Rule({"x": Range(1, 2)}, {"turn": Members((1,))})]  # equal to the first
    plans = [Plan(rules), Plan([r.copy() for r in reversed(rules)])]
    first = _arrays(compile_plans(plans, sig))
    table = C._table(sig)
    assert table.n == 2  # two distinct bodies
    again = _arrays(compile_plans([p.copy() for p in plans], sig))
    assert C._table(sig) is table and table.n == 2
    monkeypatch.setattr(C._Columns, "LIMIT", 2)
    fresh = _arrays(compile_plans(plans, sig))
    assert C._table(sig) is not table
    for a, b, c in zip(first, again, fresh, strict=True):
        assert np.array_equal(a, b) and np.array_equal(a, c)
    # the same rule objects under a signature with other values for x
    other = Sig((LinearSensor("x", (0, 1, 2, 3, 4, 5)), sig.sensors[1]), sig.controls)
    cp = compile_plans(plans, other)
    assert cp.cond.shape[1] == 6 + 6
    assert cp.cond[0, 0:6, 0].tolist() == [0, 1, 1, 0, 0, 0]
    assert np.array_equal(_arrays(compile_plans(plans, sig))[0], first[0])


def test_action_mask_of_a_64_setting_control():
    control = Control("c", tuple(range(64)))
    sig = Sig((LinearSensor("x", (0, 1)),), (control,))
    cp = compile_plans([Plan([Rule({}, {"c": ANY}), Rule({}, {"c": Members((63,))})])], sig)
    assert int(cp.act[0, 0, 0]) == 2**64 - 1
    assert int(cp.act[0, 0, 1]) == 2**63


def test_mask_regressions():
    """Hand-picked cases: INF bound, wrap-round, DAG node with two parents, long pattern."""
    lin = LinearSensor("sonar", grid(0, 10, 5), none_value=True)  # 0, 5, 10, INF
    cyc = CyclicSensor("bearing", tuple(range(1, 13)))
    dag = StructuredSensor.of("zone", {"top": ["a", "b"], "a": ["c"], "b": ["c", "d"]})
    pat = PatternSensor("bits", 62)
    sig = Sig((lin, cyc, dag, pat), (Control("turn", (-1, 0, 1)),))
    rules = [
        Rule({"sonar": Range(5, INF)}, {"turn": Range(-1, 0)}),
        Rule({"bearing": Range(11, 1)}, {"turn": Members((1,))}),
        Rule({"zone": Members(("b",))}, {"turn": ANY}),
        Rule({"bits": Pattern("1" + "#" * 60 + "0")}, {"turn": Members((0, 1))}),
    ]
    cp = compile_plans([Plan(rules)], sig)
    assert cp.offset[:3].tolist() == [0, 4, 16]  # rows: 4 sonar values, 12 bearings, zones
    assert cp.cond.shape[1] == 4 + 12 + dag.n_values
    assert cp.cond[0, 0:4, 0].tolist() == [0, 1, 1, 1]
    assert cp.cond[0, 4:16, 1].tolist() == [1] + [0] * 9 + [1, 1]
    admitted = {dag.nodes[k] for k in range(dag.n_values) if cp.cond[0, 16 + k, 2]}
    assert admitted == {"b", "c", "d"}
    j = cp.slot[3]
    assert int(cp.care[0, j, 3]) == (1 << 61) | 1 and int(cp.bits[0, j, 3]) == 1 << 61
    assert [int(cp.act[0, 0, r]) for r in range(4)] == [0b011, 0b100, 0b111, 0b110]


# =========================================================================================
# 2. decision semantics against a slow reference
# =========================================================================================


def ref_decision(dom, plan, strengths, readings):
    """Per control: (candidates, {setting: bid}, {rule: action mask}); and the partial flag.

    From the decide.py docstring: score = sensors whose condition holds (unnamed = held);
    candidates for a control = rules naming it with the highest score among those; a
    setting's bid = strength of its strongest recommending candidate.
    """
    n_s = len(dom.sensors)
    scores = [semantics.matches(dom, rule, readings) for rule in plan.rules]
    partial = not any(s == n_s for s in scores)
    out = []
    for c, control in enumerate(dom.controls):
        naming = [r for r, rule in enumerate(plan.rules) if control.name in rule.actions]
        if not naming:
            out.append(([], {}, {}))
            continue
        top = max(scores[r] for r in naming)
        cands = [r for r in naming if scores[r] == top]
        masks = {r: semantics.action_mask(control, plan.rules[r].actions[control.name])
                 for r in cands}
        bids: dict[int, float] = {}
        for r in cands:
            for k in np.flatnonzero(masks[r]):
                bids[int(k)] = max(bids.get(int(k), -math.inf), strengths[r, c])
        out.append((cands, bids, masks))
    return partial, out


def random_rule(dom, rnd: np.random.Generator, strength_pool=(0.2, 0.5, 0.8)) -> Rule:
    conds = {}
    n_time = dom.sensors[4].n_values
    if rnd.random() < 0.5:
        conds["bearing"] = Range(int(rnd.integers(1, 9)), int(rnd.integers(1, 9)))
    if rnd.random() < 0.5:
        a, b = sorted(rnd.integers(0, dom.size, 2).tolist())
        conds["distance"] = Range(a, b)
    if rnd.random() < 0.4:
        conds["walls"] = Pattern("".join(rnd.choice(list("01###"), 4)))
    if rnd.random() < 0.4:
        nodes = dom.sensors[3].nodes
        conds["zone"] = Members(tuple(rnd.choice(nodes, int(rnd.integers(1, 3)))))
    if rnd.random() < 0.3:
        a, b = sorted(rnd.integers(0, n_time, 2).tolist())
        conds["time"] = Range(a, b)
    if rnd.random() < 0.15:
        act = ANY
    else:
        k = int(rnd.integers(1, 4))
        act = Members(tuple(rnd.choice(MOVES, k, replace=False)))
    if rnd.random() < 0.5:
        s = float(rnd.choice(strength_pool))  # ties on purpose
    else:
        s = float(rnd.random())
    mean = float(rnd.random())
    var = float(rnd.random() * 0.1)
    return Rule(conds, {"move": act}, {"move": ControlStats(mean=mean, var=var, strength=s)})


def random_plan(dom, rnd, max_rules=7) -> Plan:
    return Plan([random_rule(dom, rnd) for _ in range(int(rnd.integers(0, max_rules + 1)))])


def check_step(dom, plan, strengths, trace, e, t):
    """One recorded step against the reference; returns the active (rule, control) pairs."""
    readings = trace.readings[e, t].tolist()
    partial, per_control = ref_decision(dom, plan, strengths, readings)
    assert bool(trace.partial[e, t]) == partial, (e, t)
    active = set()
    for c, (cands, bids, masks) in enumerate(per_control):
        chosen = int(trace.actions[e, t, c])
        winner = int(trace.winners[e, t, c])
        assert 0 <= chosen < dom.controls[c].n_settings
        if not cands:
            assert winner == -1
            continue
        best = max(bids.values())
        assert bids.get(chosen) == best, (e, t, chosen, bids)
        recommending = [r for r in cands if masks[r][chosen]]
        assert recommending
        strongest = max(strengths[r, c] for r in recommending)
        assert winner in recommending
        assert strengths[winner, c] == strongest
        active |= {(r, c) for r in recommending}
    return active


def strengths_of(plan, dom) -> np.ndarray:
    out = np.full((max(len(plan.rules), 1), len(dom.controls)), np.nan)
    for r, rule in enumerate(plan.rules):
        for c, control in enumerate(dom.controls):
            if control.name in rule.stats:
                out[r, c] = rule.stats[control.name].strength
    return out


def test_decisions_match_reference_frozen(dom):
    rnd = np.random.default_rng(2024)
    plans = [random_plan(dom, rnd) for _ in range(14)]
    plans[0] = Plan([])  # no rules: every setting random, winner -1
    before = [strengths_of(p, dom) for p in plans]
    traces = evaluate(dom, plans, seeds(len(plans), 4, key=11), learn=False, record=True)
    n_partial = n_full = 0
    for plan, tr, strengths in zip(plans, traces, before, strict=True):
        assert np.array_equal(strengths_of(plan, dom), strengths, equal_nan=True)
        for e in range(len(tr.payoffs)):
            assert 1 <= tr.steps[e] <= dom.max_steps
            for t in range(tr.steps[e]):
                check_step(dom, plan, strengths, tr, e, t)
                n_partial += bool(tr.partial[e, t])
                n_full += not tr.partial[e, t]
    assert n_partial > 50 and n_full > 50  # both branches exercised


def test_decisions_of_plans_over_64_rules_match_reference(dom):
    """Rules past the first 64-bit word of the full-match bitsets decide as the rest."""
    rnd = np.random.default_rng(77)
    plans = [Plan([random_rule(dom, rnd) for _ in range(n)]) for n in (64, 65, 150)]
    before = [strengths_of(p, dom) for p in plans]
    traces = evaluate(dom, plans, seeds(len(plans), 4, key=12), learn=False, record=True)
    high = 0
    for plan, tr, strengths in zip(plans, traces, before, strict=True):
        for e in range(len(tr.payoffs)):
            for t in range(tr.steps[e]):
                check_step(dom, plan, strengths, tr, e, t)
                high += int((tr.winners[e, t] >= 64).sum())
    assert high > 0  # some rule beyond the first word won


def test_decisions_and_credit_match_reference_learning(dom):
    """With learning on, replay strengths episode by episode: choices, counters and stats."""
    cps = CPSSettings(psp_rate=0.3, strength_bias=0.4)
    rnd = np.random.default_rng(99)
    plans = [random_plan(dom, rnd) for _ in range(8)]
    originals = [p.copy() for p in plans]
    traces = evaluate(dom, plans, seeds(len(plans), 5, key=12), settings=cps, learn=True)
    a, b = cps.psp_rate, cps.strength_bias
    for orig, plan, tr in zip(originals, plans, traces, strict=True):
        n_r = len(orig.rules)
        mean = np.array([r.stats["move"].mean for r in orig.rules]).reshape(n_r, 1)
        var = np.array([r.stats["move"].var for r in orig.rules]).reshape(n_r, 1)
        strength = strengths_of(orig, dom)[:n_r].copy()
        matched = np.zeros((n_r, 1), dtype=int)
        active = np.zeros((n_r, 1), dtype=int)
        fired = np.zeros((n_r, 1), dtype=int)
        for e in range(len(tr.payoffs)):
            act_ep = set()
            for t in range(tr.steps[e]):
                act_step = check_step(dom, orig, strength, tr, e, t)
                _, per_control = ref_decision(dom, orig, strength, tr.readings[e, t].tolist())
                for c, (cands, _, _) in enumerate(per_control):
                    for r in cands:
                        matched[r, c] += 1
                for r, c in act_step:
                    active[r, c] += 1
                act_ep |= act_step
            pay = tr.payoffs[e]
            for r, c in act_ep:
                m0 = mean[r, c]
                mean[r, c] = (1 - a) * m0 + a * pay
                var[r, c] = (1 - a) * var[r, c] + a * (m0 - pay) ** 2
                strength[r, c] = mean[r, c] - b * math.sqrt(var[r, c])
                fired[r, c] += 1
        for r, rule in enumerate(plan.rules):
            s = rule.stats["move"]
            assert s.mean == pytest.approx(mean[r, 0], rel=1e-12, abs=1e-15)
            assert s.var == pytest.approx(var[r, 0], rel=1e-12, abs=1e-15)
            assert s.strength == pytest.approx(strength[r, 0], rel=1e-12, abs=1e-15)
            assert (s.matched, s.active, s.fired) == (matched[r, 0], active[r, 0],
                                                      fired[r, 0])


def test_partial_match_falls_back_to_best_partial_rules(dom):
    """No rule matches fully: the best-scoring ones decide, a worse one does not."""
    # time never reads its last value (the episode ends first), and the walls never read
    # 1111: rule A fails one sensor at every step, rule B two.
    last = dom.sensors[4].values[-1]
    a = Rule({"time": Range(last, last)}, {"move": Members(("stay",))},
             {"move": ControlStats(strength=0.1)})
    b = Rule({"time": Range(last, last), "walls": Pattern("1111")},
             {"move": Members(("north",))}, {"move": ControlStats(strength=0.9)})
    plan = Plan([a, b])
    tr = evaluate(dom, [plan], seeds(1, 3, key=13), learn=False)[0]
    for e in range(3):
        assert tr.steps[e] == dom.steps  # stays put: never reaches the goal
        for t in range(tr.steps[e]):
            assert tr.partial[e, t]
            assert tr.actions[e, t, 0] == MOVES.index("stay")
            assert tr.winners[e, t, 0] == 0
        assert tr.status[e] == TIMEOUT


def test_rule_not_naming_a_setting_never_bids_it(dom):
    """A strong rule recommending only 'stay' against a weak one recommending 'north'."""
    strong = Rule({}, {"move": Members(("stay",))}, {"move": ControlStats(strength=0.9)})
    weak = Rule({}, {"move": Members(("north", "stay"))}, {"move": ControlStats(strength=0.2)})
    tr = evaluate(dom, [Plan([weak, strong])], seeds(1, 2, key=14), learn=False)[0]
    for e in range(2):
        n = tr.steps[e]
        assert (tr.actions[e, :n, 0] == MOVES.index("stay")).all()
        assert (tr.winners[e, :n, 0] == 1).all()
        assert not tr.partial[e, :n].any()


# =========================================================================================
# 3. credit
# =========================================================================================


@pytest.mark.parametrize("action", [ANY, Members(("north", "east", "south", "west", "stay"))])
def test_profit_sharing_recurrence(dom, action):
    n = 25
    cps = CPSSettings(psp_rate=0.2, strength_bias=0.7)
    m0, v0 = 0.3, 0.04
    rule = Rule({}, {"move": action},
                {"move": ControlStats(mean=m0, var=v0, strength=m0 - 0.7 * 0.2)})
    plan = Plan([rule])
    tr = evaluate(dom, [plan], seeds(1, n, key=21), settings=cps, learn=True)[0]
    assert set(np.unique(tr.status)) <= {SUCCESS, TIMEOUT}
    mean, var = m0, v0
    for r in tr.payoffs:  # episode order
        mean, var = (1 - cps.psp_rate) * mean + cps.psp_rate * r, \
            (1 - cps.psp_rate) * var + cps.psp_rate * (mean - r) ** 2
    s = plan.rules[0].stats["move"]
    assert s.mean == pytest.approx(mean, rel=1e-12)
    assert s.var == pytest.approx(var, rel=1e-12)
    assert s.strength == pytest.approx(mean - cps.strength_bias * math.sqrt(var), rel=1e-12)
    assert s.fired == n
    assert s.matched == s.active == int(tr.steps.sum())
    assert (tr.winners[0, : tr.steps[0], 0] == 0).all()


def test_no_learning_leaves_stats_alone(dom):
    stats = ControlStats(mean=0.3, var=0.04, strength=0.25, matched=7, active=5, fired=2)
    plan = Plan([Rule({}, {"move": ANY}, {"move": stats.copy()})])
    evaluate(dom, [plan], seeds(1, 10, key=22), learn=False)
    assert plan.rules[0].stats["move"] == stats
    evaluate(dom, [plan], seeds(1, 10, key=22), learn=False, record=False)
    assert plan.rules[0].stats["move"] == stats


def test_credit_once_per_episode_and_only_for_active(dom):
    """A rule that is matched but never active gets no credit; stats are per rule."""
    taken = Rule({}, {"move": Members(("east",))}, {"move": ControlStats(strength=0.9)})
    idle = Rule({}, {"move": Members(("west",))}, {"move": ControlStats(strength=0.1)})
    plan = Plan([taken, idle])
    tr = evaluate(dom, [plan], seeds(1, 6, key=23), learn=True)[0]
    t_st, i_st = (r.stats["move"] for r in plan.rules)
    assert t_st.fired == 6 and i_st.fired == 0
    assert i_st.matched == t_st.matched == int(tr.steps.sum())
    assert i_st.active == 0 and t_st.active == int(tr.steps.sum())
    assert (i_st.mean, i_st.var) == (0.5, 0.0)


# =========================================================================================
# 4. determinism
# =========================================================================================


def traces_equal(a, b) -> bool:
    fields = ("payoffs", "status", "steps", "readings", "actions", "winners", "partial")
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in fields)


def stats_of(plan):
    return [(r.stats["move"].mean, r.stats["move"].var, r.stats["move"].strength,
             r.stats["move"].matched, r.stats["move"].active, r.stats["move"].fired)
            for r in plan.rules]


def test_same_seeds_same_results(dom):
    rnd = np.random.default_rng(5)
    base = [random_plan(dom, rnd, 5) for _ in range(3)]
    s = seeds(3, 6, key=31)
    settings_ = CPSSettings(bid_bias=1.0)  # the random selection path too
    runs = []
    for _ in range(2):
        plans = [p.copy() for p in base]
        runs.append((plans, evaluate(dom, plans, s, settings=settings_, learn=True)))
    (pa, ta), (pb, tb) = runs
    for x, y in zip(ta, tb, strict=True):
        assert traces_equal(x, y)
    assert [stats_of(p) for p in pa] == [stats_of(p) for p in pb]
    assert np.array_equal(s, seeds(3, 6, key=31))


def test_different_seeds_different_results(dom):
    plan = Plan([])
    t1 = evaluate(dom, [plan], seeds(1, 10, key=41), learn=False)[0]
    t2 = evaluate(dom, [plan], seeds(1, 10, key=42), learn=False)[0]
    assert not np.array_equal(t1.readings, t2.readings)
    assert not np.array_equal(t1.actions, t2.actions)


def test_results_do_not_depend_on_batching(dom):
    rnd = np.random.default_rng(8)
    a, b = random_plan(dom, rnd, 7), random_plan(dom, rnd, 2)
    a.rules.append(Rule({}, {"move": ANY}))  # never an empty plan
    s = seeds(2, 5, key=51)
    for learn, bias in ((True, math.inf), (False, 0.5), (True, 0.0)):
        cps = CPSSettings(bid_bias=bias, psp_rate=0.2)
        together = [a.copy(), b.copy()]
        t_all = evaluate(dom, together, s, settings=cps, learn=learn)
        alone_a, alone_b = a.copy(), b.copy()
        t_a = evaluate(dom, [alone_a], s[:1], settings=cps, learn=learn)[0]
        t_b = evaluate(dom, [alone_b], s[1:], settings=cps, learn=learn)[0]
        assert traces_equal(t_all[0], t_a) and traces_equal(t_all[1], t_b)
        assert stats_of(together[0]) == stats_of(alone_a)
        assert stats_of(together[1]) == stats_of(alone_b)
        # recording does not change what happens
        t_norec = evaluate(dom, [a.copy(), b.copy()], s, settings=cps, learn=learn,
                           record=False)
        for x, y in zip(t_all, t_norec, strict=True):
            assert np.array_equal(x.payoffs, y.payoffs) and np.array_equal(x.steps, y.steps)
            assert y.readings is None


def test_evaluate_rejects_mismatched_seeds(dom):
    with pytest.raises(ValueError):
        evaluate(dom, [Plan([])], seeds(2, 3))


# =========================================================================================
# 5. bid bias
# =========================================================================================


def three_bidders() -> Plan:
    def rule(move, s):
        return Rule({}, {"move": Members((move,))}, {"move": ControlStats(strength=s)})
    return Plan([rule("north", 0.9), rule("east", 0.1), rule("south", 0.5)])


def choice_counts(tr) -> np.ndarray:
    counts = np.zeros(5, dtype=int)
    for e in range(len(tr.steps)):
        counts += np.bincount(tr.actions[e, : tr.steps[e], 0], minlength=5)
    return counts


def test_bid_bias_zero_is_uniform_over_bidding_settings(dom):
    tr = evaluate(dom, [three_bidders()], seeds(1, 40, key=61),
                  settings=CPSSettings(bid_bias=0.0), learn=False)[0]
    counts = choice_counts(tr)
    total = counts.sum()
    assert total > 600
    assert counts[3] == counts[4] == 0  # west, stay: no bid
    frac = counts[:3] / total
    assert (np.abs(frac - 1 / 3) < 0.06).all(), frac


def test_bid_bias_inf_is_greedy(dom):
    tr = evaluate(dom, [three_bidders()], seeds(1, 20, key=62),
                  settings=CPSSettings(bid_bias=math.inf), learn=False)[0]
    counts = choice_counts(tr)
    assert counts[0] == counts.sum() > 0
    for e in range(20):
        assert (tr.winners[e, : tr.steps[e], 0] == 0).all()


def test_bid_bias_large_is_nearly_greedy_and_one_in_between(dom):
    big = choice_counts(evaluate(dom, [three_bidders()], seeds(1, 20, key=63),
                                 settings=CPSSettings(bid_bias=50.0), learn=False)[0])
    assert big[0] >= 0.99 * big.sum()
    mid = choice_counts(evaluate(dom, [three_bidders()], seeds(1, 40, key=64),
                                 settings=CPSSettings(bid_bias=1.0), learn=False)[0])
    assert mid[0] > mid[2] > mid[1]  # ordered by bid
    assert mid[3] == mid[4] == 0


@pytest.mark.parametrize("bids, bias, expected", [
    ((0.9, 0.6, 0.3), 1.0, (0.5, 1 / 3, 1 / 6)),   # roulette: in proportion to the bids
    ((0.5, 0.49, -np.inf), 1.0, (0.505, 0.495, 0.0)),  # no shift: near-ties stay near
    ((0.8, 0.4, 0.2), 2.0, (16 / 21, 4 / 21, 1 / 21)),
    ((0.5, -0.5, 0.0), 1.0, (2 / 3, 0.0, 1 / 3)),  # a bid not above 0: shifted by the lowest
])
def test_select_setting_draws_in_proportion_to_bid_to_the_power(bids, bias, expected):
    from samuel.cps.decide import select_setting
    from samuel.cps.rng import episode_states
    state = episode_states(np.array([12345], dtype=np.uint64))[0]
    b = np.array(bids, dtype=np.float64)
    n = 40_000
    counts = np.bincount([select_setting(b, len(b), bias, state) for _ in range(n)],
                         minlength=len(b))
    assert np.abs(counts / n - np.array(expected)).max() < 0.01, counts / n


def test_greedy_ties_are_broken_at_random(dom):
    def rule(move):
        return Rule({}, {"move": Members((move,))}, {"move": ControlStats(strength=0.5)})
    plan = Plan([rule("east"), rule("west")])
    tr = evaluate(dom, [plan], seeds(1, 20, key=65), learn=False)[0]
    counts = choice_counts(tr)
    total = counts.sum()
    assert counts[1] + counts[3] == total
    assert abs(counts[1] / total - 0.5) < 0.08, counts
    # the recorded winner is the rule recommending the chosen setting
    for e in range(20):
        n = tr.steps[e]
        acts, wins = tr.actions[e, :n, 0], tr.winners[e, :n, 0]
        assert ((acts == 1) == (wins == 0)).all() and ((acts == 3) == (wins == 1)).all()


@pytest.mark.parametrize("strengths, bias", [((0.9, 0.1, 0.5), 5000.0),
                                             ((3.0, 0.0, 1.0), 700.0)])
def test_bid_bias_very_large_is_greedy(dom, strengths, bias):
    def rule(move, s):
        return Rule({}, {"move": Members((move,))}, {"move": ControlStats(strength=s)})
    plan = Plan([rule(m, s) for m, s in zip(("north", "east", "south"), strengths,
                                            strict=True)])
    tr = evaluate(dom, [plan], seeds(1, 3, key=66), settings=CPSSettings(bid_bias=bias),
                  learn=False)[0]
    counts = choice_counts(tr)
    assert counts[0] == counts.sum()


def test_trace_active_sets_are_the_credited_rules() -> None:
    """The per-episode active sets in the trace are exactly what profit sharing credited."""
    from samuel.lang.rule import general_rule

    domain = make("reach")
    rules = [general_rule(["move"]),
             Rule({"bearing": Range(1, 3)}, {"move": Members(("north", "east"))}, id=2),
             Rule({"distance": Range(0, 2)}, {"move": Members(("south",))}, id=3)]
    for r in rules:
        r.stats["move"].matched = r.stats["move"].active = r.stats["move"].fired = 0
    plan = Plan(rules)
    trace = evaluate(domain, [plan], episode_seeds(4, 0, 0, 30)[None])[0]
    assert trace.active.shape == (30, 3, 1)
    fired = [r.stats["move"].fired for r in plan.rules]
    assert fired == [int(n) for n in trace.active[:, :, 0].sum(axis=0)]
    assert trace.active[:, 0, 0].any()
