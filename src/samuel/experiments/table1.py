"""The paper's Table 1: AUV navigation trained on 25 mines, tested in four environments.

Protocol (paper section 3.1): each run seeds the population with the paper's initial rules
and learns on 25-mine fields; every ``test_interval`` generations the extracted plan is
tested on ``test_episodes`` fresh episodes (the learning curve). Afterwards the initial
rules and each run's best plan are tested, strengths frozen, on 25 mines, 50 mines, 25
drifting and 50 drifting mines (drift 7, or ``Protocol.drift``). The table gives mean
and spread over runs; the best plan of the whole experiment is tested on fresh episodes
and saved too (``champion``).

Runs are independent and run in parallel over the backend's workers; every run's seed is
derived from (seed, run), so the results do not depend on the number of workers. Each run's
folder ``runs/run-NN`` gets its files as the run ends (``best.plan``, ``config.toml`` and
``result.json``): a reproduce stopped and run again with the same protocol into the same
folder runs only the runs that had not ended (``samuel.experiments.kept``).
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
from samuel.cps.evaluate import evaluate
from samuel.cps.rng import episode_seeds
from samuel.experiments.kept import check_folder, clear_temporaries, finished, keep_run, wall_line
from samuel.lang.format import format_plan, save_plan
from samuel.lang.parse import load_plan, parse_plan
from samuel.learn.loop import Learner, initial_population
from samuel.learn.settings import LearnSettings
from samuel.run.checkpoint import write_atomic
from samuel.run.config import RunConfig, dump_config
from samuel.run.lock import hold_run
from samuel.spread import sample_sd

PAPER_DRIFT = 7.0
"""The paper's drifting mines: "random walks at a speed of seven units" (the AUV's
``drift`` option, units per decision)."""


def environments(drift: float = PAPER_DRIFT) -> tuple[tuple[str, dict[str, Any]], ...]:
    """The four test environments, the drifting ones at ``drift``."""
    return (
        ("25 mines", {"mines": 25}),
        ("50 mines", {"mines": 50}),
        ("25 drifting mines", {"mines": 25, "drift": drift}),
        ("50 drifting mines", {"mines": 50, "drift": drift}),
    )


ENVIRONMENTS = environments()
PAPER = {"25 mines": (8, 96), "50 mines": (1, 46), "25 drifting mines": (1, 91),
         "50 drifting mines": (0, 41)}
"""The paper's Table 1, percent: (initial rules, learned)."""

PAPER_LEARNED_FROM = {"25 mines": "learned", "50 mines": "best_plan_of_experiment",
                      "25 drifting mines": "best_plan_of_experiment",
                      "50 drifting mines": "best_plan_of_experiment"}
"""Which of our columns each of the paper's learned figures stands for (section 3.1):
its 96 % is the mean of its ten runs after 100 generations; "to test the robustness of
the learned behavior, the best behavior learned over the whole experiment was extracted"
and tested with 50 mines and with drifting mines, so its 46, 91 and 41 % are one plan's,
as our best plan of the experiment is."""

ROBUSTNESS_STREAM = 5


@dataclass(frozen=True)
class Protocol:
    """The experiment's budget (defaults: the paper's)."""

    runs: int = 10
    generations: int = 100
    population: int = 100
    episodes: int = 20
    seed: int = 0
    test_interval: int = 10
    test_episodes: int = 100
    drift: float = PAPER_DRIFT
    """The drifting environments' mine speed (a reading of the paper's units to try)."""


QUICK = Protocol(runs=2, generations=20, population=40, episodes=10, test_interval=5)
"""A small setting (2 runs of 20 generations: 10 s with one worker, measured 2026-12-25):
shows the shape and the files, not the figures."""


def run_seed(seed: int, run: int) -> int:
    return int(np.random.SeedSequence([seed, run]).generate_state(1, dtype=np.uint64)[0]
               % (2**63 - 1))


def success_in(plan_text: str, options: dict[str, Any], episodes: int, seed: int,
               key: int) -> float:
    """Success rate of a plan (frozen) in the AUV with ``options`` on fresh episodes."""
    domain = domains.make("auv", **options)
    plan = parse_plan(plan_text, domain)
    seeds = episode_seeds(seed, key, 0, episodes, ROBUSTNESS_STREAM)[None]
    return evaluate(domain, [plan], seeds, learn=False, record=False)[0].success_rate()


def run_settings(protocol: Protocol, run: int) -> LearnSettings:
    """The learning settings of run ``run``: ``samuel train auv`` with these (its
    ``config.toml`` in ``runs/run-NN``) makes the same run."""
    return LearnSettings.for_domain(domains.domain_class("auv"),
                                    population=protocol.population,
                                    episodes=protocol.episodes,
                                    generations=protocol.generations,
                                    test_interval=protocol.test_interval,
                                    test_episodes=protocol.test_episodes,
                                    seed=run_seed(protocol.seed, run))


