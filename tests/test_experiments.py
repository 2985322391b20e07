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


# ------------------------------------------------------------------ stopped and continued

def _timeless_json(path, drop=("wall_seconds", "reused_runs")) -> dict:
    """A table's JSON without the measured times (and the count of runs kept)."""
    data = json.loads(path.read_text())
    for key in drop:
        data.pop(key, None)
    for run in data.get("runs", []):
        run.pop("train_seconds")
    return data


def _run_files(folder) -> dict:
    """Every file of every run folder: bytes, and result.json without its seconds."""
    files = {}
    for path in sorted((folder / "runs").rglob("*")):
        if path.is_file():
            key = str(path.relative_to(folder))
            if path.name == "result.json":
                data = json.loads(path.read_text())
                data["result"].pop("train_seconds", None)
                data["result"].pop("seconds", None)
                files[key] = data
            else:
                files[key] = path.read_bytes()
    return files


def _without_wall_line(path) -> list[str]:
    return [t for t in path.read_text().splitlines() if not t.startswith("Wall time:")]


def _as_if_stopped(folder, table: str, outputs) -> None:
    """What a stop leaves: no table files yet."""
    for name in outputs:
        (folder / name).unlink()


def test_a_stopped_table1_continues_to_the_table_of_an_uninterrupted_one(tmp_path,
                                                                          monkeypatch):
    """Each run's result.json is written as the run ends; a rerun of the same protocol
    into the folder runs only the runs without one, and its table, best plan and run
    files are those of a reproduce never stopped (apart from the measured times)."""
    import shutil

    whole, resumed = tmp_path / "whole", tmp_path / "resumed"
    table1.reproduce(TINY1, whole, verbose=False)
    shutil.copytree(whole, resumed)
    _as_if_stopped(resumed, "table1", table1.OUTPUTS)
    (resumed / "runs" / "run-01" / "result.json").unlink()  # run 1 had not ended
    ran: list[int] = []
    real = table1.run_one

    def counted(task):
        ran.append(task[1])
        return real(task)

    monkeypatch.setattr(table1, "run_one", counted)
    notes: list[str] = []
    summary = table1.reproduce(TINY1, resumed, verbose=False, note=notes.append)
    assert ran == [1]
    assert notes == [f"reusing 1 finished runs from {resumed}; running 1"]
    assert summary["reused_runs"] == 1
    assert json.loads((whole / "table1.json").read_text())["reused_runs"] == 0
    assert _timeless_json(resumed / "table1.json") == _timeless_json(whole / "table1.json")
    assert _without_wall_line(resumed / "table1.md") == _without_wall_line(whole / "table1.md")
    assert "1 of its runs were kept" in (resumed / "table1.md").read_text()
    assert (resumed / "best.plan").read_bytes() == (whole / "best.plan").read_bytes()
    assert _run_files(resumed) == _run_files(whole)
    ran.clear()  # every run kept: the table is made from them alone
    again = table1.reproduce(TINY1, resumed, verbose=False)
    assert ran == [] and again["reused_runs"] == 2
    assert _timeless_json(resumed / "table1.json") == _timeless_json(whole / "table1.json")


def test_a_stopped_table2_continues_and_a_damaged_result_is_run_again(tmp_path,
                                                                      monkeypatch):
    import shutil

    whole, resumed = tmp_path / "whole", tmp_path / "resumed"
    table2.reproduce(TINY2, whole, verbose=False)
    shutil.copytree(whole, resumed)
    _as_if_stopped(resumed, "table2", table2.OUTPUTS)
    shutil.rmtree(resumed / "runs" / "tracking-run-00")  # not started
    (resumed / "runs" / "evasion-run-00" / "result.json").write_text('{"format": "sam')
    ran: list[tuple[str, int]] = []
    real = table2.run_one
    monkeypatch.setattr(table2, "run_one", lambda t: ran.append((t[1], t[3])) or real(t))
    summary = table2.reproduce(TINY2, resumed, verbose=False)
    assert sorted(ran) == [("evasion", 0), ("tracking", 0)] and summary["reused_runs"] == 2
    assert _timeless_json(resumed / "table2.json") == _timeless_json(whole / "table2.json")
    assert _without_wall_line(resumed / "table2.md") == _without_wall_line(whole / "table2.md")
    assert _run_files(resumed) == _run_files(whole)


def test_a_folder_of_another_protocol_or_table_is_refused_not_mixed(tmp_path) -> None:
    from dataclasses import replace

    from samuel.errors import SamuelError

    table1.reproduce(TINY1, tmp_path, verbose=False)
    before = (tmp_path / "table1.json").read_text()
    with pytest.raises(SamuelError, match=r"another protocol \(table1.json: drift 7.0 "
                                          r"there, 3.5 here\): give another --out"):
        table1.reproduce(replace(TINY1, drift=3.5), tmp_path, verbose=False)
    (tmp_path / "table1.json").unlink()  # the runs' own records say it too
    with pytest.raises(SamuelError, match=r"runs/run-00/result.json: seed 3 there, 4 here"):
        table1.reproduce(replace(TINY1, seed=4), tmp_path, verbose=False)
    with pytest.raises(SamuelError, match=r"holds table1's results \(runs/run-00/result.json"
                                          r"\), not table2's"):
        table2.reproduce(TINY2, tmp_path, verbose=False)
    assert not any((tmp_path / "runs").glob("evasion-*"))
    assert before  # nothing run, nothing written over


