"""What a worker does for one generation: evaluate plans, then modify each with its trace.

Running the rule-level operators (paper section 2.3.2.4) next to the evaluation keeps the
step logs where they were made: only plans and a few numbers cross between processes, and
the operators, the costly Python part of a generation, run on every core. The learning
module's main process keeps what needs the whole population: the baseline, selection and
crossover (``samuel.learn.loop``).

New rules leave a worker with provisional negative ids; the main process renumbers them in
plan order, so ids (like everything else) do not depend on how plans were split.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from samuel.cps.compile import STAT_FIELDS
from samuel.cps.evaluate import CPSSettings, drive, evaluate_steps
from samuel.cps.trace import Trace
from samuel.domains.base import Domain
from samuel.errors import DomainError, EvaluationError, SamuelError
from samuel.lang.rule import ControlStats, Plan, Rule
from samuel.learn.allocation import few_collections
from samuel.learn.modify import modify
from samuel.learn.operators import OpContext
from samuel.learn.settings import LearnSettings

OPS_STREAM = 3
"""Key of the operators' random generators: (seed, OPS_STREAM, generation, plan)."""


@dataclass
class Evaluated:
    """One plan after its evaluation, and what the operators made of it.

    ``stats``: the rules' statistics after the evaluation (``stats_table``), which the
    main process writes into its own copy of the plan (``adopt``): numbers travel back,
    not rule objects, which are slow to unpickle (None for plans evaluated in place,
    which hold them); ``plan``: that plan once adopted, or the plan evaluated in place
    (the candidate champion); ``payoff``/``success_rate``: over its episodes; ``successes``:
    per successful episode, the ids of the rules that won a control in it (crossover's
    clusters); ``offspring``: the modified plan as entries, an int indexing a rule of
    ``plan`` or a new ``Rule``; ``child``: that modified plan once made (``modified``).
    """

    stats: np.ndarray | None
    payoff: float
    success_rate: float
    successes: list[tuple[int, ...]]
    offspring: list[int | Rule]
    plan: Plan | None = None
    child: Plan | None = None

    def adopt(self, plan: Plan, controls, seen: set[int] | None = None) -> None:
        """Write the evaluated statistics into ``plan`` (the plan as it was sent).

        With ``seen`` (the ids of the rule objects adopted so far this generation), a
        rule object another plan already adopted is first replaced by a copy: statistics
        are learned per plan, and a pickled task gave each plan its own copies anyway.
        """
        assert self.stats is not None, "evaluated in place: the plan holds its statistics"
        column = {c.name: k for k, c in enumerate(controls)}
        rules = plan.rules
        for k, (rule, row) in enumerate(zip(rules, self.stats.tolist(), strict=True)):
            if seen is not None:
                if id(rule) in seen:  # a copy, made straight from the new statistics
                    rule = rules[k] = rule.with_stats(
                        {name: ControlStats.of(row[column[name]]) for name in rule.stats})
                    seen.add(id(rule))
                    continue
                seen.add(id(rule))
            for name, st in rule.stats.items():
                st.load(row[column[name]])
        self.plan = plan

    def modified(self, new_id) -> Plan:
        """The modified plan, its new rules given ids by ``new_id()`` in order (once)."""
        assert self.plan is not None, "adopt the evaluated plan first"
        rules = []
        for entry in self.offspring:
            if isinstance(entry, Rule):
                entry.id = new_id()
                rules.append(entry)
            else:
                rules.append(self.plan.rules[entry])
        self.child = Plan(rules)
        return self.child


def fired_in_successes(plan: Plan, trace: Trace) -> list[tuple[int, ...]]:
    """Per successful episode, the sorted ids of the rules that won a control in it."""
    wins = trace.successes
    if trace.winners is None or len(wins) == 0:
        return []
    ids = np.array([r.id for r in plan.rules], dtype=np.int64)
    order = np.argsort(ids, kind="stable")
    flat, ends = _winner_ids(np.asarray(trace.winners), np.asarray(wins, dtype=np.int64),
                             np.asarray(trace.steps, dtype=np.int64), ids[order], order)
    found = flat.tolist()
    out, start = [], 0
    for end in ends.tolist():
        out.append(tuple(found[start:end]))
        start = end
    return out


