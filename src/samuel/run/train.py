"""A training run with its outputs: the best plan, a per-generation log and the settings.

``RunWriter`` is an observer: it appends one CSV row per generation as it happens (so a
long run's log is never lost) and rewrites ``best.plan`` atomically whenever the best
tested plan changes. ``Checkpointer`` (``samuel.run.checkpoint``) saves the whole state
after every generation, so ``resume`` can continue a stopped or killed run exactly.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from samuel.domains.base import Domain
from samuel.errors import SamuelError, span
from samuel.lang.format import save_plan
from samuel.lang.rule import Plan
from samuel.learn.loop import Learner, initial_population
from samuel.learn.settings import LearnSettings
from samuel.run.checkpoint import FILENAME as CHECKPOINT
from samuel.run.checkpoint import Checkpointer, load_checkpoint, write_atomic
from samuel.run.config import (
    RunConfig,
    differences,
    differences_text,
    read_config,
    write_config,
)
from samuel.run.config import resolve as resolve_config
from samuel.run.lock import hold_existing_run, hold_run

LOG_FIELDS = ("generation", "best_payoff", "mean_payoff", "success_rate", "baseline",
              "mean_rules", "test_success", "test_payoff", "test_return")
"""``log.csv``'s columns; ``test_return`` (the tested plan's mean return in the
environment's own units) is filled for Gymnasium domains only."""

LOG_DIGITS = 12
"""Significant digits of ``log.csv``'s numbers: enough for any figure a reader compares,
and no float noise (0.125, not 0.12499999999999999). The exact values live in the
checkpoint, which resumes from them; the log is for reading and plotting."""


def log_row(record: dict[str, Any]) -> list[Any]:
    """One ``log.csv`` row: ``record``'s fields in ``LOG_FIELDS`` order, floats rounded to
    ``LOG_DIGITS`` significant digits, a missing field blank."""
    return [format(v, f".{LOG_DIGITS}g") if isinstance(v, float) else v
            for v in (record.get(k, "") for k in LOG_FIELDS)]


class RunWriter:
    """Writes ``log.csv`` row by row and ``best.plan`` when the best plan changes."""

    read_only = True  # writes files, changes nothing (``samuel.learn.loop.Observer``)

    def __init__(self, out: Path, history: list[dict[str, Any]] | None = None) -> None:
        """Start ``log.csv``; with ``history`` (a resumed run), rewrite it from the records
        so far, so the log matches the checkpoint whatever was appended after it."""
        self.out = out
        out.mkdir(parents=True, exist_ok=True)
        self._best_id: int | None = None
        buf = io.StringIO(newline="")
        writer = csv.writer(buf)
        writer.writerow(LOG_FIELDS)
        for record in history or ():
            writer.writerow(log_row(record))
        write_atomic(out / "log.csv", buf.getvalue())

    def on_generation(self, learner: Learner, record: dict[str, Any]) -> None:
        with open(self.out / "log.csv", "a", newline="") as f:
            csv.writer(f).writerow(log_row(record))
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


SEED_PLAN = "init_rules.plan"
"""Where ``train`` keeps the plan a run from Python was seeded with (its config.toml's
``init_rules``), so that ``samuel train --config`` makes the same run."""

RUN_FILES = (CHECKPOINT, "log.csv", "best.plan", "config.toml", "settings.json", SEED_PLAN)
"""The files ``train`` writes into a run folder (``samuel train --replace`` removes them
before the new run writes)."""


def train(domain: Domain, settings: LearnSettings, seed_plan: Plan | None = None,
          out: Path | None = None, backend: Any = None,
          observers: tuple[Any, ...] = (), config: RunConfig | None = None) -> Learner:
    """Run the learning module to ``settings.generations``; write outputs to ``out``
    (holding its run lock, ``samuel.run.lock``): settings.json, config.toml, log.csv,
    checkpoint.json and best.plan. ``config`` is what config.toml says (``samuel train``
    passes its own); without it, the file is made from the arguments: the population
    starts from ``seed_plan`` (kept as ``init_rules.plan``) or, without one, from the
    maximally general rule (``adaptive``), as it does here. No config.toml is written
    where no file could make the run again (``_config_of``)."""
    population = initial_population(domain, settings, seed_plan)
    if out is None:
        learner = Learner(domain, settings, population, backend=backend,
                          observers=list(observers))
        learner.run()
        return learner
    out = Path(out)
    with hold_run(out):
        write_settings(out, domain, settings)
        if config is None:
            config = _config_of(domain, settings, seed_plan, population[0], out)
        if config is not None:
            write_config(out, config)
        # the checkpoint first: a stop between the two leaves the log a row short of it
        # (resume rewrites the log from the checkpoint), never a row ahead
        obs = [Checkpointer(out / CHECKPOINT), RunWriter(out), *observers]
        learner = Learner(domain, settings, population, backend=backend, observers=obs)
        learner.run()
        if learner.best_plan is not None:
            save_plan(learner.best_plan, out / "best.plan", domain)
    return learner


