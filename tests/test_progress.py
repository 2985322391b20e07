"""Progress displays: plain lines, a rich bar on a terminal, nothing with --quiet."""

from __future__ import annotations

import io
from types import SimpleNamespace

from samuel.cli import main
from samuel.run.progress import Bar, Lines, Quiet, line, make_progress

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


def test_bar_shows_generation_payoffs_test_and_time_left():
    from rich.console import Console

    buf = io.StringIO()
    ticks = iter(range(0, 1000, 10))  # 10 s per generation
    console = Console(file=buf, force_terminal=True, width=150, color_system=None)
    with Bar(console, clock=lambda: float(next(ticks))) as bar:
        bar.on_generation(LEARNER, record(0, 0.4))
        bar.on_generation(LEARNER, record(1))
        text = buf.getvalue()
    assert "gen 1/5" in text and "best 0.510" in text and "mean 0.250" in text
    assert "test 40%" in text  # the last test, carried over
    assert "0:00:40 left" in text  # 10 s a generation, 4 to go
    assert bar._task is None  # stopped


def test_cli_quiet_prints_only_summary(capsys, tmp_path):
    code = main(["train", "reach", "--generations", "1", "--population", "2", "--episodes",
                 "1", "--out", str(tmp_path / "o"), "--quiet", "--workers", "1"])
    out = capsys.readouterr().out
    assert code == 0
    assert len(out.splitlines()) == 1 and out.startswith("best plan: ")
