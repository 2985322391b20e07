"""Property: formatting then parsing any plan gives the same plan, statistics included."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from samuel.lang.format import format_plan, format_plans
from samuel.lang.parse import PlanReader, parse_plan
from samuel.lang.rule import ANY, ControlStats, Members, Pattern, Plan, Range, Rule
from samuel.lang.sensors import (
    INF,
    Control,
    CyclicSensor,
    LinearSensor,
    PatternSensor,
    StructuredSensor,
)

# Lower-case keywords are legal names: the lexer only expects them where no name can go.
names = st.one_of(
    st.from_regex(r"[A-Za-z_][A-Za-z0-9_-]{0,7}", fullmatch=True),
    st.sampled_from(["is", "mean", "var", "born", "parents", "fired", "IFF", "ANDY",
                     "directly-ahead", "last-turn", "asonar4"]),
).filter(lambda n: n not in {"IF", "THEN", "AND", "ANY", "INF", "RULE", "STATS"})

awkward = st.sampled_from([1e-17, -0.0, 0.1, 0.30000000000000004, 2.5, -1e300, 5e-324, 1e16])
floats = st.one_of(awkward, st.floats(allow_nan=False, allow_infinity=False))
numbers = st.one_of(st.integers(-10**6, 10**6), floats)
KINDS = ("linear", "cyclic", "structured", "pattern")
_index = st.integers(0, 10**6)


@st.composite
def pick(draw, n: int) -> int:
    """An index below n (one shared strategy, so hypothesis does not rebuild one per draw)."""
    return draw(_index) % n


@st.composite
def some(draw, items, max_size: int):
    """A non-empty list of items (repeats allowed)."""
    count = 1 + draw(pick(max_size))
    return tuple(items[draw(pick(len(items)))] for _ in range(count))


@st.composite
def sensor(draw, name: str, kind: str):
    if kind in ("linear", "cyclic"):
        values = tuple(sorted(draw(st.lists(numbers, min_size=1, max_size=6, unique=True))))
        if kind == "cyclic":
            return CyclicSensor(name, values)
        return LinearSensor(name, values, none_value=draw(st.booleans()))
    if kind == "pattern":
        return PatternSensor(name, draw(st.integers(1, 12)))
    nodes = draw(st.lists(names, min_size=2, max_size=7, unique=True))
    children: dict[str, list[str]] = {}
    for i, node in enumerate(nodes[1:], start=1):  # one or two parents: a DAG
        for parent in {draw(pick(i)), draw(pick(i))}:
            children.setdefault(nodes[parent], []).append(node)
    return StructuredSensor.of(name, children)


@st.composite
def domains(draw):
    sensor_names = draw(st.lists(names, min_size=4, max_size=7, unique=True))
    kinds = list(draw(st.permutations(KINDS)))
    kinds += [KINDS[draw(pick(4))] for _ in sensor_names[4:]]
    sensors = tuple(draw(sensor(n, k)) for n, k in zip(sensor_names, kinds, strict=True))
    control_names = draw(st.lists(names, min_size=2, max_size=4, unique=True))
    controls = []
    for i, name in enumerate(control_names):
        named = i == 1 or (i > 1 and draw(st.booleans()))
        pool = names if named else numbers
        settings_ = draw(st.lists(pool, min_size=1, max_size=6, unique=True))
        controls.append(Control(name, tuple(settings_ if named else sorted(settings_))))
    return SimpleNamespace(sensors=sensors, controls=tuple(controls))


@st.composite
def condition(draw, s):
    if draw(st.integers(0, 5)) == 0:
        return ANY
    if isinstance(s, PatternSensor):
        return Pattern("".join("01#"[draw(pick(3))] for _ in range(s.length)))
    values = s.value_names()
    if isinstance(s, StructuredSensor) or draw(st.booleans()):
        return Members(draw(some(values, 4)))
    if isinstance(s, CyclicSensor):
        return Range(values[draw(pick(len(values)))], values[draw(pick(len(values)))])
    i = draw(pick(len(s.values)))
    j = i + draw(pick(len(values) - i))  # values[-1] is INF when there is one
    return Range(values[i], values[j])


@st.composite
def action(draw, c):
    choice = draw(st.integers(0, 4))
    if choice == 0:
        return ANY
    if choice == 1 and c.numeric:
        i = draw(pick(c.n_settings))
        j = i + draw(pick(c.n_settings - i))
        return Range(c.settings[i], c.settings[j])
    return Members(draw(some(c.settings, 3)))


stats = st.builds(ControlStats, mean=floats, var=floats.map(abs), strength=floats,
                  matched=st.integers(0, 10**12), active=st.integers(0, 10**6),
                  fired=st.integers(0, 10**6))
ids = st.integers(0, 10**9)


@st.composite
def rules(draw, domain):
    used = {s.name: s for s in draw(some(domain.sensors, 8))}.values()
    used = list(used)[: draw(pick(len(used) + 1))]  # sometimes no condition at all
    controls = {c.name: c for c in draw(some(domain.controls, 4))}.values()
    actions = {c.name: draw(action(c)) for c in controls}
    return Rule(
        conditions={s.name: draw(condition(s)) for s in used},
        actions=actions,
        stats={name: draw(stats) for name in actions},
        id=draw(ids),
        parents=tuple(draw(st.lists(ids, max_size=3))),
        born=draw(st.integers(0, 10**6)),
    )


@st.composite
def plans(draw):
    domain = draw(domains())
    # each rule of a plan has its own id (the parser refuses a repeated one)
    return domain, Plan(draw(st.lists(rules(domain), max_size=5,
                                      unique_by=lambda r: r.id)))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(plans())
def test_format_then_parse_is_identity(case):
    domain, plan = case
    text = format_plan(plan)
    back = parse_plan(text)
    assert back == plan
    assert format_plan(back) == text
    assert parse_plan(text, domain) == plan
    assert parse_plan(format_plan(plan, domain), domain) == plan


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(plans(), st.lists(st.integers(0, 9), max_size=12))
def test_format_plans_is_format_plan_of_each(case, picks):
    """Plans that share rule objects (offspring of one parent), empty ones among them:
    ``format_plans`` gives each its ``format_plan``, with a domain's layout and without."""
    domain, plan = case
    rules = plan.rules
    plans = [Plan([rules[k % len(rules)] for k in picks[: i + 1]]) if rules else Plan([])
             for i in range(len(picks))] + [Plan([]), plan]
    for layout in (None, domain):
        assert format_plans(plans, layout) == [format_plan(p, layout) for p in plans]


