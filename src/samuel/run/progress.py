"""Progress of a training run: a live bar on a terminal, plain lines otherwise, or nothing.

Each display is an observer (``on_generation``) and a context manager (the bar needs
starting and stopping); ``make_progress`` picks one: ``Quiet`` for ``--quiet``, ``Bar``
(rich) when the output is a terminal, else ``Lines``, one line per generation.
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
    """One plain line per generation (for logs, pipes and files)."""

    def __init__(self, file: TextIO | None = None) -> None:
        self.file = file

    def on_generation(self, learner: Any, record: dict[str, Any]) -> None:
        print(line(record), file=self.file or sys.stdout, flush=True)


class Bar(_Display):
    """A rich progress bar: generation, best and mean payoff, last test success, time left.

    Time left is this session's mean time per generation times the generations to go (a
    resumed run counts from where it resumed).
    """

    def __init__(self, console: Any = None, clock=time.monotonic) -> None:
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        self._clock = clock
        self._t0 = clock()
        self._done = 0
        self._test: str = "-"
        self._task = None
        self.progress = Progress(
            TextColumn("gen {task.fields[gen]}"), BarColumn(),
            TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
            TextColumn("elapsed, {task.fields[left]} left"), console=console, transient=False)

    def on_generation(self, learner: Any, record: dict[str, Any]) -> None:
        end = learner.settings.generations
        g = record["generation"]
        self._done += 1
        if record.get("test_success") is not None:
            self._test = f"{record['test_success']:.0%}"
        per = (self._clock() - self._t0) / self._done
        left = _clock(per * max(end - g, 0))
        info = (f"best {record['best_payoff']:.3f}  mean {record['mean_payoff']:.3f}  "
                f"test {self._test}")
        fields = {"gen": f"{g}/{end}", "info": info, "left": left}
        if self._task is None:
            self.progress.start()
            self._task = self.progress.add_task("train", total=end + 1, completed=g + 1,
                                                **fields)
        else:
            self.progress.update(self._task, total=end + 1, completed=g + 1, **fields)
        self.progress.refresh()

    def close(self) -> None:
        if self._task is not None:
            self.progress.stop()
            self._task = None


def make_progress(quiet: bool = False, file: TextIO | None = None) -> _Display:
    """The display for a run: nothing, a bar (terminal) or plain lines (anything else)."""
    if quiet:
        return Quiet()
    stream = file or sys.stdout
    isatty = getattr(stream, "isatty", None)
    if isatty is not None and isatty():
        from rich.console import Console

        return Bar(Console(file=stream))
    return Lines(file)
