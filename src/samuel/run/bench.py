"""``samuel bench``: how fast the engine runs, measured side by side in one process.

Figures (keys of ``--json``; README "Benchmarks" documents them):

- ``decision_steps_per_second``: {rules: median steps/s} of the whole decision loop on one
  core (sensing with noise, matching, bids, selection, trace, world step, credit) for
  plans of 32 and 128 random legal rules, compiling the plans included; with
  ``kernel_median`` (the compiled loop alone) and ``setup_share`` beside it;
- ``bare_loop``: steps/s of a bare numba loop with nothing of samuel in it, the issue's
  yardstick (``samuel.run.bareloop``), timed just before the decision loop so both meet
  the machine at the same hour; each decision-loop entry gives ``of_bare_loop``, its
  median over the bare loop's;
- ``generations_per_second``: {workers: median generations/s} of the learning loop at
  population 100 x 20 episodes, timed after 20 untimed generations (the plans' size then:
  ``mean_rules``); ``speedup_2_workers``: the median over rounds of (1 worker time / 2
  workers time) for the same generation run both ways back to back, on the pool of
  processes (the default backend), and ``speedup_2_threads``, the same on 2 threads
  (``speedup_rounds``);
- ``speedup_protocol`` (AUV): the main job's speed-up, ``samuel reproduce table1`` on a
  small protocol with 1 worker over 2 (``protocol_speedup``): there whole runs go to the
  workers, and a generation's barrier is each run's own;
- ``peak_memory_mb``: peak resident memory of this process and of its worker processes;
- ``compile_seconds``: {cold, warm}: a fresh process evaluating one plan, with empty
  numba caches and then with the caches it left;
- ``eval_seconds``: ``samuel eval DOMAIN <initial plan> --episodes 100`` end to end with a
  warm cache;
- ``machine``: a fixed pure-Python loop timed alone and two at once, in fresh processes:
  the machine's speed at the hour of the bench (on this project's shared 2-core machine
  the same code ran 1.6 to 1.9 times slower from one hour to the next) and how much of a
  second core it gave (``two_cores``), which bounds ``speedup_2_workers``.
"""

from __future__ import annotations

import gc
import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import psutil

from samuel import domains
from samuel.cps.evaluate import evaluate
from samuel.cps.rng import episode_seeds
from samuel.lang.rule import Members, Pattern, Plan, Range, Rule, general_rule
from samuel.lang.sensors import CyclicSensor, LinearSensor, PatternSensor, StructuredSensor
from samuel.run.bareloop import bare_rate


def random_condition(sensor, rng: np.random.Generator):
    """A random legal condition for a sensor (for benchmarks and stress tests)."""
    if isinstance(sensor, PatternSensor):
        return Pattern("".join(rng.choice(list("01##"), sensor.length)))
    if isinstance(sensor, StructuredSensor):
        return Members((str(rng.choice(sensor.nodes)),))
    names = sensor.value_names()
    if isinstance(sensor, CyclicSensor):
        i, j = rng.integers(0, len(names), 2)
        return Range(names[int(i)], names[int(j)])
    grid = len(sensor.values)
    i, j = sorted(int(x) for x in rng.integers(0, grid, 2))
    hi = "INF" if isinstance(sensor, LinearSensor) and sensor.none_value and \
        rng.random() < 0.3 else names[j]
    return Range(names[i], hi)


def random_plan(domain, n_rules: int, rng: np.random.Generator) -> Plan:
    """The general rule plus ``n_rules - 1`` random rules with random strengths."""
    rules = [general_rule([c.name for c in domain.controls], domain.initial_mean())]
    for k in range(n_rules - 1):
        conds = {s.name: random_condition(s, rng) for s in domain.sensors if rng.random() < 0.4}
        acts = {c.name: Members((c.settings[int(rng.integers(c.n_settings))],))
                for c in domain.controls}
        rules.append(Rule(conds, acts, id=k + 2))
    lo, hi = domain.payoff_range
    for r in rules:
        for st in r.stats.values():
            st.mean = st.strength = float(lo + (hi - lo) * rng.random())
    return Plan(rules)


