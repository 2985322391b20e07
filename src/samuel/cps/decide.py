"""One CPS decision step, compiled: match, bid, select, mark active (SPEC section 2).

Arrays are those of ``samuel.cps.compile.CompiledPlans``; plan ``p`` is a slice of them.

- Match: a rule's score is the number of sensors whose condition holds (a sensor the rule
  does not name holds), so a full match scores the number of sensors. The match set is the
  rules with the highest score: the full matches if any, else the best partial matches.
- Bid, per control: the candidates are the match-set rules that name the control; if none
  does, the best-scoring rules that do. Both cases are "the rules naming the control with
  the highest score among those", which is how it is computed. Each setting's bid is the
  strength of its strongest recommending candidate (paper section 2.2.2). No candidate at
  all: a uniform random setting.
- Select: greedy with random tie-break when ``bid_bias`` is infinite (the default), else
  probability proportional to ((bid - lowest) / (highest - lowest) + eps) ** bid_bias,
  so bids are shifted to be positive and scale does not matter.
- Active: the candidates recommending the chosen setting; the strongest is the step's
  *winner*, which the trace records.

Fast path: the full matches are the AND of one bit row per sensor (``cbits``, 64 rules a
word); a control with a fully matching rule that names it bids among those rules only,
visited by their set bits, so a step costs about the number of sensors times the words,
not the number of rules. Scores are counted only when some control has no full match.
"""

from __future__ import annotations

import numpy as np
from numba import njit, uint64
from numba.cpython.unsafe.numbers import trailing_zeros

from samuel.cps import rng as _rng
from samuel.cps.jit import JIT


@njit(**JIT)
def select_setting(bids: np.ndarray, n: int, bid_bias: float, state: np.ndarray) -> int:
    """Choose a setting among those with a finite bid (at least one must have one).

    With probability proportional to bid ** ``bid_bias`` (SPEC section 2.3: 0 uniform, 1
    roulette, inf greedy with ties broken at random). Bids are used as they are when all
    are positive; otherwise all are shifted by the lowest, which then weighs almost
    nothing. Weights are divided by the top one's first, so the top weight is 1 whatever
    the power.
    """
    hi = -np.inf
    lo = np.inf
    for k in range(n):
        b = bids[k]
        if b > -np.inf:
            if b > hi:
                hi = b
            if b < lo:
                lo = b
    if np.isinf(bid_bias) or hi == lo:
        ties = 0
        for k in range(n):
            if bids[k] == hi:
                ties += 1
        pick = _rng.integer(state, ties) if ties > 1 else 0
        for k in range(n):
            if bids[k] == hi:
                if pick == 0:
                    return k
                pick -= 1
        return 0
    # weights (bid - base) / (hi - base) lie in (0, 1]: the top one never underflows or
    # overflows, whatever the bias; base is 0 unless a bid is not positive
    eps = 1e-6
    base = 0.0 if lo > 0.0 else lo - eps * (hi - lo)
    span = hi - base
    total = 0.0
    for k in range(n):
        if bids[k] > -np.inf:
            total += ((bids[k] - base) / span) ** bid_bias
    u = _rng.uniform(state) * total
    last = 0
    for k in range(n):
        if bids[k] > -np.inf:
            last = k
            u -= ((bids[k] - base) / span) ** bid_bias
            if u < 0.0:
                return k
    return last


@njit(**JIT)
def _scores(p, readings, cond, care, bits, slot, offset, n_r, score) -> int:
    """Match scores of plan ``p``'s rules; returns the highest."""
    n_s = readings.shape[0]
    for r in range(n_r):
        score[r] = 0
    for s in range(n_s):
        j = slot[s]
        if j < 0:
            row = cond[p, offset[s] + readings[s]]
            for r in range(n_r):
                score[r] += row[r]
        else:
            x = uint64(readings[s])
            for r in range(n_r):
                if (x & care[p, j, r]) == bits[p, j, r]:
                    score[r] += 1
    best = -1
    for r in range(n_r):
        if score[r] > best:
            best = score[r]
    return best


