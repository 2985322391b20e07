"""``replay`` / ``samuel trace``: one episode decision by decision, as eval and explain see it."""

from __future__ import annotations

import json

import pytest

from samuel.cli import main
from samuel.cps.evaluate import evaluate
from samuel.cps.explain import EVAL_STREAM, explain
from samuel.cps.replay import format_replay, replay
from samuel.cps.rng import episode_seeds
from samuel.domains import make
from samuel.lang.parse import parse_plan

# reach: a plan that often matches only partly, with a pattern sensor and a structured
# one among the readings
PLAN = """\
RULE 1
IF bearing is [8 .. 2] THEN move is [north]
STATS move strength 0.89
RULE 2
IF bearing is [3 .. 5] AND walls is "#0##" THEN move is [east, south]
STATS move strength 0.68
RULE 3
IF zone is [corner, near] THEN move is ANY
STATS move strength 0.4
"""


@pytest.fixture(scope="module")
def dom():
    return make("reach")


def test_each_decision_is_the_one_explain_takes_apart(dom):
    plan = parse_plan(PLAN, dom)
    for seed, episode in [(0, 0), (1, 4)]:
        r = replay(dom, plan, seed=seed, episode=episode)
        assert r.decisions and [d.step for d in r.decisions] == list(range(len(r.decisions)))
        for d in r.decisions:
            ex = explain(dom, plan, seed=seed, episode=episode, step=d.step)
            assert d.readings == ex.readings
            assert d.settings == tuple(ex.chosen().values())
            assert d.winners == tuple(c.winner for c in ex.decisions)
            assert d.partial == (not ex.full_match)
            score = {m.id: m.score for m in ex.scores}
            assert d.full == tuple(w is not None and score[w] == ex.n_sensors
                                   for w in d.winners)
        assert r.status == ex.status and r.payoff == ex.payoff


def test_the_episode_is_samuel_evals(dom):
    plan = parse_plan(PLAN, dom)
    seeds = episode_seeds(2, 0, 0, 6, stream=EVAL_STREAM)[None]
    trace = evaluate(dom, [plan], seeds, learn=False, record=False)[0]
    for e in range(6):
        r = replay(dom, plan, seed=2, episode=e)
        assert len(r.decisions) == int(trace.steps[e]) and r.payoff == trace.payoffs[e]


def test_format_has_a_line_per_decision_and_says_random_settings():
    auv = make("auv")
    plan = parse_plan("IF bearing is [11 .. 1] THEN turn is [0]\n", auv)  # speed: random
    r = replay(auv, plan, seed=0, episode=1)
    lines = format_replay(r).splitlines()
    assert lines[0].startswith("auv: episode 1 of --seed 0: ")
    assert lines[1].split() == ["step", *r.sensors, *r.controls]
    assert len(lines) == 2 + len(r.decisions)
    assert "(random)" in lines[2] and "(rule 1)" in format_replay(r)


def test_the_header_says_the_end_in_the_domains_words_and_the_options():
    """As the picture of the same episode and ``samuel render`` do: ``hit a mine``, ``auv
    (mines=50)``, not the status name (``failure``); the JSON keeps ``status`` and adds
    ``outcome``."""
    from samuel.cps.replay import replay_json

    auv = make("auv", mines=50)
    plan = parse_plan("IF THEN turn is [0] AND speed is [20]\n", auv)  # straight on
    r = replay(auv, plan, seed=0, episode=0)
    head = format_replay(r).splitlines()[0]
    assert head.startswith("auv (mines=50): episode 0 of --seed 0: hit a mine after "), head
    assert replay_json(r)["status"] == "failure"
    assert replay_json(r)["outcome"] == "hit a mine"


def test_a_setting_decided_by_a_partial_match_is_marked_where_another_matched_fully():
    """speed's general rule matches every decision fully; turn's rule only when the goal
    is ahead: its other decisions are partial matches, marked on turn alone."""
    auv = make("auv")
    plan = parse_plan("IF bearing is [11 .. 1] THEN turn is [0]\nIF THEN speed is ANY\n", auv)
    r = replay(auv, plan, seed=0, episode=12)
    partial_turns = [d for d in r.decisions if d.full == (False, True)]
    assert partial_turns and not any(d.partial for d in partial_turns)
    line = format_replay(r).splitlines()[2 + partial_turns[0].step]
    assert line.split()[0] == str(partial_turns[0].step)  # the step is not marked
    assert ")*" in line and line.count("*") == 1


def test_cli_trace_table_json_and_run_folder(capsys, tmp_path):
    path = tmp_path / "p.plan"
    path.write_text(PLAN)
    assert main(["trace", "reach", str(path), "--episode", "3", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["episode"] == 3 and data["controls"] == ["move"]
    first = data["decisions"][0]
    assert set(first) == {"step", "readings", "settings", "winners", "partial", "full"}
    assert len(first["readings"]) == len(data["sensors"])
    out = tmp_path / "run"
    assert main(["train", "reach", "--generations", "1", "--population", "4", "--episodes",
                 "2", "--workers", "1", "--quiet", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["trace", str(out)]) == 0
    assert capsys.readouterr().out.startswith("reach: episode 0 of --seed 0: ")
