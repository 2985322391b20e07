"""Pruning a plan to the rules that decide (samuel.cps.prune, samuel prune)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from samuel import domains
from samuel.cli import main
from samuel.cps.evaluate import evaluate
from samuel.cps.prune import keep_winners, prune, winners
from samuel.cps.rng import episode_seeds
from samuel.cps.trace import Trace
from samuel.lang.parse import load_plan, parse_plan
from samuel.learn.loop import Learner, initial_population
from samuel.learn.settings import LearnSettings

PLANS = Path(__file__).resolve().parents[1] / "src" / "samuel" / "plans"

# Rules that cannot win beside the reference plan: the same condition as a stronger rule
# with another turn; and a rule whose turn loses that way while its speed is the only one
# offered when the sonar sees nothing ahead (so it keeps its speed action alone).
LOSERS = """
IF asonar2 is [0 .. 40] THEN turn is [30]
STATS turn mean 0.1 strength 0.1
RULE 900
IF asonar6 is [0 .. 60] THEN turn is [-30] AND speed is [35]
STATS turn mean 0.1 strength 0.1
STATS speed mean 0.99 strength 0.99
"""


def _decisions(trace: Trace, plan) -> list:
    """Each decision's settings and winning rule ids, over the decisions taken."""
    taken = np.arange(trace.winners.shape[1])[None, :] < trace.steps[:, None]
    ids = [plan.rules[i].id if i >= 0 else -1 for i in trace.winners[taken].ravel()]
    return [trace.steps.tolist(), trace.actions[taken].tolist(), ids]


def test_winners_are_the_rules_recorded_as_winning_over_the_decisions_taken():
    trace = Trace(np.zeros(2), np.zeros(2, dtype=np.int64), np.array([2, 1]))
    trace.winners = np.array([[[0, -1], [3, 1]], [[2, 2], [5, 5]]])  # episode 1: 1 step
    assert winners(trace, 2) == {(0, 0), (3, 0), (1, 1), (2, 0), (2, 1)}


def test_an_action_that_never_won_is_dropped_and_the_rest_kept_as_it_was():
    d = domains.make("auv")
    plan = parse_plan(LOSERS, d)
    pruned = keep_winners(plan, d, {(1, 1)})  # the second rule's speed only
    (rule,) = pruned.rules
    assert rule.id == 900 and list(rule.actions) == ["speed"]
    assert rule.conditions == plan.rules[1].conditions
    assert rule.stats["speed"].values() == plan.rules[1].stats["speed"].values()
    assert keep_winners(plan, d, set()).rules == []


def test_pruning_the_reference_plan_drops_the_losers_and_no_decision_changes():
    d = domains.make("auv")
    text = (PLANS / "auv_reference.plan").read_text()
    reference = parse_plan(text, d, initial_mean=d.initial_mean())
    plan = parse_plan(text + LOSERS, d, initial_mean=d.initial_mean())
    seeds = episode_seeds(3, 0, 0, 200, stream=9)[None]
    result = prune(d, plan, seeds, episode_seeds(4, 0, 0, 200, stream=9)[None])
    kept = {r.id: list(r.actions) for r in result.plan.rules}
    assert kept[900] == ["speed"]  # its speed decided, its turn never did
    loser = parse_plan(LOSERS, d).rules[0]
    assert not any(r.same_behaviour(loser) for r in result.plan.rules)
    assert len(result.plan.rules) <= len(reference.rules)
    assert result.rules[1] == len(plan.rules) and result.actions[1] == 28 + 3
    assert result.before == result.after and result.fresh_before == result.fresh_after
    a = evaluate(d, [plan], seeds, learn=False, record=True)[0]
    b = evaluate(d, [result.plan], seeds, learn=False, record=True)[0]
    assert _decisions(a, plan) == _decisions(b, result.plan)


def test_a_learned_plan_decides_with_few_of_its_rules(tmp_path):
    """reach (structured and pattern sensors): a few generations leave rules that never
    decide; the pruned plan takes every decision the plan took, with the same winners."""
    d = domains.make("reach")
    s = LearnSettings(population=12, episodes=6, generations=6, seed=2, test_episodes=20)
    learner = Learner(d, s, initial_population(d, s))
    plan = learner.run()
    seeds = episode_seeds(0, 0, 0, 100, stream=9)[None]
    result = prune(d, plan, seeds)
    assert 0 < result.rules[0] < result.rules[1] == len(plan.rules)
    a = evaluate(d, [plan], seeds, learn=False, record=True)[0]
    b = evaluate(d, [result.plan], seeds, learn=False, record=True)[0]
    assert _decisions(a, plan) == _decisions(b, result.plan)


