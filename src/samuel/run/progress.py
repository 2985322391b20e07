"""Progress of a training run: a live bar on a terminal, plain lines otherwise, or nothing.

Each display is an observer (``on_phase`` as each step of a generation begins,
``on_generation`` as it ends; ``samuel.learn.loop.Observer``) and a context manager (the
bar needs starting and stopping); ``make_progress`` picks one: ``Quiet`` for ``--quiet``,
``Bar`` (rich) when the output is an interactive terminal, else ``Lines``, one line per
generation and no carriage returns. ``summary`` is the run's closing line.
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO


def line(record: dict[str, Any]) -> str:
    """The plain one-line summary of a generation's record."""
    test = record.get("test_success")
    extra = f" test {test:.0%}" if test is not None else ""
    return (f"gen {record['generation']:>4}  best {record['best_payoff']:.3f}  "
            f"mean {record['mean_payoff']:.3f}  rules {record['mean_rules']:.1f}{extra}")


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


class _Display:
    read_only = True  # reads the record only (``samuel.learn.loop.Observer``)

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        pass


class Quiet(_Display):
    """Prints nothing per generation."""

    def on_generation(self, learner: Any, record: dict[str, Any]) -> None:
        pass


class Lines(_Display):
    """One plain line per generation (for logs, pipes and files); a resumed run's first
    says where it resumed."""

    def __init__(self, file: TextIO | None = None, resuming: str | None = None) -> None:
        self.file = file
        self.resuming = resuming

    def _print(self, text: str) -> None:
        print(text, file=self.file or sys.stdout, flush=True)

    def on_phase(self, learner: Any, phase: str) -> None:
        if self.resuming is not None:
            self._print(resuming_line(self.resuming, learner))
            self.resuming = None

    def on_generation(self, learner: Any, record: dict[str, Any]) -> None:
        self._print(line(record))


def resuming_line(run: str, learner: Any) -> str:
    """What a resumed run says once, as it begins its first generation."""
    return (f"resuming {run} at generation {learner.generation} of "
            f"{learner.settings.generations}")


class Bar(_Display):
    """A rich progress bar from the run's first step: the generation under way and what it
    is doing (evaluating, extracting, testing, validating: ``Observer.on_phase``), the last
    generation's best and mean payoff, the last test's success, the time since the display
    began (this invocation's run: a resumed run's since it resumed) and the time left,
    this session's mean time per generation times the generations to go. ``resuming``: a
    resumed run's folder, named once above the bar with the generation it resumed at.
    """

    def __init__(self, console: Any = None, clock=time.monotonic,
                 resuming: str | None = None) -> None:
        from rich.progress import BarColumn, Progress, TextColumn
        from rich.table import Column

        self._clock = clock
        self._t0 = clock()
        self._done = 0
        self._fields = {"gen": "", "phase": "", "info": "best - mean - test -",
                        "left": "-:--:--"}
        self._test = "-"
        self._task: Any = None
        self.resuming = resuming

        def text(form: str) -> Any:  # cropped, not wrapped, in a narrow terminal
            return TextColumn(form, table_column=Column(no_wrap=True))

        self.progress = Progress(
            text("gen {task.fields[gen]}"), BarColumn(bar_width=24),
            text("{task.fields[phase]:<10}"), text("{task.fields[info]:<30}"),
            _since_column(self), text("{task.fields[left]} left"), console=console,
            transient=False, redirect_stderr=_stderr_is_terminal())

    def elapsed(self) -> str:
        """Time since the display began (so a resumed run's: since it resumed)."""
        return f"{_clock(self._clock() - self._t0)},"

    def _show(self, learner: Any, completed: int) -> None:
        end = learner.settings.generations
        total = end + 1
        if self._task is None:
            if self.resuming is not None:
                self.progress.console.print(resuming_line(self.resuming, learner),
                                            markup=False, highlight=False)
            history = getattr(learner, "history", ())
            if history and self._done == 0:  # a resumed run: its figures so far
                for r in history:
                    self._note_test(r)
                self._fields["info"] = self._info(history[-1])
            self.progress.start()
            self._task = self.progress.add_task("train", total=total, completed=completed,
                                                **self._fields)
        else:
            self.progress.update(self._task, total=total, completed=completed,
                                 **self._fields)
        self.progress.refresh()

    def on_phase(self, learner: Any, phase: str) -> None:
        g = learner.generation
        self._fields.update(gen=_gen(g, learner.settings.generations), phase=phase)
        self._show(learner, g)

    def on_generation(self, learner: Any, record: dict[str, Any]) -> None:
        end = learner.settings.generations
        g = record["generation"]
        self._done += 1
        self._note_test(record)
        per = (self._clock() - self._t0) / self._done
        self._fields.update(gen=_gen(g, end), phase="done" if g >= end else "",
                            info=self._info(record), left=_clock(per * max(end - g, 0)))
        self._show(learner, g + 1)

    def _note_test(self, record: dict[str, Any]) -> None:
        if record.get("test_success") is not None:
            self._test = f"{record['test_success']:.0%}"

    def _info(self, record: dict[str, Any]) -> str:
        return (f"best {record['best_payoff']:.3f} mean {record['mean_payoff']:.3f} "
                f"test {self._test}")

    def close(self) -> None:
        if self._task is not None:
            self.progress.stop()
            self._task = None


