"""The learning curve of one run folder (``samuel plot RUN_DIR``), from its ``log.csv``;
with several folders (``samuel plot A B ...``), their test curves side by side.

The thick line is the test success of the extracted plan (the generations where it was
tested: the ``test_success`` column is blank in the others); the thinner lines are the
population's training success (``success_rate``) and, on the right-hand axis, its mean
payoff (``mean_payoff``). Drawn with matplotlib's Agg backend; the format follows the
file name's extension (``.png`` or ``.svg``).
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from samuel.errors import SamuelError
from samuel.learn.settings import MAX_GENERATIONS

FORMATS = (".png", ".svg")
DEFAULT_NAME = "learning_curve.png"
COMPARISON_NAME = "comparison.png"
"""Where ``samuel plot A B ...`` draws by default: the current folder."""
REQUIRED = ("generation", "success_rate", "mean_payoff", "test_success")
_MAX_GENERATION = MAX_GENERATIONS + 1
"""The bound a checkpoint's generation has too (``samuel.run.checkpoint``): a bigger
generation is a damaged log."""


@dataclass
class RunLog:
    """The columns of a run's ``log.csv`` the curve needs (NaN where a cell is blank)."""

    generation: list[int]
    success_rate: list[float]
    mean_payoff: list[float]
    test_success: list[float]
    domain: str = ""
    seed: int | None = None
    options: str = ""
    """The run's domain options that are not the defaults, `` (mines=50)``."""


def _number(text: str | None, where: str, column: str) -> float:
    """A log cell as a number; an empty cell (no test that generation) is NaN, a gap."""
    if text is None or not text.strip():
        return math.nan
    try:
        value = float(text)
    except ValueError:
        raise SamuelError(f"{where}: {column} {text!r} is not a number") from None
    return value if math.isfinite(value) else math.nan  # inf: nothing to draw


def read_log(run_dir: str | Path) -> RunLog:
    """Read ``RUN_DIR/log.csv`` (and the domain and seed from ``settings.json`` if there)."""
    run = Path(run_dir)
    if not run.is_dir():
        why = "a file, not a folder" if run.exists() else "no such folder"
        raise SamuelError(f"{run} is not a run folder ({why})")
    path = run / "log.csv"
    if not path.is_file():
        raise SamuelError(f"{run} has no log.csv: not a run folder of 'samuel train'")
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            missing = [k for k in REQUIRED if k not in (reader.fieldnames or [])]
            if missing:
                raise SamuelError(f"{path}: not a training log (no column "
                                  f"{', '.join(missing)})")
            rows = [(reader.line_num, row) for row in reader]  # the line a row ends on:
            # the reader skips blank lines, and a quoted cell may span lines
    except (UnicodeDecodeError, csv.Error) as e:
        raise SamuelError(f"{path}: not a training log ({e})") from None
    log = RunLog([], [], [], [])
    for i, row in rows:
        where = f"{path}, line {i}"
        g = _number(row["generation"], where, "generation")
        if not 0 <= g <= _MAX_GENERATION or g != int(g):
            raise SamuelError(f"{where}: generation {row['generation']!r} is not a "
                              f"generation number (a whole number from 0 to {_MAX_GENERATION})")
        if log.generation and g <= log.generation[-1]:
            raise SamuelError(f"{where}: generation {int(g)} after generation "
                              f"{log.generation[-1]}: a training log's generations rise "
                              "line by line")
        log.generation.append(int(g))
        log.success_rate.append(_number(row["success_rate"], where, "success_rate"))
        log.mean_payoff.append(_number(row["mean_payoff"], where, "mean_payoff"))
        log.test_success.append(_number(row["test_success"], where, "test_success"))
    if not log.generation:
        raise SamuelError(f"{path} has no generations yet")
    settings = run / "settings.json"
    if settings.is_file():
        try:
            data = json.loads(settings.read_text())
            log.domain = str(data.get("domain", ""))
            seed = data.get("learn", {}).get("seed")
            log.seed = int(seed) if seed is not None else None
            log.options = _options_text(log.domain, data.get("options") or {})
        except (ValueError, AttributeError, TypeError):
            pass  # the title is a nicety; the log is what counts
    return log


def _options_text(name: str, options: dict) -> str:
    """``Domain.options_text`` of a run's settings.json, without making the domain (a
    gym: domain would build its environment); empty where the domain is unknown."""
    from samuel import domains

    try:
        return domains.domain_class(name).options_text_of(options)
    except Exception:  # an unknown or unloadable domain: the title goes without
        return ""


def output_path(out: str | Path | None, default: Path) -> Path:
    """``out`` (or ``default``) checked for a known extension."""
    path = Path(out) if out else default
    if path.suffix.lower() not in FORMATS:
        raise SamuelError(f"--out {path}: the picture format follows the extension, which "
                          f"must be one of {', '.join(FORMATS)}")
    return path


