"""A training run with its outputs: the best plan, a per-generation log and the settings.

``RunWriter`` is an observer: it appends one CSV row per generation as it happens (so a
long run's log is never lost) and rewrites ``best.plan`` atomically whenever the best
tested plan changes.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

from samuel.domains.base import Domain
from samuel.lang.format import save_plan
from samuel.lang.rule import Plan
from samuel.learn.loop import Learner, initial_population
from samuel.learn.settings import LearnSettings

LOG_FIELDS = ("generation", "best_payoff", "mean_payoff", "success_rate", "baseline",
              "mean_rules", "test_success", "test_payoff")


class RunWriter:
    """Writes ``log.csv`` row by row and ``best.plan`` when the best plan changes."""

    def __init__(self, out: Path) -> None:
        self.out = out
        out.mkdir(parents=True, exist_ok=True)
        self._best_id: int | None = None
        with open(out / "log.csv", "w", newline="") as f:
            csv.writer(f).writerow(LOG_FIELDS)

    def on_generation(self, learner: Learner, record: dict[str, Any]) -> None:
        with open(self.out / "log.csv", "a", newline="") as f:
            csv.writer(f).writerow([record.get(k, "") for k in LOG_FIELDS])
        if learner.best_plan is not None and id(learner.best_plan) != self._best_id:
            self._best_id = id(learner.best_plan)
            save_plan(learner.best_plan, self.out / "best.plan", learner.domain)


def write_settings(out: Path, domain: Domain, settings: LearnSettings,
                   extra: dict[str, Any] | None = None) -> None:
    """The resolved settings of a run, as JSON (domain, its options, learning settings)."""
    data = {"domain": domain.name, "options": domain.options, "learn": settings.to_dict()}
    data["learn"]["bid_bias"] = str(settings.bid_bias) if settings.bid_bias == float("inf") \
        else settings.bid_bias
    data.update(extra or {})
    out.mkdir(parents=True, exist_ok=True)
    (out / "settings.json").write_text(json.dumps(data, indent=2) + "\n")


def train(domain: Domain, settings: LearnSettings, seed_plan: Plan | None = None,
          out: Path | None = None, backend: Any = None,
          observers: tuple[Any, ...] = ()) -> Learner:
    """Run the learning module to ``settings.generations``; write outputs to ``out``."""
    obs = list(observers)
    if out is not None:
        write_settings(out, domain, settings)
        obs.insert(0, RunWriter(out))
    learner = Learner(domain, settings, initial_population(domain, settings, seed_plan),
                      backend=backend, observers=obs)
    learner.run()
    if out is not None and learner.best_plan is not None:
        save_plan(learner.best_plan, out / "best.plan", domain)
    return learner
