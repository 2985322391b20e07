"""A plan as a policy: observation in, action out, strengths frozen.

``Policy(plan, domain)`` makes the CPS decision of ``samuel.cps.decide`` (SPEC section 2:
match, bid, select, with the plan's strengths as they are) for one observation at a time,
so a learned plan can drive a Gymnasium environment:

    env = gymnasium.make("samuel/Reach-v0")        # after import samuel.domains.gym_env
    policy = samuel.Policy(plan, env.unwrapped.domain)
    obs, _ = env.reset(seed=1)
    obs, reward, terminated, truncated, info = env.step(policy(obs))

Observations: the Dict of ``samuel.domains.gym_env`` for a compiled domain; for a
``gym:`` domain the environment's own observation (binned by the domain's sensors, a
batch of one accepted); or, for a compiled domain, an int array of sensor readings (value
indices). Readings outside their sensor's values are refused with one ``ValueError``.
Actions: the MultiDiscrete setting indices (compiled domain) or the environment's action
(``gym:`` domain).

The decision is the compiled ``decide`` itself; random tie-breaks (and the uniform choice
for a control no rule names) draw from the policy's own xoshiro generator, seeded by
``seed`` (``reset(seed)`` starts it again). ``explain(obs)`` shows the match scores, the
match set and each control's candidates and bids, and the action ``policy(obs)`` would
take next, without advancing the generator.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from samuel.cps.compile import compile_plans
from samuel.cps.decide import decide
from samuel.cps.rng import episode_states
from samuel.errors import indices
from samuel.lang.format import format_rule
from samuel.lang.rule import Plan
from samuel.lang.semantics import signature_of


@dataclass
class ControlBids:
    """One control's auction: the candidate rules, each setting's bid, the choice."""

    control: str
    candidates: list[int]
    """Rules (plan indices) that bid: those naming the control with the top score."""
    top_score: int
    """Their match score (-1 when no rule names the control: uniform random choice)."""
    bids: dict[Any, float]
    """Setting -> bid (the strongest candidate recommending it); settings without a bid
    are left out."""
    choice: Any
    """The setting taken."""
    winner: int
    """The strongest candidate recommending the choice (-1 when drawn at random)."""
    active: list[int] = field(default_factory=list)
    """Every candidate recommending the choice (the rules the step makes active)."""


@dataclass
class Explanation:
    """Why a policy takes its action for one observation (``Policy.explain``)."""

    readings: dict[str, Any]
    """Sensor name -> the value read."""
    scores: np.ndarray
    """Match score of each rule (conditions satisfied; a sensor not named counts)."""
    match_set: list[int]
    """Rules with the highest score: the full matches if any, else the best partial."""
    full_match: bool
    controls: list[ControlBids]
    action: Any
    """What ``policy(obs)`` returns next for this observation."""
    rules: list[str]
    """The plan's rules as text, indexed like ``scores``."""
    ids: list[int] = field(default_factory=list)
    """Each rule's ``RULE`` id in the plan file, indexed like ``scores``."""

    def __str__(self) -> str:
        """The rules named by their ``RULE`` ids, as ``samuel explain`` and the plan file
        name them (the fields hold plan indices)."""
        def rule(i: int) -> str:
            return str(self.ids[i]) if i < len(self.ids) else f"#{i}"

        match = "[" + ", ".join(rule(i) for i in self.match_set) + "]"
        lines = ["readings: " + ", ".join(f"{k}={v}" for k, v in self.readings.items()),
                 f"match set ({'full' if self.full_match else 'partial'} match, score "
                 f"{int(self.scores.max()) if len(self.scores) else 0}): rules {match}"]
        for cb in self.controls:
            bids = ", ".join(f"{k}: {v:.4f}" for k, v in cb.bids.items()) or "none"
            who = f"rule {rule(cb.winner)}" if cb.winner >= 0 else "drawn at random"
            lines.append(f"{cb.control}: bids {{{bids}}} -> {cb.choice} ({who})")
        return "\n".join(lines)


