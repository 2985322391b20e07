"""Every setting of a learning run, with the defaults of SPEC section 3, in one place.

Strict: ``LearnSettings.from_dict`` rejects an unknown key (naming the closest one), a wrong
type or a value out of range with a ``ConfigError``; ``to_dict`` gives back what
``from_dict`` accepts, so a saved run's settings load back equal.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from samuel.errors import ConfigError, did_you_mean, number_text

MAX_GENERATIONS = 1_000_000
"""Most generations a run takes (``generations``)."""

_BOUNDS: dict[str, tuple[float, float]] = {
    "population": (2, 100000),
    "episodes": (1, 100000),
    "generations": (0, MAX_GENERATIONS),
    "max_rules": (1, 4096),
    "delete_trigger": (1, 4096),
    "delete_strength": (0.0, 1.0),
    "min_age": (0, 1000000),
    "max_new_rules": (0, 64),
    "rate_mutation": (0.0, 1e6),
    "rate_creep": (0.0, 1e6),
    "rate_specialize": (0.0, 1e6),
    "rate_generalize": (0.0, 1e6),
    "rate_merge": (0.0, 1e6),
    "specialize_boost": (0.0, 1.0),
    "specialize_generality": (0.0, 1.0),
    "specialize_sensors": (0.0, 1.0),
    "crossover_rate": (0.0, 1.0),
    "baseline_rate": (0.0, 1.0),
    "baseline_sd": (0.0, 100.0),
    "test_interval": (1, 1000000),
    "test_episodes": (0, 1000000),
    "extract_screen": (0, 1000000),
    "extract_candidates": (1, 100000),
    "extract_episodes": (0, 1000000),
    "extract_pool": (0, 100000),
    "extract_rounds": (1, 20),
    "validate_episodes": (0, 1000000),
    "bid_bias": (0.0, math.inf),
    "psp_rate": (0.0, 1.0),
    "strength_bias": (0.0, 100.0),
    "blame_decay": (0.0, 1.0),
    "seed": (0, 2**63 - 1),
}


def _accepted(want: type, lo: float, hi: float) -> str:
    """A setting's bounds as its message says them: ``a number in 0 .. 1``, ``a whole
    number at least 0`` (no upper bound: infinity, or a cap no one meets)."""
    kind = "a whole number" if want is int else "a number"
    if hi == math.inf:
        return f"{kind} at least {number_text(lo)}"
    return f"{kind} in {number_text(lo)} .. {number_text(hi)}"


@dataclass(frozen=True)
class LearnSettings:
    """Settings of the generational loop (paper section 2.3; SPEC section 3).

    ``specialize_generality`` > 0 lets SPECIALIZE act only on rules at least that general
    (``samuel.learn.operators.generality``); off by default: on the reach domain 0.75
    lowered the population's success at generation 40 from 0.44 to 0.32 (3 seeds).

    ``specialize_sensors`` (SPEC is silent; the paper's "for each sensor" is 1): the
    probability that SPECIALIZE narrows each sensor's condition. Below 1 a new rule narrows
    only some sensors (at the AUV's 0.02, none of its twelve in four rules of five) instead
    of all of them; a rule narrowed on every sensor seldom matches again, and GENERALIZE
    hardly ever widens it, since some rule nearly always matches fully. Domains that gain
    set their own value (``Domain.learn_defaults``; ``docs/learning.md`` has the
    measurements).

    ``delete_strength`` is a fraction of the domain's payoff range: a rule whose strength
    lies below ``lo + delete_strength * (hi - lo)`` is weak.

    ``extract_pool``, ``extract_screen``, ``extract_candidates``, ``extract_episodes``,
    ``extract_rounds`` (SPEC says "the current best plan"): how the plan tested every
    ``test_interval`` generations is chosen (``Learner.extract``), by rounds of episodes
    with frozen strengths. The ``extract_pool`` plans with the best training payoffs (0:
    every plan) play ``extract_screen`` episodes; the ``extract_candidates`` best play
    ``extract_episodes`` more; each of the ``extract_rounds`` - 1 further rounds keeps the
    best third of the plans (rounded up) and plays 2.5 times the episodes of the round
    before; the best over all its episodes is tested. ``extract_screen`` 0: the plan with
    the best training payoff (a checkpoint without these keys resumes that way; one
    without ``extract_pool`` and ``extract_rounds`` resumes with 0 and 1, the two rounds
    of every plan that samuel had until 2026-12-17).

    ``validate_episodes`` (SPEC keeps "the best plan of the whole run"; which is best is
    left open): every tested plan also plays this many frozen episodes of its own, and
    the run's best plan is the one with the best success over its test and these
    together. 0: its test alone (a checkpoint without the key resumes that way).

    ``blame_decay`` (SPEC credits every active rule alike; 1 does so): after an episode
    that ends in failure (a collision, a hit), a rule last active k decisions before the
    end moves at ``psp_rate * blame_decay ** k`` (``samuel.cps.decide.credit_decayed``);
    successes and time-outs credit every active rule at ``psp_rate``.

    ``share_common_rules`` (SPEC is silent; on): crossover gives a rule both parents carry
    to both children (``samuel.learn.crossover``).
    """

    population: int = 100
    episodes: int = 20
    generations: int = 100
    max_rules: int = 256
    delete_trigger: int = 64
    delete_strength: float = 0.1
    min_age: int = 5
    max_new_rules: int = 2
    rate_mutation: float = 1.0
    rate_creep: float = 1.0
    rate_specialize: float = 1.0
    rate_generalize: float = 1.0
    rate_merge: float = 1.0
    specialize_boost: float = 1.0
    specialize_generality: float = 0.0
    specialize_sensors: float = 1.0
    crossover_rate: float = 1.0
    clustering: bool = True
    share_common_rules: bool = True
    baseline_rate: float = 0.1
    baseline_sd: float = 1.0
    test_interval: int = 10
    test_episodes: int = 100
    extract_pool: int = 40
    extract_screen: int = 20
    extract_candidates: int = 13
    extract_episodes: int = 50
    extract_rounds: int = 3
    validate_episodes: int = 400
    bid_bias: float = math.inf
    psp_rate: float = 0.01
    strength_bias: float = 0.1
    blame_decay: float = 1.0
    seed: int = 0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            want = bool if f.type in ("bool", bool) else int if f.type in ("int", int) else float
            if want is float and isinstance(value, int) and not isinstance(value, bool):
                object.__setattr__(self, f.name, float(value))
                value = float(value)
            if not isinstance(value, want) or (want is not bool and isinstance(value, bool)):
                kind = {bool: "true or false", int: "a whole number"}.get(want, "a number")
                raise ConfigError(f"setting {f.name}: expected {kind}, got {value!r}")
            if f.name in _BOUNDS:
                lo, hi = _BOUNDS[f.name]
                if not lo <= value <= hi:
                    raise ConfigError(f"setting {f.name}={number_text(value)} is out of range: "
                                      f"{f.name} takes {_accepted(want, lo, hi)}")
        if self.delete_trigger > self.max_rules:
            raise ConfigError(f"setting delete_trigger={self.delete_trigger} must not exceed "
                              f"max_rules={self.max_rules} (DELETE acts when a plan has more "
                              f"than delete_trigger rules): lower delete_trigger too")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LearnSettings:
        names = [f.name for f in fields(cls)]
        for key in data:
            if key not in names:
                raise ConfigError(f"unknown setting {key!r}{did_you_mean(key, names)}")
        return cls(**data)

    @classmethod
    def for_domain(cls, domain: Any, **values: Any) -> LearnSettings:
        """The settings for a domain (class or instance): its ``learn_defaults``, then
        ``values``."""
        return cls.from_dict({**getattr(domain, "learn_defaults", {}), **values})

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def replace(self, **changes: Any) -> LearnSettings:
        return LearnSettings.from_dict({**self.to_dict(), **changes})
