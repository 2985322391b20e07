"""``explain``: one decision taken apart, consistent with the kernel's own trace."""

from __future__ import annotations

import pytest

from samuel.cli import main
from samuel.cps.evaluate import evaluate
from samuel.cps.explain import EVAL_STREAM, explain, format_explanation, rule_stats, rule_text
from samuel.cps.rng import episode_seeds
from samuel.domains import make
from samuel.errors import SamuelError
from samuel.lang.parse import parse_plan
from samuel.lang.rule import Plan
from samuel.lang.sensors import PatternSensor, value_text

PLAN = """\
RULE 1 born 0
IF bearing is [8 .. 2] THEN move is [north]
STATS move mean 0.9 var 0.01 strength 0.89 matched 10 active 5 fired 3

RULE 2 born 1
IF bearing is [3 .. 5] AND walls is "#0##" THEN move is [east, south]
STATS move mean 0.7 var 0.04 strength 0.68 matched 20 active 9 fired 4

RULE 3 parents 1 born 2
IF zone is [corner, near] THEN move is ANY
STATS move mean 0.4 var 0.0 strength 0.4 matched 50 active 7 fired 6

RULE 4 born 2
IF distance is [4 .. 8] AND time is [0 .. 3] THEN move is [west, stay]
STATS move mean 0.6 var 0.09 strength 0.57 matched 2 active 1 fired 1

RULE 5 born 3
IF bearing is [6 .. 7] AND zone is [inside] THEN move is [west]
STATS move mean 0.8 var 0.0 strength 0.8 matched 0 active 0 fired 0
"""


@pytest.fixture(scope="module")
def dom():
    return make("reach")


@pytest.fixture(scope="module")
def plan(dom) -> Plan:
    return parse_plan(PLAN, dom)


def reference(dom, plan, seed, episode):
    seeds = episode_seeds(seed, 0, 0, episode + 1, stream=EVAL_STREAM)[episode:][None]
    return evaluate(dom, [plan.copy()], seeds, learn=False, record=True)[0]


def test_explanations_agree_with_trace(dom, plan):
    kinds = set()
    for seed, episode in [(0, 0), (0, 3), (2, 2)]:
        trace = reference(dom, plan, seed, episode)
        for step in range(int(trace.steps[0])):
            ex = explain(dom, plan, seed=seed, episode=episode, step=step)
            assert ex.steps == int(trace.steps[0]) and ex.step == step
            chosen = [dom.controls[c].settings[int(k)]
                      for c, k in enumerate(trace.actions[0, step])]
            assert list(ex.chosen().values()) == chosen
            assert ex.full_match == (not bool(trace.partial[0, step]))
            kinds.add(ex.full_match)
            for c, d in enumerate(ex.decisions):
                w = int(trace.winners[0, step, c])
                assert d.winner == (None if w < 0 else plan.rules[w].id)
                assert d.random == (w < 0)
                if not d.random:  # the chosen setting has the best bid (bid_bias = inf)
                    bids = dict(d.bids)
                    best = max(b for b in bids.values() if b is not None)
                    assert bids[d.chosen] == best
                    assert d.winner in d.active and set(d.active) <= set(d.candidates)
                    own = dict(zip(d.candidates, d.strengths, strict=True))
                    assert own[d.winner] == best  # the bid is the winner's own strength
            for r, s in zip(ex.readings, dom.sensors, strict=True):
                x = int(trace.readings[0, step, dom.sensor_index(s.name)])
                assert r.sensor == s.name and r.index == x
                shown = f'"{s.text(x)}"' if isinstance(s, PatternSensor) \
                    else value_text(s.value(x))
                assert r.value == shown
            assert {m.score for m in ex.match_set} == {ex.best_score}
            assert all(m.score <= ex.best_score for m in ex.scores)
            assert len(ex.scores) == len(plan.rules)
    assert kinds == {True, False}  # both full and partial matches were explained


def test_frozen_strengths(dom, plan):
    before = [r.stats["move"].strength for r in plan.rules]
    explain(dom, plan, step=0)
    assert [r.stats["move"].strength for r in plan.rules] == before


def test_empty_plan_decides_at_random(dom):
    ex = explain(dom, Plan([]), step=0)
    assert ex.match_set == () and not ex.full_match
    assert all(d.random and d.winner is None for d in ex.decisions)
    assert "at random" in format_explanation(ex)


def test_step_beyond_episode_end(dom, plan):
    n = int(reference(dom, plan, 0, 0).steps[0])
    with pytest.raises(SamuelError, match=rf"decision {n} is beyond the end of episode 0"):
        explain(dom, plan, step=n)


