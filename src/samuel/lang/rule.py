"""Rules and plans: the knowledge structures SAMUEL learns (paper sections 2.2.1 and 2.3).

A rule is ``IF c1 AND ... AND cn THEN a1 AND ... AND am``. Conditions and actions are kept
as written (numbers and names, not indices) so a plan file round-trips exactly; a domain
gives them meaning (``samuel.lang.semantics``). Each rule carries, per control it names,
the profit-sharing statistics of SPEC section 3.
"""

from __future__ import annotations

import math
import pickle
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

    def values(self) -> tuple[float, float, float, int, int, int]:
        """The fields in their order (``samuel.cps.compile.STAT_FIELDS``)."""
        return (self.mean, self.var, self.strength, self.matched, self.active, self.fired)

    def load(self, values) -> None:
        """Set the fields from ``values()``-ordered numbers (counters made int)."""
        self.mean, self.var, self.strength, matched, active, fired = values
        self.matched, self.active, self.fired = int(matched), int(active), int(fired)

    @staticmethod
    def of(values) -> ControlStats:
        """From ``values()``-ordered numbers (counters made int), as ``load`` sets them."""
        stats = ControlStats()
        stats.load(values)
        return stats

    def copy(self) -> ControlStats:
        return ControlStats(*self.values())

    def __reduce__(self):  # plain arguments: plans cross processes every generation
        return (ControlStats, self.values())


_STAT_WIDTH = len(ControlStats().values())


class Key:
    """A dict's items as a hashable snapshot: the memo key of a rule's conditions or
    actions (``samuel.learn.operators``, ``samuel.cps.compile``).

    Made only by ``key_of``, which gives one ``Key`` object per content, so a key hashes
    and compares by identity, in C: a memo lookup then costs no call of Python code
    (hashing a memo's key tuple through a Python ``__hash__`` took about as long as the
    rest of the lookup). Clearing ``key_of``'s table when full can give equal contents
    two keys; a memo then misses and computes the same value again.
    """

    __slots__ = ("items",)

    def __init__(self, items: tuple) -> None:
        self.items = items


_KEYS: dict[tuple, Key] = {}
_KEYS_LIMIT = 1 << 17


def key_of(mapping: dict) -> Key:
    """The process's one ``Key`` for a dict's items. Rules made apart often have equal
    conditions (at generation 12 of an AUV run, 707 bodies held 431 distinct
    conditions): they share a key, so the memos keyed by it share their entries."""
    items = tuple(mapping.items())
    held = _KEYS.get(items)
    if held is None:
        if len(_KEYS) >= _KEYS_LIMIT:
            _KEYS.clear()
        held = _KEYS[items] = Key(items)
    return held


class Body:
    """What a rule does, its conditions and actions, with their keys and pickled form.

    A rule's conditions and actions are never changed in place once it exists (operators
    build new dicts), so the keys are made once per rule body and per process. Plans
    cross to the workers every generation: a rule then travels as the body's bytes,
    pickled once, and a worker that has seen those bytes reuses its ``Body``
    (``_BODIES``), so it unpickles each body once and its memos keep hitting.
    """

    __slots__ = ("conditions", "actions", "ckey", "akey", "_blob", "text", "compiled", "ops")

    def __init__(self, conditions: dict, actions: dict, blob: bytes | None = None) -> None:
        self.conditions = conditions
        self.actions = actions
        self.ckey = key_of(conditions)
        self.akey = key_of(actions)
        self._blob = blob
        self.text: tuple | None = None  # samuel.lang.format's lines for one layout
        self.compiled: tuple | None = None  # samuel.cps.compile's (table token, row)
        self.ops: tuple | None = None  # samuel.learn.operators' keys and value sets

    def blob(self) -> bytes:
        if self._blob is None:
            self._blob = pickle.dumps((self.conditions, self.actions),
                                      protocol=pickle.HIGHEST_PROTOCOL)
        return self._blob


_BODIES: dict[bytes, Body] = {}
_BODIES_LIMIT = 1 << 17


def _body_of(blob: bytes) -> Body:
    body = _BODIES.get(blob)
    if body is None:
        if len(_BODIES) >= _BODIES_LIMIT:
            _BODIES.clear()
        conditions, actions = pickle.loads(blob)
        body = _BODIES[blob] = Body(conditions, actions, blob)
    return body


def _rebuild(blob: bytes, stats: tuple, ident: int, parents: tuple[int, ...],
             born: int) -> Rule:
    """Unpickle a rule: its body from the process's cache, fresh statistics."""
    return _bare_rule(_body_of(blob),
                      {name: ControlStats(*values) for name, *values in stats}, ident,
                      parents, born)