def test_cli_prune_writes_the_pruned_plan_and_reports_both_plans(tmp_path, capsys):
    d = domains.make("auv")
    src = tmp_path / "with_losers.plan"
    src.write_text((PLANS / "auv_reference.plan").read_text() + LOSERS)
    assert main(["prune", "auv", str(src), "--episodes", "50", "--seed", "7"]) == 0
    out = capsys.readouterr().out
    written = tmp_path / "with_losers_pruned.plan"
    assert f"wrote {written}" in out and "(--seed 8)" in out and "of 30 rules" in out
    pruned = load_plan(written, d)
    assert 900 in {r.id for r in pruned.rules} and len(pruned.rules) < 30
    assert main(["prune", "auv", str(src), "--episodes", "50", "--json", "--out",
                 str(tmp_path / "p.plan")]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["rules"][1] == 30 and data["fresh_seed"] == 1
    assert set(data["before"]) == {"success_rate", "mean_payoff"}
    assert main(["prune", "auv", str(src), "--out", str(src)]) == 2
    assert "is the plan being pruned" in capsys.readouterr().err
    assert main(["prune", "auv", str(src), "--out", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert main(["prune", "auv", str(src), "--out", str(tmp_path / "no" / "p.plan")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_cli_prune_takes_a_run_folder(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "reach", "--generations", "2", "--population", "6", "--episodes",
                 "3", "--quiet", "--workers", "1", "--out", str(out)]) == 0
    assert main(["prune", str(out), "--episodes", "20"]) == 0
    assert (out / "best_pruned.plan").is_file()
    assert "reach: kept " in capsys.readouterr().out


@pytest.mark.parametrize("argv", [("prune", "auv"), ("prune", "auv", "nosuch.plan"),
                                  ("prune", "auv", "x.plan", "--episodes", "0")])
def test_cli_prune_refuses_bad_input(capsys, argv):
    try:
        code = main(list(argv))
    except SystemExit as stop:  # argparse's own refusals
        code = stop.code
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("samuel: error:") and "Traceback" not in err


def test_cli_prune_of_a_gymnasium_plan_gives_the_mean_return_too(tmp_path, capsys):
    src = tmp_path / "walk.plan"
    src.write_text("IF\nTHEN push is ANY\n")
    assert main(["prune", "gym:CartPole-v1", str(src), "--episodes", "20", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["rules"] == [1, 1]
    assert data["after"]["mean_return"] == pytest.approx(data["after"]["mean_payoff"] * 500)


TIE = (PLANS / "auv_initial.plan").read_text() + "IF time is [0] THEN turn is [-5]\n"
"""At decision 0, `turn 0` and `turn -5` tie (equal strengths): the second loses the draw
on episode 0 of --seed 3, so it never wins; dropped, the draw is not taken and the
random stream, which the sonar noise and drift share, goes otherwise from there."""


def test_a_rule_that_only_ties_is_kept_so_that_the_episodes_go_as_they_did():
    d = domains.make("auv")
    plan = parse_plan(TIE, d, initial_mean=d.initial_mean())
    seeds = episode_seeds(3, 0, 0, 1, stream=9)[None]
    bare = keep_winners(plan, d, winners(
        evaluate(d, [plan], seeds, learn=False, record=True)[0], 2))
    a = evaluate(d, [plan], seeds, learn=False, record=True)[0]
    b = evaluate(d, [bare], seeds, learn=False, record=True)[0]
    assert _decisions(a, plan) != _decisions(b, bare)  # winners alone: it goes otherwise
    result = prune(d, plan, seeds)
    assert result.exact and result.restored >= 1
    c = evaluate(d, [result.plan], seeds, learn=False, record=True)[0]
    assert _decisions(a, plan) == _decisions(c, result.plan)


def test_pruning_in_chunks_gives_the_same_plan(monkeypatch):
    from samuel.cps import prune as module
    from samuel.lang.format import format_plan

    d = domains.make("auv")
    plan = parse_plan(TIE, d, initial_mean=d.initial_mean())
    seeds = episode_seeds(3, 0, 0, 30, stream=9)[None]
    whole = prune(d, plan, seeds)
    monkeypatch.setattr(module, "CHUNK", 7)
    parts = prune(d, plan, seeds)
    assert format_plan(parts.plan, d) == format_plan(whole.plan, d)
    assert parts.before == whole.before and parts.after == whole.after


def test_a_plan_beyond_the_logs_rule_indices_is_refused():
    """Winners are logged as 16-bit rule indices: a bigger plan would read as 'random'
    (and prune as never winning), so it is refused with one message."""
    from samuel.cps.compile import MAX_PLAN_RULES, compile_plans
    from samuel.errors import SamuelError
    from samuel.lang.rule import Plan, general_rule

    d = domains.make("reach")
    rule = general_rule(["move"])
    compile_plans([Plan([rule] * 3)], d)
    with pytest.raises(SamuelError, match="at most 32,767"):
        compile_plans([Plan([rule] * (MAX_PLAN_RULES + 1))], d)