def _named(domain: Domain) -> bool:
    """Whether ``domain``'s name makes its class (a config file can name it), not a class
    used from Python directly."""
    from samuel import domains

    try:
        return domains.domain_class(domain.name) is type(domain)
    except SamuelError:
        return False


def _config_of(domain: Domain, settings: LearnSettings, seed_plan: Plan | None,
               start: Plan, out: Path) -> RunConfig | None:
    """The config.toml of a run begun from Python, or None where no file can make it
    again: a domain class its name does not make (one used from Python directly, not
    installed), or a seed plan that would not load again (a plan file refuses it)."""
    if not _named(domain):
        return None
    seeded = seed_plan is not None and bool(seed_plan.rules)
    if seeded:  # the seed as the population has it (ids given), before learning
        try:
            save_plan(start, out / SEED_PLAN, domain)
        except SamuelError:
            return None
    return RunConfig(domain.name, domain.options, settings,
                     init_rules=str((out / SEED_PLAN).resolve()) if seeded else None,
                     adaptive=not seeded, out=str(out))


def resume(out: Path, generations: int | None = None, backend: Any = None,
           observers: tuple[Any, ...] = (), note: Callable[[str], None] | None = None
           ) -> Learner:
    """Continue the run in ``out`` from its checkpoint (to ``generations`` if given).

    ``log.csv`` is rewritten from the checkpoint's history and then appended to, and
    ``best.plan`` kept current, so a run stopped at any point and resumed ends with the same
    files as one that never stopped. A new ``generations`` is written to ``settings.json``
    and to ``config.toml`` if the folder has one (``train`` writes it). Going beyond a
    finished run's end continues from its final population exactly as a longer run would
    have, with one difference: the old last generation was tested (a run tests its last
    generation), so its test stays in the log and may have given the kept plan. The extended
    run equals a longer run exactly when the old total is a multiple of ``test_interval``
    (100 of 10: yes; 6 of 10: no). Going back before the checkpoint is refused.

    A ``config.toml`` whose domain or options were edited since the run began is
    rewritten to the run's own (the checkpoint's), and ``note`` is told: the run goes
    on as it was set up, and its folder says so.
    """
    out = Path(out)
    with hold_existing_run(out, CHECKPOINT):
        learner = load_checkpoint(out / CHECKPOINT, backend=backend)
        g = learner.generation
        saved = out / "config.toml"
        try:
            if not saved.exists() and _named(learner.domain):  # train writes one for
                raise SamuelError(f"{saved} is gone")  # every domain its name makes
            file = read_config(saved) if saved.exists() else None
            apart = differences(file, learner.domain.name, learner.domain.options) if file \
                else {}
        except SamuelError as err:  # the checkpoint is the run: write the file again
            if note is not None:
                note(f"{err}; the run goes on from its checkpoint, and {saved.name} is "
                     f"written again from it (its domain, options and learning settings; "
                     f"the checkpoint holds no workers, backend or init_rules to write)")
            write_config(out, RunConfig(learner.domain.name, learner.domain.options,
                                        learner.settings))
            file, apart = read_config(saved), {}
        if file is not None and "domain" not in apart:  # and the learning settings
            said = resolve_config(file).learn.to_dict()
            run = learner.settings.to_dict()
            apart.update({k: (said[k], run[k]) for k in sorted(said)
                          if said[k] != run.get(k) and not (k == "generations"
                                                            and generations is not None)})
        if apart and note is not None:
            note(f"{saved} was edited since the run began ({differences_text(apart)}); "
                 f"the run goes on as it was set up, which config.toml says again"
                 + (" (--generations N extends it)" if "generations" in apart else ""))
        extended = generations is not None and generations != learner.settings.generations
        if extended:
            if generations < g:
                raise SamuelError(f"the run in {out} has done generation{'s' * (g > 1)} "
                                  f"{span(0, g - 1)} of "
                                  f"{learner.settings.generations}: --generations must be at "
                                  f"least {g} to continue it (or {learner.settings.generations}, "
                                  f"as it was set up)")
            learner.settings = learner.settings.replace(generations=generations)
        if file is not None and (apart or extended):
            if "domain" in apart:  # the edited file's options are another domain's
                file = replace(file, options={})
            cfg = resolve_config(file, domain=learner.domain.name,
                                 options=learner.domain.options)
            write_config(out, replace(cfg, learn=learner.settings))
        write_settings(out, learner.domain, learner.settings)
        learner.observers = [Checkpointer(out / CHECKPOINT), RunWriter(out, learner.history),
                             *observers]
        if learner.best_plan is not None:
            save_plan(learner.best_plan, out / "best.plan", learner.domain)
        learner.run()
        if learner.best_plan is not None:
            save_plan(learner.best_plan, out / "best.plan", learner.domain)
    return learner
