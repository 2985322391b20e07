"""Rules and plans: the knowledge structures SAMUEL learns (paper sections 2.2.1 and 2.3).

A rule is ``IF c1 AND ... AND cn THEN a1 AND ... AND am``. Conditions and actions are kept
as written (numbers and names, not indices) so a plan file round-trips exactly; a domain
gives them meaning (``samuel.lang.semantics``). Each rule carries, per control it names,
the profit-sharing statistics of SPEC section 3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from samuel.lang.sensors import Value


@dataclass(frozen=True)
class Range:
    """``[lo .. hi]`` over a linear or cyclic sensor; ``hi`` may be ``INF``."""

    lo: Value
    hi: Value


@dataclass(frozen=True)
class Members:
    """``[v1, v2, ...]``: nodes of a structured sensor, or settings of a control."""

    values: tuple[Value, ...]


@dataclass(frozen=True)
class Pattern:
    """A string over {0, 1, #} for a pattern sensor; ``#`` matches either bit."""

    text: str


@dataclass(frozen=True)
class Any:
    """``ANY``: every value. As an action: the rule recommends every setting."""


ANY = Any()

Condition = Range | Members | Pattern | Any
Action = Members | Range | Any


@dataclass
class ControlStats:
    """Profit-sharing statistics of a rule for one control (SPEC section 3).

    ``matched``: decision steps the rule was in the match set for this control;
    ``active``: steps it recommended the setting that was taken;
    ``fired``: episodes in which it was active, i.e. credit updates received.
    """

    mean: float = 0.5
    var: float = 0.0
    strength: float = 0.5
    matched: int = 0
    active: int = 0
    fired: int = 0

    @staticmethod
    def fresh(mean: float, strength_bias: float = 0.1, var: float = 0.0) -> ControlStats:
        sd = math.sqrt(max(var, 0.0))
        return ControlStats(mean=mean, var=var, strength=mean - strength_bias * sd)

    def copy(self) -> ControlStats:
        return ControlStats(self.mean, self.var, self.strength, self.matched, self.active,
                            self.fired)

    def __reduce__(self):  # plain arguments: plans cross processes every generation
        return (ControlStats, (self.mean, self.var, self.strength, self.matched, self.active,
                               self.fired))


@dataclass
class Rule:
    """One IF-THEN rule with its identity (id, parents, birth generation) and statistics.

    ``conditions`` maps sensor names to conditions (a sensor not named matches anything);
    ``actions`` maps control names to recommended settings; ``stats`` has one entry per
    control in ``actions``.
    """

    conditions: dict[str, Condition]
    actions: dict[str, Action]
    stats: dict[str, ControlStats] = field(default_factory=dict)
    id: int = 0
    parents: tuple[int, ...] = ()
    born: int = 0

    def __post_init__(self) -> None:
        for control in self.actions:
            self.stats.setdefault(control, ControlStats())

    def strength(self) -> float:
        """The rule's overall strength: the mean of its per-control strengths."""
        if not self.stats:
            return 0.0
        return sum(s.strength for s in self.stats.values()) / len(self.stats)

    def fired(self) -> int:
        return max((s.fired for s in self.stats.values()), default=0)

    def same_behaviour(self, other: Rule) -> bool:
        """Same conditions and actions, whatever the statistics and identity."""
        return self.conditions == other.conditions and self.actions == other.actions

    def __reduce__(self):  # plain arguments: plans cross processes every generation
        return (Rule, (self.conditions, self.actions, self.stats, self.id, self.parents,
                       self.born))

    def copy(self) -> Rule:
        return Rule(
            conditions=dict(self.conditions),
            actions=dict(self.actions),
            stats={k: v.copy() for k, v in self.stats.items()},
            id=self.id,
            parents=self.parents,
            born=self.born,
        )


@dataclass
class Plan:
    """A set of rules (order irrelevant to behaviour, kept for files): one behaviour."""

    rules: list[Rule] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.rules)

    def copy(self) -> Plan:
        return Plan([r.copy() for r in self.rules])

    def max_id(self) -> int:
        return max((r.id for r in self.rules), default=0)


def general_rule(controls: list[str] | tuple[str, ...], mean: float = 0.5) -> Rule:
    """The maximally general rule: for any sensor readings, take any action."""
    return Rule(
        conditions={},
        actions={c: ANY for c in controls},
        stats={c: ControlStats.fresh(mean) for c in controls},
    )