def plot_run(run_dir: str | Path, out: str | Path | None = None) -> Path:
    """Draw the run's learning curve to ``out`` (see the module docstring); returns it."""
    log = read_log(run_dir)
    path = output_path(out, Path(run_dir) / DEFAULT_NAME)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    g = log.generation
    tested = [(x, y * 100.0) for x, y in zip(g, log.test_success, strict=True)
              if not math.isnan(y)]
    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=100)
    dot = "o" if len(g) == 1 else None  # a line of one point draws nothing
    ax.plot(g, [y * 100.0 for y in log.success_rate], color="tab:green", lw=1.0, alpha=0.85,
            marker=dot, ms=4, label="population training success")
    if tested:
        tx, ty = zip(*tested, strict=True)
        ax.plot(tx, ty, color="tab:blue", lw=2.2, marker="o", ms=5,
                label="extracted plan, test success")
    ax.set_xlabel("generation")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # no generation 0.5
    ax.set_ylabel("success (%)")
    ax.set_ylim(0, 100)
    ax.set_xlim(min(g), max(max(g), min(g) + 1))
    ax.grid(alpha=0.3)
    right = ax.twinx()
    right.plot(g, log.mean_payoff, color="tab:orange", lw=1.0, ls="--", alpha=0.9,
               marker=dot, ms=4, label="population mean payoff")
    right.set_ylabel("mean payoff", color="tab:orange")
    right.tick_params(axis="y", colors="tab:orange")
    lo = min((v for v in log.mean_payoff if not math.isnan(v)), default=0.0)
    hi = max((v for v in log.mean_payoff if not math.isnan(v)), default=1.0)
    right.set_ylim(min(0.0, lo), hi * 1.1 if hi > 0 else 1.0)
    handles = ax.get_legend_handles_labels()[0] + right.get_legend_handles_labels()[0]
    # below the axes: inside, the right-hand axis' curve (drawn later) would cross it
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3,
              fontsize=8, frameon=False)
    title = (log.domain + log.options) if log.domain else Path(run_dir).name
    if log.seed is not None:
        title += f", seed {log.seed}"
    best = max((y for _, y in tested), default=None)
    if best is not None:
        title += f": best test success {best:.0f}%"
    ax.set_title(_wrapped(title), fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


TITLE_WIDTH = 78
"""Characters of a title line at fontsize 10 across the figure (a gym: domain's id with
its options runs longer: it is wrapped, not cut at both edges)."""


def _wrapped(title: str) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(title, TITLE_WIDTH, break_on_hyphens=False)) or title


def _labels(runs: list[Path]) -> list[str]:
    """The shortest tails of the folders' paths that tell them apart (``a/run-00`` and
    ``b/run-00``, not ``run-00`` twice)."""
    parts = [Path(os.path.abspath(r)).parts for r in runs]
    for k in range(1, max(len(p) for p in parts) + 1):
        tails = ["/".join(p[-k:]) for p in parts]
        if len(set(tails)) == len(tails):
            return tails
    return [str(r) for r in runs]  # the same folder twice


def compare_runs(run_dirs: list[str | Path], out: str | Path | None = None,
                 note: Callable[[str], None] | None = None) -> Path:
    """Draw the test success of several runs on one axis (each run's tested generations,
    labelled by its folder with its best test) and, thin and dashed in the same colour,
    its population's training success; returns the picture's path (default
    ``comparison.png`` here). Folders are read, and refused, before anything is drawn.
    ``note`` hears of a folder given twice and of runs of different domains, which are
    drawn all the same (success is a fraction in every domain)."""
    logs = [(Path(d), read_log(d)) for d in run_dirs]
    labels = _labels([run for run, _ in logs])
    worlds = sorted({log.domain + log.options for _, log in logs if log.domain})
    if note is not None:
        seen: dict[str, Path] = {}
        for run, _ in logs:
            key = os.path.realpath(run)
            if key in seen:
                also = f" (as {seen[key]})" if str(seen[key]) != str(run) else ""
                note(f"{run} is given twice{also}: its curve is drawn twice")
            seen.setdefault(key, run)
        named = sorted({log.domain for _, log in logs if log.domain})
        if len(named) > 1:
            note(f"the runs are of different domains ({', '.join(named)}): their success "
                 f"rates share one axis")
        elif len(worlds) > 1:
            note(f"the runs are of one domain with different options ({'; '.join(worlds)}):"
                 f" each curve's label says which")
    path = output_path(out, Path(COMPARISON_NAME))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    fig, ax = plt.subplots(figsize=(6.8, 4.2 + 0.18 * ((len(logs) + 1) // 2)), dpi=100)
    lo, hi = math.inf, -math.inf
    for k, (_, log) in enumerate(logs):
        color = f"C{k % 10}"
        g = log.generation
        lo, hi = min(lo, g[0]), max(hi, g[-1])
        tested = [(x, y * 100.0) for x, y in zip(g, log.test_success, strict=True)
                  if not math.isnan(y)]
        best = max((y for _, y in tested), default=None)
        label = labels[k]
        if len(worlds) > 1 and log.domain:  # runs of several worlds: say whose curve
            label += f" [{log.domain + log.options}]"
        label += f" (best test {best:.0f}%)" if best is not None else " (not tested)"
        if tested:
            tx, ty = zip(*tested, strict=True)
            ax.plot(tx, ty, color=color, lw=2.0, marker="o", ms=4, label=label)
        ax.plot(g, [y * 100.0 for y in log.success_rate], color=color, lw=0.8, ls="--",
                alpha=0.6, label=None if tested else label)
    ax.set_xlabel("generation")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("success (%)")
    ax.set_ylim(0, 100)
    ax.set_xlim(lo, max(hi, lo + 1))
    ax.grid(alpha=0.3)
    # below the axes, two to a row: inside, it would hide the curves it names
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2 if len(logs) > 1 else 1,
              fontsize=8, frameon=False)
    world = worlds[0] + ": " if len(worlds) == 1 else ""
    ax.set_title(_wrapped(f"{world}test success of {len(logs)} runs") + "\n(dashed: "
                 "population training success)", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
