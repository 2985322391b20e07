"""Plan files: the paper's listings parse as printed, headers and STATS, load and save."""

from __future__ import annotations

import os
from importlib.resources import files
from types import SimpleNamespace

import pytest

from samuel.errors import SamuelError
from samuel.lang import semantics
from samuel.lang.format import format_plan, format_rule, save_plan
from samuel.lang.parse import load_plan, parse_plan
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

AUV_LISTING = """\
# Goal is somewhat in front of us; nothing
# is too close ahead, go straight
IF bearing is [11 .. 1] AND asonar4 is [180 .. INF]
THEN turn is [0]
# Goal is somewhat is front of us; object
# within range in front of us; turn hard.
IF bearing is [11 .. 1] AND asonar4 is [10 .. 190]
THEN turn is [30]
# Turn towards the goal.
IF bearing is [2 .. 6]
THEN turn is [-30]
IF bearing is [6 .. 10]
THEN turn is [30]
# A maximally general rule.
# Choose speed randomly.
IF
THEN speed is ANY
"""

TRACKING_LISTING = """\
IF bearing is [directly-ahead] AND range is [high]
THEN turn is [straight] AND speed is [medium high]
IF bearing is [hard-right, behind-right] AND range is [high]
THEN turn is [soft-right] AND speed is [medium, high]
IF bearing is [directly-behind] AND range is [high]
THEN turn is [hard-right] AND speed is [medium, high]
IF bearing is [hard-left behind-left] AND range is [high]
THEN turn is [soft-left] AND speed is [medium, high]
IF range is [close low medium] THEN turn is [straight] AND speed is [low, medium]
"""

CANONICAL = """\
RULE 3 parents 1 2 born 5
IF bearing is [11 .. 1]
  AND asonar4 is [180 .. INF]
  AND zone is [edge, corner]
  AND walls is "01#1"
THEN turn is [0]
  AND speed is ANY
STATS turn mean 0.5 var 0.0 strength 0.5 matched 0 active 0 fired 0
STATS speed mean 0.25 var 0.01 strength 0.24 matched 10 active 3 fired 1
"""

AUV = SimpleNamespace(
    sensors=(
        LinearSensor("time", grid(0, 20, 1)),
        LinearSensor("asonar4", grid(0, 200, 10), none_value=True),
        CyclicSensor("bearing", tuple(range(1, 13))),
        StructuredSensor.of("zone", {"anywhere": ["open", "border"],
                                     "border": ["edge", "corner"]}),
        PatternSensor("walls", 4),
    ),
    controls=(Control("turn", grid(-30, 30, 15)), Control("speed", grid(0, 40, 5))),
)

TRACKING = SimpleNamespace(
    sensors=(
        StructuredSensor.of("bearing", {
            "any-bearing": ["front", "right", "left", "back"],
            "front": ["directly-ahead"],
            "right": ["hard-right", "behind-right"],
            "left": ["hard-left", "behind-left"],
            "back": ["behind-right", "directly-behind", "behind-left"],  # a DAG
        }),
        StructuredSensor.of("range", {"any-range": ["near", "far"],
                                      "near": ["close", "low"], "far": ["medium", "high"]}),
        PatternSensor("contact", 3),
    ),
    controls=(
        Control("turn", ("hard-left", "soft-left", "straight", "soft-right", "hard-right")),
        Control("speed", ("low", "medium", "high")),
    ),
)


def test_auv_listing_parses_as_printed():
    plan = parse_plan(AUV_LISTING, AUV)
    assert len(plan) == 5
    first, second, _, fourth, general = plan.rules
    assert first.conditions == {"bearing": Range(11, 1), "asonar4": Range(180, INF)}
    assert first.actions == {"turn": Members((0,))}
    assert list(first.conditions) == ["bearing", "asonar4"]
    assert second.conditions["asonar4"] == Range(10, 190)
    assert second.actions == {"turn": Members((30,))}
    assert fourth.conditions == {"bearing": Range(6, 10)}
    assert general.conditions == {} and general.actions == {"speed": ANY}
    assert [r.id for r in plan.rules] == [1, 2, 3, 4, 5]
    assert all(r.parents == () and r.born == 0 for r in plan.rules)
    assert general.stats == {"speed": ControlStats(0.5, 0.0, 0.5, 0, 0, 0)}
    assert type(plan.rules[2].actions["turn"].values[0]) is int


