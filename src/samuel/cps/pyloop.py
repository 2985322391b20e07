"""The episode loop for world models written in Python (Gymnasium environments).

``samuel.cps.evaluate.evaluate`` dispatches here when ``domain.episode_loop == "python"``.
The result is the one the compiled kernel (``samuel.cps.kernel.run_episodes``) gives: one
``Trace`` per plan, the same step logs, and with ``learn`` profit sharing (``credit``)
after every episode, written back into the plans. The decision step is the compiled
``decide`` itself, called for a whole batch of episodes at once (``decide_batch``).

Batching. The domain steps many episodes together (``domain.episode_batch(n)``, see
``samuel.domains.gym_domain.EpisodeBatch``). With ``learn`` a plan's episodes must run in
order, since each one's credit changes the strengths the next one bids with, so episode
``e`` of every plan runs in one batch, then episode ``e + 1``. Without ``learn``
strengths are frozen and the episodes are independent: all (plan, episode) pairs run
together, ``domain.batch_size`` at a time.

Determinism. Each (plan, episode) pair has its own seed word: the environment is reset
with it and the decision's random tie-breaks draw from a xoshiro state made from it
(``samuel.cps.rng.episode_states``), so results do not depend on batch sizes. (The
compiled kernel shares one random stream between world model and decisions; here the
environment owns its generator, so the two loops agree in distribution, not draw for
draw.)

Protocol a Python domain provides: ``episode_loop = "python"``, ``batch_size``,
``max_steps``, ``sensors``, ``controls`` and ``episode_batch(n)``. A batch that keeps the
environment's running ``returns`` (as ``EpisodeBatch`` does) gives each ``Trace`` its
episodes' returns too: the payoff is that return clipped into a range, so a user who
knows the environment's own scale can read both.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

from samuel.cps.compile import compile_plans, write_back
from samuel.cps.decide import credit, credit_decayed, decide
from samuel.cps.rng import episode_states
from samuel.cps.trace import FAILURE, RUNNING, TIMEOUT, Trace
from samuel.lang.rule import Plan


@njit(cache=True)
def decide_batch(rows, plan_of, readings, cond, care, bits, slot, offset, act, n_settings,
                 strength, n_rules, bid_bias, rng, score, bids, choice, winners, partial, active_ep,
                 stamp, matched, active, count, cbits, nbits, words):
    """``decide`` for each row ``i`` in ``rows``: plan ``plan_of[i]``, readings ``readings[i]``,
    random state ``rng[i]``; writes ``choice[i]``, ``winners[i]``, ``partial[i]``,
    ``active_ep[i]``."""
    for j in range(rows.shape[0]):
        i = rows[j]
        partial[i] = decide(plan_of[i], readings[i], cond, care, bits, slot, offset, act,
                            n_settings, strength, n_rules, bid_bias, rng[i], score, bids, choice[i],
                            winners[i], active_ep[i], stamp, matched, active, count, cbits,
                            nbits, words)


@njit(cache=True)
def credit_batch(plan_of, active_ep, t_end, status, n_rules, payoff, mean, var, strength,
                 fired, psp_rate, strength_bias, blame_decay):
    """Profit sharing at the end of the episode of every row (each row's own plan), as the
    compiled kernel does it: ``credit_decayed`` for a failed episode when ``blame_decay`` <
    1, else ``credit``."""
    for i in range(plan_of.shape[0]):
        p = plan_of[i]
        if status[i] == FAILURE and blame_decay < 1.0:
            credit_decayed(p, active_ep[i], t_end[i], n_rules[p], payoff[i], mean, var,
                           strength, fired, psp_rate, strength_bias, blame_decay)
        else:
            credit(p, active_ep[i], n_rules[p], payoff[i], mean, var, strength, fired,
                   psp_rate, strength_bias)


def _groups(n_p: int, n_e: int, learn: bool, size: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """(plan, episode) index arrays of the batches, in run order."""
    if learn:
        plans = np.arange(n_p, dtype=np.int64)
        out = []
        for e in range(n_e):
            for k in range(0, n_p, size):
                p = plans[k: k + size]
                out.append((p, np.full(len(p), e, dtype=np.int64)))
        return out
    p_all = np.repeat(np.arange(n_p, dtype=np.int64), n_e)
    e_all = np.tile(np.arange(n_e, dtype=np.int64), n_p)
    return [(p_all[k: k + size], e_all[k: k + size]) for k in range(0, len(p_all), size)]


def evaluate_python(domain, plans: Sequence[Plan], seeds: np.ndarray, *, settings,
                    learn: bool = True, record: bool = True) -> list[Trace]:
    """``evaluate`` for a domain whose episodes run in Python (same arguments and result)."""
    seeds = np.asarray(seeds, dtype=np.uint64)
    n_p, n_e = seeds.shape
    if n_p != len(plans):
        raise ValueError("one row of episode seeds per plan")
    c = compile_plans(plans, domain)
    states = episode_states(seeds.ravel()).reshape(n_p, n_e, 4)
    n_s, n_c = len(domain.sensors), len(domain.controls)
    max_steps = int(domain.max_steps)
    t_max = max_steps if record else 1
    shape = (n_p, n_e, t_max) if record else (1, 1, 1)
    log_read = np.zeros(shape + (n_s,), dtype=np.int64)
    log_act = np.zeros(shape + (n_c,), dtype=np.int16)
    log_win = np.zeros(shape + (n_c,), dtype=np.int16)
    log_partial = np.zeros(shape, dtype=np.bool_)
    r_max = c.cond.shape[2]
    log_active = np.zeros((n_p, n_e, r_max, n_c) if record else (1, 1, 1, n_c), dtype=np.bool_)
    payoffs = np.zeros((n_p, n_e))
    returns = np.zeros((n_p, n_e))
    status = np.zeros((n_p, n_e), dtype=np.int64)
    steps = np.zeros((n_p, n_e), dtype=np.int64)
    k_max = max([1, *(int(k) for k in c.n_settings)])
    score = np.zeros(max(r_max, 1), dtype=np.int64)
    bids = np.zeros(k_max)
    bid_bias = float(settings.bid_bias)
    groups = _groups(n_p, n_e, learn, max(1, int(domain.batch_size)))
    batch = domain.episode_batch(len(groups[0][0])) if groups else None
    keeps_returns = hasattr(batch, "returns")  # the environment's own returns, if kept
    for plan_of, ep_of in groups:
        m = len(plan_of)
        rng = states[plan_of, ep_of].copy()
        readings = batch.reset(seeds[plan_of, ep_of])
        choice = np.zeros((m, n_c), dtype=np.int64)
        winners = np.zeros((m, n_c), dtype=np.int64)
        partial = np.zeros(m, dtype=np.bool_)
        active_ep = np.zeros((m, max(r_max, 1), n_c), dtype=np.int64)  # last decision + 1
        alive = np.ones(m, dtype=np.bool_)
        pay = np.zeros(m)
        t = 0
        while alive.any():
            rows = np.flatnonzero(alive)
            decide_batch(rows, plan_of, readings, c.cond, c.care, c.bits, c.slot, c.offset,
                         c.act, c.n_settings, c.strength, c.n_rules, bid_bias, rng, score, bids,
                         choice, winners, partial, active_ep, t + 1, c.matched, c.active, learn,
                         c.cbits, c.nbits, c.words())
            if record:
                pr, er = plan_of[rows], ep_of[rows]
                log_read[pr, er, t] = readings[rows]
                log_act[pr, er, t] = choice[rows]
                log_win[pr, er, t] = winners[rows]
                log_partial[pr, er, t] = partial[rows]
            t += 1
            readings, st, py = batch.step(choice, alive, learn)
            if t >= max_steps:
                st = np.where(alive & (st == RUNNING), TIMEOUT, st)
            ended = alive & (st != RUNNING)
            if ended.any():
                pe, ee = plan_of[ended], ep_of[ended]
                status[pe, ee] = st[ended]
                payoffs[pe, ee] = py[ended]
                if keeps_returns:
                    returns[pe, ee] = batch.returns[:m][ended]
                steps[pe, ee] = t
                pay[ended] = py[ended]
            alive &= ~ended
        if record:
            log_active[plan_of, ep_of] = active_ep[:, :r_max] != 0
        if learn:
            credit_batch(plan_of, active_ep, steps[plan_of, ep_of], status[plan_of, ep_of],
                         c.n_rules, pay, c.mean, c.var, c.strength, c.fired,
                         float(settings.psp_rate), float(settings.strength_bias),
                         float(settings.blame_decay))
    if learn:
        write_back(plans, c, domain)
    traces = []
    for p in range(n_p):
        tr = Trace(payoffs[p].copy(), status[p].copy(), steps[p].copy(),
                   returns=returns[p].copy() if keeps_returns else None)
        if record:
            tr.readings, tr.actions = log_read[p], log_act[p]
            tr.winners, tr.partial = log_win[p], log_partial[p]
            tr.active = log_active[p, :, : len(plans[p].rules)]
        traces.append(tr)
    return traces
