"""Checkpoints: exact save/load, resume after a stop or a SIGKILL, clear errors."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from samuel.cli import main
from samuel.domains import make
from samuel.learn.loop import Learner, initial_population
from samuel.learn.settings import LearnSettings
from samuel.run.checkpoint import (
    FORMAT,
    VERSION,
    CheckpointError,
    learner_state,
    load_checkpoint,
    save_checkpoint,
)
from samuel.run.train import resume, train

SETTINGS = LearnSettings(population=6, episodes=3, generations=6, test_interval=2,
                         test_episodes=10, seed=4)
OPTIONS = {"size": 7}


def run(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 1
    out, err = capsys.readouterr()
    return code, out, err


def assert_usage_error(code: int, err: str) -> str:
    """Exit status 2, no traceback, one line starting 'samuel: error:'."""
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("samuel: error: "), err
    return lines[0]


class Stop(Exception):
    pass


class StopAfter:
    """Observer that interrupts the run once generation ``k`` is done (and checkpointed)."""

    def __init__(self, k: int) -> None:
        self.k = k

    def on_generation(self, learner, record) -> None:
        if record["generation"] == self.k:
            raise Stop


def outputs(out: Path) -> dict[str, str]:
    return {name: (out / name).read_text() for name in ("best.plan", "log.csv",
                                                        "checkpoint.json")}


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> dict[str, str]:
    out = tmp_path_factory.mktemp("whole") / "run"
    train(make("reach", **OPTIONS), SETTINGS, out=out)
    return outputs(out)


def test_state_round_trips_exactly(tmp_path):
    dom = make("reach", **OPTIONS)
    learner = Learner(dom, SETTINGS, initial_population(dom, SETTINGS))
    for _ in range(3):
        learner.step()
    path = tmp_path / "c.json"
    save_checkpoint(learner, path)
    back = load_checkpoint(path)
    assert learner_state(back) == learner_state(learner)
    assert back.population == learner.population
    for a, b in zip(back.population, learner.population, strict=True):
        for ra, rb in zip(a.rules, b.rules, strict=True):  # dict order matters to operators
            assert list(ra.conditions) == list(rb.conditions)
            assert list(ra.actions) == list(rb.actions) and list(ra.stats) == list(rb.stats)
    assert (back.generation, back.baseline, back.next_id, back.best_test) == \
        (learner.generation, learner.baseline, learner.next_id, learner.best_test)
    assert back.history == learner.history and back.best_plan == learner.best_plan
    assert back.settings == learner.settings and back.domain.options == dom.options
    data = json.loads(path.read_text())
    assert data["format"] == FORMAT and data["version"] == VERSION
    assert data["settings"]["bid_bias"] == "inf"
    assert not list(tmp_path.glob(".*tmp"))  # no temporary file left behind
    # and both go on identically
    for _ in range(2):
        assert back.step() == learner.step()
    assert learner_state(back) == learner_state(learner)


@pytest.mark.parametrize("k", [0, 3, 5])
def test_stopped_and_resumed_run_is_identical(tmp_path, uninterrupted, k):
    out = tmp_path / "run"
    with pytest.raises(Stop):
        train(make("reach", **OPTIONS), SETTINGS, out=out, observers=(StopAfter(k),))
    assert json.loads((out / "checkpoint.json").read_text())["generation"] == k + 1
    with open(out / "log.csv", "a") as f:  # as if killed after a row, before a checkpoint
        f.write("99,0.5,0.5\n")
    learner = resume(out)
    assert learner.generation == SETTINGS.generations + 1
    assert outputs(out) == uninterrupted


def test_resume_from_cli_and_resume_finished_run(capsys, tmp_path, uninterrupted):
    out = tmp_path / "run"
    with pytest.raises(Stop):
        train(make("reach", **OPTIONS), SETTINGS, out=out, observers=(StopAfter(2),))
    code, stdout, err = run(capsys, "train", "--resume", str(out), "--workers", "1")
    assert code == 0, err
    lines = stdout.splitlines()
    assert lines[0] == f"resuming {out} at generation 3 of 6"
    assert [line.split()[1] for line in lines[1:-1]] == ["3", "4", "5", "6"]
    assert lines[-1].startswith("best plan: ")
    assert outputs(out) == uninterrupted
    assert "had finished" not in err
    # a finished run resumed: nothing to do, same files, and it says so
    code, stdout, err = run(capsys, "train", "--resume", str(out), "--workers", "1")
    assert code == 0 and stdout.startswith("best plan: ")
    assert f"the run in {out} had finished its 6 generations; --generations N, a new " \
        "total above 6, continues it" in err
    assert outputs(out) == uninterrupted


def test_resume_with_more_generations(capsys, tmp_path):
    out = tmp_path / "run"
    code, _, err = run(capsys, "train", "reach", "--generations", "2", "--population", "4",
                       "--episodes", "2", "--out", str(out), "--workers", "1", "--quiet")
    assert code == 0, err
    code, _, err = run(capsys, "train", "--resume", str(out), "--generations", "4",
                       "--quiet", "--workers", "1")
    assert code == 0, err
    rows = (out / "log.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == ["0", "1", "2", "3", "4"]
    assert "generations = 4" in (out / "config.toml").read_text()
    assert json.loads((out / "settings.json").read_text())["learn"]["generations"] == 4
    assert load_checkpoint(out).generation == 5
    before = {p.name: p.read_text() for p in out.iterdir()}
    code, _, err = run(capsys, "train", "--resume", str(out), "--generations", "3",
                       "--workers", "1")
    line = assert_usage_error(code, err)
    assert "0 .. 4" in line and "at least 5" in line
    assert {p.name: p.read_text() for p in out.iterdir()} == before  # nothing touched


def test_extending_a_finished_run_equals_a_longer_run(tmp_path):
    """A finished run resumed with more generations ends as the longer run from scratch."""
    dom = make("reach", **OPTIONS)
    base = dict(population=6, episodes=3, test_interval=2, test_episodes=10, seed=4)
    longer = train(dom, LearnSettings(generations=4, **base), out=tmp_path / "long")
    train(dom, LearnSettings(generations=2, **base), out=tmp_path / "short")
    extended = resume(tmp_path / "short", generations=4)
    assert extended.history == longer.history
    assert (tmp_path / "short" / "best.plan").read_text() == \
        (tmp_path / "long" / "best.plan").read_text()


def test_killed_subprocess_resumes_to_same_result(tmp_path):
    cfg = tmp_path / "run.toml"
    cfg.write_text('domain = "reach"\nseed = 2\ngenerations = 40\npopulation = 8\n'
                   'episodes = 4\nworkers = 1\nquiet = true\n[learn]\ntest_interval = 5\n'
                   'test_episodes = 10\n')
    killed = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "samuel.cli", "train", "--config",
                             str(cfg), "--out", str(killed)], cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    checkpoint = killed / "checkpoint.json"
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if checkpoint.exists() and json.loads(checkpoint.read_text())["generation"] >= 2:
                break
            time.sleep(0.005)
        assert proc.poll() is None, "the run ended before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    stopped_at = json.loads(checkpoint.read_text())["generation"]
    assert 2 <= stopped_at <= 40
    print("killed after generation", stopped_at - 1)
    assert main(["train", "--resume", str(killed), "--quiet"]) == 0
    whole = tmp_path / "whole"
    assert main(["train", "--config", str(cfg), "--out", str(whole)]) == 0
    assert outputs(killed) == outputs(whole)


# --------------------------------------------------------------------------------- errors

@pytest.fixture(scope="module")
def good_state(tmp_path_factory) -> dict:
    dom = make("reach")
    settings = SETTINGS.replace(generations=1)
    learner = Learner(dom, settings, initial_population(dom, settings))
    learner.step()
    return learner_state(learner)


def _broken(state: dict, how: str) -> str:
    state = json.loads(json.dumps(state))
    if how == "truncated":
        text = json.dumps(state)
        return text[: len(text) // 2]
    if how == "version":
        state["version"] = VERSION + 1
    elif how == "not a checkpoint":
        state = {"hello": 1}
    elif how.startswith("missing "):
        del state[how.removeprefix("missing ")]
    elif how == "bad plan":
        state["population"][0] = "IF bearing is [1 .. 99] THEN move is [north]\n"
    elif how == "overflowing statistic":  # finite, but credit arithmetic on it overflows
        state["population"][0] = re.sub(r" mean \S+", " mean 1e300",
                                        state["population"][0], count=1)
    elif how == "bad setting":
        state["settings"]["population"] = 1
    elif how == "bad generation":
        state["generation"] = "seven"
    elif how == "bad domain":
        state["domain"] = "nowhere"
    elif how == "negative generation":
        state["generation"] = -5
    elif how == "huge generation":
        state["generation"] = 10**30
    elif how == "generation past the bound":
        state["generation"] = 1_000_002  # one past the last a run of 10**6 generations saves
    elif how == "nan baseline":
        state["baseline"] = "nan"
    elif how == "stale next_id":
        state["next_id"] = 0
    elif how == "population size":
        state["population"] = state["population"][:-1]
    elif how == "bad history":
        state["history"][0]["generation"] = [1, 2]
    elif how == "nested":
        return "[" * 100_000 + "]" * 100_000
    return json.dumps(state)


@pytest.mark.parametrize("how, words", [
    ("truncated", ["damaged", "not valid JSON"]),
    ("version", ["version", str(VERSION + 1)]),
    ("not a checkpoint", ["not a samuel checkpoint"]),
    ("missing baseline", ["damaged", "'baseline'"]),
    ("missing population", ["damaged", "'population'"]),
    ("bad plan", ["damaged", "population[0]", "99"]),
    ("overflowing statistic", ["damaged", "population[0]", "mean must be at most 1e100"]),
    ("bad setting", ["damaged", "population"]),
    ("bad generation", ["damaged", "generation"]),
    ("bad domain", ["its domain nowhere cannot be made here: unknown domain"]),
    ("negative generation", ["damaged", "generation -5 is out of range"]),
    ("huge generation", ["damaged", "generation 1000000000000000000000000000000 is out"]),
    ("generation past the bound", ["damaged", "generation 1000002 is out of range"]),
    ("nan baseline", ["damaged", "baseline must be a finite number"]),
    ("stale next_id", ["damaged", "next_id 0 is not above"]),
    ("population size", ["damaged", "settings.population"]),
    ("bad history", ["damaged", "history.generation"]),
    ("nested", ["damaged", "nested too deeply"]),
])
def test_damaged_checkpoint_one_line_message(capsys, tmp_path, good_state, how, words):
    out = tmp_path / "run"
    out.mkdir()
    (out / "checkpoint.json").write_text(_broken(good_state, how))
    with pytest.raises(CheckpointError) as info:
        load_checkpoint(out)
    msg = str(info.value)
    assert "\n" not in msg and str(out / "checkpoint.json") in msg, msg
    for w in words:
        assert w in msg, msg
    code, _, err = run(capsys, "train", "--resume", str(out), "--workers", "1")
    line = assert_usage_error(code, err)
    assert words[0] in line


def test_missing_checkpoint(capsys, tmp_path):
    code, _, err = run(capsys, "train", "--resume", str(tmp_path / "none"), "--workers", "1")
    line = assert_usage_error(code, err)
    assert "no checkpoint" in line and "config" not in line
    assert line.endswith(f"there is no folder {tmp_path / 'none'}"), line
    (tmp_path / "empty").mkdir()
    code, _, err = run(capsys, "train", "--resume", str(tmp_path / "empty"))
    assert assert_usage_error(code, err).endswith("is an empty folder, not a run's")
    (tmp_path / "other" / "notes").mkdir(parents=True)
    code, _, err = run(capsys, "train", "--resume", str(tmp_path / "other"))
    assert "is not a run folder of samuel train" in assert_usage_error(code, err)
    stopped = tmp_path / "stopped"  # a run stopped within generation 0 left its config
    stopped.mkdir()
    (stopped / "config.toml").write_text('domain = "reach"\n')
    code, _, err = run(capsys, "train", "--resume", str(stopped), "--workers", "1")
    line = assert_usage_error(code, err)  # a config file alone: nothing more to say
    assert line.endswith(f"no checkpoint at {stopped / 'checkpoint.json'}"), line
    (stopped / "best.plan").write_text("")
    code, _, err = run(capsys, "train", "--resume", str(stopped), "--workers", "1")
    line = assert_usage_error(code, err)  # as a reproduce run folder: a plan and config
    assert line.endswith(f"{stopped} keeps only the plan and settings of its run (samuel "
                         f"reproduce keeps no checkpoints); samuel train --config "
                         f"{stopped / 'config.toml'} makes the same run again"), line
    (stopped / "log.csv").write_text("generation\n")
    code, _, err = run(capsys, "train", "--resume", str(stopped), "--workers", "1")
    line = assert_usage_error(code, err)
    assert line.endswith(f"no checkpoint at {stopped / 'checkpoint.json'}: the run there "
                         f"stopped during generation 0, before its first checkpoint; "
                         f"samuel train --config {stopped / 'config.toml'} starts it again")


@pytest.mark.parametrize("extra, named", [
    (["reach"], "DOMAIN"), (["--seed", "3"], "--seed"), (["--set", "size=7"], "--set"),
    (["--population", "4"], "--population"), (["--out", "x"], "--out"),
    (["--sensors", "s.toml"], "--sensors"),
    (["--sensors", "s.toml", "--set", "bins=3"], "--sensors, --set")])
def test_resume_refuses_setup_flags(capsys, tmp_path, extra, named):
    code, _, err = run(capsys, "train", "--resume", str(tmp_path), *extra)
    line = assert_usage_error(code, err)
    assert "--resume" in line and line.endswith(f", not {named}"), line


def test_checkpoint_that_is_a_folder(capsys, tmp_path):
    (tmp_path / "checkpoint.json").mkdir()
    code, _, err = run(capsys, "train", "--resume", str(tmp_path), "--workers", "1")
    line = assert_usage_error(code, err)
    assert "is a folder, not a file" in line and "checkpoint.json/checkpoint.json" not in line


def test_resume_writes_a_deleted_config_again_and_eval_says_a_run_has_no_plan_yet(
        capsys, tmp_path):
    out = tmp_path / "run"
    assert main(["train", "reach", "--generations", "2", "--population", "4", "--episodes",
                 "2", "--workers", "1", "--quiet", "--out", str(out)]) == 0
    (out / "config.toml").unlink()
    code, _, err = run(capsys, "train", "--resume", str(out), "--generations", "3",
                       "--quiet")
    assert code == 0 and f"{out / 'config.toml'} is gone; the run goes on" in err
    assert 'domain = "reach"' in (out / "config.toml").read_text()
    assert main(["eval", str(out), "--episodes", "2"]) == 0  # a run folder again
    (out / "best.plan").unlink()
    code, _, err = run(capsys, "eval", str(out))
    assert f"the run in {out} has no best.plan yet (samuel train --resume {out} " \
        "continues it)" in assert_usage_error(code, err)
    (out / "checkpoint.json").unlink()
    code, _, err = run(capsys, "eval", str(out))
    assert "(it stopped in generation 0: samuel train --config" in \
        assert_usage_error(code, err)
