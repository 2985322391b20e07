"""Paired learning runs: the measurement behind docs/learning.md's settings studies.

``run`` trains one domain on each of ``--seeds`` (the seed is the run's own seed, as in
``samuel train --seed S``) for ``--generations`` generations with the domain's learning
defaults and any ``--learn KEY=VALUE`` learning settings on top; the plan the run extracts
at its last generation (the one its last test scores) is then scored, strengths frozen, on
``--episodes`` fresh episodes (``episode_seeds(424242, 0, 0, N, 3)``, never a run's own)
in each ``--condition`` (domain options; none: the domain's defaults), and so is the plan
the run keeps (``best.plan`` of ``samuel train``), as ``samuel eval --seed 424242`` scores
it (figures named "kept ..."). The runs spread
over ``--workers`` processes; each run is serial, so the figures do not depend on them.
``compare BASE OTHER ...`` pairs result files by seed: the mean difference of each
figure with its standard error (sd of the paired differences over sqrt(seeds)).

Usage, e.g. session twenty-seven's ``specialize_sensors`` study (48 seeds, about 15
minutes on two cores)::

    python bench/paired_runs.py run --seeds 161-208 --out runs/pr/main.json
    python bench/paired_runs.py run --seeds 161-208 --learn specialize_sensors=0.05 \\
        --out runs/pr/ss005.json
    python bench/paired_runs.py compare runs/pr/main.json runs/pr/ss005.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from samuel import domains
from samuel.cps.evaluate import evaluate
from samuel.cps.rng import episode_seeds
from samuel.errors import SamuelError
from samuel.lang.format import format_plan
from samuel.lang.parse import load_plan, parse_plan
from samuel.learn.loop import Learner, initial_population
from samuel.learn.settings import LearnSettings

SCORE_SEED = 424242
"""The scoring episodes' run seed (``samuel eval --seed 424242`` in docs/learning.md)."""
SCORE_STREAM = 3
"""The extracted plan's scoring stream (session twenty-seven's generation-50 study)."""
EVAL_STREAM = 9
"""``samuel eval``'s stream: the kept plan scores as ``samuel eval --seed 424242`` would."""


def seed_list(text: str) -> list[int]:
    """``161-168,170`` -> [161, ..., 168, 170]; anything else is a usage error."""
    out: list[int] = []
    for part in text.split(","):
        lo, dash, hi = part.partition("-")
        try:
            first, last = int(lo), int(hi if dash else lo)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected seeds like 161-168,170, got {text!r}"
                                             ) from None
        if first < 0 or last < first:
            raise argparse.ArgumentTypeError(f"seed range {part!r} is empty or negative")
        out += list(range(first, last + 1))
    if len(set(out)) != len(out):
        raise argparse.ArgumentTypeError(f"a seed appears twice in {text!r}")
    return out


def usage_error(message: str) -> NoReturn:
    """One line on stderr and exit status 2, as the samuel CLI does for bad input."""
    print(message, file=sys.stderr)
    raise SystemExit(2)