def _bare_rule(body: Body, stats: dict[str, ControlStats], ident: int,
               parents: tuple[int, ...], born: int) -> Rule:
    """A rule without ``__init__``: unpickling makes thousands a generation. Like
    ``__post_init__``, it gives a control of the actions without statistics fresh ones.
    Sets every field of ``Rule``: a new field must be added here too."""
    if len(stats) < len(body.actions):
        for control in body.actions:
            stats.setdefault(control, ControlStats())
    rule = Rule.__new__(Rule)
    rule.__dict__.update(conditions=body.conditions, actions=body.actions, stats=stats,
                         id=ident, parents=parents, born=born, _body=body)
    return rule


def _rebuild_plan(blobs: list[bytes], controls: list[tuple[str, ...]], numbers: list,
                  ids: list[int], parents: list[tuple[int, ...]], born: list[int]) -> Plan:
    """Unpickle a plan packed by ``Plan.__reduce__``."""
    rules = []
    k = 0
    for blob, names, ident, par, b in zip(blobs, controls, ids, parents, born, strict=True):
        stats = {}
        for name in names:
            stats[name] = ControlStats(*numbers[k : k + _STAT_WIDTH])
            k += _STAT_WIDTH
        rules.append(_bare_rule(_body_of(blob), stats, ident, par, b))
    return Plan(rules)


@dataclass
class Rule:
    """One IF-THEN rule with its identity (id, parents, birth generation) and statistics.

    ``conditions`` maps sensor names to conditions (a sensor not named matches anything);
    ``actions`` maps control names to recommended settings; ``stats`` has one entry per
    control in ``actions``. Conditions and actions are never changed in place: copies
    and unpickled rules share them (``Body``); make a new dict to make a new rule.
    """

    conditions: dict[str, Condition]
    actions: dict[str, Action]
    stats: dict[str, ControlStats] = field(default_factory=dict)
    id: int = 0
    parents: tuple[int, ...] = ()
    born: int = 0
    _body: Body | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for control in self.actions:
            self.stats.setdefault(control, ControlStats())

    @property
    def body(self) -> Body:
        """The rule's ``Body`` (made on first use; remade if a dict was replaced)."""
        b = self._body
        if b is None or b.conditions is not self.conditions or b.actions is not self.actions:
            b = self._body = Body(self.conditions, self.actions)
        return b

    def strength(self) -> float:
        """The rule's overall strength: the mean of its per-control strengths."""
        if not self.stats:
            return 0.0
        total = 0  # left to right, as sum() adds floats on Python 3.11 (3.12 compensates)
        for s in self.stats.values():
            total += s.strength
        return total / len(self.stats)

    def fired(self) -> int:
        return max((s.fired for s in self.stats.values()), default=0)

    def same_behaviour(self, other: Rule) -> bool:
        """Same conditions and actions, whatever the statistics and identity."""
        return self.conditions == other.conditions and self.actions == other.actions

    def __reduce__(self):  # plans cross processes every generation: see ``Body``
        stats = tuple((name, *s.values()) for name, s in self.stats.items())
        return (_rebuild, (self.body.blob(), stats, self.id, self.parents, self.born))

    def copy(self) -> Rule:
        """A copy with its own statistics; the body (never changed in place) is shared."""
        return self.with_stats({k: v.copy() for k, v in self.stats.items()})

    def with_stats(self, stats: dict[str, ControlStats]) -> Rule:
        """This rule (body shared, same identity) with the statistics ``stats`` (kept, not
        copied); made without ``__init__``, as crossover and adoption copy thousands of
        rules a generation."""
        return _bare_rule(self.body, stats, self.id, self.parents, self.born)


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

    def __reduce__(self):
        """A plan pickles as a few flat lists, not rule by rule: plans cross to the
        workers every generation (a task of 12 plans: 1.2 to 1.7 ms to pickle against
        1.8 to 2.0). A rule object held twice (in one plan, or in two plans of one
        pickle or deep copy) comes back as two objects; a population's rules never are
        (``samuel.learn.loop._own_rules``)."""
        rules = self.rules
        return (_rebuild_plan, ([r.body.blob() for r in rules],
                                [tuple(r.stats) for r in rules],
                                [v for r in rules for st in r.stats.values()
                                 for v in st.values()],
                                [r.id for r in rules], [r.parents for r in rules],
                                [r.born for r in rules]))


def general_rule(controls: list[str] | tuple[str, ...], mean: float = 0.5) -> Rule:
    """The maximally general rule: for any sensor readings, take any action."""
    return Rule(
        conditions={},
        actions={c: ANY for c in controls},
        stats={c: ControlStats.fresh(mean) for c in controls},
    )