def test_the_cli_keeps_the_runs_of_an_interrupted_reproduce_and_continues(
        tmp_path, monkeypatch, capsys) -> None:
    """Ctrl-C says how many runs are kept; the same command runs the rest, says it reuses
    the others, and lists only the files it wrote."""
    from dataclasses import replace

    monkeypatch.setattr(table1, "QUICK", replace(TINY1, seed=0))
    real = table1.run_one

    def stopped_at_run_1(task):
        if task[1] == 1:
            raise KeyboardInterrupt
        return real(task)

    monkeypatch.setattr(table1, "run_one", stopped_at_run_1)
    out = tmp_path / "t1"
    argv = ["reproduce", "table1", "--quick", "--workers", "1", "--quiet", "--out", str(out)]
    assert main(argv) == 130
    err = capsys.readouterr().err
    assert err == (f"samuel: interrupted: 1 of 2 runs are kept in {out}; the same command "
                   "runs the rest\n")
    assert (out / "runs" / "run-00" / "result.json").is_file()
    assert not (out / "runs" / "run-01").exists() and not (out / "table1.json").exists()
    ran: list[int] = []
    monkeypatch.setattr(table1, "run_one", lambda t: ran.append(t[1]) or real(t))
    assert main(argv) == 0
    got = capsys.readouterr()
    assert ran == [1]
    assert got.err == f"samuel: note: reusing 1 finished runs from {out}; running 1\n"
    wrote = got.out.strip().splitlines()[-1]
    assert wrote == ("wrote " + ", ".join(str(out / n) for n in sorted(table1.OUTPUTS))
                     + f" and the folders of the 1 runs made now in {out / 'runs'} "
                     "(best.plan, config.toml, result.json)")
    assert ".samuel.lock" not in wrote
    assert json.loads((out / "table1.json").read_text())["reused_runs"] == 1


def test_the_cli_refuses_a_train_run_folder_and_a_folder_in_use(tmp_path, capsys):
    import threading

    from samuel.run.lock import hold_run

    run = tmp_path / "run"
    run.mkdir()
    (run / "checkpoint.json").write_text("{}")
    (run / "best.plan").write_text("# the run's own\n")
    assert main(["reproduce", "table1", "--quick", "--out", str(run)]) == 2
    err = capsys.readouterr().err
    assert err == (f"samuel: error: --out {run} is a samuel train run's folder (it has "
                   "checkpoint.json): a reproduce writes a table's folder, with a best.plan "
                   "of its own; give another --out\n")
    assert (run / "best.plan").read_text() == "# the run's own\n"
    busy = tmp_path / "busy"
    held, done = threading.Event(), threading.Event()

    def holder() -> None:
        with hold_run(busy):
            held.set()
            done.wait()

    t = threading.Thread(target=holder)
    t.start()
    try:
        held.wait()
        assert main(["reproduce", "table1", "--quick", "--out", str(busy)]) == 2
    finally:
        done.set()
        t.join()
    err = capsys.readouterr().err
    assert err.startswith(f"samuel: error: {busy} is in use by another samuel run"), err
    assert sorted(p.name for p in busy.iterdir()) == [".samuel.lock"]


def test_the_cli_refuses_another_protocol_in_a_folder_of_results(tmp_path, capsys):
    table1.reproduce(TINY1, tmp_path, verbose=False)
    assert main(["reproduce", "table1", "--quick", "--seed", "3", "--out",
                 str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"samuel: error: --out {tmp_path} holds results of table1 with "
                          "another protocol (table1.json: generations 2 there, 20 here; "
                          "population 4 there, 40 here; episodes 2 there, 10 here; "
                          "test_interval 1 there, 5 here; test_episodes 10 there, 100 here"
                          "): give another --out"), err


def test_ctrl_c_of_a_pooled_reproduce_keeps_the_ended_runs_and_stops_its_workers(tmp_path):
    """A real SIGINT to ``samuel reproduce`` on a pool of 2: the runs that ended are kept
    (their result.json), the running ones are dropped at once, the workers end."""
    import re
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    out = tmp_path / "t2"
    proc = subprocess.Popen([sys.executable, "-m", "samuel.cli", "reproduce", "table2",
                             "--quick", "--generations", "40", "--workers", "2", "--quiet",
                             "--out", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300
        while len(list(out.glob("runs/*/result.json"))) < 2 and time.monotonic() < deadline:
            time.sleep(0.1)
        workers = [w for w in subprocess.run(["pgrep", "-P", str(proc.pid)],
                                             capture_output=True, text=True).stdout.split()
                   if "spawn_main" in Path(f"/proc/{w}/cmdline").read_text()]
        assert len(workers) == 2
        for _ in range(3):  # a second and third Ctrl-C, as the stop ends: ignored
            proc.send_signal(signal.SIGINT)
            time.sleep(0.05)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    kept = len(list(out.glob("runs/*/result.json")))
    assert 2 <= kept < 8
    assert re.fullmatch(rf"samuel: interrupted: {kept} of 8 runs are kept in {re.escape(str(out))}"
                        r"; the same command runs the rest\n", err), err
    for w in workers:  # reaped by this process's join: gone, not zombies
        assert not Path(f"/proc/{w}").exists() or "zombie" in \
            Path(f"/proc/{w}/status").read_text().lower()


def test_quick_tables_go_to_a_folder_of_their_own(tmp_path, monkeypatch, capsys) -> None:
    """runs/table1-quick, so a full table after a quick look is not refused as another
    protocol in runs/table1."""
    from samuel.errors import SamuelError

    def where(protocol, out, *args, **kwargs):
        raise SamuelError(f"would write {out}")

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(table1, "reproduce", where)
    assert main(["reproduce", "table1", "--quick", "--workers", "1"]) == 2
    assert "would write runs/table1-quick" in capsys.readouterr().err
    assert main(["reproduce", "table1", "--workers", "1"]) == 2
    assert "would write runs/table1\n" in capsys.readouterr().err