def _gen(g: int, end: int) -> str:
    """``g/end``, padded to the width of ``end/end`` (so the bar keeps its width)."""
    return f"{g}/{end}".ljust(2 * len(str(end)) + 1)


def _since_column(bar: Bar) -> Any:
    """A rich column of ``bar.elapsed()``, drawn at every refresh (so it runs on)."""
    from rich.progress import ProgressColumn
    from rich.table import Column
    from rich.text import Text

    class Since(ProgressColumn):
        def render(self, task: Any) -> Text:
            return Text(bar.elapsed(), style="progress.elapsed", no_wrap=True)

    return Since(table_column=Column(no_wrap=True))


def _stderr_is_terminal() -> bool:
    """Whether stderr is a terminal: only then does the bar take what is written to it
    (above the bar, where it would land anyway); else it goes where stderr goes."""
    isatty = getattr(sys.stderr, "isatty", None)
    try:
        return bool(isatty and isatty())
    except ValueError:  # closed
        return False


def make_progress(quiet: bool = False, file: TextIO | None = None,
                  resuming: str | None = None) -> _Display:
    """The display for a run: nothing, a bar (an interactive terminal) or plain lines
    (anything else: a pipe, a file, a dumb terminal: no carriage returns). ``resuming``:
    the folder of a resumed run, which the display names once as it begins."""
    if quiet:
        return Quiet()
    stream = file or sys.stdout
    isatty = getattr(stream, "isatty", None)
    if isatty is not None and isatty():
        from rich.console import Console

        console = Console(file=stream)
        if console.is_interactive:
            return Bar(console, resuming=resuming)
    return Lines(file, resuming)


def summary(plan: Any, learner: Any) -> str:
    """The closing line of a run: where its best plan is, the generation whose test kept
    it and that test, and the last test when it is another generation's."""
    success, payoff = learner.best_test
    if success < 0:  # test_episodes 0: kept for its training payoff, never tested
        return f"best plan: {plan} (not tested: test_episodes is 0)"
    tests = [r for r in learner.history if r.get("test_success") is not None]
    kept = [r["generation"] for r in tests
            if (r["test_success"], r.get("test_payoff")) == (success, payoff)]
    figures = f"test success {success:.0%}, payoff {payoff:.3f}"
    if not kept:  # a history that does not hold it (not one a run writes)
        return f"best plan: {plan} ({figures})"
    where = " or ".join(map(str, kept))  # tests alike (say 100%, payoff 1): one of them
    text = f"best plan: {plan} (from generation {where}: {figures}"
    last = tests[-1]
    if last["generation"] not in kept:
        text += f"; the last test, generation {last['generation']}: " \
                f"{last['test_success']:.0%}"
    return text + ")"