def decision_rate(domain, n_rules: int, plans: int = 20, episodes: int = 20,
                  repeats: int = 5) -> dict[str, Any]:
    """Median decision steps per second of ``evaluate(learn=True, record=True)``.

    ``median``: the whole call, plans compiled and statistics written back included, as
    the learning loop runs it (a plan's 20 episodes per compilation). ``kernel_median``:
    the compiled episode loop alone; ``setup_share``: the share of the call spent on
    compiling plans, allocating step logs and writing statistics back."""
    rng = np.random.default_rng(n_rules)
    population = [random_plan(domain, n_rules, rng) for _ in range(plans)]
    seeds = np.stack([episode_seeds(0, 0, i, episodes) for i in range(plans)])
    evaluate(domain, [population[0].copy()], seeds[:1])  # load the kernel
    rates, kernel, setup = [], [], []
    for _ in range(repeats):
        batch = [p.copy() for p in population]
        phases: dict[str, float] = {}
        t = time.perf_counter()
        traces = evaluate(domain, batch, seeds, timings=phases)
        dt = time.perf_counter() - t
        steps = sum(int(tr.steps.sum()) for tr in traces)
        rates.append(steps / dt)
        if "kernel" in phases:  # a compiled domain (a Python one has no separate kernel)
            kernel.append(steps / phases["kernel"])
            setup.append((phases["setup"] + phases["write_back"]) / dt)
    return {"median": statistics.median(rates), "runs": [round(r) for r in rates],
            "mean_episode_steps": float(np.mean([tr.steps.mean() for tr in traces])),
            "kernel_median": statistics.median(kernel) if kernel else None,
            "setup_share": statistics.median(setup) if setup else None}


def _seeded_learner(domain_name: str, population: int, episodes: int, generations: int,
                    backend: Any = None, options: dict[str, Any] | None = None):
    """A learning run seeded with the domain's rules (if it ships any), no tests."""
    from samuel.lang.parse import load_plan
    from samuel.learn.loop import Learner, initial_population
    from samuel.learn.settings import LearnSettings

    domain = domains.make(domain_name, **(options or {}))
    path = domain.initial_plan_path()
    seed_plan = load_plan(path, domain, initial_mean=domain.initial_mean()) if path else None
    settings = LearnSettings.for_domain(domain, population=population, episodes=episodes,
                                        generations=generations, test_episodes=0, seed=1)
    return Learner(domain, settings, initial_population(domain, settings, seed_plan),
                   backend=backend)


def generation_rate(domain_name: str, workers: int, generations: int = 4,
                    population: int = 100, episodes: int = 20,
                    warmup: int = 20, options: dict[str, Any] | None = None) -> dict[str, Any]:
    """Median generations per second of the learning loop, seeded with the domain's rules.

    The first ``warmup`` generations are not timed: by then the plans have grown to the
    size they have for most of a run (``mean_rules`` in the result), where the operators
    and the evaluation cost what they do in the paper's protocol.
    """
    from samuel.run.backends import make_backend

    backend = make_backend(workers)
    try:
        learner = _seeded_learner(domain_name, population, episodes,
                                  warmup + generations + 1, backend, options)
        for _ in range(max(warmup, 1)):  # start the workers, load kernels, grow the plans
            learner.step()
        times = []
        for _ in range(generations):
            t = time.perf_counter()
            learner.step()
            times.append(time.perf_counter() - t)
    finally:
        backend.close()
    return {"median": 1.0 / statistics.median(times), "seconds": [round(x, 3) for x in times],
            "mean_rules": float(np.mean([len(p) for p in learner.population]))}


