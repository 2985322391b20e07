"""The generational loop of SAMUEL's learning module (paper section 2.3; SPEC section 3).

One generation:

1. Evaluate every plan on ``episodes`` fresh episodes keyed by (seed, generation, plan);
   profit sharing updates the rules' strengths as it goes (Lamarckian).
2. Move the baseline; fitness = payoff above it.
3. Every ``test_interval`` generations (and at the last) extract the plan with the best
   payoff and test it, strengths frozen, on ``test_episodes`` fresh episodes: the learning
   curve. The best tested plan of the whole run is kept.
4. Apply the creative operators and DELETE to each plan, using its own trace.
5. Draw parents by stochastic universal sampling on fitness and recombine them by
   clustered crossover into the next population.

The loop logs, shows progress and saves nothing itself: observers do (``Observer``).
Every random choice comes from generators keyed by (seed, generation, purpose), so a run
does not depend on the backend or the number of workers.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from samuel.cps.rng import episode_seeds
from samuel.cps.trace import Trace
from samuel.cps.turns import WriteGate
from samuel.domains.base import Domain
from samuel.errors import ConfigError, SamuelError
from samuel.lang.rule import Plan, general_rule
from samuel.learn.allocation import few_collections
from samuel.learn.crossover import crossover
from samuel.learn.selection import fitness, sus, update_baseline
from samuel.learn.settings import LearnSettings
from samuel.learn.worker import (
    Evaluated,
    frozen_scores,
    frozen_task,
    generation_task,
    stats_table,
)

TRAIN_STREAM, TEST_STREAM = 0, 1
_GA_STREAM = 2
EXTRACT_STREAM = 6
"""Episodes that choose the extracted plan (``Learner.extract``); never a test's."""
VALIDATE_STREAM = 7
"""Episodes that choose the run's best plan among the tested ones (``Learner._validated``)."""
_TASKS_PER_WORKER = 4
"""Tasks per worker for a compiled domain: balance against per-task overhead."""
_TAPER = 3.0
"""First task over last task in cost (``balanced_bounds``): workers take tasks in order,
so small last ones let them finish together (paired against equal tasks, 2 workers over
1: 1.75 against 1.63 over 40 rounds)."""
_TASK_COST = 20
"""A plan's evaluation cost in rules, beyond its own: the world model's share."""

__all__ = ["Learner", "Observer", "initial_population"]


class Observer(Protocol):
    """Hooks on the loop: each is optional; ``record`` is a plain dict (see ``Learner``).

    An observer with ``read_only = True`` promises not to change the learner or its plans:
    when every observer does, ``run`` hands the next generation to the workers before the
    observers run (``Learner._prefetch``), so they work while the checkpoint is written
    (on threads, the plans themselves: their statistics stay as they are until the
    observers are done).
    """

    def on_generation(self, learner: Learner, record: dict[str, Any]) -> None: ...

    def on_phase(self, learner: Learner, phase: str) -> None:
        """Optional: a step of generation ``learner.generation`` begins: "evaluating" (the
        population), then on a test generation "extracting", "testing" and, with
        ``validate_episodes``, "validating" (for progress displays; told, never asked)."""


def initial_population(domain: Domain, settings: LearnSettings,
                       seed_plan: Plan | None = None) -> list[Plan]:
    """Adaptive initialization (the maximally general rule) or copies of a seed plan."""
    if seed_plan is None or not seed_plan.rules:
        base = Plan([general_rule([c.name for c in domain.controls], domain.initial_mean())])
        base.rules[0].id = 1
    else:
        base = seed_plan.copy()
        _number_rules([base], 1 + base.max_id())  # rules built in Python have id 0
    return [base.copy() for _ in range(settings.population)]