def parse_value(text: str) -> Any:
    """A number, true/false or a string, as JSON reads it."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def key_values(pairs: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            usage_error(f"paired_runs: error: expected KEY=VALUE, got {pair!r}")
        out[key] = parse_value(value)
    return out


def check_run(a: argparse.Namespace, conditions: list[dict[str, Any]]) -> None:
    """Every setting and option a run will use, built once here: a bad one is one line
    and exit status 2 before any worker starts, not a traceback from inside one."""
    def fail(message: str) -> None:
        usage_error(f"paired_runs run: error: {message}")

    learn = key_values(a.learn)
    for key in ("seed", "generations"):
        if key in learn:
            fail(f"--learn {key}=... is set by --{key}s" if key == "seed"
                 else f"--learn {key}=... is set by --{key}")
    try:
        domain = domains.make(a.domain, **key_values(a.option))
        for c in conditions:
            domains.make(a.domain, **c)
        settings = LearnSettings.for_domain(domain, generations=a.generations, seed=0,
                                            **learn)
    except (SamuelError, TypeError, ValueError) as e:
        fail(str(e))
    if settings.test_episodes == 0:
        fail("--learn test_episodes=0: the runs must test, or no plan is extracted")


def score(name: str, options: dict[str, Any], plan_text: str, episodes: int,
          stream: int = SCORE_STREAM) -> float:
    """Success rate of a plan (strengths frozen) on the scoring episodes."""
    domain = domains.make(name, **options)
    plan = parse_plan(plan_text, domain)
    seeds = episode_seeds(SCORE_SEED, 0, 0, episodes, stream)[None]
    return evaluate(domain, [plan], seeds, learn=False, record=False)[0].success_rate()


def run_one(task: tuple[str, int, int, dict, dict, list[dict], int, bool]) -> dict[str, Any]:
    """One run: train ``generations`` generations, score its last extracted plan."""
    name, seed, generations, settings_over, train_options, conditions, episodes, seeded = task
    domain = domains.make(name, **train_options)
    settings = LearnSettings.for_domain(domain, generations=generations, seed=seed,
                                        **settings_over)
    start_plan = None
    if seeded and domain.initial_plan_path() is not None:
        start_plan = load_plan(domain.initial_plan_path(), domain,
                               initial_mean=domain.initial_mean())
    learner = Learner(domain, settings, initial_population(domain, settings, start_plan))
    extracted: list[Any] = []
    extract = learner.extract
    learner.extract = lambda payoffs: extracted.append(extract(payoffs)) or extracted[-1]
    start = time.perf_counter()
    learner.run()
    seconds = time.perf_counter() - start
    plan = format_plan(extracted[-1], domain)
    curve = [(r["generation"], r["test_success"]) for r in learner.history
             if "test_success" in r]
    kept = format_plan(learner.best_plan, domain)
    scores = {}
    for c in conditions:
        key = json.dumps(c, sort_keys=True)
        scores[key] = score(name, c, plan, episodes)
        scores["kept " + key] = score(name, c, kept, episodes, EVAL_STREAM)
    return {"seed": seed, "curve": curve, "scores": scores, "seconds": seconds,
            "plan": plan, "kept_plan": kept}


def cmd_run(a: argparse.Namespace) -> None:
    conditions = [key_values(c.split(",")) if c else {} for c in (a.condition or [""])]
    check_run(a, conditions)
    tasks = [(a.domain, s, a.generations, key_values(a.learn), key_values(a.option),
              conditions, a.episodes, not a.unseeded) for s in a.seeds]
    start = time.perf_counter()
    with ProcessPoolExecutor(a.workers) as pool:
        results = []
        for r in pool.map(run_one, tasks):
            results.append(r)
            print(f"seed {r['seed']}: " + "  ".join(f"{k} {v:.3f}"
                                                    for k, v in r["scores"].items())
                  + f"  ({r['seconds']:.0f} s)", flush=True)
    out = {"domain": a.domain, "generations": a.generations, "set": key_values(a.learn),
           "option": key_values(a.option), "conditions": conditions,
           "seeded": not a.unseeded, "episodes": a.episodes, "results": results,
           "wall_seconds": time.perf_counter() - start}
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(out, indent=1))
    for key in results[0]["scores"]:
        v = np.array([r["scores"][key] for r in results])
        print(f"{key}: mean {v.mean():.3f}, sd over runs {v.std(ddof=1) if len(v) > 1 else 0:.3f}")


SETUP = ("domain", "generations", "option", "seeded", "episodes")
"""What two result files must share for their pairs to mean what ``compare`` says."""


def read_results(path: str) -> dict[str, Any]:
    """A result file of ``run``; a missing or foreign one is one line and exit 2."""
    try:
        data = json.loads(Path(path).read_text())
        if not isinstance(data, dict) or not isinstance(data.get("results"), list):
            raise ValueError("no 'results' list")
        return data
    except (OSError, ValueError) as e:
        usage_error(f"paired_runs compare: error: {path} is not a result file of "
                    f"'paired_runs.py run' ({e})")


def figures(data: dict[str, Any], path: str = "") -> dict[int, dict[str, float]]:
    """Per seed: each scored condition and the mean of the run's own tests after gen 0."""
    out = {}
    try:
        for r in data["results"]:
            f = {k: float(v) for k, v in r["scores"].items()}
            f["own tests"] = float(np.mean([s for g, s in r["curve"] if g > 0]))
            f["last own test"] = float(r["curve"][-1][1])
            out[int(r["seed"])] = f
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as e:
        why = f"a run without {e}" if isinstance(e, KeyError) else str(e)
        usage_error(f"paired_runs compare: error: {path} is not a result file of "
                    f"'paired_runs.py run' ({why})")
    return out


def cmd_compare(a: argparse.Namespace) -> None:
    base_data = read_results(a.base)
    base = figures(base_data, a.base)
    for other in a.others:
        other_data = read_results(other)
        cand = figures(other_data, other)
        seeds = sorted(set(base) & set(cand))
        if not seeds:
            usage_error(f"paired_runs compare: error: {other} and {a.base} have no seed "
                        "in common")
        print(f"{other} against {a.base}, {len(seeds)} seeds in common")
        for key in SETUP:  # files written before a key was saved do not have it
            if key in base_data and key in other_data and base_data[key] != other_data[key]:
                print(f"  note: {key} differs: {base_data[key]!r} -> {other_data[key]!r}")
        keys = [k for k in base[seeds[0]] if k in cand[seeds[0]]]
        for side, fig, name in ((a.base, base, "base"), (other, cand, "other")):
            alone = [k for k in fig[seeds[0]] if k not in keys]
            if alone:
                print(f"  note: only in the {name} file {side}: {', '.join(alone)}")
        for key in keys:
            b = np.array([base[s][key] for s in seeds])
            c = np.array([cand[s][key] for s in seeds])
            d = c - b
            se = d.std(ddof=1) / np.sqrt(len(d)) if len(d) > 1 else float("nan")
            print(f"  {key}: {b.mean():.3f} -> {c.mean():.3f}, {d.mean():+.3f} ± {se:.3f}")


def positive(text: str) -> int:
    """An argparse type: a whole number of at least 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a number >= 1, got {value}")
    return value


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="train and score one setting on many seeds")
    r.add_argument("--domain", default="auv")
    r.add_argument("--seeds", type=seed_list, default="161-168",
                   help="e.g. 161-208 or 151,153")
    r.add_argument("--generations", type=positive, default=50)
    r.add_argument("--learn", "--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a learning setting (a LearnSettings field, as a config file's "
                        "[learn] table), repeatable; not a domain option as in "
                        "'samuel train --set': those are --option")
    r.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help="a domain option for training, repeatable")
    r.add_argument("--condition", action="append", metavar="K=V[,K=V]",
                   help="domain options to score in, repeatable ('' = defaults)")
    r.add_argument("--episodes", type=positive, default=1000)
    r.add_argument("--unseeded", action="store_true", help="start from the general rule")
    r.add_argument("--workers", type=positive, default=2)
    r.add_argument("--out", required=True)
    c = sub.add_parser("compare", help="paired differences by seed")
    c.add_argument("base")
    c.add_argument("others", nargs="+")
    a = ap.parse_args()
    (cmd_run if a.cmd == "run" else cmd_compare)(a)


if __name__ == "__main__":
    main()