@njit(cache=True)
def _winner_ids(winners, wins, steps, sorted_ids, order):
    """For episode ``wins[k]``: the ids of the rules that won a control within its steps,
    ascending and each once, as ``flat[ends[k - 1]:ends[k]]`` (one pass, instead of a
    dozen numpy calls a plan, 29 ms of a serial AUV generation)."""
    n = order.shape[0]
    n_t = winners.shape[1]
    flat = np.empty(wins.shape[0] * n, dtype=np.int64)
    ends = np.empty(wins.shape[0], dtype=np.int64)
    won = np.zeros(n, dtype=np.bool_)
    m = 0
    for k in range(wins.shape[0]):
        e = wins[k]
        won[:] = False
        for t in range(min(steps[e], n_t)):
            for c in range(winners.shape[2]):
                w = winners[e, t, c]
                if 0 <= w < n:
                    won[w] = True
        start = m
        for pos in range(n):
            if won[order[pos]] and (m == start or flat[m - 1] != sorted_ids[pos]):
                flat[m] = sorted_ids[pos]  # a repeated id counts once
                m += 1
        ends[k] = m
    return flat[:m], ends


def stats_table(plan: Plan, controls, trace: Trace | None = None) -> np.ndarray:
    """float64 (rules, controls, ``STAT_FIELDS``), NaN where a rule has no statistics for
    the control; exact, since the counters stay far below 2**53. From the evaluation's
    own arrays (``trace.stats``) when it learned, else read from the rules."""
    if trace is not None and trace.stats is not None and len(trace.stats) == len(plan):
        names = [c.name for c in controls]
        held = np.fromiter((name in rule.stats for rule in plan.rules for name in names),
                           dtype=bool, count=len(plan) * len(names))
        return np.where(held.reshape(len(plan), len(names))[:, :, None], trace.stats,
                        math.nan)
    missing = [math.nan] * len(STAT_FIELDS)
    rows = [[st.values() if (st := rule.stats.get(c.name)) is not None else missing
             for c in controls]
            for rule in plan.rules]
    return np.array(rows, dtype=np.float64).reshape(len(plan.rules), len(controls),
                                                    len(STAT_FIELDS))


def _offspring(plan: Plan, modified: Plan) -> list[int | Rule]:
    where = {id(r): i for i, r in enumerate(plan.rules)}
    return [where[id(r)] if id(r) in where else r for r in modified.rules]


def generation_steps(task: tuple):
    """``generation_task`` in steps (``samuel.cps.evaluate.Steps``): the thread backend
    runs another task's Python while this one's compiled loop runs."""
    return (yield from _generation(*task))


def generation_task(task: tuple) -> list[Evaluated]:
    """One backend task: evaluate a few plans on their episodes, then modify each.

    ``task`` is (domain, plans, seeds, learn settings, generation, label[, in place[,
    gate]]): ``label`` is the population index of the first plan (it keys the operators'
    generators and names a plan in an error); ``in place`` (default False) says the plans
    are the caller's own, evaluated in its process: they hold their new statistics, so
    none are sent back (``Evaluated.stats`` is None, ``Evaluated.plan`` the plan);
    ``gate`` (a ``samuel.cps.turns.WriteGate``, threads only) holds the write-back. An
    error inside the world model becomes an ``EvaluationError`` naming the plan, the seed
    of the first episode that fails on its own, and the error.
    """
    with few_collections():
        return drive(_generation(*task))


generation_task.steps = generation_steps  # type: ignore[attr-defined]


def _generation(domain: Domain, plans: list[Plan], seeds: np.ndarray,
                settings: LearnSettings, generation: int, label: int,
                in_place: bool = False, gate=None) -> list[Evaluated]:
    cps = cps_settings(settings)
    traces = yield from run_episodes_steps(domain, plans, seeds, cps, learn=True,
                                           record="successes", label=label,
                                           hold=None if gate is None else gate.wait)
    _check_payoffs(domain, traces, seeds, label)
    out = []
    for k, (plan, trace) in enumerate(zip(plans, traces, strict=True)):
        rng = np.random.default_rng([settings.seed, OPS_STREAM, generation, label + k])
        provisional = iter(range(-1, -(1 << 62), -1))
        ctx = OpContext(domain=domain, generation=generation, settings=settings,
                        new_id=lambda it=provisional: next(it))
        modified = modify(plan, trace, rng, ctx)
        stats = None if in_place else stats_table(plan, domain.controls, trace)
        out.append(Evaluated(stats, trace.fitness(),
                             trace.success_rate(), fired_in_successes(plan, trace),
                             _offspring(plan, modified), plan if in_place else None))
    return out