@dataclass
class Learner:
    """A learning run: its population and everything needed to continue it.

    ``history`` has one record per generation: generation, best_payoff, mean_payoff,
    success_rate (of training episodes), baseline, mean_rules, and on test generations
    test_success and test_payoff (and test_return, the mean of the environment's own
    returns, for a Gymnasium domain). ``best_plan`` is the tested plan with the best
    ``best_score``: (success rate, payoff) over its test and its ``validate_episodes``
    validation episodes together; ``best_test`` is that plan's test. With
    ``test_episodes`` 0 nothing is tested, and ``best_plan`` is the plan of the best
    training payoff in the latest generation.

    The learner owns the plans it is given (their statistics are learned in place); a
    plan object given twice is copied, and rules whose ids are not positive or repeat
    in their plan get fresh ones (``_number_rules``). The population given may have
    any size: generation 0 evaluates every plan given, and selection breeds
    ``settings.population`` plans from them, the size from generation 1 on.
    """

    domain: Domain
    settings: LearnSettings
    population: list[Plan]
    backend: Any = None
    observers: Sequence[Any] = ()
    generation: int = 0
    baseline: float = 0.0
    next_id: int = 1
    history: list[dict[str, Any]] = field(default_factory=list)
    best_plan: Plan | None = None
    best_test: tuple[float, float] = (-1.0, -np.inf)
    best_score: tuple[float, float] | None = None
    _torn: bool = field(default=False, init=False, repr=False, compare=False)
    _prefetched: tuple | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.population:
            raise ConfigError("a learner needs a population of at least one plan: "
                              "initial_population(domain, settings) makes one")
        self.next_id = max(self.next_id, 1 + max((p.max_id() for p in self.population),
                                                 default=0))
        seen: set[int] = set()  # a plan given twice ([plan] * n) is learned as n plans
        population = []
        for plan in self.population:
            population.append(plan.copy() if id(plan) in seen else plan)
            seen.add(id(plan))
        self.population = _own_rules(population)  # first: one object held twice in a
        self.next_id = _number_rules(self.population, self.next_id)  # plan, two ids
        if self.best_score is None:  # a run from before validation: its test alone
            self.best_score = self.best_test

    # --- steps -------------------------------------------------------------------------
    def _map(self, fn, tasks):
        if self.backend is None:
            return [fn(t) for t in tasks]
        return self.backend.map(fn, tasks)

    def _pickles_tasks(self) -> bool:
        """Whether tasks reach the plans as copies (a pool, Dask) rather than as the
        population's own objects, which an evaluation in this process updates in place."""
        return bool(getattr(self.backend, "pickles_tasks", False))

    def _imap(self, fn, tasks) -> Iterator[Any]:
        """Results in order as they come (a backend with only ``map``: all at once)."""
        if self.backend is None:
            return (fn(t) for t in tasks)
        imap = getattr(self.backend, "imap", None)
        return imap(fn, tasks) if imap is not None else iter(self.backend.map(fn, tasks))

    def _new_id(self) -> int:
        self.next_id += 1
        return self.next_id - 1

    def evaluate_population(self) -> list[Evaluated]:
        """Evaluate every plan on its own episodes and modify it; results in plan order.

        Workers run the operators too (``samuel.learn.worker``). A compiled domain gets
        four tasks per worker (balance without much overhead); a Python-stepped one
        (Gymnasium) one task per worker (on threads, which step Python one at a time, one
        in all), so its episode loop can step many plans' episodes together. Tasks are
        runs of plans, by rule count (``balanced_bounds``): of equal cost when there is
        one per worker, else shrinking from the first to the last so the workers, taking
        them in order, finish together. The split never changes the results.
        """
        in_place = not self._pickles_tasks()
        prefetched, self._prefetched = self._prefetched, None
        if prefetched is not None and prefetched[0] == self._prefetch_key():
            chunks, gate = prefetched[1], prefetched[2]
            if gate is not None:  # on the plans themselves: they may take statistics now
                gate.open()
        else:
            if prefetched is not None:  # the learner changed since: evaluate it afresh
                _discard(prefetched)
            chunks = self._submit_generation(in_place)
        # each plan adopts its statistics when tasks are pickled (copying a rule object
        # another plan adopted: crossover leaves some shared) and makes its modified plan
        # (new rules numbered in plan order) as its task comes back, while the workers
        # run the last tasks: the main process's share of a generation caps their gain
        results: list[Evaluated] = []
        seen: set[int] | None = None if in_place else set()
        for chunk in chunks:
            for e in chunk:
                self._torn = True  # until the generation is done (``_step``)
                plan = self.population[len(results)]
                if e.plan is not plan:  # else evaluated here: it holds its statistics
                    if e.stats is None:  # a backend that copied an in-place task
                        e.stats = stats_table(e.plan, self.domain.controls)
                    e.adopt(plan, self.domain.controls, seen)
                e.modified(self._new_id)
                results.append(e)
        if len(results) != len(self.population):
            raise SamuelError(f"the evaluation gave {len(results)} results for "
                              f"{len(self.population)} plans")
        return results

    def _submit_generation(self, in_place: bool, gate: WriteGate | None = None
                           ) -> Iterator[Any]:
        """The generation's tasks handed to the backend; their results as they come
        (``gate``: their write-back held, ``_prefetch``)."""
        s = self.settings
        if in_place:  # evaluated here: each plan its own rules
            _own_rules(self.population)
        tasks = []
        for a, b in itertools.pairwise(self._bounds(self.population)):
            part = self.population[a:b]
            seeds = np.stack([episode_seeds(s.seed, self.generation, a + k, s.episodes,
                                            TRAIN_STREAM) for k in range(len(part))])
            task = (self.domain, part, seeds, s, self.generation, a, in_place)
            tasks.append(task if gate is None else (*task, gate))
        return self._imap(generation_task, tasks)

    def _prefetch_key(self) -> tuple:
        """What a generation submitted ahead was made from (``run``): it is used only if
        none of these changed before the generation ran (a safeguard: observers that
        allow a prefetch promise to change nothing, ``Observer``)."""
        return (self.generation, self.settings, self.backend, self.domain,
                tuple(map(id, self.population)))

    def _prefetch(self) -> None:
        """Submit the next generation now, before the observers run (``run``), when every
        observer is ``read_only`` and the backend has ``imap``: the workers start on it
        while this process writes the checkpoint and the log (0.1 to 0.3 s a generation).

        Tasks that travel pickled work on copies. Tasks that run here on the plans
        themselves, beside this thread (a backend with ``runs_beside = True``: threads),
        get a ``WriteGate``: their compiled loops run while the observers read the plans,
        and nothing is written into a plan until the generation is asked for
        (``evaluate_population`` opens the gate; ``discard_prefetch`` discards it).
        """
        if self._prefetched is not None or not hasattr(self.backend, "imap") or \
                not all(getattr(obs, "read_only", False) for obs in self.observers):
            return
        pickled = self._pickles_tasks()
        if not pickled and not getattr(self.backend, "runs_beside", False):
            return
        gate = None if pickled else WriteGate()
        try:
            self._prefetched = (self._prefetch_key(),
                                self._submit_generation(not pickled, gate), gate)
        except Exception:  # noqa: BLE001 - the next step submits again and reports it,
            self._prefetched = None  # after this generation's observers (checkpoint)
            return
        if gate is not None:
            gate.submitted()

    def discard_prefetch(self) -> None:
        """Cancel a generation submitted ahead and not run (the run stopped early)."""
        prefetched, self._prefetched = self._prefetched, None
        if prefetched is not None:
            _discard(prefetched)

    def __getstate__(self) -> dict[str, Any]:  # pickles and copies leave the prefetch
        state = dict(self.__dict__)
        state["_prefetched"] = None
        return state

    def _bounds(self, plans: list[Plan]) -> list[int]:
        """Cut points of the backend tasks for ``plans`` (see ``evaluate_population``)."""
        workers = int(getattr(self.backend, "workers", 1) or 1)
        if getattr(self.domain, "episode_loop", "compiled") == "python":
            # threads step Python one at a time: one task steps every plan's episodes
            # together, as serially (two took twice as long on CartPole)
            pieces = 1 if getattr(self.backend, "runs_beside", False) else workers
        else:
            pieces = _TASKS_PER_WORKER * workers if workers > 1 else 1
        return balanced_bounds([len(p.rules) + _TASK_COST for p in plans], pieces,
                               _TAPER if pieces > workers else 1.0)

    def _frozen_scores(self, plans: list[Plan], episodes: int, key: int) -> list[tuple]:
        """(success rate, payoff) of each plan, strengths frozen, all on the same
        ``episodes`` episodes of the extraction stream (``key`` picks them)."""
        if not plans or episodes <= 0:
            return [(0.0, 0.0)] * len(plans)
        seeds = episode_seeds(self.settings.seed, self.generation, key, episodes,
                              EXTRACT_STREAM)
        # the plans themselves, not copies, even when evaluated here: a frozen evaluation
        # writes nothing back (copying 100 plans cost 80 to 160 ms an extraction)
        tasks = [(self.domain, plans[a:b], seeds, self.settings)
                 for a, b in itertools.pairwise(self._bounds(plans))]
        return [score for part in self._map(frozen_scores, tasks) for score in part]

    def extract(self, payoffs: np.ndarray) -> Plan:
        """The generation's best plan, to be tested (SPEC section 3, extraction): a copy.

        With ``extract_screen`` 0, the plan with the best training payoff. Else the
        ``extract_pool`` plans with the best training payoffs race over rounds of frozen
        episodes (``extraction_rounds``), each round's plans all on the same episodes,
        the best of each round going on to the next; the plan with the best success rate
        over all its episodes (then payoff) wins. Training payoffs come from 20 noisy
        episodes during which strengths still move: the best of 100 such is mostly the
        luckiest, at times worse than the population's mean (docs/learning.md). The
        episodes are the extraction stream's, never a test's; the learning does not
        change.
        """
        s = self.settings
        order = [int(i) for i in np.argsort(-payoffs, kind="stable")]
        if s.extract_screen <= 0 or len(order) < 2:
            return self.population[order[0]].copy()
        if s.extract_pool > 0:
            order = order[: max(s.extract_pool, 2)]
        rounds = extraction_rounds(len(order), s)
        alive = list(range(len(order)))  # positions in ``order``, best first
        sums: dict[int, list[float]] = {}  # position: [successes, payoff sum, episodes]
        means: dict[int, tuple[float, float]] = {}
        for key, (keep, episodes) in enumerate(rounds):
            if key > 0:
                alive = sorted(alive, key=lambda j: (-means[j][0], -means[j][1], j))[:keep]
                if len(alive) == 1:
                    return self.population[order[alive[0]]].copy()
            scores = self._frozen_scores([self.population[order[j]] for j in alive],
                                         episodes, key)
            for j, (rate, pay) in zip(alive, scores, strict=True):
                if j not in sums:  # the first round: its figures as they are
                    sums[j] = [rate * episodes, pay * episodes, episodes]
                    means[j] = (rate, pay)
                    continue
                acc = sums[j]
                acc[0] += rate * episodes
                acc[1] += pay * episodes
                acc[2] += episodes
                means[j] = (acc[0] / acc[2], acc[1] / acc[2])  # acc[2] >= the screen's
        best = max(range(len(alive)), key=lambda k: (means[alive[k]], -k))
        return self.population[order[alive[best]]].copy()

    def test_plan(self, plan: Plan, episodes: int, stream: int = TEST_STREAM,
                  key: int | None = None) -> Trace:
        """Frozen-strength test of a plan on fresh episodes (no learning, no step log)."""
        _check_whole(episodes, 1, "test_plan: episodes must be a whole number of at least 1")
        gen = self.generation if key is None else key
        seeds = episode_seeds(self.settings.seed, gen, 0, episodes, stream)[None]
        task = (self.domain, plan.copy(), seeds, self.settings)
        return self._map(frozen_task, [task])[0]

    def _validated(self, plan: Plan, test: tuple[float, float]) -> tuple[float, float]:
        """(success rate, payoff) of a tested plan over its test and ``validate_episodes``
        more frozen episodes of the validation stream, which only choose the run's best
        plan. The best of 11 tests of 100 episodes is mostly the luckiest of similar
        plans: in Table 1's runs the plans so chosen then made 7 points less on fresh
        episodes (docs/learning.md)."""
        s = self.settings
        if s.validate_episodes <= 0:
            return test
        val = self.test_plan(plan, s.validate_episodes, stream=VALIDATE_STREAM)
        n1, n2 = s.test_episodes, s.validate_episodes
        return ((test[0] * n1 + val.success_rate() * n2) / (n1 + n2),
                (test[1] * n1 + val.fitness() * n2) / (n1 + n2))

    def step(self, prefetch: bool = False) -> dict[str, Any]:
        """Run one generation; returns its history record.

        ``prefetch``: submit the next generation's evaluation before the observers run
        (``run`` does, but for the last generation); the next ``step`` uses it if the
        learner is unchanged, and ``discard_prefetch`` cancels it. Results are the same.
        A generation that failed once its plans began to take this generation's
        statistics (a later task, the champion's test, an interrupt) leaves a learner
        that cannot go on: load its last checkpoint.
        """
        if self._torn:
            raise SamuelError("a generation failed part-way through its evaluation; "
                              "resume the run from its last checkpoint")
        with few_collections():
            return self._step(prefetch)

    def _phase(self, phase: str) -> None:
        """Tell the observers that have ``on_phase`` which step begins (``Observer``)."""
        for obs in self.observers:
            hook = getattr(obs, "on_phase", None)
            if hook:
                hook(self, phase)

    def _step(self, prefetch: bool = False) -> dict[str, Any]:
        s = self.settings
        self._phase("evaluating")
        results = self.evaluate_population()
        payoffs = np.array([e.payoff for e in results])
        self.baseline = update_baseline(self.baseline, payoffs, s.baseline_rate, s.baseline_sd)
        fit = fitness(payoffs, self.baseline)
        record: dict[str, Any] = {
            "generation": self.generation,
            "best_payoff": float(payoffs.max()),
            "mean_payoff": float(payoffs.mean()),
            "success_rate": float(np.mean([e.success_rate for e in results])),
            "baseline": self.baseline,
            "mean_rules": float(np.mean([len(p) for p in self.population])),
        }
        last = self.generation >= s.generations
        if s.test_episodes > 0 and (self.generation % s.test_interval == 0 or last):
            self._phase("extracting")
            champion = self.extract(payoffs)
            self._phase("testing")
            test = self.test_plan(champion, s.test_episodes)
            record["test_success"] = test.success_rate()
            record["test_payoff"] = test.fitness()
            if test.mean_return() is not None:  # a Gymnasium environment's own return
                record["test_return"] = test.mean_return()
            score = (record["test_success"], record["test_payoff"])
            if s.validate_episodes > 0:
                self._phase("validating")
            pooled = self._validated(champion, score)
            if pooled > self.best_score:
                self.best_score, self.best_test, self.best_plan = pooled, score, champion
        elif self.best_plan is None or s.test_episodes == 0:  # untested: the latest
            self.best_plan = self.population[int(payoffs.argmax())].copy()  # generation's
            # best training payoff (the first one's alone would stay at generation 0)
        self.history.append(record)
        # reproduce after the last generation too, so a run extended later (--resume
        # --generations) continues exactly as a longer run would have
        self._reproduce(results, fit)
        self.generation += 1
        self._torn = False
        if prefetch:
            self._prefetch()
        for obs in self.observers:
            hook = getattr(obs, "on_generation", None)
            if hook:
                hook(self, record)
        return record

    def _reproduce(self, results: list[Evaluated], fit: np.ndarray) -> None:
        """Selection (SUS on fitness) and clustered crossover of the modified plans."""
        s = self.settings
        modified: list[Plan] = [e.child for e in results]  # type: ignore[misc]  # made as adopted
        rng = np.random.default_rng([s.seed, _GA_STREAM, self.generation])
        parents = sus(fit, s.population, rng)
        rng.shuffle(parents)
        nxt: list[Plan] = []
        for k in range(0, len(parents), 2):
            i = int(parents[k])
            j = int(parents[k + 1]) if k + 1 < len(parents) else i
            a, b = modified[i], modified[j]
            if i != j and rng.random() < s.crossover_rate:
                c1, c2 = crossover(a, results[i].successes, b, results[j].successes, rng,
                                   s.clustering, s.share_common_rules, copy=False)
            else:
                c1, c2 = Plan(list(a.rules)), Plan(list(b.rules))
            nxt += [self._cap(c1), self._cap(c2)]
        self.population = nxt[: s.population]  # may share rule objects: see below

    def _cap(self, plan: Plan) -> Plan:
        """Keep at most ``max_rules`` rules, dropping the weakest."""
        limit = self.settings.max_rules
        if len(plan.rules) <= limit:
            return plan
        keep = sorted(plan.rules, key=lambda r: r.strength(), reverse=True)[:limit]
        ids = {id(r) for r in keep}
        return Plan([r for r in plan.rules if id(r) in ids])

    def run(self, generations: int | None = None) -> Plan:
        """Run until generation ``generations`` (default: the settings') has been tested.

        Fewer than the settings' is a part of the run (``run(k)`` then ``run()`` is one
        run). More extends the run to that total: the settings take it, as ``samuel
        train --resume DIR --generations N`` does, so the new last generation is the one
        tested as last (not every generation past the old total)."""
        if generations is not None:
            _check_whole(generations, 0, "run: generations must be a whole number >= 0")
        end = self.settings.generations if generations is None else int(generations)
        if end > self.settings.generations:
            self.settings = self.settings.replace(generations=end)
        try:
            while self.generation <= end:
                self.step(prefetch=self.generation < end)
        finally:
            self.discard_prefetch()  # an observer stopped the run, or it failed
        assert self.best_plan is not None
        return self.best_plan


