"""What the performance module records of a plan's episodes, for credit and the operators.

One ``Trace`` per evaluated plan. Rule numbers index ``plan.rules``; settings and readings
are indices (see ``samuel.lang.sensors``). The per-step arrays are filled up to
``steps[e]`` for episode ``e``; the rest is padding.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RUNNING, SUCCESS, FAILURE, TIMEOUT = 0, 1, 2, 3
"""Episode status codes returned by a world model's step (TIMEOUT: the step cap was hit)."""

STATUS_NAMES = {RUNNING: "running", SUCCESS: "success", FAILURE: "failure",
                TIMEOUT: "timeout"}
"""The status codes' names (``samuel trace``, ``--json`` and a SamuelEnv's ``info``);
a domain's own words for them: ``Domain.outcome``."""


@dataclass
class Trace:
    """The episodes of one plan's evaluation.

    payoffs[e]: critic's payoff; status[e]: how episode e ended; steps[e]: decisions taken;
    readings[e, t, s]: sensor s at decision t; actions[e, t, c]: setting chosen for
    control c; winners[e, t, c]: the strongest active rule for control c (-1 when no rule
    recommended it and the setting was drawn at random); partial[e, t]: no rule matched
    fully at decision t; full[e, t, c]: the winner for control c matched every sensor
    (compiled domains; None otherwise); active[e, r, c]: rule r was active for control c
    at some step of episode e (the rules that episode's payoff credited). ``readings``
    etc. are None when evaluation ran without recording; the learning loop keeps them only
    as far as its longest successful episode (``evaluate(record="successes")``), since
    only successes feed the operators.
    """

    payoffs: np.ndarray
    status: np.ndarray
    steps: np.ndarray
    readings: np.ndarray | None = None
    actions: np.ndarray | None = None
    winners: np.ndarray | None = None
    partial: np.ndarray | None = None
    active: np.ndarray | None = None
    full: np.ndarray | None = None
    stats: np.ndarray | None = None  # float64 (rules, controls, STAT_FIELDS) after learning
    returns: np.ndarray | None = None  # the environment's own episode returns (Gymnasium)

    @property
    def successes(self) -> np.ndarray:
        """Indices of the episodes that ended in success."""
        return np.flatnonzero(self.status == SUCCESS)

    def fitness(self) -> float:
        """Average payoff over the episodes (paper section 2.3.2.2)."""
        return float(self.payoffs.mean()) if len(self.payoffs) else 0.0

    def success_rate(self) -> float:
        return float((self.status == SUCCESS).mean()) if len(self.status) else 0.0

    def mean_return(self) -> float | None:
        """Mean of the environment's own (unclipped) episode returns; None for a world
        model whose critic gives the payoff alone."""
        if self.returns is None or not len(self.returns):
            return None
        return float(self.returns.mean())