def paired_speedup(domain_name: str, rounds: int = 12, population: int = 100,
                   episodes: int = 20, warmup: int = 20,
                   options: dict[str, Any] | None = None) -> dict[str, Any]:
    """Time of a generation with 1 worker over its time with 2, on the same population:
    on the pool of processes (the default backend, ``median``) and on threads
    (``threads_median``).

    Beside the times, the CPU seconds each way: ``cpu_1`` (the serial generation),
    ``cpu_2_main`` and ``cpu_2_workers`` (the pool's generation: this process, its two
    workers), ``cpu_threads`` (the threaded generation, all of this process's threads),
    and ``cpu_bound``, the median of 2 x ``cpu_1`` / (main + workers): the speed-up two
    fully used cores would give for the CPU the pool spends (pickling plans both ways,
    writing statistics back, the workers' share of a generation run as eight tasks
    instead of one), which the measured ratio can approach but not pass; ``cpu_bound_threads``
    the same for the threads, 2 x ``cpu_1`` / ``cpu_threads`` (the same work costs more CPU
    on two threads than on one: 3.7 to 9 % in paired rounds on 2026-12-18).

    After ``warmup`` generations, each round copies the learner three times and runs the
    same next generation serially, on a pool of 2 and on 2 threads, back to back, so the
    machine's drift hits all alike; the results are the medians of the rounds' ratios (the
    copies end with the same population: results never depend on the backend). The copies
    share the domain, as a run has one: a copied domain would make the serial copy rebuild
    this process's per-rule memos (keyed by the domain) every round, while the workers
    keep theirs. Each timed generation starts after a full collection. The bench's own
    work (its other parts, the deep copies) leaves this process a heap a run does not
    have; the full collection it set off when a timed generation ended (0.3 to 0.4 s)
    fell in one round of most runs and made its ratio about 1.0, or doubled it (a
    40-generation ``samuel train`` has one full collection, of 0.02 to 0.04 s).
    """
    import copy

    from samuel.run.backends import PoolBackend, ThreadBackend

    learner = _seeded_learner(domain_name, population, episodes, warmup + 2 * rounds + 4,
                              options=options)
    for _ in range(warmup):
        learner.step()
    pool, threads = PoolBackend(2), ThreadBackend(2)
    try:
        shared = {id(learner.domain): learner.domain}
        warm = copy.deepcopy(learner, dict(shared))
        warm.backend = pool
        warm.step()  # start the workers, load their kernels
        workers = [psutil.Process(pid) for pid in pool.worker_pids()]
        times: dict[str, list[float]] = {"serial": [], "pool": [], "threads": []}
        cpu: dict[str, list[tuple[float, float]]] = {k: [] for k in times}
        for _ in range(rounds):
            for kind, backend in (("serial", None), ("pool", pool), ("threads", threads)):
                run = copy.deepcopy(learner, dict(shared))
                run.backend = backend
                gc.collect()  # the copies' garbage is the bench's, not the run's
                spent = _cpu_seconds(workers)
                t = time.perf_counter()
                run.step()
                times[kind].append(time.perf_counter() - t)
                cpu[kind].append(tuple(b - a for a, b in zip(spent, _cpu_seconds(workers),
                                                             strict=True)))
            learner.step()
        peaks = [m for m in (_peak_rss_mb(w.pid) for w in workers) if m is not None]
        workers_peak = max(peaks, default=None)  # None: not Linux, or the workers died
    finally:
        pool.close()
        threads.close()
    serial = times["serial"]
    ratios = [a / b for a, b in zip(serial, times["pool"], strict=True)]
    by_threads = [a / b for a, b in zip(serial, times["threads"], strict=True)]
    one_cpu = [c[0] for c in cpu["serial"]]
    main_cpu, workers_cpu = [c[0] for c in cpu["pool"]], [c[1] for c in cpu["pool"]]
    threads_cpu = [c[0] for c in cpu["threads"]]
    return {"median": statistics.median(ratios), "runs": [round(r, 3) for r in ratios],
            "seconds_1": [round(x, 3) for x in serial],
            "seconds_2": [round(x, 3) for x in times["pool"]],
            "threads_median": statistics.median(by_threads),
            "runs_threads": [round(r, 3) for r in by_threads],
            "seconds_threads": [round(x, 3) for x in times["threads"]],
            "cpu_1": one_cpu, "cpu_2_main": main_cpu, "cpu_2_workers": workers_cpu,
            "cpu_threads": threads_cpu,
            "cpu_bound": statistics.median(
                2.0 * a / (b + c) for a, b, c in zip(one_cpu, main_cpu, workers_cpu,
                                                     strict=True)),
            "cpu_bound_threads": statistics.median(
                2.0 * a / b for a, b in zip(one_cpu, threads_cpu, strict=True)),
            "workers_peak_mb": workers_peak}