def test_tracking_listing_parses_as_printed():
    plan = parse_plan(TRACKING_LISTING, TRACKING)
    assert len(plan) == 5
    assert plan.rules[0].conditions == {"bearing": Members(("directly-ahead",)),
                                        "range": Members(("high",))}
    assert plan.rules[0].actions == {"turn": Members(("straight",)),
                                     "speed": Members(("medium", "high"))}
    assert plan.rules[1].conditions["bearing"] == Members(("hard-right", "behind-right"))
    assert plan.rules[3].conditions["bearing"] == Members(("hard-left", "behind-left"))
    assert plan.rules[4].conditions == {"range": Members(("close", "low", "medium"))}
    assert plan.rules[4].actions["speed"] == Members(("low", "medium"))
    for rule in plan.rules:
        semantics.check_rule(TRACKING, rule)


@pytest.mark.parametrize("name, listing, domain",
                         [("auv_initial.plan", AUV_LISTING, AUV),
                          ("tracking_initial.plan", TRACKING_LISTING, TRACKING)])
def test_shipped_plans_are_the_listings(name, listing, domain):
    path = files("samuel").joinpath("plans", name)
    assert load_plan(path, domain) == parse_plan(listing)
    assert "#" in path.read_text()


def test_canonical_text_parses_and_formats_back_exactly():
    plan = parse_plan(CANONICAL, AUV)
    (rule,) = plan.rules
    assert (rule.id, rule.parents, rule.born) == (3, (1, 2), 5)
    assert rule.conditions == {"bearing": Range(11, 1), "asonar4": Range(180, INF),
                               "zone": Members(("edge", "corner")), "walls": Pattern("01#1")}
    assert rule.stats["speed"] == ControlStats(0.25, 0.01, 0.24, 10, 3, 1)
    assert format_plan(plan) == CANONICAL


def test_values_keep_their_written_form():
    plan = parse_plan("IF time is [5] AND asonar4 is [2.5 .. 1e-3] THEN turn is [-15 .. 30]")
    rule = plan.rules[0]
    assert rule.conditions["time"] == Members((5,))
    lo, hi = rule.conditions["asonar4"].lo, rule.conditions["asonar4"].hi
    assert (lo, hi) == (2.5, 0.001) and type(lo) is float
    assert rule.actions["turn"] == Range(-15, 30)
    assert type(rule.actions["turn"].lo) is int


def test_rule_forms_without_if_header_or_stats():
    text = "THEN speed is ANY\nRULE 7\nIF THEN turn is [0]\nIF time is [1..2] THEN speed is [5]"
    plan = parse_plan(text, initial_mean=0.8, strength_bias=0.5)
    assert [r.id for r in plan.rules] == [1, 7, 8]
    assert plan.rules[0].conditions == {} and plan.rules[0].actions == {"speed": ANY}
    assert plan.rules[2].stats["speed"] == ControlStats.fresh(0.8, 0.5)


def test_partial_stats_fill_in_from_mean_and_var():
    text = "THEN turn is ANY\nSTATS turn var 0.04 fired 2 mean 0.7"
    (rule,) = parse_plan(text, strength_bias=0.5).rules
    stats = rule.stats["turn"]
    assert (stats.mean, stats.var, stats.fired, stats.matched) == (0.7, 0.04, 2, 0)
    assert stats.strength == pytest.approx(0.7 - 0.5 * 0.2)


def test_comments_and_commas_anywhere():
    text = "IF # nothing\nTHEN speed is [5 10, 15] # three speeds\n# end\n"
    assert parse_plan(text).rules[0].actions["speed"] == Members((5, 10, 15))
    assert parse_plan("") == Plan([]) and parse_plan("# only a comment\n") == Plan([])


def test_format_uses_domain_order():
    rule = Rule({"walls": Pattern("0##1"), "bearing": Range(3, 4)},
                {"speed": ANY, "turn": Members((0, 15))}, id=2)
    text = format_rule(rule, AUV)
    assert text.index("bearing") < text.index("walls")
    assert text.index("THEN turn") < text.index("AND speed")
    assert format_plan(Plan([rule])) == format_rule(rule) + "\n"
    assert parse_plan(format_plan(Plan([rule]), AUV), AUV) == Plan([rule])


def test_format_refuses_what_it_cannot_read_back():
    with pytest.raises(ValueError, match="cannot write"):
        format_rule(Rule({"bad name": ANY}, {"turn": ANY}))
    with pytest.raises(ValueError, match="no actions"):
        format_rule(Rule({}, {}))
    rule = Rule({}, {"turn": ANY})
    rule.stats["turn"].var = float("nan")
    with pytest.raises(ValueError, match="non-finite"):
        format_rule(rule)


