"""The batched episode loop: many (plan, episode) pairs in one compiled call.

``run_episodes`` is the source of every domain's kernel. Numba cannot cache a function that
takes other compiled functions as arguments, so ``samuel.cps.runner`` writes a small module
per domain that binds the domain's ``world_*`` functions as globals, copies this function's
source and compiles it with ``cache=True``. The stubs below only make this file readable and
lint-clean; they are never called.

A plan's episodes run in order and credit is applied at the end of each, so later episodes
see the strengths earlier ones earned (paper section 2.3.1); that is why the episodes of a
plan stay together in one task.
"""

from __future__ import annotations

import numpy as np

from samuel.cps.decide import credit, credit_decayed, decide
from samuel.cps.trace import FAILURE


def world_reset(params, state, rng):  # pragma: no cover - replaced per domain
    raise NotImplementedError


def world_sense(params, state, rng, readings):  # pragma: no cover - replaced per domain
    raise NotImplementedError


def world_step(params, state, action, rng):  # pragma: no cover - replaced per domain
    raise NotImplementedError


def world_payoff(params, state, status):  # pragma: no cover - replaced per domain
    raise NotImplementedError


def run_episodes(params, state_size, max_steps, rng_states, cond, care, bits, slot, offset,
                 act, n_settings, mean, var, strength, matched, active, fired, n_rules,
                 bid_bias, psp_rate, strength_bias, learn, record, payoffs, status, steps,
                 log_read, log_act, log_win, log_partial, log_active, cbits, nbits,
                 log_full, blame_decay):
    """Run ``rng_states.shape[1]`` episodes of each of ``rng_states.shape[0]`` plans.

    Outputs: payoffs/status/steps (plans, episodes); when ``record``, the step logs
    (plans, episodes, max_steps, ...) and the active rules of each episode
    (plans, episodes, rules, controls) of ``samuel.cps.trace.Trace``; ``log_full`` is
    its ``full``, read off the full-match bits ``decide`` leaves in ``words[0]``. When
    ``learn``, strengths and counters are updated in place (profit sharing after every
    episode; after a failure with ``blame_decay`` < 1, ``credit_decayed``).
    """
    n_p = rng_states.shape[0]
    n_e = rng_states.shape[1]
    n_s = slot.shape[0]
    n_c = n_settings.shape[0]
    r_max = cond.shape[2]
    k_max = 1
    for c in range(n_c):
        k_max = max(k_max, n_settings[c])
    state = np.zeros(state_size)
    readings = np.zeros(n_s, dtype=np.int64)
    choice = np.zeros(n_c, dtype=np.int64)
    winners = np.zeros(n_c, dtype=np.int64)
    score = np.zeros(max(r_max, 1), dtype=np.int64)
    bids = np.zeros(k_max)
    active_ep = np.zeros((max(r_max, 1), n_c), dtype=np.int64)  # last active decision + 1
    words = np.zeros((2, cbits.shape[2]), dtype=np.uint64)
    for p in range(n_p):
        for e in range(n_e):
            rng = rng_states[p, e].copy()
            active_ep[:, :] = 0
            state[:] = 0.0
            world_reset(params, state, rng)
            t = 0
            st = 0
            while True:
                world_sense(params, state, rng, readings)
                part = decide(p, readings, cond, care, bits, slot, offset, act, n_settings,
                              strength, n_rules, bid_bias, rng, score, bids, choice, winners,
                              active_ep, t + 1, matched, active, learn, cbits, nbits, words)
                if record:
                    for s in range(n_s):
                        log_read[p, e, t, s] = readings[s]
                    for c in range(n_c):
                        log_act[p, e, t, c] = choice[c]
                        w = winners[c]
                        log_win[p, e, t, c] = w
                        if w >= 0:
                            bit = (words[0, w >> 6] >> np.uint64(w & 63)) & np.uint64(1)
                            log_full[p, e, t, c] = bit != np.uint64(0)
                    log_partial[p, e, t] = part
                t += 1
                st = world_step(params, state, choice, rng)
                if st != 0:
                    break
                if t >= max_steps:
                    st = 3
                    break
            pay = world_payoff(params, state, st)
            payoffs[p, e] = pay
            status[p, e] = st
            steps[p, e] = t
            if record:
                for r in range(n_rules[p]):
                    for c in range(n_c):
                        log_active[p, e, r, c] = active_ep[r, c] != 0
            if learn and st == FAILURE and blame_decay < 1.0:
                credit_decayed(p, active_ep, t, n_rules[p], pay, mean, var, strength, fired,
                               psp_rate, strength_bias, blame_decay)
            elif learn:
                credit(p, active_ep, n_rules[p], pay, mean, var, strength, fired, psp_rate,
                       strength_bias)
