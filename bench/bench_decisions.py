"""Decision steps per second of the whole decision loop on one core.

The whole loop: sensing (with the domain's noise), matching, bids, selection, trace
recording, world step and profit-sharing credit, as the learning module runs it
(``evaluate(..., learn=True, record=True)``). Plans of random legal rules, sizes 32 and
128. Usage: ``python bench/bench_decisions.py [--domain reach] [--repeats 5] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from samuel import domains
from samuel.cps.evaluate import evaluate
from samuel.cps.rng import episode_seeds
from samuel.lang.rule import Members, Pattern, Plan, Range, Rule, general_rule
from samuel.lang.sensors import CyclicSensor, LinearSensor, PatternSensor, StructuredSensor


def random_condition(sensor, rng: np.random.Generator):
    if isinstance(sensor, PatternSensor):
        return Pattern("".join(rng.choice(list("01##"), sensor.length)))
    if isinstance(sensor, StructuredSensor):
        return Members((str(rng.choice(sensor.nodes)),))
    names = sensor.value_names()
    i, j = sorted(rng.integers(0, len(names), 2))
    if isinstance(sensor, CyclicSensor):
        i, j = rng.integers(0, len(names), 2)
    if isinstance(sensor, LinearSensor) and names[i] == "INF":
        i = j = len(names) - 2
    return Range(names[int(i)], names[int(j)])


def random_plan(domain, n_rules: int, rng: np.random.Generator) -> Plan:
    rules = [general_rule([c.name for c in domain.controls])]
    for k in range(n_rules - 1):
        conds = {s.name: random_condition(s, rng) for s in domain.sensors if rng.random() < 0.5}
        acts = {c.name: Members((c.settings[int(rng.integers(c.n_settings))],))
                for c in domain.controls}
        rules.append(Rule(conds, acts, id=k + 2))
    for r in rules:
        for st in r.stats.values():
            st.mean = st.strength = float(rng.random())
    return Plan(rules)


def measure(domain, n_rules: int, plans: int, episodes: int, repeats: int) -> dict:
    rng = np.random.default_rng(0)
    population = [random_plan(domain, n_rules, rng) for _ in range(plans)]
    seeds = np.stack([episode_seeds(0, 0, i, episodes) for i in range(plans)])
    evaluate(domain, [p.copy() for p in population[:1]], seeds[:1])  # compile / load cache
    rates = []
    for _ in range(repeats):
        batch = [p.copy() for p in population]
        t = time.perf_counter()
        traces = evaluate(domain, batch, seeds)
        dt = time.perf_counter() - t
        rates.append(sum(int(tr.steps.sum()) for tr in traces) / dt)
    return {"rules": n_rules, "steps_per_second": statistics.median(rates),
            "runs": [round(r) for r in rates]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--domain", default="reach")
    ap.add_argument("--plans", type=int, default=20)
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    domain = domains.make(args.domain)
    results = [measure(domain, n, args.plans, args.episodes, args.repeats) for n in (32, 128)]
    if args.json:
        print(json.dumps({"domain": args.domain, "results": results}))
    else:
        for r in results:
            print(f"{args.domain}: {r['rules']:>3} rules  "
                  f"{r['steps_per_second']:,.0f} decision steps/s (median of {args.repeats})")


if __name__ == "__main__":
    main()
