"""Progress displays: plain lines, a rich bar on a terminal, nothing with --quiet."""

from __future__ import annotations

import io
import re
import sys
from types import SimpleNamespace

from samuel.cli import main
from samuel.run.progress import Bar, Lines, Quiet, line, make_progress, summary

LEARNER = SimpleNamespace(settings=SimpleNamespace(generations=5))


def record(g: int, test: float | None = None) -> dict:
    r = {"generation": g, "best_payoff": 0.5 + g / 100, "mean_payoff": 0.25,
         "success_rate": 0.1, "baseline": 0.2, "mean_rules": 3.0}
    if test is not None:
        r["test_success"], r["test_payoff"] = test, 0.4
    return r


class FakeTTY(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_line_format():
    assert line(record(0, 0.05)) == "gen    0  best 0.500  mean 0.250  rules 3.0 test 5%"
    assert line(record(12)) == "gen   12  best 0.620  mean 0.250  rules 3.0"


def test_lines_and_quiet_observers():
    buf = io.StringIO()
    with Lines(buf) as obs:
        obs.on_generation(LEARNER, record(0, 0.5))
        obs.on_generation(LEARNER, record(1))
    assert buf.getvalue().splitlines() == [line(record(0, 0.5)), line(record(1))]
    with Quiet() as q:
        q.on_generation(LEARNER, record(0))  # nothing to see


def test_make_progress_picks_by_terminal():
    assert isinstance(make_progress(quiet=True, file=FakeTTY()), Quiet)
    assert isinstance(make_progress(file=io.StringIO()), Lines)
    bar = make_progress(file=FakeTTY())
    assert isinstance(bar, Bar)
    bar.close()


class Clock:
    """A clock the test moves (the bar reads it whenever it draws)."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def learner(generation: int = 0, end: int = 5, history: list | None = None,
            best: tuple = (-1.0, float("-inf"))) -> SimpleNamespace:
    return SimpleNamespace(settings=SimpleNamespace(generations=end), generation=generation,
                           history=history or [], best_test=best)


def frames(buf: io.StringIO) -> list[str]:
    """The frames a bar drew, escape codes left out."""
    text = re.sub(r"\x1b\[[0-9;?]*[a-zA-Z]", "", buf.getvalue())
    return [f.strip("\n") for f in text.split("\r") if f.strip("\n")]


def console(buf: io.StringIO, width: int = 100):
    from rich.console import Console

    return Console(file=buf, force_terminal=True, width=width, color_system=None)


def test_bar_shows_generation_payoffs_test_and_time_left():
    buf, clock = io.StringIO(), Clock()
    with Bar(console(buf, 150), clock=clock) as bar:
        clock.now = 10.0  # 10 s a generation
        bar.on_generation(LEARNER, record(0, 0.4))
        clock.now = 20.0
        bar.on_generation(LEARNER, record(1))
        last = frames(buf)[-1]
    assert "gen 1/5" in last and "best 0.510" in last and "mean 0.250" in last
    assert "test 40%" in last  # the last test, carried over
    assert "0:00:40 left" in last  # 10 s a generation, 4 to go
    assert bar._task is None  # stopped


def test_bar_shows_generation_zero_from_its_start():
    buf, clock = io.StringIO(), Clock()
    with Bar(console(buf), clock=clock) as bar:
        bar.on_phase(learner(0), "evaluating")  # before any generation has ended
        first = frames(buf)[-1]
        assert first.startswith("gen 0/5 ") and "evaluating" in first
        assert "best - mean - test -" in first and "-:--:-- left" in first


def test_bar_elapsed_counts_from_the_start_of_the_run():
    buf, clock = io.StringIO(), Clock()
    with Bar(console(buf), clock=clock) as bar:  # the run begins with the display
        bar.on_phase(learner(0), "evaluating")
        clock.now = 1.6  # generation 0: 1.6 s
        bar.on_generation(learner(1), record(0, 0.4))
        assert "0:00:02, 0:00:08 left" in frames(buf)[-1]  # 1.6 s a generation, 5 to go
        clock.now = 2.4
        bar.on_generation(learner(2), record(1))
        assert "0:00:02, 0:00:05 left" in frames(buf)[-1]  # not 0:00:01: gen 0 counts


def test_bar_shows_the_phase_of_the_generation_under_way():
    buf, clock = io.StringIO(), Clock()
    with Bar(console(buf), clock=clock) as bar:
        bar.on_generation(learner(1), record(0, 0.4))
        for phase in ("evaluating", "extracting", "testing", "validating"):
            bar.on_phase(learner(1), phase)
            last = frames(buf)[-1]
            assert last.startswith("gen 1/5 ") and phase in last and "test 40%" in last
        bar.on_generation(learner(2), record(1, 0.5))
        assert "testing" not in frames(buf)[-1]
        bar.on_generation(learner(6), record(5, 0.6))
        assert frames(buf)[-1].startswith("gen 5/5 ") and " done " in frames(buf)[-1]


def test_bar_fits_an_80_column_terminal():
    buf, clock = io.StringIO(), Clock()
    with Bar(console(buf, 80), clock=clock) as bar:
        bar.on_generation(learner(17, 30), record(16, 0.24))
        bar.on_phase(learner(17, 30), "validating")
        last = frames(buf)[-1]
    assert "\n" not in last and "…" not in last  # one line, nothing cut
    assert last.endswith(" left") and "gen 17/30 " in last


def test_resumed_run_says_where_it_resumed_once():
    buf = io.StringIO()
    with Lines(buf, resuming="runs/x") as lines:
        lines.on_phase(learner(16, 30), "evaluating")
        lines.on_generation(learner(17, 30), record(16))
        lines.on_phase(learner(17, 30), "evaluating")
        lines.on_generation(learner(18, 30), record(17))
    assert buf.getvalue().splitlines() == [
        "resuming runs/x at generation 16 of 30", line(record(16)), line(record(17))]
    buf, clock = io.StringIO(), Clock()
    so_far = [record(10, 0.3), record(15)]
    with Bar(console(buf), clock=clock, resuming="runs/[x]") as bar:
        bar.on_phase(learner(16, 30, so_far), "evaluating")
        bar.on_phase(learner(16, 30, so_far), "testing")
    text = "\n".join(frames(buf))
    assert text.count("resuming runs/[x] at generation 16 of 30") == 1  # not markup
    assert frames(buf)[-1].startswith("gen 16/30 ")
    assert "best 0.650 mean 0.250 test 30%" in frames(buf)[-1]  # the run's figures so far


def test_bar_leaves_stderr_alone_unless_it_is_the_terminal(monkeypatch):
    err = io.StringIO()  # stderr to a file (2>log): notes during the run go there
    monkeypatch.setattr("sys.stderr", err)
    buf = io.StringIO()
    with Bar(console(buf), clock=Clock()) as bar:
        bar.on_phase(learner(0), "evaluating")
        print("samuel: note: something", file=sys.stderr)
    assert err.getvalue() == "samuel: note: something\n"
    assert "something" not in buf.getvalue()
    tty = FakeTTY()  # stderr on the terminal too: the bar prints it above itself
    monkeypatch.setattr("sys.stderr", tty)
    buf = io.StringIO()
    with Bar(console(buf), clock=Clock()) as bar:
        bar.on_phase(learner(0), "evaluating")
        print("samuel: note: something", file=sys.stderr)
    assert "something" in buf.getvalue() and tty.getvalue() == ""


def test_make_progress_plain_lines_on_a_dumb_terminal(monkeypatch):
    monkeypatch.delenv("TTY_INTERACTIVE", raising=False)
    monkeypatch.setenv("TERM", "dumb")  # a live bar would draw only its last frame
    assert isinstance(make_progress(file=FakeTTY()), Lines)


def test_summary_names_the_generation_of_the_kept_plan():
    tests = [dict(record(0, 0.1), test_payoff=0.2), dict(record(10, 0.31), test_payoff=0.51),
             record(11), dict(record(15, 0.24), test_payoff=0.45)]
    kept = summary("d/best.plan", learner(16, 15, tests, (0.31, 0.51)))
    assert kept == ("best plan: d/best.plan (from generation 10: test success 31%, payoff "
                    "0.510; the last test, generation 15: 24%)")
    last = summary("d/best.plan", learner(16, 15, tests, (0.24, 0.45)))
    assert last == "best plan: d/best.plan (from generation 15: test success 24%, payoff 0.450)"
    tied = [dict(record(g, 1.0), test_payoff=1.0) for g in (0, 10, 20)]
    assert "from generation 0 or 10 or 20: test success 100%" in \
        summary("p", learner(21, 20, tied, (1.0, 1.0)))
    assert summary("p", learner(3, 2, [record(0)])) == \
        "best plan: p (not tested: test_episodes is 0)"


def test_learner_tells_its_phases_and_learns_the_same(tmp_path):
    from samuel.domains import make
    from samuel.learn.loop import Learner, initial_population
    from samuel.learn.settings import LearnSettings

    class Phases:
        read_only = True

        def __init__(self) -> None:
            self.seen: list[tuple[int, str]] = []

        def on_phase(self, learner, phase: str) -> None:
            self.seen.append((learner.generation, phase))

    settings = LearnSettings(population=4, episodes=2, generations=3, test_interval=2,
                             test_episodes=5, validate_episodes=5, seed=2)
    domain = make("reach", size=7)
    runs = []
    for observers in ([], [Phases()]):
        lrn = Learner(domain, settings, initial_population(domain, settings),
                      observers=observers)
        lrn.run()
        runs.append((lrn.history, str(lrn.best_plan)))
    assert runs[0] == runs[1]  # telling the phases changes nothing
    test = ["evaluating", "extracting", "testing", "validating"]
    assert observers[0].seen == [(0, p) for p in test] + [(1, "evaluating")] + \
        [(2, p) for p in test] + [(3, p) for p in test]  # 3: the last is tested


def test_cli_resume_says_where_it_resumes(capsys, tmp_path):
    out = tmp_path / "o"
    args = ["--population", "2", "--episodes", "1", "--workers", "1"]
    assert main(["train", "reach", "--generations", "1", "--out", str(out), *args]) == 0
    capsys.readouterr()
    assert main(["train", "--resume", str(out), "--generations", "3", "--workers", "1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"resuming {out} at generation 2 of 3"
    assert [row.split()[1] for row in lines[1:-1]] == ["2", "3"]
    assert lines[-1].startswith("best plan: ") and "from generation " in lines[-1]
    assert "\r" not in "".join(lines) and "\x1b" not in "".join(lines)  # a pipe: plain


def test_cli_quiet_prints_only_summary(capsys, tmp_path):
    code = main(["train", "reach", "--generations", "1", "--population", "2", "--episodes",
                 "1", "--out", str(tmp_path / "o"), "--quiet", "--workers", "1"])
    out = capsys.readouterr().out
    assert code == 0
    assert len(out.splitlines()) == 1 and out.startswith("best plan: ")
