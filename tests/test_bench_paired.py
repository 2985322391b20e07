"""bench/paired_runs.py: its runs are samuel train's, its scores samuel eval's, its pairing
by seed."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from samuel import domains
from samuel.cli import main
from samuel.cps.evaluate import evaluate
from samuel.cps.rng import episode_seeds
from samuel.lang.parse import parse_plan
from samuel.learn.settings import LearnSettings
from samuel.run.train import train

ROOT = Path(__file__).resolve().parents[1]


def test_seed_list_and_key_values(bench_script):
    pr = bench_script("paired_runs")
    assert pr.seed_list("161-164,170") == [161, 162, 163, 164, 170]
    assert pr.seed_list("7") == [7]
    assert pr.key_values(["population=4", "bid_bias=inf", "x=0.5"]) == \
        {"population": 4, "bid_bias": "inf", "x": 0.5}
    with pytest.raises(SystemExit):
        pr.key_values(["population"])


def test_kept_plan_is_samuel_trains_and_scored_as_samuel_eval(tmp_path, capsys, bench_script):
    """Seed 6: the kept plan is also the last extracted one, and the two scoring streams
    give it different figures, so a kept plan scored on the wrong stream fails here."""
    pr = bench_script("paired_runs")
    over = {"population": 6, "episodes": 3, "test_interval": 1, "test_episodes": 30}
    out = pr.run_one(("reach", 6, 2, over, {}, [{}], 40, True))
    domain = domains.make("reach")
    settings = LearnSettings.for_domain(domain, generations=2, seed=6, **over)
    learner = train(domain, settings, None, tmp_path)
    best = tmp_path / "best.plan"
    assert out["kept_plan"] == best.read_text()
    assert main(["eval", "reach", str(best), "--episodes", "40", "--seed",
                 str(pr.SCORE_SEED), "--json"]) == 0
    assert out["scores"]["kept {}"] == json.loads(capsys.readouterr().out)["success_rate"]
    # the last extracted plan: the one the run's last test scored, on stream 3
    last = parse_plan(out["plan"], domain)
    assert learner.test_plan(last, 30, key=2).success_rate() == out["curve"][-1][1]
    seeds = episode_seeds(pr.SCORE_SEED, 0, 0, 40, stream=3)[None]
    assert out["scores"]["{}"] == \
        evaluate(domain, [last], seeds, learn=False, record=False)[0].success_rate()
    assert out["plan"] == out["kept_plan"]
    assert out["scores"]["{}"] != out["scores"]["kept {}"]
    assert [g for g, _ in out["curve"]] == [0, 1, 2]


def test_bad_arguments_are_one_line_and_exit_2(tmp_path, capsys, bench_script):
    pr = bench_script("paired_runs")
    script = str(ROOT / "bench" / "paired_runs.py")
    for args in (["--seeds", "170-161"], ["--seeds", "161-"], ["--learn", "mines=50"],
                 ["--learn", "test_episodes=0"], ["--learn", "seed=3"],
                 ["--option", "mines=-1"], ["--condition", "drift=abc"]):
        done = subprocess.run([sys.executable, script, "run", *args, "--out",
                               str(tmp_path / "x.json")], capture_output=True, text=True)
        assert done.returncode == 2, (args, done.stderr)
        assert "error" in done.stderr and "Traceback" not in done.stderr, done.stderr
    assert not (tmp_path / "x.json").exists()
    a = tmp_path / "a.json"
    a.write_text(json.dumps({"results": [{"seed": 1, "scores": {"{}": 0.5},
                                          "curve": [[0, 0.1], [1, 0.5]]}]}))
    b = tmp_path / "b.json"
    b.write_text(json.dumps({"results": [{"seed": 2, "scores": {"{}": 0.5},
                                          "curve": [[0, 0.1], [1, 0.5]]}]}))
    for base, other, words in ((a, b, "no seed in common"),
                               (a, tmp_path / "none.json", "not a result file")):
        with pytest.raises(SystemExit) as info:
            pr.cmd_compare(type("A", (), {"base": str(base), "others": [str(other)]}))
        assert info.value.code == 2 and words in capsys.readouterr().err


def test_compare_pairs_by_seed(tmp_path, capsys, bench_script):
    pr = bench_script("paired_runs")

    def write(name, rates, extra=None, **setup):
        results = [{"seed": s, "scores": {"{}": v, **(extra or {})},
                    "curve": [[0, 0.1], [10, v]]} for s, v in rates.items()]
        (tmp_path / name).write_text(json.dumps({"results": results, **setup}))
        return str(tmp_path / name)

    base = write("a.json", {1: 0.5, 2: 0.7, 3: 0.9}, generations=50)
    other = write("b.json", {2: 0.8, 3: 0.9, 4: 0.1},  # seed 4 has no pair
                  {'{"drift": 7}': 0.3}, generations=100)
    pr.cmd_compare(type("A", (), {"base": base, "others": [other]}))
    text = capsys.readouterr().out
    assert "2 seeds in common" in text
    assert "{}: 0.800 -> 0.850, +0.050 ± 0.050" in text
    assert "note: generations differs: 50 -> 100" in text
    assert 'note: only in the other file' in text and '{"drift": 7}' in text
    assert '{"drift": 7}:' not in text  # a figure with no pair is not compared
