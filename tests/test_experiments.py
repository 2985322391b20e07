"""The paper's tables, on tiny budgets: the files, their layout and their consistency."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from samuel.cli import main
from samuel.domains import make
from samuel.experiments import table1, table2
from samuel.lang.parse import load_plan
from samuel.spread import sample_sd

TINY1 = table1.Protocol(runs=2, generations=2, population=4, episodes=2, test_interval=1,
                        test_episodes=10, seed=3)
TINY2 = table2.Protocol(runs=1, generations=2, population=4, episodes=2, test_interval=1,
                        test_episodes=10, seed=3)


def test_table1_writes_the_paper_layout(tmp_path) -> None:
    summary = table1.reproduce(TINY1, tmp_path, verbose=False)
    data = json.loads((tmp_path / "table1.json").read_text())
    assert list(data["table"]) == [name for name, _ in table1.ENVIRONMENTS]
    for row in data["table"].values():
        assert len(row["learned"]["runs"]) == 2 and len(row["initial"]["runs"]) == 2
        assert 0.0 <= row["learned"]["mean"] <= 1.0
        a, b = row["learned"]["runs"]
        assert row["learned"]["sd"] == pytest.approx(abs(a - b) / 2 ** 0.5)  # n - 1
    assert data["curve"]["generations"] == [0, 1, 2]
    text = (tmp_path / "table1.md").read_text()
    # the paper's 96 % beside the mean over runs; its 46, 91, 41 % beside the best plan,
    # since they are its best plan of the whole experiment's (section 3.1)
    rows = {t.split(" | ")[0].strip("| "): t.split(" | ") for t in text.splitlines()
            if t.startswith("| ") and "mines" in t}
    assert rows["25 mines"][2].endswith("[96%]") and "[" not in rows["25 mines"][3]
    for name, paper in (("50 mines", 46), ("25 drifting mines", 91),
                        ("50 drifting mines", 41)):
        assert "[" not in rows[name][2] and rows[name][3].endswith(f"[{paper}%] |"), rows
        assert data["table"][name]["paper_learned_is"] == "best_plan_of_experiment"
    assert data["table"]["25 mines"]["paper_learned_is"] == "learned"
    assert Image.open(tmp_path / "learning_curve.png").size[0] > 100
    load_plan(tmp_path / "best.plan", make("auv"))
    assert summary["protocol"]["runs"] == 2


def test_table1s_run_folders_give_samuel_train_and_eval_each_run(tmp_path, capsys) -> None:
    """runs/run-NN holds the run's best.plan and a config.toml: ``samuel eval`` of the
    folder tests the plan in its training world, and ``samuel train --config`` of it
    makes the same run, to the same best plan."""
    table1.reproduce(TINY1, tmp_path, verbose=False)
    run = tmp_path / "runs" / "run-01"
    assert main(["eval", str(run), "--episodes", "5"]) == 0
    assert capsys.readouterr().out.startswith("auv: success ")
    again = tmp_path / "again"
    assert main(["train", "--config", str(run / "config.toml"), "--out", str(again),
                 "--workers", "1", "--quiet"]) == 0
    assert (again / "best.plan").read_text() == (run / "best.plan").read_text()


def test_table1_tests_the_drifting_mines_at_the_protocols_drift(tmp_path, monkeypatch):
    """``Protocol.drift`` (``--drift``) sets the drifting environments' mine speed and
    nothing else; the table says it."""
    seen: list[dict] = []
    real = table1.success_in

    def spy(plan_text, options, episodes, seed, key):
        seen.append(dict(options))
        return real(plan_text, options, episodes, seed, key)

    monkeypatch.setattr(table1, "success_in", spy)
    from dataclasses import replace
    table1.reproduce(replace(TINY1, drift=3.5), tmp_path, verbose=False)
    assert {o.get("drift") for o in seen} == {None, 3.5}
    assert sum(o.get("drift") == 3.5 for o in seen) == len(seen) // 2  # 2 of 4 rows
    assert "drifting mines at speed 3.5" in (tmp_path / "table1.md").read_text()
    assert json.loads((tmp_path / "table1.json").read_text())["protocol"]["drift"] == 3.5
    assert [o for _, o in table1.ENVIRONMENTS][2] == {"mines": 25, "drift": 7.0}


def test_table1_does_not_depend_on_the_backend(tmp_path) -> None:
    from samuel.run.backends import PoolBackend

    serial = table1.reproduce(TINY1, tmp_path / "a", verbose=False)
    backend = PoolBackend(2)
    try:
        pooled = table1.reproduce(TINY1, tmp_path / "b", backend, verbose=False)
    finally:
        backend.close()
    assert serial["table"] == pooled["table"] and serial["curve"] == pooled["curve"]


def test_table2_writes_the_paper_layout(tmp_path) -> None:
    table2.reproduce(TINY2, tmp_path, verbose=False)
    data = json.loads((tmp_path / "table2.json").read_text())
    assert list(data["table"]) == ["Evasion", "Dogfight", "Tracking", "Navigation"]
    assert [r["initialized_with_rules"] for r in data["table"].values()] == \
        [False, False, True, True]
    assert data["table"]["Tracking"]["controls"] == 2
    text = (tmp_path / "table2.md").read_text()
    assert "| Evasion | 6 | 1 |" in text and "Gen 2 Performance" in text
    assert "| Navigation | 12 [13] | 2 |" in text  # the paper's count, which its list is not
    for name in ("evasion", "dogfight", "tracking", "auv"):
        assert Image.open(tmp_path / f"learning_curve_{name}.png").size[0] > 100


def test_table2s_run_folders_give_samuel_train_each_run(tmp_path, capsys) -> None:
    """runs/DOMAIN-run-NN holds each run's best plan and a config.toml from which
    ``samuel train --config`` makes the same run (adaptive start for evasion, the
    paper's rules for tracking)."""
    table2.reproduce(TINY2, tmp_path, verbose=False)
    runs = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert runs == ["auv-run-00", "dogfight-run-00", "evasion-run-00", "tracking-run-00"]
    for name in ("evasion", "tracking"):
        run = tmp_path / "runs" / f"{name}-run-00"
        load_plan(run / "best.plan", make(name))
        again = tmp_path / f"again-{name}"
        assert main(["train", "--config", str(run / "config.toml"), "--out", str(again),
                     "--workers", "1", "--quiet"]) == 0
        assert (again / "best.plan").read_text() == (run / "best.plan").read_text()
    capsys.readouterr()


def test_table2_initial_performance_is_the_starting_plan() -> None:
    """The navigation row's initial figure is the paper's rules themselves on the
    generation-0 test episodes, not the plan extracted after the first evaluation."""
    from samuel.cps.evaluate import evaluate
    from samuel.cps.rng import episode_seeds
    from samuel.experiments.table1 import run_seed
    from samuel.learn.loop import TEST_STREAM
    from samuel.learn.worker import cps_settings

    result = table2.run_one((TINY2, "auv", True, 0, False))
    dom = make("auv")
    seed = run_seed(TINY2.seed, 1000 * 4)
    rules = load_plan(dom.initial_plan_path(), dom, initial_mean=dom.initial_mean())
    seeds = episode_seeds(seed, 0, 0, TINY2.test_episodes, TEST_STREAM)[None]
    trace = evaluate(dom, [rules], seeds, settings=cps_settings(table2.LearnSettings()),
                     learn=False, record=False)[0]
    assert result["initial"] == trace.success_rate()
    assert result["curve"][0][0] == 0


def test_table1_champion_weighs_both_tests_of_a_run() -> None:
    """The luckiest best test (0.9, then 0.6 on fresh episodes) loses to a plan that
    made 0.85 and 0.8."""
    def run(k, best, fresh):
        return {"run": k, "best_test": [best, 0.5], "tests": {"learned": {"25 mines": fresh}}}

    results = [run(0, 0.9, 0.6), run(1, 0.85, 0.8), run(2, 0.7, 0.7)]
    assert table1.champion(results)["run"] == 1
    assert table1.champion([run(0, 0.8, 0.8), run(1, 0.8, 0.8)])["run"] == 0


def test_table1_champion_weighs_the_validation_that_chose_a_runs_plan() -> None:
    """A best test of 0.9 whose plan made 0.7 over its 500 test and validation episodes
    loses to 0.8 over 500, though its 25-mine test is the better (0.8 against 0.75)."""
    def run(k, best, score, fresh):
        return {"run": k, "best_test": [best, 0.5], "best_score": [score, 0.5],
                "scored_episodes": 500, "test_episodes": 100,
                "tests": {"learned": {"25 mines": fresh}}}

    assert table1.champion([run(0, 0.9, 0.7, 0.8), run(1, 0.8, 0.8, 0.75)])["run"] == 1


def test_sample_sd_divides_by_n_minus_one_and_gives_one_run_no_spread() -> None:
    assert sample_sd([0.2, 0.4, 0.9]) == pytest.approx(np.std([0.2, 0.4, 0.9], ddof=1))
    assert sample_sd([0.7]) == 0.0
    runs = [[0.1, 0.5], [0.3, 0.5]]
    assert list(sample_sd(runs, axis=0)) == pytest.approx([2 ** 0.5 / 10, 0.0])
    assert list(sample_sd([[0.1, 0.5]], axis=0)) == [0.0, 0.0]