def test_cli_explain(capsys, tmp_path, dom, plan):
    path = tmp_path / "p.plan"
    path.write_text(PLAN)
    assert main(["explain", "reach", str(path), "--step", "1", "--episode", "2",
                 "--seed", "3"]) == 0
    out = capsys.readouterr().out
    ex = explain(dom, plan, seed=3, episode=2, step=1)
    assert out == format_explanation(ex)
    for s in dom.sensors:
        assert s.name in out
    assert f"chosen: {value_text(ex.decisions[0].chosen)}" in out
    assert ("full match" if ex.full_match else "partial match") in out
    for m in ex.match_set:
        assert m.text in out
    n = ex.steps
    code = main(["explain", "reach", str(path), "--step", str(n + 5), "--episode", "2",
                 "--seed", "3"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.splitlines()) == 1 and "beyond the end" in err
    assert "Traceback" not in err


def test_rule_stats_ranking(dom, plan):
    rows = rule_stats(plan, dom)
    assert [r.id for r in rows] == [1, 5, 2, 4, 3]
    top = rows[0]
    assert (top.strength, top.mean, top.fired, top.active, top.matched, top.born) == \
        (0.89, 0.9, 3, 5, 10, 0)
    assert top.sd == pytest.approx(0.1)
    assert rows[0].text == "IF bearing is [8 .. 2] THEN move is [north]"
    assert rule_text(plan.rules[1], dom, width=20).endswith("...")
    assert len(rule_text(plan.rules[1], dom, width=20)) == 20


def test_cli_show_stats(capsys, tmp_path):
    path = tmp_path / "p.plan"
    path.write_text(PLAN)
    for extra in ([], ["--domain", "reach"]):
        assert main(["show", str(path), "--stats", *extra]) == 0
        lines = capsys.readouterr().out.splitlines()
        assert lines[0].split()[:8] == ["id", "strength", "mean", "sd", "fired", "active",
                                        "matched", "born"]
        assert [int(row.split()[0]) for row in lines[1:]] == [1, 5, 2, 4, 3]
        assert lines[1].split()[1] == "0.8900"


def test_rule_stats_count_a_two_control_rules_decisions_once(capsys, tmp_path):
    from samuel.domains import make
    from samuel.lang.parse import parse_plan

    auv = make("auv")
    text = ("IF range is [0 .. 500] AND bearing is [11 .. 1] AND asonar4 is [100 .. INF] "
            "AND asonar3 is [100 .. INF] AND asonar5 is [100 .. INF]\n"
            "THEN turn is [0] AND speed is [40]\n"
            "STATS turn mean 0.9 var 0.01 strength 0.89 matched 120 active 80 fired 7\n"
            "STATS speed mean 0.8 var 0.01 strength 0.79 matched 120 active 60 fired 5\n")
    (row,) = rule_stats(parse_plan(text, auv), auv)
    assert (row.matched, row.active, row.fired) == (120, 80, 7)
    path = tmp_path / "two.plan"
    path.write_text(text)
    assert main(["show", str(path), "--domain", "auv", "--stats"]) == 0
    out = capsys.readouterr().out
    assert "THEN turn is [0] AND speed is [40]" in out  # the whole rule, not cut at 60
    assert out.splitlines()[-1].startswith("(a rule naming several controls: strength")


def test_each_control_lists_its_candidates_own_strengths():
    """A two-control rule bids with each control's strength, not with its overall one
    (the match set's column): the explanation shows the ones the bids are made of."""
    from samuel.domains import make
    from samuel.lang.parse import parse_plan

    auv = make("auv")
    plan = parse_plan("IF THEN turn is ANY AND speed is [10 .. 20]\n"
                      "STATS turn strength 0.3\nSTATS speed strength 0.7\n"
                      "IF THEN speed is [30]\nSTATS speed strength 0.6\n", auv)
    ex = explain(auv, plan, step=0)
    turn, speed = ex.decisions
    assert turn.strengths == (0.3,) and speed.strengths == (0.7, 0.6)
    assert dict(speed.bids)[10] == 0.7 and dict(speed.bids)[30] == 0.6
    assert "with their strength for speed: 1 (0.7000), 2 (0.6000)" in \
        format_explanation(ex)


def test_a_range_of_one_value_reads_as_that_value():
    """``turn is [-30]``, not ``[-30 .. -30]`` (the plan file keeps what it says); the
    text still reads back as the same rule."""
    auv = make("auv")
    text = ("IF range is [300 .. 1000] AND bearing is [3 .. 3] AND asonar4 is [10 .. 100] "
            "THEN turn is [-30 .. -30] AND speed is [5 .. 5]")
    rule = parse_plan(text, auv).rules[0]
    shown = rule_text(rule, auv)
    assert shown == ("IF range is [300 .. 1000] AND bearing is [3] AND asonar4 is [10 .. 100] "
                     "THEN turn is [-30] AND speed is [5]")
    from samuel.lang.semantics import action_mask, condition_mask

    again = parse_plan(shown, auv).rules[0]
    for s in auv.sensors:
        if s.name in rule.conditions:
            assert (condition_mask(s, rule.conditions[s.name])
                    == condition_mask(s, again.conditions[s.name])).all()
    for c in auv.controls:
        assert (action_mask(c, rule.actions[c.name]) == action_mask(c, again.actions[c.name])
                ).all()
    wraps = parse_plan("IF bearing is [11 .. 1] AND asonar1 is [200 .. INF] THEN turn is "
                       "[-30 .. 30]", auv).rules[0]
    assert rule_text(wraps, auv) == ("IF bearing is [11 .. 1] AND asonar1 is [200 .. INF] "
                                     "THEN turn is [-30 .. 30]")


def test_explain_trace_and_render_say_the_end_in_the_same_words(capsys, tmp_path, dom):
    """reach's TIMEOUT is "out of time" in all three (trace said "timeout (out of
    time)", explain "timeout"); the one-step episode list reads "decisions: 0"."""
    path = tmp_path / "stay.plan"
    path.write_text("IF\nTHEN move is [stay]\n")
    ends = []
    assert main(["explain", "reach", str(path)]) == 0
    ends.append(capsys.readouterr().out.splitlines()[0])
    assert main(["trace", "reach", str(path)]) == 0
    ends.append(capsys.readouterr().out.splitlines()[0])
    assert main(["render", "reach", str(path), "--out", str(tmp_path / "e.png")]) == 0
    ends.append(capsys.readouterr().out.splitlines()[0])
    for line in ends:
        assert "out of time" in line and "timeout" not in line, line
    ex = explain(dom, parse_plan("IF\nTHEN move is [stay]\n", dom))
    assert (ex.status, ex.outcome) == ("timeout", "out of time")
    short = make("reach", steps=1)
    with pytest.raises(SamuelError, match=r"took 1 decisions \(out of time\); decisions: 0$"):
        explain(short, parse_plan("IF\nTHEN move is [stay]\n", short), step=3)


def test_a_span_of_one_value_is_that_value():
    from samuel.errors import indices, span

    assert (span(0, 0), span(0, 4), span(-30, -30)) == ("0", "0 .. 4", "-30")
    assert (indices(1), indices(5), indices(0)) == ("index 0", "indices 0 .. 4", "no indices")


AUV_PLAN = """\
IF bearing is [11 .. 2] AND asonar4 is [180 .. INF]
THEN turn is [0] AND speed is [20 .. 30]
STATS turn strength 0.9

IF bearing is [3 .. 6] AND range is [0 .. 1500]
THEN turn is [-30, -15]
STATS turn mean 0.8 var 0.01 strength 0.7 matched 3 active 2 fired 1

IF asonar4 is [INF]
THEN speed is [40]

IF asonar3 is [0 .. 50] AND last-turn is [-60 .. 60] AND time is ANY
THEN turn is [30] AND speed is [5]

IF bearing is [7 .. 10]
THEN turn is [30]
IF
THEN speed is ANY
"""


def test_candidates_that_do_not_match_say_which_conditions_fail(dom, plan):
    """Every candidate short of a full match lists the conditions its readings fail:
    as many as the sensors its score misses, each one failing indeed."""
    from samuel.lang.semantics import condition_mask, pattern_bits, sensor_named

    seen = 0
    for seed, episode in [(0, 0), (0, 3), (2, 2)]:
        for step in range(int(reference(dom, plan, seed, episode).steps[0])):
            ex = explain(dom, plan, seed=seed, episode=episode, step=step)
            raw = {r.sensor: r.index for r in ex.readings}
            for d in ex.decisions:
                if d.random:
                    continue
                assert len(d.unmet) == len(d.candidates)
                for rid, failed in zip(d.candidates, d.unmet, strict=True):
                    assert len(failed) == ex.n_sensors - d.score
                    rule = next(r for r in plan.rules if r.id == rid)
                    for u in failed:
                        s = sensor_named(dom, u.sensor)
                        cond = rule.conditions[u.sensor]
                        if isinstance(s, PatternSensor):
                            care, bits = pattern_bits(s, cond)
                            assert raw[u.sensor] & care != bits
                        else:
                            assert not condition_mask(s, cond)[raw[u.sensor]]
                        seen += 1
    assert seen > 0


def test_the_auv_walkthrough_names_the_failed_sonar():
    """The walkthrough's decision: no rule naming turn matches fully; the strongest one
    fails on asonar4 (150, it wants 180 or more), as the text and --json say."""
    auv = make("auv")
    ex = explain(auv, parse_plan(AUV_PLAN, auv), seed=1, step=7)
    turn = ex.decisions[0]
    assert not turn.from_match_set and turn.score == 11
    first = dict(zip(turn.candidates, turn.unmet, strict=True))[1]
    assert [u.text() for u in first] == ["asonar4 is 150, wants [180 .. INF]"]
    text = format_explanation(ex)
    assert "    rule 1 (score 11 of 12) fails: asonar4 is 150, wants [180 .. INF]" in text
    lines = [line for line in text.splitlines() if "fails:" in line]
    assert len(lines) == 3  # the three strongest of the four candidates
    assert "    ... and 1 more with score 11 of 12" in text


def test_a_tie_between_equal_bids_is_said_to_be_drawn_at_random():
    auv = make("auv")
    plan = parse_plan("IF THEN speed is ANY\nIF THEN turn is [0]\nSTATS turn strength 0.9\n"
                      "IF THEN turn is [30]\nSTATS turn strength 0.4\n", auv)
    ex = explain(auv, plan, step=0)
    turn, speed = ex.decisions
    assert (turn.selection, turn.tie, turn.probability) == ("best", 1, 1.0)
    assert (speed.selection, speed.tie) == ("tie", 9)
    assert speed.probability == pytest.approx(1 / 9)
    text = format_explanation(ex)
    assert "  chosen: 0 (winner rule 2; active: 2)" in text
    assert (f"  chosen: {value_text(speed.chosen)} (a tie of 9 settings at 0.5000, drawn "
            f"at random; winner rule 1; active: 1)") in text


def test_a_finite_bid_bias_says_the_chosen_settings_chance():
    from samuel.cps.evaluate import CPSSettings
    from samuel.cps.explain import selection

    auv = make("auv")
    plan = parse_plan("IF THEN turn is [0]\nSTATS turn strength 0.9\n"
                      "IF THEN turn is [30]\nSTATS turn strength 0.3\n", auv)
    ex = explain(auv, plan, step=0, settings=CPSSettings(bid_bias=1.0))
    turn = ex.decisions[0]
    assert turn.selection == "weighted"
    assert turn.probability == pytest.approx(0.75 if turn.chosen == 0 else 0.25)
    assert f"drawn with probability {turn.probability:.2f}, weighted by bid" in \
        format_explanation(ex)
    bids = [b for _, b in turn.bids]
    total = sum(selection(bids, k, 2.0)[2] for k, b in enumerate(bids) if b is not None)
    assert total == pytest.approx(1.0)


def test_the_match_set_shows_each_controls_strength():
    """A two-control rule's strengths per control, not one mean that no bid uses; a
    one-control domain keeps its one strength column."""
    auv = make("auv")
    plan = parse_plan("IF THEN turn is [0] AND speed is [20]\n"
                      "STATS turn strength 0.9\nSTATS speed strength 0.5\n", auv)
    ex = explain(auv, plan, step=0)
    assert dict(ex.match_set[0].strengths) == {"turn": 0.9, "speed": 0.5}
    lines = format_explanation(ex).splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("match set:"))
    assert lines[at].endswith("with each rule's strength for each control")
    assert lines[at + 1].split() == ["rule", "score", "turn", "speed", "text"]
    assert lines[at + 2].split()[:4] == ["1", "12", "0.9000", "0.5000"]
    reach = make("reach")
    ex = explain(reach, parse_plan("IF THEN move is ANY\n", reach), step=0)
    lines = format_explanation(ex).splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("match set:"))
    assert lines[at + 1].split() == ["rule", "score", "strength", "text"]


def test_cli_explain_json(capsys, tmp_path):
    import json

    from samuel.cps.explain import explain_json

    path = tmp_path / "auv1.plan"
    path.write_text(AUV_PLAN)
    assert main(["explain", "auv", str(path), "--seed", "1", "--step", "7", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    auv = make("auv")
    assert data == explain_json(explain(auv, parse_plan(AUV_PLAN, auv), seed=1, step=7))
    assert {"domain", "seed", "episode", "step", "steps", "status", "outcome", "payoff",
            "readings", "full_match", "best_score", "n_sensors", "match_set",
            "decisions"} <= set(data)
    turn, speed = data["decisions"]
    assert turn["score"] == 11 and turn["candidates"][0] == 1
    assert turn["unmet"][0] == [{"sensor": "asonar4", "reading": "150",
                                 "wants": "[180 .. INF]"}]
    assert speed["selection"] == "tie" and speed["tie"] == 9
    assert data["match_set"][0]["strengths"] == {"speed": 0.5}