@settings(max_examples=50, deadline=None)
@given(plans())
def test_inf_and_names_survive(case):
    _, plan = case
    for rule, back in zip(plan.rules, parse_plan(format_plan(plan)).rules, strict=True):
        for name, cond in rule.conditions.items():
            if isinstance(cond, Range) and cond.hi == INF:
                assert back.conditions[name].hi == INF
            assert type(back.conditions[name]) is type(cond)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(plans(), plans())
def test_plan_reader_reads_canonical_text_as_parse_plan(case, other):
    """PlanReader (a checkpoint's many plans) gives parse_plan's plans, reading the
    canonical layout itself: the fast path is taken, not only the fallback."""
    domain, plan = case
    read = PlanReader(domain)
    for text in (format_plan(plan, domain), format_plan(plan)):
        if plan.rules:
            assert read._canonical(text) == parse_plan(text, domain)
        assert read(text) == parse_plan(text, domain) == plan
    # a second plan of shared rule bodies with other statistics, through the same memo
    shuffled = Plan([r.with_stats({n: ControlStats(s.mean / 2, s.var, s.strength, 1, 2, 3)
                                   for n, s in r.stats.items()}) for r in plan.rules[::-1]])
    assert read(format_plan(shuffled, domain)) == shuffled
    assert PlanReader()(format_plan(other[1])) == other[1]


def test_plan_reader_falls_back_to_parse_plan_for_other_layouts_and_errors():
    from samuel import domains as _domains
    from samuel.errors import RuleSyntaxError

    auv = _domains.make("auv")
    read = PlanReader(auv)
    written = auv.initial_plan_path().read_text(encoding="utf-8")  # comments, no headers
    assert read(written) == parse_plan(written, auv)
    assert read._canonical(written) is None
    good = ("RULE 4 parents 1 2 born 3\nIF bearing is [11 .. 1]\nTHEN turn is [0]\n"
            "STATS turn mean 0.5 var 0.0 strength 0.5 matched 1 active 1 fired 1\n")
    assert read._canonical(good) == parse_plan(good, auv)
    bad = [good.replace("var 0.0", "var -1.0"),  # negative variance
           good.replace("STATS turn", "STATS speed"),  # statistics of a control not named
           good.replace("IF bearing", "RULE 1 born 0\nIF bearing"),  # two headers
           good.replace("[11 .. 1]", "[11 .. 13]")]  # a value the sensor does not have
    other = [good + "\n\n" + good.replace("RULE 4", "RULE 5"),  # two blank lines
             good.replace("IF bearing", "# a comment\nIF bearing"),
             good.replace("THEN", "  THEN"), good.replace("mean 0.5", "mean 5e-1")]
    for text in other:
        assert read(text) == parse_plan(text, auv)
    assert read._canonical(other[-1]) == parse_plan(other[-1], auv)
    for text in bad:
        with pytest.raises(RuleSyntaxError) as slow:
            parse_plan(text, auv, filename="f")
        with pytest.raises(RuleSyntaxError) as fast:
            read(text, filename="f")
        assert str(fast.value) == str(slow.value)


def test_show_without_a_domain_invents_no_statistics(tmp_path, capsys):
    """A STATS-less evasion plan shown without --domain keeps no STATS line, so loaded
    with evasion it starts at evasion's strength (500), not the 0.5 of no domain."""
    from samuel import domains
    from samuel.cli import main
    from samuel.lang.parse import load_plan

    path = tmp_path / "hand.plan"
    path.write_text("IF range is [very-close] THEN turn is [-45 .. 45]\n\n"
                    "IF THEN turn is [0]\nSTATS turn strength 300\n")
    assert main(["show", str(path)]) == 0
    shown = capsys.readouterr().out
    assert shown.count("STATS") == 1
    assert "STATS turn mean 300.0 var 0.0 strength 300.0" in shown
    saved = tmp_path / "shown.plan"
    saved.write_text(shown)
    assert main(["show", str(saved)]) == 0
    assert capsys.readouterr().out == shown  # the shown text shows as itself
    evasion = domains.make("evasion")
    plan = load_plan(saved, evasion, initial_mean=evasion.initial_mean())
    assert evasion.initial_mean() == 500.0
    assert plan.rules[0].stats["turn"].strength == 500.0
    assert plan.rules[1].stats["turn"].strength == 300.0
    assert main(["show", str(saved), "--domain", "evasion"]) == 0  # with one: as before
    assert "STATS turn mean 500.0 var 0.0 strength 500.0" in capsys.readouterr().out


def test_format_plan_leaves_out_only_the_unstated():
    text = "IF THEN a is [1] AND b is [2]\nSTATS b mean 0.25\n"
    unstated: set = set()
    plan = parse_plan(text, unstated=unstated)
    assert unstated == {(0, "a")}
    out = format_plan(plan, unstated=unstated)
    assert "STATS a" not in out and "STATS b mean 0.25" in out
    assert format_plan(parse_plan(out)) == format_plan(plan)  # the same plan when read
