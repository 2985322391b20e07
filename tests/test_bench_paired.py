"""bench/paired_runs.py: its runs are samuel train's, its scores samuel eval's, its pairing
by seed."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from samuel import domains
from samuel.cps.evaluate import evaluate
from samuel.cps.rng import episode_seeds
from samuel.lang.parse import parse_plan
from samuel.learn.settings import LearnSettings
from samuel.run.train import train

ROOT = Path(__file__).resolve().parents[1]


def _paired():
    spec = importlib.util.spec_from_file_location("paired_runs",
                                                  ROOT / "bench" / "paired_runs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_seed_list_and_key_values():
    pr = _paired()
    assert pr.seed_list("161-164,170") == [161, 162, 163, 164, 170]
    assert pr.seed_list("7") == [7]
    assert pr.key_values(["population=4", "bid_bias=inf", "x=0.5"]) == \
        {"population": 4, "bid_bias": "inf", "x": 0.5}
    with pytest.raises(SystemExit):
        pr.key_values(["population"])


def test_kept_plan_is_samuel_trains_and_scored_as_samuel_eval(tmp_path):
    pr = _paired()
    over = {"population": 6, "episodes": 3, "test_interval": 1, "test_episodes": 10}
    out = pr.run_one(("reach", 5, 2, over, {}, [{}], 40, True))
    domain = domains.make("reach")
    settings = LearnSettings.for_domain(domain, generations=2, seed=5, **over)
    learner = train(domain, settings, None, tmp_path)
    assert out["kept_plan"] == (tmp_path / "best.plan").read_text()
    seeds = episode_seeds(pr.SCORE_SEED, 0, 0, 40, stream=9)[None]  # samuel eval's
    plan = parse_plan(out["kept_plan"], domain)
    want = evaluate(domain, [plan], seeds, learn=False, record=False)[0].success_rate()
    assert out["scores"]["kept {}"] == want
    assert [g for g, _ in out["curve"]] == [0, 1, 2]
    assert learner.best_plan is not None


def test_compare_pairs_by_seed(tmp_path, capsys):
    pr = _paired()

    def write(name, rates):
        results = [{"seed": s, "scores": {"{}": v}, "curve": [[0, 0.1], [10, v]]}
                   for s, v in rates.items()]
        (tmp_path / name).write_text(json.dumps({"results": results}))
        return str(tmp_path / name)

    base = write("a.json", {1: 0.5, 2: 0.7, 3: 0.9})
    other = write("b.json", {2: 0.8, 3: 0.9, 4: 0.1})  # seed 4 has no pair
    pr.cmd_compare(type("A", (), {"base": base, "others": [other]}))
    text = capsys.readouterr().out
    assert "2 seeds in common" in text
    assert "{}: 0.800 -> 0.850, +0.050 ± 0.050" in text