def test_save_and_load(tmp_path):
    plan = parse_plan(CANONICAL)
    path = tmp_path / "best.plan"
    save_plan(plan, path)
    save_plan(plan, path, AUV)
    assert load_plan(path, AUV) == plan
    assert os.listdir(tmp_path) == ["best.plan"]
    with pytest.raises(SamuelError, match="cannot write plan file"):
        save_plan(plan, tmp_path / "missing" / "x.plan")


def test_load_missing_file():
    with pytest.raises(SamuelError) as info:
        load_plan("/nonexistent/dir/p.plan")
    assert "/nonexistent/dir/p.plan" in str(info.value)
    assert "\n" not in str(info.value)


def test_a_repeated_rule_id_is_an_error_at_the_second():
    from samuel.errors import RuleSyntaxError

    text = ("RULE 4 born 0\nIF\nTHEN move is [north]\n\nIF\nTHEN move is ANY\n\n"
            "RULE 4 born 0\nIF\nTHEN move is [east]\n")
    with pytest.raises(RuleSyntaxError) as info:
        parse_plan(text, filename="pasted.plan")
    err = info.value
    assert (err.line, err.column) == (8, 6) and "line 1" in str(err)
    # a rule without a RULE line takes a fresh id, never a used one
    plan = parse_plan("RULE 4 born 0\nIF\nTHEN move is [north]\n\nIF\nTHEN move is ANY\n")
    assert [r.id for r in plan.rules] == [4, 5]
    # nor one that a RULE line further down takes (a rule added at the top of a plan)
    plan = parse_plan("IF\nTHEN move is [north]\n\nRULE 1\nIF\nTHEN move is ANY\n\n"
                      "IF\nTHEN move is [east]\n\nRULE 3\nIF\nTHEN move is [south]\n")
    assert [r.id for r in plan.rules] == [2, 1, 4, 3]
    # nor one a RULE line names as a parent: that would make a false lineage
    plan = parse_plan("IF\nTHEN move is [north]\n\nRULE 1 parents 2\nIF\nTHEN move is ANY\n")
    assert [(r.id, r.parents) for r in plan.rules] == [(3, ()), (1, (2,))]


def test_a_strength_alone_sets_the_mean_it_stands_for():
    """Learning derives strength from mean and var: a STATS line that gives only a strength
    must not leave the mean at the starting value, or the first update undoes it."""
    plan = parse_plan("IF\nTHEN move is [north]\nSTATS move strength 0.99\n")
    stats = plan.rules[0].stats["move"]
    assert stats.mean == 0.99 and stats.var == 0.0 and stats.strength == 0.99
    plan = parse_plan("IF\nTHEN move is [north]\nSTATS move var 0.04 strength 0.9\n",
                      strength_bias=0.1)
    stats = plan.rules[0].stats["move"]
    assert stats.mean == pytest.approx(0.92) and stats.strength == 0.9


def test_rules_without_stats_start_at_the_domains_mean_in_python_as_on_the_cli(tmp_path):
    """parse_plan / load_plan with a domain give a rule without STATS the domain's starting
    mean (evasion's payoffs run 0 to 1000: 500), as samuel train and show do."""
    from samuel import domains
    from samuel.lang.parse import PlanReader, load_plan

    evasion = domains.make("evasion")
    text = "IF\nTHEN turn is [0]\n"
    assert parse_plan(text, evasion).rules[0].stats["turn"].mean == evasion.initial_mean()
    assert evasion.initial_mean() != 0.5
    assert parse_plan(text).rules[0].stats["turn"].mean == 0.5  # no domain
    assert parse_plan(text, evasion, initial_mean=3.0).rules[0].stats["turn"].mean == 3.0
    (tmp_path / "e.plan").write_text(text)
    assert load_plan(tmp_path / "e.plan", evasion) == parse_plan(text, evasion)
    assert PlanReader(evasion)(text) == parse_plan(text, evasion)


def test_the_plan_file_functions_are_exported_by_samuel_lang():
    import samuel.lang
    from samuel.lang import format, parse

    for name, module in (("parse_plan", parse), ("load_plan", parse), ("format_plan", format),
                         ("save_plan", format), ("format_rule", format)):
        assert getattr(samuel.lang, name) is getattr(module, name) and name in samuel.lang.__all__
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        samuel.lang.nothing  # noqa: B018