class Policy:
    """A plan's frozen-strength CPS decision as a callable ``obs -> action``."""

    def __init__(self, plan: Plan, domain: Any, *, seed: int = 0,
                 bid_bias: float = float("inf")) -> None:
        domain = signature_of(domain)  # a name: the domain with its default options
        self.plan = plan.copy()  # compile_plans checks it fits the domain
        self.domain = domain
        self._n_values = np.array([s.n_values for s in domain.sensors], dtype=np.int64)
        self.bid_bias = float(bid_bias)
        self._c = compile_plans([self.plan], domain)
        n_c = len(domain.controls)
        r_max = self._c.cond.shape[2]
        self._score = np.zeros(max(r_max, 1), dtype=np.int64)
        self._bids = np.zeros(max([1, *(c.n_settings for c in domain.controls)]))
        self._choice = np.zeros(n_c, dtype=np.int64)
        self._winners = np.zeros(n_c, dtype=np.int64)
        self._active_ep = np.zeros((max(r_max, 1), n_c), dtype=np.int64)
        self._words = self._c.words()
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        """Restart the tie-break generator (``None``: keep the policy's seed)."""
        if seed is not None:
            self.seed = int(seed)
        self._rng = episode_states(np.array([self.seed % (1 << 64)], dtype=np.uint64))[0]

    # -- observation -> readings -> decision ------------------------------------------------

    def readings(self, obs: Any) -> np.ndarray:
        """Sensor readings (value indices, int64) of an observation."""
        d = self.domain
        if isinstance(obs, dict):
            from samuel.domains.gym_env import obs_to_readings

            return self._in_range(obs_to_readings(d, obs))
        if hasattr(d, "env_id"):  # a gym: domain bins the environment's observation
            shape = getattr(getattr(d, "observation_space", None), "shape", None)
            arr = np.asarray(obs)
            if shape is not None and arr.shape != tuple(shape):
                if arr.size != int(np.prod(shape, dtype=np.int64)):
                    raise ValueError(f"expected an observation of shape {tuple(shape)} "
                                     f"for {d.name}, got shape {arr.shape}")
                arr = arr.reshape(shape)  # a batch of one, (1, 4) for (4,)
            return d.reading(arr)
        arr = np.asarray(obs)
        if arr.size != len(d.sensors):
            raise ValueError(f"expected {len(d.sensors)} sensor readings, got shape "
                             f"{arr.shape}")
        r = arr.astype(np.int64).reshape(-1)
        if not np.array_equal(r, arr.reshape(-1)):
            raise ValueError(f"sensor readings are value indices (whole numbers), got "
                             f"{arr.reshape(-1).tolist()}")
        return self._in_range(r)

    def _in_range(self, r: np.ndarray) -> np.ndarray:
        """``r``, once every reading is one of its sensor's value indices."""
        bad = np.flatnonzero((r < 0) | (r >= self._n_values))
        if len(bad):
            sensor, x = self.domain.sensors[bad[0]], int(r[bad[0]])
            raise ValueError(f"reading {x} of sensor {sensor.name} is not one of its "
                             f"{sensor.n_values} values ({indices(sensor.n_values)})")
        return r

    def _decide(self, readings: np.ndarray, rng: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = self._c
        self._active_ep[:] = 0
        decide(0, np.ascontiguousarray(readings, dtype=np.int64), c.cond, c.care, c.bits,
               c.slot, c.offset, c.act, c.n_settings, c.strength, c.n_rules, self.bid_bias, rng,
               self._score, self._bids, self._choice, self._winners, self._active_ep, 1,
               c.matched, c.active, False, c.cbits, c.nbits, self._words)
        return self._choice.copy(), self._winners.copy()

    def settings(self, obs: Any) -> np.ndarray:
        """The chosen setting index of each control (advances the generator)."""
        return self._decide(self.readings(obs), self._rng)[0]

    def _action(self, choice: np.ndarray) -> Any:
        to_env = getattr(self.domain, "env_action", None)
        return to_env(choice) if to_env is not None else choice

    def __call__(self, obs: Any) -> Any:
        """The action for an observation (frozen strengths)."""
        return self._action(self.settings(obs))

    act = __call__

    # -- explanation ---------------------------------------------------------------------------

    def explain(self, obs: Any) -> Explanation:
        """Match scores, match set, bids and the next action, for one observation."""
        d, c = self.domain, self._c
        x = self.readings(obs)
        n_r = int(c.n_rules[0])
        scores = np.zeros(n_r, dtype=np.int64)
        for s in range(len(d.sensors)):
            j = int(c.slot[s])
            if j < 0:
                scores += c.cond[0, c.offset[s] + x[s], :n_r].astype(np.int64)
            else:
                xs = np.uint64(x[s])
                scores += ((xs & c.care[0, j, :n_r]) == c.bits[0, j, :n_r]).astype(np.int64)
        best = int(scores.max()) if n_r else -1
        choice, winners = self._decide(x, self._rng.copy())
        controls = []
        for k, control in enumerate(d.controls):
            names = c.act[0, k, :n_r] != 0
            top = int(scores[names].max()) if names.any() else -1
            cands = [int(r) for r in np.flatnonzero(names & (scores == top))] if top >= 0 \
                else []
            bids: dict[Any, float] = {}
            for i, setting in enumerate(control.settings):
                vals = [float(c.strength[0, r, k]) for r in cands
                        if (int(c.act[0, k, r]) >> i) & 1]
                if vals:
                    bids[setting] = max(vals)
            ch = int(choice[k])
            active = [r for r in cands if (int(c.act[0, k, r]) >> ch) & 1]
            controls.append(ControlBids(control.name, cands, top, bids, control.settings[ch],
                                        int(winners[k]), active))
        values = {}
        for s, sensor in zip(range(len(d.sensors)), d.sensors, strict=True):
            if sensor.kind == "pattern":
                values[sensor.name] = sensor.text(int(x[s]))
            else:
                values[sensor.name] = sensor.value(int(x[s]))
        return Explanation(
            readings=values, scores=scores,
            match_set=[int(r) for r in np.flatnonzero(scores == best)] if n_r else [],
            full_match=bool(n_r) and best == len(d.sensors), controls=controls,
            action=self._action(choice),
            rules=[format_rule(r, d) for r in self.plan.rules],
            ids=[r.id for r in self.plan.rules])


__all__ = ["ControlBids", "Explanation", "Policy"]