def _check_whole(value: Any, least: int, what: str) -> None:
    """``value`` is a whole number (not a bool) of at least ``least``, or ``what``, with
    the value, is raised as a ConfigError."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
        raise ConfigError(f"{what}, got {value!r}")


def _discard(prefetched: tuple) -> None:
    """Stop a generation submitted ahead: its gate (if any) makes the tasks waiting at it
    stop unwritten, then the rest are cancelled and the running ones waited for."""
    _key, results, gate = prefetched
    if gate is not None:
        gate.discard()
    results.close()


def _number_rules(population: list[Plan], next_id: int) -> int:
    """Give a fresh id (from ``next_id``) to every rule whose id is not positive or
    repeats another's in its plan: a plan file, a checkpoint and a trace name rules by
    id, so two rules of a plan may not share one. Rules of the same conditions and
    actions get one id, so the copies of a seed plan stay alike. The plans' rule objects
    must be their own (``_own_rules``). Returns the next free id."""
    fresh: dict[tuple, int] = {}
    for plan in population:
        ids = [r.id for r in plan.rules]
        if min(ids, default=1) > 0 and len(set(ids)) == len(ids):
            continue
        taken: set[int] = set()
        for rule in plan.rules:
            if rule.id <= 0 or rule.id in taken:
                key = (rule.body.ckey, rule.body.akey)
                if key not in fresh or fresh[key] in taken:
                    fresh[key], next_id = next_id, next_id + 1
                rule.id = fresh[key]
            taken.add(rule.id)
    return next_id


def _own_rules(population: list[Plan]) -> list[Plan]:
    """Each plan with rule objects of its own: a rule object that reached several plans
    (a parent chosen twice, a rule both parents carry) is copied for all but the first,
    since statistics are learned per plan. Copying only those is cheaper than copying
    every rule: the main process's share of a generation caps what more workers gain."""
    seen: set[int] = set()
    for plan in population:
        rules = plan.rules
        ids = list(map(id, rules))
        if seen.isdisjoint(ids) and len(set(ids)) == len(ids):  # most plans: set work in C
            seen.update(ids)
            continue
        for k, rule in enumerate(rules):
            if id(rule) in seen:
                rules[k] = rule.copy()
            else:
                seen.add(id(rule))
    return population


