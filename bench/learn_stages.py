"""What one generation does to a population: the learning measurement of docs/learning.md.

From a run's checkpoint, steps ``--generations`` generations by hand and scores every plan,
strengths frozen, on the same ``--episodes`` episodes of the extraction stream at each
stage: the population as bred, after its training episodes (profit sharing), with the
operators' new rules, the parents selection draws, the children of crossover. First, on
the checkpoint's population, each creative operator on its own: one new rule per plan
(two draws), the change against the plan before it, and SPECIALIZE's new rules (four
draws) by how many sensors the rule they copy names. Training, selection and crossover
are the loop's own (its seeds and generators), so the figures follow from the checkpoint.
Usage: ``python bench/learn_stages.py CHECKPOINT [--episodes 100] [--generations 3]``,
e.g. on ``runs/auv-s69/checkpoint.json`` from ``samuel train auv --seed 69 --workers 1
--out runs/auv-s69``.
"""

from __future__ import annotations

import argparse
import json
from itertools import count

import numpy as np

from samuel.cps.rng import episode_seeds
from samuel.lang.rule import Plan
from samuel.learn.loop import _GA_STREAM, TRAIN_STREAM, Learner
from samuel.learn.operators import CREATIVE, OpContext
from samuel.learn.selection import fitness, sus, update_baseline
from samuel.learn.worker import cps_settings, run_episodes
from samuel.run.checkpoint import learner_from_state

_KEY = 11
"""Which episodes of the extraction stream score the plans (never the loop's own keys)."""


def _scores(lr: Learner, plans: list[Plan], episodes: int) -> np.ndarray:
    return np.array([rate for rate, _ in lr._frozen_scores(plans, episodes, _KEY)])


def generation_stages(lr: Learner, episodes: int) -> dict[str, float]:
    """One generation as ``Learner`` runs it, scored stage by stage; advances ``lr``."""
    s = lr.settings
    bred = _scores(lr, [p.copy() for p in lr.population], episodes)
    results = lr.evaluate_population()
    payoffs = np.array([e.payoff for e in results])
    trained = _scores(lr, lr.population, episodes)
    modified = _scores(lr, [e.child for e in results], episodes)
    lr.baseline = update_baseline(lr.baseline, payoffs, s.baseline_rate, s.baseline_sd)
    fit = fitness(payoffs, lr.baseline)
    # the parents the loop's own generator draws, to score them; then the loop breeds
    parents = sus(fit, s.population, np.random.default_rng([s.seed, _GA_STREAM,
                                                            lr.generation]))
    lr._reproduce(results, fit)
    out = {"generation": lr.generation, "bred": bred.mean(), "trained": trained.mean(),
           "modified": modified.mean(), "parents": modified[parents].mean(),
           "children": _scores(lr, lr.population, episodes).mean(),
           "fitness_vs_frozen": float(np.corrcoef(payoffs, trained)[0, 1])}
    lr.generation += 1
    lr._torn = False
    return out


def _evaluated_copies(lr: Learner, episodes: int):
    """Copies of the population after their training episodes (the loop's seeds), their
    traces, and their frozen scores: what the operators act on."""
    s = lr.settings
    plans = [p.copy() for p in lr.population]
    seeds = np.stack([episode_seeds(s.seed, lr.generation, k, s.episodes, TRAIN_STREAM)
                      for k in range(len(plans))])
    traces = run_episodes(lr.domain, plans, seeds, cps_settings(s), learn=True, record=True)
    return plans, traces, _scores(lr, plans, episodes)


def _new_rule(op, plan: Plan, trace, lr: Learner, draw: int, k: int):
    ctx = OpContext(domain=lr.domain, generation=lr.generation, settings=lr.settings,
                    new_id=count(10**9).__next__)
    return op(plan, trace, np.random.default_rng([99, draw, k]), ctx)


def operator_effects(lr: Learner, episodes: int, draws: int = 2) -> list[dict]:
    """Each creative operator alone: one new rule per plan, against the plan before it."""
    plans, traces, before = _evaluated_copies(lr, episodes)
    rows = []
    for name, op in CREATIVE.items():
        for draw in range(draws):
            kids, index = [], []
            for k, (plan, trace) in enumerate(zip(plans, traces, strict=True)):
                rule = _new_rule(op, plan, trace, lr, draw, k)
                if rule is not None:
                    kids.append(Plan(list(plan.rules) + [rule]))
                    index.append(k)
            change = _scores(lr, kids, episodes) - before[index] if kids else np.zeros(0)
            rows.append({"operator": name, "draw": draw, "made": len(kids),
                         "change": float(change.mean()) if kids else float("nan"),
                         "worse": float(np.mean(change < -0.02)) if kids else float("nan"),
                         "better": float(np.mean(change > 0.02)) if kids else float("nan")})
    return rows


def specialize_by_source(lr: Learner, episodes: int, draws: int = 4) -> list[dict]:
    """SPECIALIZE's new rules grouped by how many sensors the rule it copies names."""
    plans, traces, before = _evaluated_copies(lr, episodes)
    kids, index, named = [], [], []
    for draw in range(draws):
        for k, (plan, trace) in enumerate(zip(plans, traces, strict=True)):
            rule = _new_rule(CREATIVE["specialize"], plan, trace, lr, draw, k)
            if rule is not None:
                source = next(r for r in plan.rules if r.id == rule.parents[0])
                kids.append(Plan(list(plan.rules) + [rule]))
                index.append(k)
                named.append(len(source.conditions))
    change = _scores(lr, kids, episodes) - before[index] if kids else np.zeros(0)
    named_arr = np.array(named, dtype=int)
    rows = []
    for label, lo, hi in (("none", 0, 0), ("one or two", 1, 2), ("three or more", 3, 10**6)):
        m = (named_arr >= lo) & (named_arr <= hi)
        if m.any():
            rows.append({"source names": label, "made": int(m.sum()),
                         "change": float(change[m].mean()),
                         "worse": float(np.mean(change[m] < -0.02)),
                         "better": float(np.mean(change[m] > 0.02))})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--generations", type=int, default=3)
    args = ap.parse_args()
    with open(args.checkpoint, encoding="utf-8") as f:
        lr = learner_from_state(json.load(f))
    for r in operator_effects(lr, args.episodes):
        effect = (f", change {r['change']:+.3f}, worse {r['worse']:.2f}, better "
                  f"{r['better']:.2f}") if r["made"] else " (nothing to score)"
        print(f"{r['operator']:<11} draw {r['draw']}: {r['made']:3d} new rules{effect}")
    for r in specialize_by_source(lr, args.episodes):
        print(f"specialize, source names {r['source names']}: {r['made']} new rules, change "
              f"{r['change']:+.3f}, worse {r['worse']:.2f}, better {r['better']:.2f}")
    for _ in range(args.generations):
        r = generation_stages(lr, args.episodes)
        print(f"generation {r['generation']}: bred {r['bred']:.3f}, trained {r['trained']:.3f}, "
              f"new rules {r['modified']:.3f}, parents {r['parents']:.3f}, children "
              f"{r['children']:.3f}; training payoff against frozen score, r = "
              f"{r['fitness_vs_frozen']:.2f}")

if __name__ == "__main__":
    main()
