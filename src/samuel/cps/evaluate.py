"""Run plans in a domain's world model: the performance module's Python entry point.

``evaluate`` compiles the plans, runs every (plan, episode) pair through the domain's
compiled kernel and returns one ``Trace`` per plan. With ``learn`` the rules' statistics
are updated (profit sharing, SPEC section 3) and written back into the plans; without it,
strengths are frozen, as for tests of an extracted plan.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from samuel.cps.compile import STAT_FIELDS, compile_plans, write_back
from samuel.cps.rng import episode_states
from samuel.cps.runner import episode_kernel
from samuel.cps.trace import SUCCESS, Trace
from samuel.cps.turns import compiled_section
from samuel.domains.base import Domain
from samuel.lang.rule import Plan


@dataclass(frozen=True)
class CPSSettings:
    """Performance-module settings (SPEC sections 2 and 3)."""

    bid_bias: float = float("inf")
    psp_rate: float = 0.01
    strength_bias: float = 0.1
    blame_decay: float = 1.0


def evaluate(domain: Domain, plans: Sequence[Plan], seeds: np.ndarray, *,
             settings: CPSSettings = CPSSettings(), learn: bool = True,
             record: bool | str = True,
             timings: dict[str, float] | None = None) -> list[Trace]:
    """Run ``seeds.shape[1]`` episodes of each plan; ``seeds`` is uint64 (plans, episodes).

    ``record``: True keeps every episode's step log; ``"successes"`` keeps it only as far
    as the longest successful episode, in the smallest integer types that hold it (all
    the operators read; much less to send back from a worker); False keeps none.
    ``timings`` (compiled domains): seconds spent compiling the plans and allocating the
    step logs (``"setup"``), in the episode kernel (``"kernel"``) and writing statistics
    back (``"write_back"``) are added to it, for the benchmarks.
    """
    return drive(evaluate_steps(domain, plans, seeds, settings=settings, learn=learn,
                                record=record, timings=timings))


Steps = Generator[Callable[[], None], None, Any]
"""A computation in steps: it yields each compiled loop it needs run (a callable that
touches no Python object and releases the GIL) and goes on when sent None, or has the
loop's exception thrown in; its return value is the result (``drive``)."""


def drive(steps: Steps) -> Any:
    """Run a computation in steps here: each compiled loop with the turn given away."""
    try:
        loop = next(steps)
        while True:
            try:
                with compiled_section():
                    loop()
            except BaseException as err:  # noqa: BLE001 - handed to the computation
                loop = steps.throw(err)
            else:
                loop = steps.send(None)
    except StopIteration as stop:
        return stop.value


def evaluate_steps(domain: Domain, plans: Sequence[Plan], seeds: np.ndarray, *,
                   settings: CPSSettings = CPSSettings(), learn: bool = True,
                   record: bool | str = True,
                   timings: dict[str, float] | None = None,
                   hold: Callable[[], None] | None = None) -> Steps:
    """``evaluate`` in steps: it yields the compiled episode loop to run. ``hold`` is
    called once the compiled loop is done, before anything is written into the plans, with
    the turn given away (``samuel.cps.turns``): a generation submitted ahead waits there
    for its observers."""
    trim = record == "successes"
    record = bool(record)
    seeds = np.asarray(seeds, dtype=np.uint64)
    if seeds.ndim != 2 or len(seeds) != len(plans):
        raise ValueError(f"seeds must be one row of episode seeds per plan, shape "
                         f"({len(plans)}, episodes), not {seeds.shape} (one plan's row: "
                         f"seeds[None])")
    n_p, n_e = seeds.shape
    if getattr(domain, "episode_loop", "compiled") == "python":  # e.g. Gymnasium domains
        from samuel.cps.pyloop import evaluate_python

        if hold is not None:  # its episodes step in Python: nothing runs meanwhile
            yield hold

        return evaluate_python(domain, plans, seeds, settings=settings, learn=learn,
                               record=record)
    clock = time.perf_counter
    t0 = clock()
    compiled = compile_plans(plans, domain)
    states = episode_states(seeds.ravel()).reshape(n_p, n_e, 4)
    n_s, n_c = len(domain.sensors), len(domain.controls)
    t = domain.max_steps if record else 1
    shape = (n_p, n_e, t) if record else (1, 1, 1)
    log_read = np.zeros(shape + (n_s,), dtype=np.int64)
    log_act = np.zeros(shape + (n_c,), dtype=np.int16)
    log_win = np.zeros(shape + (n_c,), dtype=np.int16)
    log_partial = np.zeros(shape, dtype=np.bool_)
    log_full = np.zeros(shape + (n_c,), dtype=np.bool_)
    r_max = compiled.cond.shape[2]
    log_active = np.zeros((n_p, n_e, r_max, n_c) if record else (1, 1, 1, n_c), dtype=np.bool_)
    payoffs = np.zeros((n_p, n_e))
    status = np.zeros((n_p, n_e), dtype=np.int64)
    steps = np.zeros((n_p, n_e), dtype=np.int64)
    run = episode_kernel(domain.world_module)
    c = compiled
    t1 = clock()
    args = (domain.params(), domain.state_size, domain.max_steps, states, c.cond, c.care,
            c.bits, c.slot, c.offset, c.act, c.n_settings, c.mean, c.var, c.strength,
            c.matched, c.active, c.fired, c.n_rules, float(settings.bid_bias),
            float(settings.psp_rate), float(settings.strength_bias), learn, record, payoffs,
            status, steps, log_read, log_act, log_win, log_partial, log_active, c.cbits,
            c.nbits, log_full, float(settings.blame_decay))

    def loop() -> None:
        run(*args)
        if hold is not None:
            hold()

    yield loop
    t2 = clock()
    learned = None
    if learn:
        write_back(plans, compiled, domain)
        learned = np.stack([getattr(c, f) for f in STAT_FIELDS], axis=-1)  # float64
    if timings is not None:
        for key, dt in (("setup", t1 - t0), ("kernel", t2 - t1), ("write_back", clock() - t2)):
            timings[key] = timings.get(key, 0.0) + dt
    traces = []
    for p in range(n_p):
        tr = Trace(payoffs[p].copy(), status[p].copy(), steps[p].copy())
        if learned is not None:
            tr.stats = learned[p, : len(plans[p].rules)]
        if record:
            tr.readings, tr.actions = log_read[p], log_act[p]
            tr.winners, tr.partial = log_win[p], log_partial[p]
            tr.full = log_full[p]
            tr.active = log_active[p, :, : len(plans[p].rules)]
            if trim:
                _trim(tr, domain)
        traces.append(tr)
    return traces


def _trim(tr: Trace, domain: Domain) -> None:
    """Step logs up to the longest successful episode, in small integer types."""
    wins = tr.status == SUCCESS
    t = int(tr.steps[wins].max()) if wins.any() else 0
    big = max((s.n_values for s in domain.sensors), default=1)
    kind = np.int16 if big <= np.iinfo(np.int16).max else np.int64
    tr.readings = np.ascontiguousarray(tr.readings[:, :t], dtype=kind)
    tr.actions = np.ascontiguousarray(tr.actions[:, :t])
    tr.winners = np.ascontiguousarray(tr.winners[:, :t])
    tr.partial = np.ascontiguousarray(tr.partial[:, :t])
    tr.full = np.ascontiguousarray(tr.full[:, :t])
    tr.active = np.ascontiguousarray(tr.active)