def run_one(task: tuple[Protocol, int, bool]) -> dict[str, Any]:
    """One run: train, then test its best plan and the initial rules in every environment."""
    protocol, run, verbose = task
    domain = domains.make("auv", mines=25)
    settings = run_settings(protocol, run)
    seed = settings.seed
    initial = load_plan(domain.initial_plan_path(), domain, initial_mean=domain.initial_mean())
    learner = Learner(domain, settings, initial_population(domain, settings, initial))
    start = time.perf_counter()
    while learner.generation <= settings.generations:
        record = learner.step()
        if verbose and "test_success" in record:
            print(f"run {run}: generation {record['generation']:>3}  test success "
                  f"{record['test_success']:.0%}", flush=True)
    best = format_plan(learner.best_plan, domain)
    initial_text = format_plan(initial, domain)
    tests = {"learned": {}, "initial": {}}
    for k, (name, options) in enumerate(environments(protocol.drift)):
        tests["learned"][name] = success_in(best, options, protocol.test_episodes, seed, k)
        tests["initial"][name] = success_in(initial_text, options, protocol.test_episodes,
                                            seed, k)
    curve = [(r["generation"], r["test_success"]) for r in learner.history
             if "test_success" in r]
    return {"run": run, "seed": seed, "curve": curve, "best_plan": best,
            "best_test": list(learner.best_test), "best_score": list(learner.best_score),
            "scored_episodes": settings.test_episodes + settings.validate_episodes,
            "test_episodes": protocol.test_episodes,
            "tests": tests,
            "train_seconds": time.perf_counter() - start}


def champion(results: list[dict[str, Any]]) -> dict[str, Any]:
    """The run whose best plan is the experiment's: the best success over the episodes
    that chose the run's best plan (its test and validation, ``best_score``) and its
    25-mine test together. The best test alone is the best of a run's 11 tests and so
    flatters the luckiest plan (the Table 1 of 9935f62 picked a plan that tested 91 % and
    then made 77 % on fresh episodes)."""
    def evidence(r: dict[str, Any]) -> tuple[float, float, int]:
        score = r.get("best_score", r["best_test"])
        n, m = r.get("scored_episodes", 1), r.get("test_episodes", 1)  # 1, 1: old results
        return (score[0] * n + r["tests"]["learned"]["25 mines"] * m, score[1], -r["run"])
    return max(results, key=evidence)


def _stats(values: list[float]) -> dict[str, Any]:
    a = np.asarray(values, dtype=float)
    return {"mean": float(a.mean()), "sd": sample_sd(a), "min": float(a.min()),
            "max": float(a.max()), "runs": [float(v) for v in a]}


def summarize(protocol: Protocol, results: list[dict[str, Any]], wall: float,
              best_of_experiment: dict[str, float]) -> dict[str, Any]:
    results = sorted(results, key=lambda r: r["run"])
    table = {}
    for name, _ in environments(protocol.drift):
        table[name] = {
            "initial": _stats([r["tests"]["initial"][name] for r in results]),
            "learned": _stats([r["tests"]["learned"][name] for r in results]),
            "best_plan_of_experiment": best_of_experiment[name],
            "paper_initial": PAPER[name][0] / 100, "paper_learned": PAPER[name][1] / 100,
            "paper_learned_is": PAPER_LEARNED_FROM[name],
        }
    gens = [g for g, _ in results[0]["curve"]]
    curves = [[s for _, s in r["curve"]] for r in results]
    return {
        "protocol": asdict(protocol),
        "table": table,
        "curve": {"generations": gens, "runs": curves,
                  "mean": list(np.mean(curves, axis=0)), "sd": list(sample_sd(curves, axis=0))},
        "runs": [{k: r[k] for k in ("run", "seed", "best_test", "best_score", "train_seconds")}
                 for r in results],
        "wall_seconds": wall,
    }


