"""The ``samuel`` command line, run in-process (plus one real subprocess)."""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from samuel.cli import main
from samuel.domains import make
from samuel.lang.format import format_plan
from samuel.lang.parse import load_plan, parse_plan
from samuel.run.train import LOG_FIELDS, log_row

TRAIN = ["--generations", "2", "--population", "6", "--episodes", "3", "--seed", "1",
         "--quiet"]


def run(capsys, *argv: str) -> tuple[int, str, str]:
    """Exit status, stdout, stderr of ``samuel ARGV`` (argparse errors raise SystemExit)."""
    try:
        code = main(list(argv))
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 1
    out, err = capsys.readouterr()
    return code, out, err


def assert_usage_error(code: int, err: str, *, lines: int | None = 1) -> str:
    """Exit status 2, no traceback, the message on a line starting 'samuel: error:'."""
    assert code == 2, err
    assert "Traceback" not in err
    got = err.splitlines()
    assert got and got[0].startswith("samuel: error: "), err
    assert sum(line.startswith("samuel: error:") for line in got) == 1, err
    if lines is not None:
        assert len(got) == lines, err
    return got[0]


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run") / "out"
    assert main(["train", "reach", *TRAIN, "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def dom():
    return make("reach")


@pytest.fixture
def good_plan(tmp_path) -> Path:
    p = tmp_path / "good.plan"
    p.write_text("# towards the goal, roughly\n"
                 "IF bearing is [8 .. 2] THEN move is [north]\n\n"
                 "IF bearing is [3 .. 4] AND walls is \"#1##\" THEN move is [south]\n\n"
                 "IF zone is [border, near] THEN move is ANY\n")
    return p


@pytest.fixture
def bad_plan(tmp_path) -> Path:
    p = tmp_path / "bad.plan"
    p.write_text("IF bearing is [1 .. 2]\n  AND distance is [0 .. 99]\nTHEN move is [north]\n")
    return p


# ------------------------------------------------------------------------------- commands


def test_domains_lists_reach_with_sensors(capsys, dom):
    code, out, err = run(capsys, "domains")
    assert code == 0 and err == ""
    assert re.search(r"^reach: ", out, re.M)
    for sensor in dom.sensors:
        assert re.search(rf"sensor\s+{sensor.name}\s+{sensor.kind}\b", out), sensor.name
    assert re.search(r"control\s+move\s+north east south west stay", out)
    assert "size=9" in out
    # what a plan may write for each: ranges and steps, hierarchies, pattern lengths
    assert "zone       structured 9 values: anywhere > border inside near; border > " in out
    assert "bearing    cyclic     8 values: 1 .. 8 step 1 (wraps)" in out
    assert "walls      pattern    16 values: strings of 4 of 0 1 #" in out
    assert "asonar4    linear     22 values: 0 .. 200 step 10, INF (nothing sensed)" in out
    assert re.search(r"^gym:ENV_ID: any Gymnasium environment", out, re.M)
    code, _, err = run(capsys, "eval", "nosuch", "x.plan")
    assert "gym:ENV_ID" in assert_usage_error(code, err)


def test_command_line_gives_blas_one_thread_unless_set(monkeypatch, capsys):
    """Before numpy loads in a command's process, BLAS gets one thread (the operators'
    products are small); a value the user set stays."""
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    assert main(["domains"]) == 0
    assert os.environ["OPENBLAS_NUM_THREADS"] == "1"
    assert os.environ["OMP_NUM_THREADS"] == "3"
    code = "import samuel.cli, sys; print('numpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.strip() == "False"  # so the setting is made before numpy loads


def test_train_writes_outputs(trained, dom):
    plan = load_plan(trained / "best.plan", dom)
    assert plan.rules
    with open(trained / "log.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == list(LOG_FIELDS)
    assert len(rows) == 4
    assert [r[0] for r in rows[1:]] == ["0", "1", "2"]
    for r in rows[1:]:
        assert 0.0 <= float(r[1]) <= 1.0  # best payoff in the payoff range
    assert rows[1][6] != "" and rows[3][6] != ""  # tested at generation 0 and at the end
    cells = [c for r in rows[1:] for c in r[1:] if c]
    assert all(len(c.lstrip("-").replace(".", "").lstrip("0")) <= 12 for c in cells
               if "e" not in c)  # at most 12 significant digits: no float noise
    settings = json.loads((trained / "settings.json").read_text())
    assert settings["domain"] == "reach"
    assert settings["options"]["size"] == 9
    learn = settings["learn"]
    assert (learn["generations"], learn["population"], learn["episodes"], learn["seed"]) == \
        (2, 6, 3, 1)


def test_log_rows_round_floats_and_keep_the_rest():
    record = {"generation": 3, "best_payoff": 0.12499999999999999, "mean_payoff": 1 / 3,
              "success_rate": 0.1 + 0.2, "mean_rules": 5.0, "test_success": ""}
    assert log_row(record) == [3, "0.125", "0.333333333333", "0.3", "", "5", "", "", ""]


def test_train_prints_summary_and_progress(capsys, tmp_path):
    code, out, err = run(capsys, "train", "reach", "--generations", "1", "--population",
                         "2", "--episodes", "2", "--out", str(tmp_path / "o"))
    assert code == 0, err
    lines = out.splitlines()
    assert sum(line.startswith("gen ") for line in lines) == 2
    assert lines[-1].startswith("best plan: ") and "best.plan" in lines[-1]


def test_train_is_deterministic(trained, tmp_path):
    again = tmp_path / "again"
    assert main(["train", "reach", *TRAIN, "--out", str(again)]) == 0
    assert (again / "best.plan").read_text() == (trained / "best.plan").read_text()
    assert (again / "log.csv").read_text() == (trained / "log.csv").read_text()
    assert json.loads((again / "settings.json").read_text()) == \
        json.loads((trained / "settings.json").read_text())


def test_train_does_not_depend_on_workers(trained, tmp_path):
    pooled = tmp_path / "pooled"
    assert main(["train", "reach", *TRAIN, "--out", str(pooled), "--workers", "2"]) == 0
    assert (pooled / "best.plan").read_text() == (trained / "best.plan").read_text()
    assert (pooled / "log.csv").read_text() == (trained / "log.csv").read_text()


def test_train_on_threads_gives_the_same_run_and_resumes_on_them(trained, tmp_path):
    threaded = tmp_path / "threaded"
    assert main(["train", "reach", *TRAIN, "--out", str(threaded), "--workers", "2",
                 "--backend", "threads"]) == 0
    assert (threaded / "best.plan").read_text() == (trained / "best.plan").read_text()
    assert (threaded / "log.csv").read_text() == (trained / "log.csv").read_text()
    assert 'backend = "threads"' in (threaded / "config.toml").read_text()
    serial = tmp_path / "serial"
    shutil.copytree(threaded, serial)
    # resumed as it was started (threads, from config.toml) and serially: the same run
    assert main(["train", "--resume", str(threaded), "--generations", "4", "--quiet"]) == 0
    assert main(["train", "--resume", str(serial), "--generations", "4", "--quiet",
                 "--workers", "1"]) == 0
    assert (threaded / "log.csv").read_text() == (serial / "log.csv").read_text()
    assert (threaded / "best.plan").read_text() == (serial / "best.plan").read_text()


@pytest.mark.parametrize("argv, words", [
    (["--backend", "thread"], ["--backend", "invalid choice: 'thread'"]),
    (["--backend", "threads", "--scheduler", "local"], ["threads", "--scheduler"]),
])
def test_bad_backend_is_a_usage_error(capsys, tmp_path, argv, words):
    code, _, err = run(capsys, "train", "reach", *TRAIN, "--out", str(tmp_path / "x"), *argv)
    line = assert_usage_error(code, err, lines=None)
    assert all(w in line for w in words), line


def test_eval_json(capsys, trained):
    code, out, err = run(capsys, "eval", "reach", str(trained / "best.plan"), "--episodes",
                         "20", "--json")
    assert code == 0, err
    lines = out.strip().splitlines()
    assert len(lines) == 1
    result = json.loads(lines[0])
    assert result["episodes"] == 20
    assert 0.0 <= result["success_rate"] <= 1.0
    assert 0.0 <= result["mean_payoff"] <= 1.0
    assert (result["success_rate"] * 20) == pytest.approx(round(result["success_rate"] * 20))
    # same seed, same figures; and the plain form says the same
    code, out2, _ = run(capsys, "eval", "reach", str(trained / "best.plan"), "--episodes",
                        "20", "--json")
    assert json.loads(out2) == result
    code, plain, _ = run(capsys, "eval", "reach", str(trained / "best.plan"), "--episodes",
                         "20")
    assert code == 0 and "over 20 episodes" in plain and plain.startswith("reach: ")
    code, plain, _ = run(capsys, "eval", "reach", str(trained / "best.plan"), "--episodes",
                         "20", "--set", "noise=0.2")  # the options asked for are named
    assert code == 0 and plain.startswith("reach (noise=0.2): success "), plain


def test_eval_does_not_change_plan_file(capsys, good_plan):
    before = good_plan.read_text()
    code, out, err = run(capsys, "eval", "reach", str(good_plan), "--episodes", "5",
                         "--json", "--set", "size=7", "--set", "noise=0.2")
    assert code == 0, err
    result = json.loads(out)
    assert result["options"]["size"] == 7 and result["options"]["noise"] == 0.2
    assert good_plan.read_text() == before


def test_show_prints_canonical_text(capsys, good_plan, trained, dom):
    for path in (good_plan, trained / "best.plan"):
        code, out, err = run(capsys, "show", str(path), "--domain", "reach")
        assert code == 0, err
        plan = parse_plan(out, dom)
        assert plan == load_plan(path, dom, initial_mean=0.5)
        assert format_plan(plan, dom) == out  # canonical: a fixed point
    code, out, err = run(capsys, "show", str(good_plan))  # without a domain
    assert code == 0 and parse_plan(out) == parse_plan(good_plan.read_text())


# --------------------------------------------------------------------------------- errors


def test_unknown_domain_suggests_reach(capsys, good_plan):
    for argv in (("train", "raech"), ("eval", "raech", str(good_plan)),
                 ("show", str(good_plan), "--domain", "raech")):
        code, out, err = run(capsys, *argv)
        line = assert_usage_error(code, err)
        assert "'raech'" in line and "did you mean 'reach'" in line, line


def test_unknown_option(capsys, good_plan):
    code, _, err = run(capsys, "eval", "reach", str(good_plan), "--set", "sise=9")
    line = assert_usage_error(code, err)
    assert "sise" in line and "did you mean 'size'" in line


def test_option_out_of_range(capsys, tmp_path):
    code, _, err = run(capsys, "train", "reach", "--set", "size=99", "--out",
                       str(tmp_path / "o"))
    line = assert_usage_error(code, err)
    assert "size" in line and "99" in line and "range" in line
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("pair", ["size", "=9", "size=", "size=nine", "size=9.5"])
def test_malformed_set(capsys, good_plan, pair):
    code, _, err = run(capsys, "eval", "reach", str(good_plan), "--set", pair)
    line = assert_usage_error(code, err)
    assert repr(pair.partition("=")[2]) in line or repr(pair) in line


def test_an_option_set_twice_to_two_values_is_refused(capsys, good_plan):
    code, _, err = run(capsys, "eval", "reach", str(good_plan), "--set", "size=7",
                       "--set", "size=9")
    line = assert_usage_error(code, err)
    assert "--set size is given twice (size=7, then size=9)" in line
    code, _, err = run(capsys, "eval", "reach", str(good_plan), "--set", "size=7",
                       "--set", "size = 7", "--episodes", "2")
    assert code == 0, err  # the same value twice says the same thing
    code, _, err = run(capsys, "eval", "reach", str(good_plan), "--set", "sensors=a.toml",
                       "--sensors", "b.toml")
    assert "--set sensors and --sensors give two (sensors=a.toml, then sensors=b.toml)" in \
        assert_usage_error(code, err)


def test_nan_option_rejected(capsys, good_plan):
    code, _, err = run(capsys, "eval", "reach", str(good_plan), "--set", "noise=nan")
    assert_usage_error(code, err)


def test_missing_plan_file(capsys, tmp_path):
    missing = tmp_path / "nope.plan"
    for argv in (("eval", "reach", str(missing)), ("show", str(missing)),
                 ("train", "reach", "--init-rules", str(missing), "--out",
                  str(tmp_path / "o"))):
        code, _, err = run(capsys, *argv)
        line = assert_usage_error(code, err)
        assert str(missing) in line


def test_unreadable_plan_files(capsys, tmp_path):
    binary = tmp_path / "bin.plan"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    for path in (binary, tmp_path):  # not UTF-8; a directory
        code, _, err = run(capsys, "show", str(path))
        assert_usage_error(code, err)
    latin = tmp_path / "latin.plan"
    latin.write_bytes(b"IF\nTHEN move is ANY\n# caf\xe9\n")
    code, _, err = run(capsys, "show", str(latin))
    assert f"{latin}:3:6: plan file is not UTF-8 text (byte 0xe9)" in \
        assert_usage_error(code, err)


def test_eval_of_an_empty_plan_says_it_is_random(capsys, tmp_path):
    empty = tmp_path / "empty.plan"
    empty.write_text("# nothing yet\n")
    code, out, err = run(capsys, "eval", "reach", str(empty), "--episodes", "5")
    assert code == 0 and "success" in out
    assert "has no rules" in err


def test_malformed_plan_file(capsys, bad_plan):
    """The message names file:line:col (the source line and a caret may follow)."""
    for argv in (("eval", "reach", str(bad_plan)), ("show", str(bad_plan), "--domain",
                                                    "reach")):
        code, _, err = run(capsys, *argv)
        line = assert_usage_error(code, err, lines=None)
        assert f"{bad_plan}:2:25:" in line, line
        assert "99" in line
    syntax = bad_plan.with_name("syntax.plan")
    syntax.write_text("IF bearing [1 .. 2] THEN move is [north]\n")
    code, _, err = run(capsys, "show", str(syntax))
    line = assert_usage_error(code, err, lines=None)
    assert re.search(rf"{re.escape(str(syntax))}:1:\d+: ", line), line


@pytest.mark.parametrize("argv, word", [
    (("train", "reach", "--population", "1"), "population"),
    (("train", "reach", "--generations", "-1"), "--generations"),
    (("train", "reach", "--episodes", "0"), "--episodes"),
    (("train", "reach", "--bogus"), "--bogus"),
    (("eval", "reach", "x.plan", "--bogus"), "see 'samuel eval --help'"),
    (("eval", "reach", "x.plan", "--episodes", "many"), "--episodes"),
    (("frobnicate",), "frobnicate"),
    ((), "command"),
    (("train", "reach", "--population", "-3"), ">= 2"),
    (("train", "reach", "--workers", "-1"), ">= 1"),
    (("train", "reach", "--seed", str(2**63)), "<= 9223372036854775807"),
    (("eval", "reach", "x.plan", "--seed", str(2**63)), "<= 9223372036854775807"),
    (("eval", "reach", "x.plan", "--episodes", "1000000000000000"), "<= 10000000"),
    (("explain", "reach", "x.plan", "--episode", "99999999999999999999999"), "--episode"),
    (("render", "reach", "x.plan", "--episode", "10000000"), "<= 9999999"),
    (("reproduce", "table1", "--runs", "-1"), ">= 1"),
    (("reproduce", "table1", "--runs", "99999999999"), "<= 10000"),
    (("train", "reach", "--workers", "99999999"), "<= 1024"),
    (("reproduce", "table1", "--workers", "5000"), "<= 1024"),
    (("reproduce", "table1", "--drift", "51"), "above 0, up to 50"),
    (("reproduce", "table1", "--drift", "0"), "above 0, up to 50"),  # no drifting rows
    (("reproduce", "table1", "--drift", "nan"), "--drift"),
    (("reproduce", "table2", "--drift", "3"), "table1 only"),
    (("train", "reach", "--init-rules", ""), "empty"),
    (("train", "--resume", ""), "empty"),
    (("train", "reach", "--config", " "), "empty"),
    (("eval", "reach", "x.plan", "--sensors", ""), "empty"),
    (("plot", "runs/x", "--out", ""), "empty"),
    (("render", "reach", "x.plan", "--out", " "), "empty"),
])
def test_bad_arguments(capsys, tmp_path, argv, word):
    code, _, err = run(capsys, *argv, *(["--out", str(tmp_path / "o")]
                                        if argv[:1] == ("train",) else []))
    line = assert_usage_error(code, err)
    assert word in line, line


def test_train_out_is_a_file(capsys, tmp_path):
    target = tmp_path / "file"
    target.write_text("")
    code, _, err = run(capsys, "train", "reach", "--generations", "0", "--population", "2",
                       "--episodes", "1", "--out", str(target), "--quiet")
    assert "it is a file, not a folder" in assert_usage_error(code, err)
    code, _, err = run(capsys, "train", "reach", "--out", "")
    assert "--out" in assert_usage_error(code, err)


def test_huge_whole_number_option_is_out_of_range(capsys, good_plan):
    code, _, err = run(capsys, "eval", "reach", str(good_plan), "--set", "size=" + "9" * 400)
    line = assert_usage_error(code, err)
    assert "size" in line and "out of range" in line


def test_bench_checks_its_domain_options_first(capsys):
    code, _, err = run(capsys, "bench", "--domain", "reach", "--set", "size=many")
    assert "size" in assert_usage_error(code, err)


def test_untested_run_says_so(capsys, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('domain = "reach"\n[learn]\ntest_episodes = 0\n')
    code, out, err = run(capsys, "train", "--config", str(cfg), "--generations", "1",
                         "--population", "4", "--episodes", "2", "--workers", "1",
                         "--quiet", "--out", str(tmp_path / "o"))
    assert code == 0, err
    assert "not tested" in out and "-100%" not in out


def test_resume_cannot_go_back(capsys, trained, tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(trained, copy)
    code, _, err = run(capsys, "train", "--resume", str(copy), "--generations", "0",
                       "--workers", "1", "--quiet")
    line = assert_usage_error(code, err)
    assert "at least 3" in line and "or 2, as it was set up" in line


@pytest.mark.parametrize("stats", ["var -1", "mean 1e999", "strength -1e999"])
def test_impossible_stats_rejected(capsys, tmp_path, stats):
    plan = tmp_path / "stats.plan"
    plan.write_text(f"THEN move is [east]\nSTATS move {stats}\n")
    code, _, err = run(capsys, "show", str(plan), "--domain", "reach")
    line = assert_usage_error(code, err, lines=None)
    assert f"{plan}:2:" in line


def test_subprocess_exit_status_and_no_traceback(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "samuel.cli", "train", "raech"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.startswith("samuel: error: ")
    assert "did you mean 'reach'" in proc.stderr
    assert proc.stdout == ""


def test_resume_takes_the_runs_scheduler_unless_told_otherwise(monkeypatch, tmp_path,
                                                                trained):
    import samuel.run.backends as backends

    copy = tmp_path / "run"
    shutil.copytree(trained, copy)
    cfg = copy / "config.toml"
    cfg.write_text(cfg.read_text().replace("quiet =", 'scheduler = "tcp://127.0.0.1:1"\nquiet ='))
    asked = []

    def fake(workers=None, scheduler=None, backend=None):
        asked.append((workers, scheduler, backend))
        return backends.SerialBackend()

    monkeypatch.setattr(backends, "make_backend", fake)
    assert main(["train", "--resume", str(copy), "--quiet"]) == 0
    assert main(["train", "--resume", str(copy), "--quiet", "--workers", "1"]) == 0
    assert [a[1] for a in asked] == ["tcp://127.0.0.1:1", None]


def test_show_gives_rules_without_stats_the_domains_starting_strength(capsys, tmp_path):
    plan = tmp_path / "ev.plan"
    plan.write_text("IF\nTHEN turn is [0]\n")
    code, out, err = run(capsys, "show", str(plan), "--domain", "evasion")
    assert code == 0, err
    start = make("evasion").initial_mean()
    assert f"mean {start!r}" in out and start != 0.5


def test_show_takes_the_domain_options_and_sensor_spec(capsys, tmp_path):
    """A plan learned with --sensors (or options) is checked against that same domain."""
    spec = tmp_path / "s.toml"
    spec.write_text('[[sensor]]\nname = "angle"\nindex = 2\nvalues = [-0.1, 0.0, 0.1]\n')
    plan = tmp_path / "p.plan"
    plan.write_text("IF angle is [0.0 .. 0.1]\nTHEN push is [right]\n")
    code, _, err = run(capsys, "show", str(plan), "--domain", "gym:CartPole-v1")
    assert "angle" in assert_usage_error(code, err, lines=None)  # not a default sensor
    code, out, err = run(capsys, "show", str(plan), "--domain", "gym:CartPole-v1",
                         "--sensors", str(spec))
    assert code == 0 and "angle is [0.0 .. 0.1]" in out, err
    mines = tmp_path / "m.plan"
    mines.write_text("IF\nTHEN turn is [0]\n")
    code, out, err = run(capsys, "show", str(mines), "--domain", "auv", "--set", "mines=50")
    assert code == 0, err
    code, _, err = run(capsys, "show", str(mines), "--domain", "auv", "--set", "mines=-5")
    assert "mines" in assert_usage_error(code, err)
    code, _, err = run(capsys, "show", str(mines), "--set", "mines=50")
    assert "--domain" in assert_usage_error(code, err)


def test_show_without_a_domain_says_it_checked_the_syntax_only(capsys, tmp_path):
    plan = tmp_path / "p.plan"
    plan.write_text("IF baering is [1 .. 3]\nTHEN move is [north]\n")  # no domain: unchecked
    code, out, err = run(capsys, "show", str(plan))
    assert code == 0 and "baering" in out
    assert "syntax only" in err and "--domain" in err
    code, _, err = run(capsys, "show", str(plan), "--domain", "reach")
    assert "bearing" in assert_usage_error(code, err, lines=None)


def test_eval_explain_and_render_take_a_run_folder(capsys, tmp_path):
    """A run folder gives its domain, options and best.plan: the plan is tested in the
    world it learned in, without repeating --set (which still overrides the run's)."""
    out = tmp_path / "run"
    assert main(["train", "reach", *TRAIN, "--set", "noise=0.2", "--out", str(out)]) == 0
    capsys.readouterr()
    code, by_folder, err = run(capsys, "eval", str(out), "--json")
    assert code == 0, err
    code, by_name, _ = run(capsys, "eval", "reach", str(out / "best.plan"), "--set",
                           "noise=0.2", "--json")
    assert json.loads(by_folder) == json.loads(by_name)
    assert json.loads(by_folder)["options"]["noise"] == 0.2
    code, plain, _ = run(capsys, "eval", str(out))
    assert plain.startswith("reach (noise=0.2): success "), plain
    code, plain, _ = run(capsys, "eval", str(out), str(out / "best.plan"), "--set",
                         "noise=0")
    assert plain.startswith("reach (noise=0.0): success "), plain
    code, text, err = run(capsys, "explain", str(out), "--step", "1")
    assert code == 0 and "decision 1" in text, err
    code, text, err = run(capsys, "render", str(out), "--out", str(tmp_path / "ep.png"))
    assert code == 0 and (tmp_path / "ep.png").stat().st_size > 0, err


def test_a_run_folder_named_like_its_domain(capsys, tmp_path, monkeypatch):
    """``reach`` alone is the folder; ``reach PLAN`` the domain, with a note; ``./reach``
    always the folder."""
    monkeypatch.chdir(tmp_path)
    assert main(["train", "reach", *TRAIN, "--set", "size=7", "--out", "reach"]) == 0
    capsys.readouterr()
    code, out, err = run(capsys, "eval", "reach")
    assert code == 0 and out.startswith("reach (size=7): "), err
    code, out, err = run(capsys, "eval", "reach", "reach/best.plan", "--set", "size=7")
    assert code == 0 and "is also a run folder here; ./reach takes" in err, err
    code, out, err = run(capsys, "eval", "./reach", "reach/best.plan")
    assert code == 0 and out.startswith("reach (size=7): ") and not err, err


@pytest.mark.parametrize("argv, words", [
    (["eval", "reach"], "give a plan file: samuel eval reach PLAN"),
    (["eval", "nosuch"], "unknown domain"),
    (["explain", "FOLDER"], "is a folder without a config.toml"),
])
def test_eval_without_a_plan_or_a_run_folder(capsys, tmp_path, argv, words):
    argv = [str(tmp_path) if a == "FOLDER" else a for a in argv]
    code, _, err = run(capsys, *argv)
    assert words in assert_usage_error(code, err)


def test_train_without_a_single_success_says_what_to_do(capsys, tmp_path):
    code, _, err = run(capsys, "train", "reach", "--adaptive", "--generations", "1",
                       "--population", "2", "--episodes", "1", "--workers", "1", "--quiet",
                       "--set", "size=25", "--set", "steps=1", "--out", str(tmp_path / "run"))
    assert code == 0
    assert "no training episode of generations 0 to 1 was a success" in err, err


def test_domains_shows_one_domain_as_its_options_set_it_up(capsys):
    code, out, err = run(capsys, "domains", "reach", "--set", "size=11")
    assert code == 0, err
    assert out.startswith("reach: ") and "  option  size=11 " in out
    assert "(5 .. 25) side of the square grid" in out  # bounds and meaning
    assert "distance   linear     11 values" in out and "auv" not in out
    code, out, _ = run(capsys, "domains", "auv")
    assert "learning (apart from the defaults): specialize_sensors=0.02" in out
    assert f"  initial rules: {make('auv').initial_plan_path()}\n" in out
    code, out, _ = run(capsys, "domains", "dogfight")
    assert "initial rules" not in out and "  adversary's rules: " in out
    assert out.rstrip().endswith("dogfight_adversary.plan")
    code, out, err = run(capsys, "domains", "gym:CartPole-v1")
    assert code == 0 and "sensor  pole_angle" in out and "control push" in out, err
    # names longer than 10 (cart_position) keep the kinds and settings in one column
    rows = [t for t in out.splitlines() if t.startswith(("  sensor", "  control"))]
    starts = {t.index(t.split()[2], 10 + len(t.split()[1])) for t in rows}
    assert len(rows) == 5 and len(starts) == 1, rows
    assert "unknown domain" in assert_usage_error(*run(capsys, "domains", "nosuch")[::2])
    code, _, err = run(capsys, "domains", "--set", "size=11")
    assert "name it" in assert_usage_error(code, err)


def test_a_gym_success_level_above_the_return_range_is_a_usage_error(capsys, tmp_path):
    plan = tmp_path / "cp.plan"
    plan.write_text("IF pole_angle is [-0.2 .. 0.2]\nTHEN push is [left]\n")
    code, _, err = run(capsys, "eval", "gym:CartPole-v1", str(plan), "--set", "success=600")
    line = assert_usage_error(code, err)
    assert "success=600 is above return_hi=500" in line and "at most 500" in line
    spec = tmp_path / "spec.toml"
    spec.write_text("[payoff]\nlo = 0\nhi = 100\n")
    code, _, err = run(capsys, "eval", "gym:CartPole-v1", str(plan), "--sensors", str(spec))
    assert "success=475 (samuel's default for CartPole-v1) is above return_hi=100" in \
        assert_usage_error(code, err)


def test_show_checks_a_gym_plan_without_a_return_range(capsys, tmp_path):
    """Reading a plan needs the sensors, not the range that maps returns to payoffs;
    scoring episodes still needs it."""
    plan = tmp_path / "fl.plan"
    plan.write_text("IF x0 is [0 .. 5]\nTHEN action is [1]\n")
    code, out, err = run(capsys, "show", str(plan), "--domain", "gym:Taxi-v4")
    assert code == 0 and "IF x0 is [0 .. 5]" in out and "STATS action mean 0.5" in out, err
    code, _, err = run(capsys, "eval", "gym:Taxi-v4", str(plan))
    line = assert_usage_error(code, err)
    assert "no return range is declared" in line and "return_hi=500" not in line
    code, _, err = run(capsys, "eval", "gym:FrozenLake-v1", str(plan))
    assert "(its reward_threshold, a solved return, is 0.7)" in assert_usage_error(code, err)
    plan.write_text("IF x0 is [0 .. 600]\nTHEN action is [1]\n")
    code, _, err = run(capsys, "show", str(plan), "--domain", "gym:Taxi-v4")
    assert "600" in assert_usage_error(code, err, lines=None)


def test_version(capsys):
    from samuel import __version__

    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0 and capsys.readouterr().out.strip() == f"samuel {__version__}"


def test_reproduce_refuses_an_unusable_out_before_it_runs(capsys, tmp_path, monkeypatch):
    from samuel.experiments import table1

    monkeypatch.setattr(table1, "reproduce", lambda *a, **k: pytest.fail("it ran"))
    afile = tmp_path / "a.plan"
    afile.write_text("")
    code, _, err = run(capsys, "reproduce", "table1", "--quick", "--out", str(afile))
    assert "is a file, not a folder" in assert_usage_error(code, err)


def test_a_plan_file_or_a_missing_folder_where_the_domain_goes(capsys, tmp_path, good_plan):
    code, _, err = run(capsys, "eval", str(good_plan))
    assert "is a file where the domain goes: give DOMAIN PLAN" in assert_usage_error(code, err)
    code, _, err = run(capsys, "explain", str(tmp_path / "gone"))
    assert "no such run folder" in assert_usage_error(code, err)


def test_train_notes_an_empty_seed_file_and_a_replaced_run_even_when_quiet(capsys, tmp_path):
    empty = tmp_path / "empty.plan"
    empty.write_text("# nothing yet\n")
    argv = ("train", "reach", *TRAIN, "--workers", "1", "--init-rules", str(empty), "--out",
            str(tmp_path / "run"))
    code, _, err = run(capsys, *argv)
    assert code == 0 and "has no rules: the population starts from the maximally general" \
        in err and "replacing" not in err
    before = (tmp_path / "run" / "log.csv").read_bytes()
    code, _, err = run(capsys, *argv)  # a run's work is not discarded unasked
    assert "holds a run (finished: generations 0 .. 2): samuel train --resume " \
        f"{tmp_path / 'run'} --generations N extends it; --replace starts a new run" \
        in assert_usage_error(code, err)
    assert (tmp_path / "run" / "log.csv").read_bytes() == before
    code, _, err = run(capsys, *argv, "--replace")
    assert code == 0 and "samuel: note: replacing the run in" in err
    before = (tmp_path / "run" / "log.csv").read_bytes()
    code, _, err = run(capsys, "train", "reach", *TRAIN, "--workers", "2", "--scheduler",
                       "local", "--backend", "threads", "--out", str(tmp_path / "run"),
                       "--replace")
    # refused: nothing is replaced, and nothing says so
    assert "takes no --scheduler" in assert_usage_error(code, err) and "replacing" not in err
    assert (tmp_path / "run" / "log.csv").read_bytes() == before


def test_sensors_for_a_domain_without_a_spec_says_what_it_is_for(capsys):
    code, _, err = run(capsys, "eval", "auv", "x.plan", "--sensors", "s.toml")
    assert "--sensors FILE is for gym: domains" in assert_usage_error(code, err)


def _edit_a_run(capsys, tmp_path, size: str) -> tuple[Path, Path, str]:
    """A reach run whose config.toml then says ``size``; eval of the folder is the same
    before and after (the checkpoint's world). Returns the folder, its config.toml and
    what eval said on stderr."""
    out = tmp_path / "run"
    code, _, err = run(capsys, "train", "reach", *TRAIN, "--workers", "1", "--out", str(out))
    assert code == 0, err
    code, before, _ = run(capsys, "eval", str(out), "--json")
    saved = out / "config.toml"
    saved.write_text(saved.read_text().replace("size = 9", size))
    code, after, err = run(capsys, "eval", str(out), "--json")
    assert code == 0 and json.loads(after) == json.loads(before)
    return out, saved, err


def test_an_edited_config_toml_is_said_and_the_run_keeps_its_own_options(capsys, tmp_path):
    """--resume continues a run from its checkpoint; eval of the folder tests the plan in
    that same world, and both say that config.toml was edited."""
    out, saved, err = _edit_a_run(capsys, tmp_path, "size = 11")
    assert "size=11 in config.toml, 9 in the run" in err
    code, _, err = run(capsys, "eval", str(out), "--set", "size=11")  # asked for: no note
    assert code == 0 and "edited" not in err
    code, _, err = run(capsys, "train", "--resume", str(out), "--generations", "3",
                       "--quiet")
    assert code == 0 and "size=11 in config.toml, 9 in the run" in err
    assert "size = 9" in saved.read_text()
    assert json.loads((out / "settings.json").read_text())["options"]["size"] == 9
    text = saved.read_text()  # the learning settings and the seed too
    saved.write_text(text.replace("psp_rate = 0.01", "psp_rate = 0.5")
                     .replace("generations = 3", "generations = 9"))
    code, _, err = run(capsys, "train", "--resume", str(out), "--quiet")
    assert code == 0 and "psp_rate=0.5 in config.toml, 0.01 in the run" in err
    assert "generations=9 in config.toml, 3 in the run" in err and "--generations N" in err
    assert saved.read_text() == text


@pytest.mark.parametrize("domain, sets, words", [
    ("evasion", ("min_speed=900", "max_speed=600"), "min_speed=900 must not exceed max_speed=600"),
    ("evasion", ("min_range=3000", "max_range=2000"), "min_range=3000 must not exceed max_range"),
    ("tracking", ("min_range=5000",), "min_range=5000 must not exceed max_range="),
    ("dogfight", ("min_range=5000",), "min_range=5000 must not exceed max_range="),
])
def test_a_reversed_option_range_names_the_pair(capsys, domain, sets, words):
    argv = ["domains", domain]
    for s in sets:
        argv += ["--set", s]
    code, _, err = run(capsys, *argv)
    assert words in assert_usage_error(code, err)


def test_a_config_toml_that_no_longer_reads_gives_way_to_the_checkpoint(capsys, tmp_path):
    out, saved, err = _edit_a_run(capsys, tmp_path, "size = -4")
    assert "size=-4 is out of range" in err and "using the run's own domain" in err
    code, _, err = run(capsys, "train", "--resume", str(out), "--quiet")
    assert code == 0 and "written again from it" in err
    assert "size = 9" in saved.read_text()
    code, _, err = run(capsys, "eval", str(out))
    assert code == 0 and "note" not in err


def test_a_run_folder_is_tested_with_the_runs_own_selection(capsys, tmp_path):
    """A run that chose settings in proportion to the bids (bid_bias 1) is evaluated so
    by eval of its folder, as its own tests did; prune, which needs greedy selection,
    refuses it."""
    from samuel.cps.evaluate import CPSSettings, evaluate
    from samuel.cps.rng import episode_seeds
    from samuel.lang.parse import load_plan

    cfg = tmp_path / "run.toml"
    cfg.write_text('domain = "reach"\n[learn]\nbid_bias = 1.0\n')
    out = tmp_path / "run"
    code, _, err = run(capsys, "train", "--config", str(cfg), *TRAIN, "--workers", "1",
                       "--out", str(out))
    assert code == 0, err
    code, text, err = run(capsys, "eval", str(out), "--episodes", "60", "--json")
    assert code == 0, err
    d = make("reach")
    plan = load_plan(out / "best.plan", d)
    seeds = episode_seeds(0, 0, 0, 60, stream=9)[None]
    for bias, same in ((1.0, True), (float("inf"), False)):
        tr = evaluate(d, [plan], seeds, settings=CPSSettings(bid_bias=bias), learn=False)[0]
        assert (json.loads(text)["mean_payoff"] == tr.fitness()) == same
    code, _, err = run(capsys, "prune", str(out))
    assert "bid_bias 1" in assert_usage_error(code, err)
    saved = out / "config.toml"  # an edit there changes nothing, and is said
    saved.write_text(saved.read_text().replace("bid_bias = 1.0", "bid_bias = 3.0"))
    code, again, err = run(capsys, "eval", str(out), "--episodes", "60", "--json")
    assert code == 0 and again == text and "config.toml says bid_bias 3" in err


@pytest.mark.parametrize("name", ["reach", "auv", "evasion", "dogfight", "tracking",
                                  "gym:CartPole-v1"])
def test_domains_says_what_each_sensor_and_control_means(capsys, name):
    """``samuel domains NAME``: under each sensor and control, one line of what its
    values mean; the listing of all domains stays one line each."""
    d = make(name)
    sensed, does = d.sensor_meanings(), d.control_meanings()
    assert set(sensed) == {s.name for s in d.sensors}
    assert set(does) == {c.name for c in d.controls}
    code, out, err = run(capsys, "domains", name)
    assert code == 0, err
    lines = out.splitlines()
    for kind, items, said in (("sensor", d.sensors, sensed), ("control", d.controls, does)):
        for x in items:
            at = next(i for i, t in enumerate(lines)
                      if t.startswith(f"  {kind:<7} {x.name} "))
            assert lines[at + 1] == " " * 10 + said[x.name], x.name
    code, out, _ = run(capsys, "domains")
    assert not any(m in out for m in sensed.values())


def test_the_meanings_say_what_the_world_models_do():
    """The conventions ``samuel domains`` states, checked in the world models: the AUV's
    turn + = left, bearing 12 ahead and 9 left, asonar1 the leftmost cell; reach's walls
    N E S W with N leftmost, bearing 3 = east; the aircraft's bearing + = right and turn
    + = right (compass headings)."""
    import math

    import numpy as np

    from samuel.cps.rng import episode_seeds, episode_states
    from samuel.domains import auv as A
    from samuel.domains import evasion as E
    from samuel.domains import reach as R

    def rng():
        return episode_states(episode_seeds(1, 0, 0, 1))[0].copy()

    auv = A.AUVDomain(cfg={"field_w": 5000.0}, mines=1, noise=0.0)
    meaning = auv.sensor_meanings()
    assert "12 dead ahead" in meaning["bearing"] and "9 left" in meaning["bearing"]
    assert "-35 .. -25 degrees off the nose, - = left" in meaning["asonar1"]
    assert "+ = left" in auv.control_meanings()["turn"]
    st = np.zeros(auv.state_size)
    st[A.S_HEADING], st[A.S_N_MINES] = 90.0, 1  # heading up the field (+y)
    st[A.S_GX] = st[A.S_GEX] = -1000.0  # the goal to the west: on the AUV's left
    a = math.radians(90.0 + 30.0)  # a mine 30 degrees to the left, 100 away
    st[A.S_MINES], st[A.S_MINES + 1] = 100 * math.cos(a), 100 * math.sin(a)
    out = np.zeros(len(auv.sensors), dtype=np.int64)
    A.world_sense(auv.params(), st, rng(), out)
    names = [s.name for s in auv.sensors]
    assert auv.sensors[names.index("bearing")].value(out[names.index("bearing")]) == 9
    assert auv.sensors[names.index("asonar1")].value(out[names.index("asonar1")]) == 100
    assert auv.sensors[names.index("asonar7")].value(out[names.index("asonar7")]) == "INF"
    st[A.S_GX] = st[A.S_GEX] = 0.0
    st[A.S_GY] = st[A.S_GEY] = 1000.0  # dead ahead
    A.world_sense(auv.params(), st, rng(), out)
    assert auv.sensors[names.index("bearing")].value(out[names.index("bearing")]) == 12
    turn = np.array([auv.controls[0].index(30), auv.controls[1].index(0)], dtype=np.int64)
    A.world_step(auv.params(), st, turn, rng())
    assert st[A.S_HEADING] == pytest.approx(150.0)  # counter-clockwise from +x: left

    reach = make("reach")
    assert '"1001" = walls north and west' in reach.sensor_meanings()["walls"]
    st = np.array([0.0, 0.0, 4.0, 0.0, 0.0])  # agent in the north-west corner, goal east
    out = np.zeros(5, dtype=np.int64)
    R.world_sense(reach.params(), st, rng(), out)
    assert reach.sensors[2].text(out[2]) == "1001"
    assert reach.sensors[0].value(out[0]) == 3 and "3 east" in reach.sensor_meanings()[
        "bearing"]

    ev = make("evasion", noise=0.0)
    said = ev.sensor_meanings()["bearing"]
    assert "+ = right" in said and "ahead-right 22.5 .. 67.5" in said
    st = np.zeros(E.STATE_SIZE)
    st[E.S_MX], st[E.S_MY], st[E.S_MV] = 1000.0, 1000.0, 600.0  # north-east: 45 right
    st[E.S_MH] = -135.0
    out = np.zeros(6, dtype=np.int64)
    E.world_sense(ev.params(), st, rng(), out)
    assert ev.sensors[E.R_BEARING].nodes[out[E.R_BEARING]] == "ahead-right"
    E.world_step(ev.params(), st, np.array([ev.controls[0].index(90)]), rng())
    assert st[E.S_PH] == pytest.approx(90.0)  # turn +90 from north: east, to the right
    assert "+ = right" in ev.control_meanings()["turn"]


def test_bins_are_said_as_the_binning_reads_them():
    from samuel.domains import aircraft as A

    tr = make("tracking")
    binning = {b.sensor.name: b for b in tr.binnings}
    said = tr.sensor_meanings()
    assert said["range"].endswith("close < 100, low 100 .. 200, medium 200 .. 350, "
                                  "high >= 350")
    assert [binning["range"].leaf(x) for x in (99.9, 100.0, 349.9, 350.0)] == \
        ["close", "low", "medium", "high"]
    assert "very-early 0 .. 9, early 10 .. 29," in said["time"]
    assert [binning["time"].leaf(t) for t in (9, 10, 29, 30)] == \
        ["very-early", "early", "early", "middle"]
    assert "directly-behind beyond +-157.5, behind-left -157.5 .. -112.5" in said["bearing"]
    assert binning["bearing"].angle_leaf(170.0) == "directly-behind"
    assert binning["bearing"].angle_leaf(-120.0) == "behind-left"
    assert "speed in m/s: low < 5.33, medium 5.33 .. 8.67, high >= 8.67" in said["speed"]
    assert isinstance(A.binned_meanings(tr.binnings, "x", "y"), dict)
