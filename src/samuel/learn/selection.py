"""Plan-level selection: a moving baseline and stochastic universal sampling (paper 2.3.2.3).

Fitness is a plan's average payoff minus a baseline that tracks the population's mean
payoff minus ``s`` standard deviations, moved slowly (rate ``c``) so the selective pressure
stays consistent. Plans at or below the baseline get no offspring.
"""

from __future__ import annotations

import numpy as np


def update_baseline(baseline: float, payoffs: np.ndarray, rate: float, sd: float) -> float:
    """B <- (1 - c) B + c (mean - s std) over this generation's plan payoffs."""
    target = float(np.mean(payoffs) - sd * np.std(payoffs))
    return (1.0 - rate) * baseline + rate * target


def fitness(payoffs: np.ndarray, baseline: float) -> np.ndarray:
    """Payoff above the baseline, zero below it."""
    return np.maximum(np.asarray(payoffs, dtype=float) - baseline, 0.0)


def sus(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Stochastic universal sampling: ``n`` indices, one random offset, evenly spaced pointers.

    Draws one uniform number. All-zero weights (every plan at or below the baseline) fall
    back to equal weights, so a generation is never lost.
    """
    w = np.asarray(weights, dtype=float)
    if w.sum() <= 0.0:
        w = np.ones_like(w)
    cum = np.cumsum(w / w.sum())
    cum[-1] = 1.0
    pointers = (rng.random() + np.arange(n)) / n
    return np.searchsorted(cum, pointers, side="right").clip(0, len(w) - 1)