def protocol_speedup(rounds: int = 3, runs: int = 10, generations: int = 10,
                     population: int = 100, episodes: int = 20) -> dict[str, Any]:
    """Time of the main job, ``samuel reproduce table1`` (``reproduce``, on a small
    protocol), with 1 worker over its time on a pool of 2: there the runs, not the plans of
    one generation, go to the workers, one run a task. Ten runs, as Table 1 has: with
    fewer, runs that grow apart split unevenly over the two workers
    (``bench/bench_protocol.py`` with 4 runs of 40 generations: 1.57 and 1.69).

    Each round runs the same protocol serially and on the pool (workers started and their
    kernels loaded beforehand, as a long job's are after its first seconds), back to back,
    the order swapped every round so the machine's drift hits both alike; ``median`` is the
    median of the rounds' ratios. ``same_results``: every run's best plan the same both
    ways (results never depend on the number of workers). AUV only (Table 1's domain).
    """
    from samuel.experiments.table1 import Protocol, reproduce
    from samuel.run.backends import PoolBackend

    protocol = Protocol(runs=runs, generations=generations, population=population,
                        episodes=episodes)
    warm = Protocol(runs=2, generations=1, population=4, episodes=2, test_interval=1,
                    test_episodes=2)
    times: dict[str, list[float]] = {"serial": [], "pool": []}
    plans: dict[str, list[str]] = {"serial": [], "pool": []}
    pool = PoolBackend(2)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            reproduce(warm, Path(tmp, "warm"), backend=pool, verbose=False)
            for k in range(rounds):
                order = [("serial", None), ("pool", pool)]
                for kind, backend in order if k % 2 == 0 else order[::-1]:
                    out = Path(tmp, f"{kind}{k}")
                    gc.collect()
                    t = time.perf_counter()
                    reproduce(protocol, out, backend=backend, verbose=False)
                    times[kind].append(time.perf_counter() - t)
                    plans[kind] += [(d / "best.plan").read_text()
                                    for d in sorted((out / "runs").iterdir())]
    finally:
        pool.close()
    ratios = [a / b for a, b in zip(times["serial"], times["pool"], strict=True)]
    return {"median": statistics.median(ratios), "runs": [round(r, 3) for r in ratios],
            "seconds_1": [round(x, 2) for x in times["serial"]],
            "seconds_2": [round(x, 2) for x in times["pool"]],
            "protocol": {"runs": runs, "generations": generations, "population": population,
                         "episodes": episodes},
            "same_results": plans["serial"] == plans["pool"]}


def _cpu_seconds(workers: list) -> tuple[float, float]:
    """CPU seconds (user + system) used so far by this process and by ``workers``."""
    own = time.process_time()
    try:
        theirs = sum(sum(p.cpu_times()[:2]) for p in workers)
    except psutil.Error:  # a worker gone: no figure rather than a wrong one
        theirs = math.nan
    return own, theirs


def _fresh_process(code: str, env: dict[str, str]) -> float:
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, env=env,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - t


def compile_times(domain_name: str, options: dict[str, Any] | None = None) -> dict[str, float]:
    """Seconds for a new process to evaluate one plan: empty caches, then warm ones."""
    code = ("import numpy as np; from samuel import domains; "
            "from samuel.cps.evaluate import evaluate; from samuel.lang.rule import Plan, "
            f"general_rule; d = domains.make({domain_name!r}, **{dict(options or {})!r}); "
            "evaluate(d, [Plan([general_rule([c.name for c in d.controls])])], "
            "np.arange(1, 3, dtype=np.uint64)[None])")
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "SAMUEL_CACHE_DIR": tmp, "NUMBA_CACHE_DIR": tmp}
        cold = _fresh_process(code, env)
        warm = _fresh_process(code, env)
    return {"cold": cold, "warm": warm}