def balanced_bounds(costs: list[float], pieces: int, taper: float = 1.0) -> list[int]:
    """Cut points of ``pieces`` contiguous runs of plans (none empty) whose costs shrink
    linearly from the first run to the last, the first ``taper`` times the last (1: all
    about equal). Workers take runs in order as they free up, so small last runs let
    them finish together."""
    n = len(costs)
    pieces = max(1, min(pieces, n))
    total = np.cumsum(costs, dtype=float)
    weights = np.linspace(taper, 1.0, pieces)
    ends = np.cumsum(weights) / weights.sum()
    cuts = [0]
    for k in range(1, pieces):
        i = int(np.searchsorted(total, total[-1] * ends[k - 1])) + 1
        cuts.append(min(max(i, cuts[-1] + 1), n - (pieces - k)))
    return cuts + [n]


_ROUND_KEEP = 3
"""Each extraction round after the second keeps 1/_ROUND_KEEP of its plans (rounded up)."""
_ROUND_GROWTH = 2.5
"""... and plays this many times the episodes of the round before."""


def extraction_rounds(plans: int, s: LearnSettings) -> list[tuple[int, int]]:
    """(plans, episodes each) of every extraction round (``Learner.extract``): all
    ``plans`` on ``extract_screen`` episodes, the ``extract_candidates`` best on
    ``extract_episodes``, then a third as many on 2.5 times as many, down to one plan.

    Successive rejection: most episodes go to the plans still in the race, whose
    differences are smallest. Measured on the populations of 17 runs at generation 50
    (docs/learning.md), it picks plans about 2 points better than two rounds of all the
    plans, for a fifth more episodes.
    """
    out = [(plans, s.extract_screen)]
    keep, episodes = min(s.extract_candidates, plans), s.extract_episodes
    out.append((keep, episodes))
    for _ in range(s.extract_rounds - 1):
        if keep <= 1:
            break
        keep = -(-keep // _ROUND_KEEP)
        episodes = int(episodes * _ROUND_GROWTH)
        out.append((keep, episodes))
    return out
