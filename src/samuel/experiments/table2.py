"""The paper's Table 2: learning in four domains, performance at generation 50.

For evasion and dogfight the population starts from the maximally general rule (a random
walk, adaptive initialization); tracking starts from the paper's Figure 3 rules and
navigation (the AUV, 25 mines) from the initial rules of section 2.3.2.1. Every
``test_interval`` generations the extracted plan is tested on ``test_episodes`` fresh
episodes; "initial performance" is the starting plan itself (the general rule or the
paper's rules, strengths as given) on the generation-0 test's episodes, "generation-50
performance" the test at the last generation, both as mean (and spread) over runs. (The
extracted plan at generation 0 is the best of the first evaluation, whose strengths have
moved: it is the learning curve's first point, not the initial performance.)

Each run keeps a folder ``runs/DOMAIN-run-NN`` with its best tested plan (``best.plan``,
as ``samuel train`` keeps it: the best of its tests, not necessarily the last), a
``config.toml`` from which ``samuel train --config`` makes the same run and its
``result.json``, all written as the run ends: a reproduce stopped and run again with the
same protocol into the same folder runs only the runs that had not ended
(``samuel.experiments.kept``).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from samuel import domains
from samuel.experiments.kept import check_folder, clear_temporaries, finished, keep_run, wall_line
from samuel.experiments.table1 import run_seed
from samuel.lang.format import format_plan
from samuel.lang.parse import load_plan
from samuel.learn.loop import Learner, initial_population
from samuel.learn.settings import LearnSettings
from samuel.run.checkpoint import write_atomic
from samuel.run.config import RunConfig, dump_config
from samuel.run.lock import hold_run
from samuel.spread import sample_sd

ROWS: tuple[tuple[str, str, bool], ...] = (
    ("Evasion", "evasion", False),
    ("Dogfight", "dogfight", False),
    ("Tracking", "tracking", True),
    ("Navigation", "auv", True),
)
"""(row name, domain, initialized with rules)."""

PAPER = {"Evasion": (31, 82), "Dogfight": (40, 83), "Tracking": (22, 72),
         "Navigation": (8, 96)}
"""The paper's Table 2, percent: (initial performance, generation-50 performance)."""

PAPER_SENSORS = {"Evasion": 6, "Dogfight": 6, "Tracking": 6, "Navigation": 13}
"""The paper's Table 2 sensor counts. Its Navigation 13 is one more than the sensors its
section 2.1.1 lists (last-turn, time, range, bearing, speed and seven sonar cells: 12),
which are the AUV's here."""


@dataclass(frozen=True)
class Protocol:
    runs: int = 10
    generations: int = 50
    population: int = 100
    episodes: int = 20
    seed: int = 0
    test_interval: int = 10
    test_episodes: int = 100


QUICK = Protocol(runs=2, generations=10, population=30, episodes=10, test_interval=5)
"""A small setting (2 runs of 10 generations per domain: 12 s with one worker, measured
2026-12-25): shows the shape and the files, not the figures."""


def run_settings(protocol: Protocol, name: str, run: int) -> LearnSettings:
    """The learning settings of run ``run`` of domain ``name`` (its ``config.toml``)."""
    seed = run_seed(protocol.seed, 1000 * (1 + [r[1] for r in ROWS].index(name)) + run)
    return LearnSettings.for_domain(domains.domain_class(name),
                                    population=protocol.population,
                                    episodes=protocol.episodes,
                                    generations=protocol.generations,
                                    test_interval=protocol.test_interval,
                                    test_episodes=protocol.test_episodes, seed=seed)


def run_one(task: tuple[Protocol, str, bool, int, bool]) -> dict[str, Any]:
    """One training run of one domain; returns its learning curve and best plan."""
    protocol, name, seeded, run, verbose = task
    domain = domains.make(name)
    settings = run_settings(protocol, name, run)
    seed = settings.seed
    start_plan = None
    if seeded:
        start_plan = load_plan(domain.initial_plan_path(), domain,
                               initial_mean=domain.initial_mean())
    learner = Learner(domain, settings, initial_population(domain, settings, start_plan))
    initial = learner.test_plan(learner.population[0], protocol.test_episodes).success_rate()
    start = time.perf_counter()
    while learner.generation <= settings.generations:
        record = learner.step()
        if verbose and "test_success" in record:
            print(f"{name} run {run}: generation {record['generation']:>3}  test success "
                  f"{record['test_success']:.0%}", flush=True)
    curve = [(r["generation"], r["test_success"]) for r in learner.history
             if "test_success" in r]
    return {"domain": name, "run": run, "seed": seed, "initial": initial, "curve": curve,
            "best_plan": format_plan(learner.best_plan, domain),
            "seconds": time.perf_counter() - start}


def _stats(values: list[float]) -> dict[str, Any]:
    a = np.asarray(values, dtype=float)
    return {"mean": float(a.mean()), "sd": sample_sd(a), "runs": [float(v) for v in a]}


def summarize(protocol: Protocol, results: list[dict[str, Any]], wall: float) -> dict:
    table = {}
    for row, name, seeded in ROWS:
        mine = sorted((r for r in results if r["domain"] == name), key=lambda r: r["run"])
        d = domains.make(name)
        table[row] = {
            "domain": name, "sensors": len(d.sensors), "controls": len(d.controls),
            "initial": _stats([r["initial"] for r in mine]),
            "final": _stats([r["curve"][-1][1] for r in mine]),
            "initialized_with_rules": seeded,
            "paper_initial": PAPER[row][0] / 100, "paper_final": PAPER[row][1] / 100,
            "curve": {"generations": [g for g, _ in mine[0]["curve"]],
                      "runs": [[s for _, s in r["curve"]] for r in mine]},
        }
    return {"protocol": asdict(protocol), "table": table, "wall_seconds": wall}