@njit(**JIT)
def _full_matches(p, readings, cbits, care, bits, slot, offset, n_r, full) -> bool:
    """full[w]: bit r % 64 of word r // 64 set when rule r matches every sensor."""
    n_w = (n_r + 63) // 64
    for w in range(n_w):
        left = n_r - 64 * w
        full[w] = ~uint64(0) if left >= 64 else (uint64(1) << uint64(left)) - uint64(1)
    for s in range(readings.shape[0]):
        j = slot[s]
        if j < 0:
            row = offset[s] + readings[s]
            for w in range(n_w):
                full[w] &= cbits[p, row, w]
        else:
            x = uint64(readings[s])
            for r in range(n_r):
                if (x & care[p, j, r]) != bits[p, j, r]:
                    full[r // 64] &= ~(uint64(1) << uint64(r % 64))
    found = False
    for w in range(n_w):
        if full[w] != 0:
            found = True
    return found


@njit(**JIT)
def decide(p, readings, cond, care, bits, slot, offset, act, n_settings, strength, n_rules,
           bid_bias, state, score, bids, choice, winners, active_ep, stamp, matched, active,
           count, cbits, nbits, words) -> bool:
    """Choose one setting per control for plan ``p``; returns True for a partial match.

    Writes ``choice[c]`` (setting index) and ``winners[c]`` (rule index or -1), marks
    ``active_ep[r, c] = stamp`` for the active rules (the decision's number + 1 in the
    episode loops, so the array ends holding each rule's last active decision), and when
    ``count`` adds to the ``matched``/``active`` counters.
    ``cbits``/``nbits`` are the bit tables of ``CompiledPlans``; ``words`` is scratch of
    shape (2, words per plan).
    """
    n_r = n_rules[p]
    n_w = (n_r + 63) // 64
    full = words[0]
    cand = words[1]
    any_full = _full_matches(p, readings, cbits, care, bits, slot, offset, n_r, full)
    scored = False
    for c in range(n_settings.shape[0]):
        n_k = n_settings[c]
        # the candidates, as bits: the fully matching rules that name the control, or
        # failing any, the best-scoring rules that name it
        found = False
        if any_full:
            for w in range(n_w):
                cand[w] = full[w] & nbits[p, c, w]
                if cand[w] != 0:
                    found = True
        if not found:
            if not scored:
                _scores(p, readings, cond, care, bits, slot, offset, n_r, score)
                scored = True
            top = -1
            for r in range(n_r):
                if act[p, c, r] != 0 and score[r] > top:
                    top = score[r]
            if top < 0:
                choice[c] = _rng.integer(state, n_k)
                winners[c] = -1
                continue
            for w in range(n_w):
                cand[w] = uint64(0)
            for r in range(n_r):
                if act[p, c, r] != 0 and score[r] == top:
                    cand[r // 64] |= uint64(1) << uint64(r % 64)
        for k in range(n_k):
            bids[k] = -np.inf
        for w in range(n_w):  # bids, candidates in rule order
            x = cand[w]
            while x != 0:
                r = 64 * w + trailing_zeros(x)
                x &= x - uint64(1)
                m = act[p, c, r]
                if count:
                    matched[p, r, c] += 1
                st = strength[p, r, c]
                for k in range(n_k):
                    if (m >> uint64(k)) & uint64(1) and st > bids[k]:
                        bids[k] = st
        k_sel = select_setting(bids, n_k, bid_bias, state)
        choice[c] = k_sel
        win = -1
        w_st = -np.inf
        for w in range(n_w):  # active: the candidates recommending the setting chosen
            x = cand[w]
            while x != 0:
                r = 64 * w + trailing_zeros(x)
                x &= x - uint64(1)
                if (act[p, c, r] >> uint64(k_sel)) & uint64(1):
                    active_ep[r, c] = stamp
                    if count:
                        active[p, r, c] += 1
                    if strength[p, r, c] > w_st:
                        w_st = strength[p, r, c]
                        win = r
        winners[c] = win
    return not any_full


@njit(**JIT)
def _share(p, r, c, a, payoff, mean, var, strength, fired, strength_bias):
    """One rule's profit-sharing update for control ``c`` at rate ``a``."""
    m0 = mean[p, r, c]
    mean[p, r, c] = (1.0 - a) * m0 + a * payoff
    var[p, r, c] = (1.0 - a) * var[p, r, c] + a * (m0 - payoff) ** 2
    strength[p, r, c] = mean[p, r, c] - strength_bias * np.sqrt(var[p, r, c])
    fired[p, r, c] += 1


@njit(**JIT)
def credit(p, active_ep, n_r, payoff, mean, var, strength, fired, psp_rate, strength_bias):
    """Profit sharing at an episode's end, once per active (rule, control) (SPEC section 3).

    mean <- (1-a) mean + a r;  var <- (1-a) var + a (mean_old - r)^2;
    strength = mean - b sd.
    """
    for r in range(n_r):
        for c in range(active_ep.shape[1]):
            if active_ep[r, c]:
                _share(p, r, c, psp_rate, payoff, mean, var, strength, fired, strength_bias)


@njit(**JIT)
def credit_decayed(p, active_ep, t_end, n_r, payoff, mean, var, strength, fired, psp_rate,
                   strength_bias, blame_decay):
    """Profit sharing after a failure, the blame decaying with time (``blame_decay``).

    As ``credit``, but ``active_ep[r, c]`` holds the number (from 1) of the last decision
    at which the rule was active for control ``c``; in an episode that failed after
    ``t_end`` decisions it moves at rate ``psp_rate * blame_decay ** (t_end -
    active_ep[r, c])``, a rule that acted at the last decision at ``psp_rate``. So the
    rules that acted just before the loss take most of the blame (the paper's question,
    section 2.3.1, of how credit or blame reaches "early rules that set the stage").
    """
    for r in range(n_r):
        for c in range(active_ep.shape[1]):
            if active_ep[r, c]:
                a = psp_rate * blame_decay ** (t_end - active_ep[r, c])
                _share(p, r, c, a, payoff, mean, var, strength, fired, strength_bias)