def eval_seconds(domain_name: str, options: dict[str, Any] | None = None) -> float | None:
    """Wall time of ``samuel eval DOMAIN <its initial plan> --episodes 100`` (warm cache)."""
    domain = domains.make(domain_name, **(options or {}))
    path = domain.initial_plan_path()
    if path is None:
        return None
    cmd = [sys.executable, "-m", "samuel.cli", "eval", domain_name, str(path),
           "--episodes", "100", "--json",
           *(f"--set={k}={v}" for k, v in (options or {}).items())]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)  # warm the cache
    t = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t


_GAUGE = ("import time\nt = time.perf_counter()\nx = 0\nfor i in range({n}): x += i\n"
          "print(time.perf_counter() - t)")


def machine_gauge(loops: int = 3_000_000) -> dict[str, Any]:
    """Seconds of ``loops`` additions in a Python loop, in one fresh process and then in
    two at once; ``two_cores`` = 2 x alone / the slower of the two (2.0: both cores free)."""
    def run(n: int) -> list[float]:
        procs = [subprocess.Popen([sys.executable, "-c", _GAUGE.format(n=loops)],
                                  stdout=subprocess.PIPE, text=True) for _ in range(n)]
        return [float(p.communicate()[0]) for p in procs]

    alone = run(1)[0]
    pair = run(2)
    return {"loops": loops, "alone": alone, "two_at_once": pair,
            "two_cores": 2.0 * alone / max(pair)}