def markdown(summary: dict[str, Any]) -> str:
    p = summary["protocol"]
    lines = [
        "# Table 1. Trained with 25 mines; varied testing",
        "",
        f"{p['runs']} runs x {p['generations']} generations, population {p['population']}, "
        f"{p['episodes']} episodes per evaluation; each test {p['test_episodes']} episodes; "
        f"drifting mines at speed {p.get('drift', PAPER_DRIFT):g}. "
        "Mean ± sd (the sample sd, n - 1) over runs; paper in brackets"
        + (" (the paper's after 100 generations)" if p["generations"] != 100 else "")
        + ", beside the figure it stands for: the paper's 96 % is the mean of its runs, its "
        "other learned figures are those of its best plan of the whole experiment "
        "(section 3.1).",
        "",
        "| test environment | before learning (initial rules) | learned with 25-mine "
        "scenarios | best plan of the experiment |",
        "|---|---|---|---|",
    ]
    for name, row in summary["table"].items():
        i, learned = row["initial"], row["learned"]
        paper = f" [{row['paper_learned']:.0%}]"
        beside = row.get("paper_learned_is", PAPER_LEARNED_FROM.get(name, "learned"))
        lines.append(
            f"| {name} | {i['mean']:.0%} ± {i['sd']:.0%} [{row['paper_initial']:.0%}] | "
            f"{learned['mean']:.0%} ± {learned['sd']:.0%}"
            f"{paper if beside == 'learned' else ''} | "
            f"{row['best_plan_of_experiment']:.0%}"
            f"{paper if beside == 'best_plan_of_experiment' else ''} |")
    lines += ["", wall_line(summary), ""]
    return "\n".join(lines)


def run_name(run: int) -> str:
    """Run ``run``'s folder under ``OUT/runs``."""
    return f"run-{run:02d}"


def run_names(protocol: Protocol) -> list[str]:
    """The run folders of the protocol, in order."""
    return [run_name(r) for r in range(protocol.runs)]


def run_files(protocol: Protocol, run: int, result: dict[str, Any]) -> dict[str, str]:
    """A finished run's files besides ``result.json``: its best plan and a ``config.toml``
    from which ``samuel train --config`` makes the same run."""
    cfg = RunConfig("auv", domains.make("auv", mines=25).options, run_settings(protocol, run))
    return {"best.plan": result["best_plan"], "config.toml": dump_config(cfg)}


def run_kept(task: tuple[Protocol, int, bool, str]) -> dict[str, Any]:
    """``run_one``, its files then written in ``OUT/runs/run-NN`` as soon as it ends
    (``samuel.experiments.kept``): a stopped reproduce keeps every finished run."""
    protocol, run, verbose, out = task
    result = run_one((protocol, run, verbose))
    return keep_run(Path(out) / "runs" / run_name(run), "table1", protocol, result,
                    run_files(protocol, run, result))


OUTPUTS = ("best.plan", "learning_curve.png", "table1.json", "table1.md")
"""The files ``reproduce`` writes in OUT, besides each run's folder."""


def reproduce(protocol: Protocol, out: Path, backend: Any = None, verbose: bool = True,
              note: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run the experiment; write table1.md, table1.json, learning_curve.png, best.plan and
    each run's folder (``runs/run-NN``: best.plan, config.toml, result.json), each run's as
    soon as it ends. The finished runs of an earlier reproduce of this protocol into
    ``out`` are taken as they are (``note`` is told how many); ``out`` holding another
    protocol's is refused (``SamuelError``). The backend's workers write the run
    folders: they share this file system (a process pool, threads, a local Dask
    cluster)."""
    from samuel.viz.curves import plot_learning_curve

    start = time.perf_counter()
    out = Path(out)
    names = run_names(protocol)
    with hold_run(out):
        check_folder(out, "table1", protocol)
        clear_temporaries(out, names)
        kept = finished(out, "table1", protocol, names)
        if kept and note is not None:
            note(f"reusing {len(kept)} finished runs from {out}; running "
                 f"{protocol.runs - len(kept)}")
        tasks = [(protocol, r, verbose, str(out)) for r in range(protocol.runs)
                 if run_name(r) not in kept]
        results = list(kept.values()) + (backend.map(run_kept, tasks) if backend is not None
                                         else [run_kept(t) for t in tasks])
        best = champion(results)
        best_tests = {name: success_in(best["best_plan"], options, protocol.test_episodes,
                                       run_seed(protocol.seed, 10_000), k)
                      for k, (name, options) in enumerate(environments(protocol.drift))}
        summary = summarize(protocol, results, time.perf_counter() - start, best_tests)
        summary["reused_runs"] = len(kept)
        domain = domains.make("auv")
        save_plan(parse_plan(best["best_plan"], domain), out / "best.plan", domain)
        # the initial rules' level (the extracted plan at generation 0 already has the
        # strengths of one evaluation, best of the population: ``Learner.extract``)
        initial = summary["table"]["25 mines"]["initial"]["mean"]
        plot_learning_curve(summary["curve"]["generations"], summary["curve"]["runs"],
                            out / "learning_curve.png", initial=initial,
                            title="AUV navigation, 25 mines (Table 1 protocol)",
                            paper=(100, PAPER["25 mines"][1] / 100))
        write_atomic(out / "table1.json", json.dumps(summary, indent=2) + "\n")
        write_atomic(out / "table1.md", markdown(summary))
    return summary