def _check_payoffs(domain: Domain, traces: list[Trace], seeds: np.ndarray,
                   label: int) -> None:
    """Stop a run whose world gave a payoff outside its ``payoff_range``: rule means
    learnt from it leave the range, and plan files and checkpoints that hold them do not
    read back (``samuel.lang.parse.Learnable``). Raised before this generation's
    checkpoint, so the last one is intact. (A plugin's ``check_world`` plays only random
    walks, which may never reach such a payoff.)"""
    lo, hi = (float(x) for x in domain.payoff_range)
    for k, trace in enumerate(traces):
        p = trace.payoffs
        inside = (p >= lo) & (p <= hi)  # NaN is in no range
        if not inside.all():
            e = int(np.flatnonzero(~inside)[0])
            raise DomainError(
                f"{domain.name}: plan {label + k}, episode seed {int(seeds[k, e])}: payoff "
                f"{float(p[e]):g} is outside the domain's payoff_range {lo:g} .. {hi:g}, "
                f"which must bound every payoff (docs/domains.md)")


def cps_settings(s: LearnSettings) -> CPSSettings:
    return CPSSettings(bid_bias=s.bid_bias, psp_rate=s.psp_rate, strength_bias=s.strength_bias,
                       blame_decay=s.blame_decay)


def run_episodes(domain: Domain, plans: list[Plan], seeds: np.ndarray, cps: CPSSettings, *,
                 learn: bool, record: bool | str, label: int = 0) -> list[Trace]:
    """``evaluate`` with a failing world model reported as an ``EvaluationError``."""
    return drive(run_episodes_steps(domain, plans, seeds, cps, learn=learn, record=record,
                                    label=label))


def run_episodes_steps(domain: Domain, plans: list[Plan], seeds: np.ndarray,
                       cps: CPSSettings, *, learn: bool, record: bool | str, label: int = 0,
                       hold=None):
    """``run_episodes`` in steps (``samuel.cps.evaluate.Steps``)."""
    try:
        return (yield from evaluate_steps(domain, plans, seeds, settings=cps, learn=learn,
                                          record=record, hold=hold))
    except SamuelError:
        raise
    except Exception as err:  # the plans are untouched: statistics are written back last
        raise _locate_failure(domain, plans, seeds, cps, label, err) from err


def _locate_failure(domain, plans, seeds, cps, label, err) -> EvaluationError:
    """Rerun the episodes one by one to name the first one that fails."""
    for p, plan in enumerate(plans):
        for e, seed in enumerate(seeds[p]):
            try:
                drive(evaluate_steps(domain, [plan.copy()], seeds[p : p + 1, e : e + 1],
                                     settings=cps, learn=False, record=False))
            except Exception as again:  # noqa: BLE001 - reported to the user
                return EvaluationError(f"plan {label + p}, episode seed {int(seed)}: "
                                       f"{type(again).__name__}: {again}")
    return EvaluationError(f"plan {label}: {type(err).__name__}: {err}")


def frozen_task(task: tuple) -> Trace:
    """One backend task: a frozen-strength test of one plan (no step log)."""
    domain, plan, seeds, settings = task
    return run_episodes(domain, [plan], seeds, cps_settings(settings), learn=False,
                        record=False)[0]


def frozen_scores(task: tuple) -> list[tuple[float, float]]:
    """One backend task: frozen-strength (success rate, payoff) of a few plans, each on
    the same episodes (the extracted plan's validation, ``Learner.extract``)."""
    domain, plans, seeds, settings = task
    traces = run_episodes(domain, plans, np.repeat(seeds[None], len(plans), axis=0),
                          cps_settings(settings), learn=False, record=False)
    return [(tr.success_rate(), tr.fitness()) for tr in traces]