def _peak_rss_mb(pid: int) -> float | None:
    """A live process's own peak resident memory (Linux ``VmHWM``; None elsewhere)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return None


def peak_memory_mb() -> dict[str, float]:
    """``self``: this process's peak resident memory; ``largest_child``: the largest
    finished child's, as ``getrusage`` gives it, which on Linux is never below this
    process's size when the child was started (the peak survives fork and exec), so it is
    no worker's own figure: ``run_bench`` adds ``largest_worker``, the pool workers' own."""
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    return {"self": own, "largest_child": children}


def run_bench(domain_name: str = "auv", quick: bool = False,
              options: dict[str, Any] | None = None) -> dict[str, Any]:
    """Every figure, measured side by side in this run (``options``: the domain's)."""
    domain = domains.make(domain_name, **(options or {}))
    repeats = 3 if quick else 5
    out: dict[str, Any] = {"domain": domain_name, "options": domain.options,
                           "cpu_count": os.cpu_count(),
                           "machine": machine_gauge(1_000_000 if quick else 3_000_000)}
    out["bare_loop"] = bare_rate(episodes=500 if quick else 2000, repeats=repeats)
    out["decision_steps_per_second"] = {
        str(n): decision_rate(domain, n, repeats=repeats) for n in (32, 128)}
    for r in out["decision_steps_per_second"].values():
        r["of_bare_loop"] = r["median"] / out["bare_loop"]["median"]
    gens, warmup = (2, 3) if quick else (4, 20)
    rates = {str(w): generation_rate(domain_name, w, generations=gens, warmup=warmup,
                                     options=options)
             for w in (1, 2)}
    out["generations_per_second"] = rates
    paired = paired_speedup(domain_name, rounds=2 if quick else 12, warmup=warmup,
                            options=options)
    out["speedup_2_workers"] = paired["median"]
    out["speedup_2_threads"] = paired["threads_median"]
    out["speedup_rounds"] = paired
    if domain_name == "auv":
        out["speedup_protocol"] = (protocol_speedup(rounds=1, runs=2, generations=2,
                                                    population=20, episodes=5)
                                   if quick else protocol_speedup())
    out["compile_seconds"] = compile_times(domain_name, options)
    out["eval_seconds"] = eval_seconds(domain_name, options)
    out["peak_memory_mb"] = peak_memory_mb()
    out["peak_memory_mb"]["largest_worker"] = paired["workers_peak_mb"]
    return out


def _bound_text(bound: float, who: str) -> str:
    """What two full cores would give for the CPU spent; above 2, the parallel generation
    spent less CPU than the serial one (warm per-worker memos, noise), and 2 is the bound."""
    if not math.isfinite(bound):  # a worker's CPU clock was lost (it died)
        return "no bound (the workers' CPU time could not be read)"
    if bound <= 2.0:
        return f"two full cores would give {bound:.2f}"
    return (f"two full cores would give 2.00 ({who} spent {2.0 / bound:.0%} of the serial "
            "CPU)")


def format_bench(result: dict[str, Any]) -> str:
    g = result["machine"]
    lines = [f"domain {result['domain']} {result['options']}",
             f"machine: {g['loops']:,} Python additions in {g['alone']:.2f} s alone; two "
             f"at once give {g['two_cores']:.2f} cores' worth"]
    b = result.get("bare_loop")
    if b is not None:
        lines.append(f"bare compiled loop ({b['rules']} rules on 13 sensors, 7 sonar cells among "
                     f"25 mines; no samuel): {b['median']:,.0f} steps/s on one core")
    for n, r in result["decision_steps_per_second"].items():
        line = (f"decision loop, {n:>3} rules: {r['median']:>12,.0f} steps/s on one core "
                f"(episodes average {r['mean_episode_steps']:.0f} steps")
        if r.get("of_bare_loop") is not None:
            line += f"; {r['of_bare_loop']:.0%} of the bare loop's"
        if r.get("kernel_median") is not None:
            line += (f"; the compiled loop alone {r['kernel_median']:,.0f}, compiling the "
                     f"plans and writing back {r['setup_share']:.0%} of the time")
        lines.append(line + ")")
    for w, r in result["generations_per_second"].items():
        lines.append(f"learning loop, {w} worker{'s' if w != '1' else ''}: "
                     f"{r['median']:.3f} generations/s (population 100 x 20 episodes, "
                     f"{r['mean_rules']:.0f} rules a plan)")
    lines.append(f"speed-up of 2 workers over 1: {result['speedup_2_workers']:.2f} on the "
                 f"pool of processes (the default), {result['speedup_2_threads']:.2f} on "
                 f"threads (--backend threads)")
    r = result["speedup_rounds"]
    if r.get("cpu_bound") is not None:
        lines.append(f"  CPU seconds a generation: serial {statistics.median(r['cpu_1']):.2f}; "
                     f"on the pool {statistics.median(r['cpu_2_main']):.2f} here and "
                     f"{statistics.median(r['cpu_2_workers']):.2f} in the workers: "
                     + _bound_text(r["cpu_bound"], "the pool"))
    if r.get("cpu_bound_threads") is not None:
        lines.append(f"  on threads {statistics.median(r['cpu_threads']):.2f}: "
                     + _bound_text(r["cpu_bound_threads"], "the threads"))
    p = result.get("speedup_protocol")
    if p is not None:
        q = p["protocol"]
        lines.append(f"speed-up of 2 workers over 1 for the main job (samuel reproduce table1, "
                     f"{q['runs']} runs x {q['generations']} generations, population "
                     f"{q['population']} x {q['episodes']} episodes): {p['median']:.2f} "
                     f"({statistics.median(p['seconds_1']):.1f} s against "
                     f"{statistics.median(p['seconds_2']):.1f} s; the same plans both ways: "
                     f"{'yes' if p['same_results'] else 'NO'})")
    c = result["compile_seconds"]
    lines.append(f"start-up with compile: cold {c['cold']:.1f} s, warm cache {c['warm']:.1f} s")
    if result["eval_seconds"] is not None:
        lines.append(f"samuel eval, 100 episodes, warm: {result['eval_seconds']:.2f} s")
    m = result["peak_memory_mb"]
    worker = m.get("largest_worker")
    lines.append(f"peak memory: {m['self']:.0f} MB (this process)"
                 + (f", {worker:.0f} MB (the largest pool worker's own)"
                    if worker is not None else ""))
    return "\n".join(lines)