def markdown(summary: dict[str, Any]) -> str:
    p = summary["protocol"]
    g = p["generations"]
    lines = [
        "# Table 2. Summary of learning behaviors in different domains",
        "",
        f"{p['runs']} runs x {g} generations, population {p['population']}, "
        f"{p['episodes']} episodes per evaluation; tests of {p['test_episodes']} episodes. "
        "Success in percent, mean ± sd (the sample sd, n - 1) over runs; paper in brackets"
        + (" (the paper's figures are at generation 50)" if g != 50 else "")
        + "; the paper's Navigation has 13 sensors, one more than its section 2.1.1 lists.",
        "",
        f"| | Sensors | Controls | Initial Performance | Gen {g} Performance | "
        "Initialized with Rules |",
        "|---|---|---|---|---|---|",
    ]
    for row, r in summary["table"].items():
        i, f = r["initial"], r["final"]
        told = PAPER_SENSORS.get(row, r["sensors"])
        sensors = f"{r['sensors']}" + (f" [{told}]" if told != r["sensors"] else "")
        lines.append(
            f"| {row} | {sensors} | {r['controls']} | {i['mean']:.0%} ± {i['sd']:.0%} "
            f"[{r['paper_initial']:.0%}] | {f['mean']:.0%} ± {f['sd']:.0%} "
            f"[{r['paper_final']:.0%}] | {'Y' if r['initialized_with_rules'] else 'N'} |")
    lines += ["", wall_line(summary), ""]
    return "\n".join(lines)


def run_name(name: str, run: int) -> str:
    """Run ``run`` of domain ``name``: its folder under ``OUT/runs``."""
    return f"{name}-run-{run:02d}"


def run_names(protocol: Protocol) -> list[str]:
    """The run folders of the protocol, in order: the rows' domains, then the runs."""
    return [run_name(name, r) for _, name, _ in ROWS for r in range(protocol.runs)]


def run_files(protocol: Protocol, name: str, run: int,
              result: dict[str, Any]) -> dict[str, str]:
    """A finished run's files besides ``result.json``: its best tested plan and a
    ``config.toml`` from which ``samuel train --config`` makes the same run."""
    seeded = {domain: rules for _, domain, rules in ROWS}[name]
    cfg = RunConfig(name, domains.make(name).options, run_settings(protocol, name, run),
                    adaptive=not seeded)
    return {"best.plan": result["best_plan"], "config.toml": dump_config(cfg)}


def run_kept(task: tuple[Protocol, str, bool, int, bool, str]) -> dict[str, Any]:
    """``run_one``, its files then written in ``OUT/runs/DOMAIN-run-NN`` as soon as it
    ends (``samuel.experiments.kept``): a stopped reproduce keeps every finished run."""
    protocol, name, seeded, run, verbose, out = task
    result = run_one((protocol, name, seeded, run, verbose))
    return keep_run(Path(out) / "runs" / run_name(name, run), "table2", protocol, result,
                    run_files(protocol, name, run, result))


OUTPUTS = ("table2.json", "table2.md", *(f"learning_curve_{name}.png" for _, name, _ in ROWS))
"""The files ``reproduce`` writes in OUT, besides each run's folder."""


def reproduce(protocol: Protocol, out: Path, backend: Any = None, verbose: bool = True,
              note: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run every row; write table2.md, table2.json, one learning curve PNG per domain and
    each run's folder (``runs/DOMAIN-run-NN``: best.plan, config.toml, result.json), each
    run's as soon as it ends. The finished runs of an earlier reproduce of this protocol
    into ``out`` are taken as they are (``note`` is told how many); ``out`` holding
    another protocol's is refused (``SamuelError``). The backend's workers write the
    run folders: they share this file system (a process pool, threads, a local Dask
    cluster)."""
    from samuel.viz.curves import plot_learning_curve

    start = time.perf_counter()
    out = Path(out)
    planned = [(name, seeded, r) for _, name, seeded in ROWS for r in range(protocol.runs)]
    names = run_names(protocol)
    with hold_run(out):
        check_folder(out, "table2", protocol)
        clear_temporaries(out, names)
        kept = finished(out, "table2", protocol, names)
        if kept and note is not None:
            note(f"reusing {len(kept)} finished runs from {out}; running "
                 f"{len(names) - len(kept)}")
        tasks = [(protocol, name, seeded, r, verbose, str(out)) for name, seeded, r in planned
                 if run_name(name, r) not in kept]
        results = list(kept.values()) + (backend.map(run_kept, tasks) if backend is not None
                                         else [run_kept(t) for t in tasks])
        summary = summarize(protocol, results, time.perf_counter() - start)
        summary["reused_runs"] = len(kept)
        for row, r in summary["table"].items():
            plot_learning_curve(r["curve"]["generations"], r["curve"]["runs"],
                                out / f"learning_curve_{r['domain']}.png",
                                initial=r["initial"]["mean"], title=f"{row} (Table 2 protocol)",
                                paper=(50, PAPER[row][1] / 100))
        write_atomic(out / "table2.json", json.dumps(summary, indent=2) + "\n")
        write_atomic(out / "table2.md", markdown(summary))
    return summary
