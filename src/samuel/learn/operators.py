"""The rule-modification operators of the learning module (paper section 2.3.2.4; SPEC 3).

Every operator but DELETE is *creative*: it builds a new rule from a copy of one (or two)
rules of a plan and returns it, leaving the plan and its rules untouched; the caller adds
the rule. A creative operator has the signature

    fn(plan, trace, rng, ctx) -> Rule | None

and returns ``None`` when it has nothing to act on, or when the rule it would make behaves
exactly like a rule already in the plan (same condition sets, same recommended settings).
The new rule gets a fresh id (``ctx.new_id()``), its source rules' ids as ``parents`` and
``born = ctx.generation``. DELETE is ``delete(plan, ctx) -> Plan``.

Conditions are built back in value terms (``Range(300, 1000)``, never indices); a
condition of a new rule that admits every value of its sensor (built or inherited, e.g.
``ANY``) is omitted: the sensor is then "any". Randomness comes only from the
``numpy.random.Generator`` passed in; each docstring says what is drawn.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from itertools import chain
from typing import Any as _Any

import numpy as np

from samuel.cps.trace import SUCCESS, Trace
from samuel.lang.rule import (
    Action,
    Any,
    Body,
    Condition,
    ControlStats,
    Key,
    Members,
    Pattern,
    Plan,
    Range,
    Rule,
    key_of,
)
from samuel.lang.semantics import action_mask, condition_mask, pattern_bits
from samuel.lang.sensors import (
    Control,
    CyclicSensor,
    LinearSensor,
    PatternSensor,
    Sensor,
    StructuredSensor,
)
from samuel.learn.settings import LearnSettings
from samuel.learn.tracescan import candidate_rows
from samuel.learn.valuesets import (
    delete_survivors,
    overlapping_pairs,
    overlaps,
    supersets,
)

__all__ = [
    "CREATIVE",
    "OpContext",
    "creep",
    "delete",
    "generalize",
    "merge",
    "mutation",
    "specialize",
]


@dataclass
class OpContext:
    """What the operators need besides the plan, its trace and the random generator.

    ``domain``: sensors, controls, ``payoff_range`` and ``initial_mean()`` (a ``Domain``);
    ``generation``: the current generation (birth date of new rules, age for DELETE);
    ``new_id``: allocates a fresh rule id (called once per rule actually returned);
    ``facts``: what the operators read of the plan they build on (``PlanFacts``), made
    once, as every operator of one ``modify`` call builds on the same plan. A context
    serves one evaluated plan: its rules may be replaced (the facts check them by
    identity), their statistics must not change while it is in use.
    """

    domain: _Any
    generation: int
    settings: LearnSettings
    new_id: Callable[[], int]
    facts: PlanFacts | None = field(default=None, repr=False, compare=False)


# --------------------------------------------------------------------------------------
# Value sets of conditions and actions
# --------------------------------------------------------------------------------------

def _ceil_half(x: int) -> int:
    """ceil(x / 2) for a non-negative integer."""
    return (x + 1) // 2


def _pick(rng: np.random.Generator, seq: Sequence):
    return seq[int(rng.integers(len(seq)))]


def _sensor_map(domain) -> dict[str, Sensor]:
    return {s.name: s for s in domain.sensors}


def _control_map(domain) -> dict[str, Control]:
    return {c.name: c for c in domain.controls}


@lru_cache(maxsize=1 << 16)
def _mask(sensor: Sensor, cond: Condition | None) -> np.ndarray:
    """Value indices admitted (not for pattern sensors); ``None`` = sensor not named.

    Read-only and cached, like ``condition_mask``: a rule body new to a process (a worker
    meets those every generation) asks for one per sensor."""
    if cond is None:
        full = np.ones(sensor.n_values, dtype=bool)
        full.flags.writeable = False
        return full
    return condition_mask(sensor, cond)


def _bits(sensor: PatternSensor, cond: Condition | None) -> tuple[int, int]:
    return (0, 0) if cond is None else pattern_bits(sensor, cond)


@lru_cache(maxsize=1 << 16)
def _cond_set(sensor: Sensor, cond: Condition | None):
    """The condition's value set: a mask, or (care, bits) for a pattern; None when full.

    Cached: ``mask.all()`` alone costs more than the lookup."""
    if isinstance(sensor, PatternSensor):
        care, bits = _bits(sensor, cond)
        return None if care == 0 else (care, bits)
    mask = _mask(sensor, cond)
    return None if mask.all() else mask


def _is_full(sensor: Sensor, cond: Condition) -> bool:
    return _cond_set(sensor, cond) is None


def _admits(sensor: Sensor, cond: Condition | None, reading: int) -> bool:
    if cond is None:
        return True
    if isinstance(sensor, PatternSensor):
        care, bits = pattern_bits(sensor, cond)
        return (int(reading) & care) == bits
    return bool(condition_mask(sensor, cond)[int(reading)])


def _put(conds: dict[str, Condition], sensor: Sensor, cond: Condition | None) -> None:
    """Set a sensor's condition, omitting it when it admits every value."""
    if cond is None or _is_full(sensor, cond):
        conds.pop(sensor.name, None)
    else:
        conds[sensor.name] = cond


_MEMO: dict[tuple, _Any] = {}
_MEMO_LIMIT = 1 << 17


def _memo(key: tuple, make: Callable[..., _Any], *args: _Any) -> _Any:
    """A bounded memo of per-rule derived values (rules are re-examined every generation):
    ``make(*args)`` on a miss. Module-level makers, not closures: a hit then builds no
    function object.

    Keys hold the domain object (hashed by identity), so two domains never share
    entries; the values must not be mutated by callers.
    """
    try:
        return _MEMO[key]
    except KeyError:
        pass
    if len(_MEMO) >= _MEMO_LIMIT:
        _MEMO.clear()
    value = _MEMO[key] = make(*args)
    return value


def _rule_sets(domain, conditions: dict[str, Condition],
               key: Key | None = None) -> dict[str, _Any]:
    """Per named sensor whose condition is not full: its value set (see ``_cond_set``).

    ``key``, here and below: the conditions' (or actions') ``Key`` when they are a rule's
    (``rule.body``, made once), else one is made from the dict.
    """
    return _memo(("sets", domain, key or key_of(conditions)), _rule_sets_of, domain,
                 conditions)


def _rule_sets_of(domain, conditions: dict[str, Condition]) -> dict[str, _Any]:
    sensors = _sensor_map(domain)
    out = {}
    for name, cond in conditions.items():
        s = _cond_set(sensors[name], cond)
        if s is not None:
            out[name] = s
    return out


def _actions_key(domain, actions: dict[str, Action], key: Key | None = None) -> tuple:
    return _memo(("actions", domain, key or key_of(actions)), _actions_key_of, domain,
                 actions)


def _actions_key_of(domain, actions: dict[str, Action]) -> tuple:
    controls = _control_map(domain)
    return tuple(sorted((name, action_mask(controls[name], act).tobytes())
                        for name, act in actions.items()))


def _behaviour_key(domain, conditions: dict[str, Condition], actions: dict[str, Action],
                   body: Body | None = None):
    """Hashable key of what a rule does: equal keys = same condition sets and actions."""
    ckey = body.ckey if body is not None else key_of(conditions)
    ck = _memo(("behaviour", domain, ckey), _conditions_key_of, domain, conditions, ckey)
    return ck, _actions_key(domain, actions, body.akey if body is not None else None)


def _conditions_key_of(domain, conditions: dict[str, Condition], ckey: Key) -> tuple:
    sets = _rule_sets(domain, conditions, ckey)
    return tuple(sorted((name, s.tobytes() if isinstance(s, np.ndarray) else s)
                        for name, s in sets.items()))


def _layout(domain) -> tuple[int, np.ndarray]:
    """Width and segment starts of ``_rule_vector``: one segment per value set to test.

    A linear, cyclic or structured sensor is one segment (its value mask); a pattern
    sensor of length L is L segments of 2 (may the bit be 0, may it be 1), so that set
    inclusion and intersection of rules are bitwise on the whole vector and per segment.
    """
    def make() -> tuple[int, np.ndarray]:
        starts, width = [], 0
        for sensor in domain.sensors:
            parts = [2] * sensor.length if isinstance(sensor, PatternSensor) else \
                [sensor.n_values]
            for size in parts:
                starts.append(width)
                width += size
        return width, np.array(starts, dtype=np.intp)

    return _memo(("layout", domain), make)


def _rule_vector(domain, conditions: dict[str, Condition], key: Key | None = None) -> np.ndarray:
    """The value sets of a rule's conditions, every sensor, as one boolean vector."""
    return _memo(("vector", domain, key or key_of(conditions)), _rule_vector_of, domain,
                 conditions)


def _rule_vector_of(domain, conditions: dict[str, Condition]) -> np.ndarray:
    parts = []
    for sensor in domain.sensors:
        cond = conditions.get(sensor.name)
        if isinstance(sensor, PatternSensor):
            care, bits = _bits(sensor, cond)
            for i in range(sensor.length):
                bit = 1 << (sensor.length - 1 - i)
                fixed, one = bool(care & bit), bool(bits & bit)
                parts.append(np.array([not fixed or not one, not fixed or one]))
        else:
            parts.append(_mask(sensor, cond))
    return np.concatenate(parts) if parts else np.zeros(0, dtype=bool)


def _rule_matrix(domain, rules: Sequence[Rule]) -> np.ndarray:
    """The rules' ``_rule_vector``s as rows: bool (rules, width)."""
    return PlanFacts(domain, rules).matrix


def _superset_matrix(domain, rules: Sequence[Rule]) -> np.ndarray:
    """sup[j, i]: rule j's conditions admit every situation rule i's admit."""
    return supersets(_rule_matrix(domain, rules))


def _overlap_matrix(domain, rules: Sequence[Rule]) -> np.ndarray:
    """ovl[i, j]: for every sensor the two rules' value sets intersect."""
    return overlaps(_rule_matrix(domain, rules), _segment_bounds(domain))


def _segment_bounds(domain) -> np.ndarray:
    """The segments of ``_rule_vector`` as cut points (``overlaps``' ``bounds``)."""
    width, starts = _layout(domain)
    return np.append(starts, width)


# structured-sensor hierarchy helpers (sensors are frozen, hence hashable)

@lru_cache(maxsize=256)
def _below(sensor: StructuredSensor, node: str) -> frozenset[str]:
    return sensor.below(node)


@lru_cache(maxsize=256)
def _ancestors(sensor: StructuredSensor, node: str) -> frozenset[str]:
    return sensor.ancestors(node)


@lru_cache(maxsize=256)
def _depth(sensor: StructuredSensor, node: str) -> int:
    return sensor.depth(node)


def _siblings(sensor: StructuredSensor, node: str) -> list[str]:
    """Nodes sharing a parent with ``node`` (roots count as siblings of each other)."""
    parents = sensor.parents(node)
    if parents:
        kids = dict(sensor.children)
        pool = set().union(*(kids[p] for p in parents))
    else:
        pool = set(sensor.roots())
    return [n for n in sensor.nodes if n in pool and n != node]


# the parts of a condition, in index terms

def _span(sensor: LinearSensor, cond: Condition | None) -> tuple[int, int]:
    """Lowest and highest admitted index of a linear condition."""
    idx = np.flatnonzero(_mask(sensor, cond))
    return int(idx[0]), int(idx[-1])


def _last_grid(sensor: LinearSensor) -> int:
    """Highest index a lower bound may take (INF is only an upper bound)."""
    return len(sensor.values) - 1


def _linear_range(sensor: LinearSensor, lo: int, hi: int) -> Range:
    lo = min(lo, _last_grid(sensor))
    return Range(sensor.value(lo), sensor.value(hi))


def _cover_arc(mask: np.ndarray) -> tuple[int, int]:
    """(start, length) of the smallest arc covering a set of cyclic indices."""
    n = len(mask)
    if mask.all():
        return 0, n
    best_len, best_end, run = 0, 0, 0
    for i in range(2 * n):
        if mask[i % n]:
            run = 0
        else:
            run += 1
            if best_len < run < n:
                best_len, best_end = run, i
    return (best_end + 1) % n, n - best_len


def _arc(sensor: CyclicSensor, cond: Condition | None) -> tuple[int, int]:
    """(start, length) of a cyclic condition (its covering arc for a list of values)."""
    n = sensor.n_values
    if cond is None or isinstance(cond, Any):
        return 0, n
    if isinstance(cond, Range):
        lo, hi = sensor.index(cond.lo), sensor.index(cond.hi)
        return lo, (hi - lo) % n + 1
    return _cover_arc(condition_mask(sensor, cond))


def _cyclic_range(sensor: CyclicSensor, lo: int, hi: int) -> Range:
    """Range over the unwrapped arc lo..hi (full circle when it has n values or more)."""
    n = sensor.n_values
    if hi - lo + 1 >= n:
        lo, hi = 0, n - 1
    return Range(sensor.value(lo % n), sensor.value(hi % n))


def _nodes(sensor: StructuredSensor, cond: Condition | None) -> tuple[str, ...]:
    if cond is None or isinstance(cond, Any):
        return sensor.roots()
    return tuple(str(v) for v in cond.values)


def _text(sensor: PatternSensor, cond: Condition | None) -> str:
    if cond is None or isinstance(cond, Any):
        return "#" * sensor.length
    return cond.text


def _dedupe(values) -> tuple:
    out: list = []
    for v in values:
        if v not in out:
            out.append(v)
    return tuple(out)


def _listed_indices(sensor: LinearSensor | CyclicSensor, cond: Members) -> list[int]:
    return [sensor.index(v) for v in cond.values]


def _members_of(sensor, indices) -> Members:
    return Members(_dedupe(sensor.value(i) for i in indices))


# --------------------------------------------------------------------------------------
# What the operators read of a plan, made once per modify call
# --------------------------------------------------------------------------------------

class PlanFacts:
    """Per-rule values of one plan that several operators of a ``modify`` call read.

    Up to eight creative operators and DELETE look at the same evaluated plan in one
    call; each used to rebuild its rules' strengths, action keys and value-set matrix
    (about half of the operators' time at generation 50 of an AUV run). Each value is
    made on first use; ``extended`` adds the rules a call appended (DELETE's plan).
    """

    __slots__ = ("domain", "rules", "_strengths", "_bodies", "_matrix", "_behaviours",
                 "_candidates", "_pairs")

    def __init__(self, domain, rules: Sequence[Rule]) -> None:
        self.domain = domain
        self.rules = tuple(rules)
        self._strengths: np.ndarray | None = None
        self._bodies: list[tuple] | None = None
        self._matrix: np.ndarray | None = None
        self._behaviours: set | None = None
        self._candidates: dict[tuple, tuple[Trace, np.ndarray]] = {}
        self._pairs: tuple[list[int], list[int]] | None = None

    def holds(self, rules: Sequence[Rule]) -> bool:
        """Whether these are the facts of ``rules``: the same rule objects (or rules
        equal in every field, whose facts are the same)."""
        return self.rules == tuple(rules)  # identical items compare without __eq__

    @property
    def strengths(self) -> np.ndarray:
        """float64 (rules,): each rule's overall strength (``Rule.strength``)."""
        if self._strengths is None:
            self._strengths = np.array([r.strength() for r in self.rules], dtype=float)
        return self._strengths

    @property
    def bodies(self) -> list[tuple]:
        """Each rule's ``_body_facts``."""
        if self._bodies is None:
            domain = self.domain
            self._bodies = [_body_facts(domain, r.body) for r in self.rules]
        return self._bodies

    @property
    def akeys(self) -> list[tuple]:
        """Each rule's actions key (``_actions_key``): equal keys, equal actions."""
        return [b[1] for b in self.bodies]

    @property
    def matrix(self) -> np.ndarray:
        """The rules' value-set vectors as rows (``_rule_matrix``)."""
        if self._matrix is None:
            width, _ = _layout(self.domain)
            rows = [b[3] for b in self.bodies]
            self._matrix = np.concatenate(rows).reshape(len(rows), width) if rows else \
                np.zeros((0, width), dtype=bool)
        return self._matrix

    @property
    def behaviours(self) -> set:
        """The rules' behaviour keys (``_behaviour_key``), for ``_finish``."""
        if self._behaviours is None:
            self._behaviours = {b[2] for b in self.bodies}
        return self._behaviours

    def extended(self, extra: Sequence[Rule]) -> PlanFacts:
        """The facts of these rules followed by ``extra``, reusing what is made."""
        out = PlanFacts(self.domain, (*self.rules, *extra))
        more = PlanFacts(self.domain, extra)
        if self._strengths is not None:
            out._strengths = np.concatenate([self._strengths, more.strengths])
        if self._bodies is not None:
            out._bodies = self._bodies + more.bodies
        if self._matrix is not None:
            out._matrix = np.concatenate([self._matrix, more.matrix])
        return out


def _body_facts(domain, body: Body) -> tuple:
    """(domain, actions key, behaviour key, ``_rule_vector``) of a rule body, kept on the
    body (``Body.ops``) for the domain last asked: the memos' lookups cost more."""
    held = body.ops
    if held is not None and held[0] is domain:
        return held
    behaviour = _behaviour_key(domain, body.conditions, body.actions, body)
    held = body.ops = (domain, behaviour[1], behaviour,
                       _rule_vector(domain, body.conditions, body.ckey))
    return held


def facts_of(plan: Plan, ctx: OpContext) -> PlanFacts:
    """The context's facts of ``plan``, made anew when the plan is not the one they hold."""
    facts = ctx.facts
    if facts is None or facts.domain is not ctx.domain or not facts.holds(plan.rules):
        facts = ctx.facts = PlanFacts(ctx.domain, plan.rules)
    return facts


# --------------------------------------------------------------------------------------
# Building the new rule
# --------------------------------------------------------------------------------------

def _inherit(rule: Rule, controls, ctx: OpContext) -> dict[str, ControlStats]:
    """The source rule's mean and variance per control, counters reset, strength redone."""
    bias = ctx.settings.strength_bias
    out = {}
    for c in controls:
        s = rule.stats.get(c)
        mean, var = (s.mean, s.var) if s is not None else (ctx.domain.initial_mean(), 0.0)
        out[c] = ControlStats.fresh(mean, bias, var)
    return out


def _finish(plan: Plan, ctx: OpContext, conditions, actions, stats, parents) -> Rule | None:
    """The new rule, or None when a rule of the plan already behaves the same.

    Conditions that admit every value of their sensor (``ANY``, a full range) are omitted.
    """
    sensors = _sensor_map(ctx.domain)
    conditions = {k: c for k, c in conditions.items() if not _is_full(sensors[k], c)}
    if _behaviour_key(ctx.domain, conditions, actions) in facts_of(plan, ctx).behaviours:
        return None
    return Rule(conditions=dict(conditions), actions=dict(actions), stats=stats,
                id=ctx.new_id(), parents=tuple(parents), born=ctx.generation)


def _modify(plan: Plan, rng: np.random.Generator, ctx: OpContext, cond_fn, act_fn):
    """Copy a random rule and change one random condition or action of it."""
    if not plan.rules:
        return None
    rule = _pick(rng, plan.rules)
    items = [("c", n) for n in rule.conditions] + [("a", n) for n in rule.actions]
    if not items:
        return None
    kind, name = _pick(rng, items)
    conds, actions = dict(rule.conditions), dict(rule.actions)
    if kind == "c":
        sensor = _sensor_map(ctx.domain)[name]
        new = cond_fn(sensor, conds[name], rng)
        if new is None:
            return None
        _put(conds, sensor, new)
    else:
        new = act_fn(_control_map(ctx.domain)[name], actions[name], rng)
        if new is None:
            return None
        actions[name] = new
    return _finish(plan, ctx, conds, actions, _inherit(rule, actions, ctx), (rule.id,))


# --------------------------------------------------------------------------------------
# MUTATION
# --------------------------------------------------------------------------------------

def _mutate_condition(sensor: Sensor, cond: Condition, rng) -> Condition | None:
    if isinstance(sensor, PatternSensor):
        text = list(_text(sensor, cond))
        i = int(rng.integers(len(text)))
        text[i] = _pick(rng, [ch for ch in "01#" if ch != text[i]])
        return Pattern("".join(text))
    if isinstance(sensor, StructuredSensor):
        nodes = list(_nodes(sensor, cond))
        i = int(rng.integers(len(nodes)))
        others = [n for n in sensor.nodes if n != nodes[i]]
        if not others:
            return None
        nodes[i] = _pick(rng, others)
        return Members(_dedupe(nodes))
    if isinstance(cond, Members):
        listed = _listed_indices(sensor, cond)
        i = int(rng.integers(len(listed)))
        others = [k for k in range(sensor.n_values) if k != listed[i]]
        if not others:
            return None
        listed[i] = _pick(rng, others)
        return _members_of(sensor, listed)
    if isinstance(sensor, LinearSensor):
        lo, hi = _span(sensor, cond)
        if rng.integers(2) == 0:
            pool = [k for k in range(_last_grid(sensor) + 1) if k != lo]
            if not pool:
                return None
            lo = _pick(rng, pool)
        else:
            pool = [k for k in range(sensor.n_values) if k != hi]
            if not pool:
                return None
            hi = _pick(rng, pool)
        if lo > hi:
            lo, hi = hi, lo
        return _linear_range(sensor, lo, hi)
    # cyclic: any pair of values is a legal range
    n = sensor.n_values
    start, length = _arc(sensor, cond)
    bounds = [start, (start + length - 1) % n]
    which = int(rng.integers(2))
    pool = [k for k in range(n) if k != bounds[which]]
    if not pool:
        return None
    bounds[which] = _pick(rng, pool)
    return Range(sensor.value(bounds[0]), sensor.value(bounds[1]))


def _mutate_action(control: Control, action: Action, rng) -> Action | None:
    n = control.n_settings
    if not isinstance(action, Members):
        return Members((control.settings[int(rng.integers(n))],))
    listed = [control.index(v) for v in action.values]
    i = int(rng.integers(len(listed)))
    others = [k for k in range(n) if k not in listed] or [k for k in range(n) if k != listed[i]]
    if not others:
        return None
    listed[i] = _pick(rng, others)
    return Members(_dedupe(control.settings[k] for k in listed))


def mutation(plan: Plan, trace: Trace, rng: np.random.Generator, ctx: OpContext) -> Rule | None:
    """MUTATION: one value of a random rule's condition or action set to a random legal value.

    Draws: a rule (uniform), one of its conditions or actions (uniform), then
    linear range: which bound (lo/hi, 1/2 each) and its new grid value (uniform among the
    other legal values; INF only for hi of a sensor with "nothing sensed"; swapped if
    lo > hi); cyclic range: which bound and any other value; structured, or a list over a
    linear/cyclic sensor: which listed value and a random other value; pattern: a position
    and one of the two other characters of 0/1/#; action list: which setting and a random
    unlisted setting; action ANY or range: one random setting, which becomes the list.
    A condition ``ANY`` is mutated as the full range (full list of roots, all-``#``).
    Statistics: the source rule's mean and variance per control. ``trace`` is unused.
    """
    return _modify(plan, rng, ctx, _mutate_condition, _mutate_action)


# --------------------------------------------------------------------------------------
# CREEP
# --------------------------------------------------------------------------------------

def _neighbour_moves(listed: list[int], n: int, wrap: bool) -> list[tuple[int, int]]:
    """(position, new index) moving one listed index to an unlisted neighbour."""
    moves = []
    for pos, k in enumerate(listed):
        for j in (k - 1, k + 1):
            if wrap:
                j %= n
            if 0 <= j < n and j not in listed:
                moves.append((pos, j))
    return _dedupe(moves)


def _bound_moves(lo: int, hi: int, lo_max: int, hi_max: int) -> list[tuple[int, int]]:
    """(lo, hi) one step from [lo .. hi], staying lo <= hi, lo <= lo_max, hi <= hi_max."""
    moves = []
    if lo > 0:
        moves.append((lo - 1, hi))
    if lo < hi and lo + 1 <= lo_max:
        moves.append((lo + 1, hi))
    if hi > lo:
        moves.append((lo, hi - 1))
    if hi < hi_max:
        moves.append((lo, hi + 1))
    return moves


def _creep_condition(sensor: Sensor, cond: Condition, rng) -> Condition | None:
    if isinstance(sensor, PatternSensor):
        text = list(_text(sensor, cond))
        i = int(rng.integers(len(text)))
        text[i] = _pick(rng, "01") if text[i] == "#" else "#"
        return Pattern("".join(text))
    if isinstance(sensor, StructuredSensor):
        nodes = list(_nodes(sensor, cond))
        i = int(rng.integers(len(nodes)))
        sibs = [s for s in _siblings(sensor, nodes[i]) if s not in nodes]
        if not sibs:
            return None
        nodes[i] = _pick(rng, sibs)
        return Members(tuple(nodes))
    if isinstance(cond, Members):
        listed = _listed_indices(sensor, cond)
        moves = _neighbour_moves(listed, sensor.n_values, isinstance(sensor, CyclicSensor))
        if not moves:
            return None
        pos, j = _pick(rng, moves)
        listed[pos] = j
        return _members_of(sensor, listed)
    if isinstance(sensor, LinearSensor):
        lo, hi = _span(sensor, cond)
        moves = _bound_moves(lo, hi, _last_grid(sensor), sensor.n_values - 1)
        if not moves:
            return None
        return _linear_range(sensor, *_pick(rng, moves))
    n = sensor.n_values
    start, length = _arc(sensor, cond)
    lo, hi = start, start + length - 1
    moves = []
    if length < n:
        moves += [(lo - 1, hi), (lo, hi + 1)]
    if length > 1:
        moves += [(lo + 1, hi), (lo, hi - 1)]
    if not moves:
        return None
    lo, hi = _pick(rng, moves)
    return _cyclic_range(sensor, lo, hi)


def _creep_action(control: Control, action: Action, rng) -> Action | None:
    n = control.n_settings
    settings = control.settings
    if isinstance(action, Members):
        listed = [control.index(v) for v in action.values]
        moves = _neighbour_moves(listed, n, wrap=False)
        if not moves:
            return None
        pos, j = _pick(rng, moves)
        listed[pos] = j
        return Members(_dedupe(settings[k] for k in listed))
    if n < 2:
        return None
    if isinstance(action, Range):
        lo, hi = control.index(action.lo), control.index(action.hi)
        moves = _bound_moves(lo, hi, n - 1, n - 1)
        if not moves:
            return None
        lo, hi = _pick(rng, moves)
        return Range(settings[lo], settings[hi])
    # ANY: give up one extreme setting (numeric) or one random setting (named)
    if control.numeric:
        lo, hi = _pick(rng, [(1, n - 1), (0, n - 2)])
        return Range(settings[lo], settings[hi])
    drop = int(rng.integers(n))
    return Members(tuple(s for k, s in enumerate(settings) if k != drop))


def creep(plan: Plan, trace: Trace, rng: np.random.Generator, ctx: OpContext) -> Rule | None:
    """CREEP: like MUTATION, but the smallest possible change (one grid step).

    Draws: a rule (uniform), one of its conditions or actions (uniform), then one of the
    legal one-step moves (uniform): linear range: a bound one grid step down or up
    (lo <= hi, lo never INF); cyclic range: one end of the arc one step out or in
    (wrapping); list over a linear/cyclic sensor: a listed value to an unlisted neighbour;
    structured: a listed node (uniform) to an unlisted sibling (uniform; siblings share a
    parent, roots are siblings of each other); pattern: a position (uniform), ``0``/``1``
    becomes ``#``, ``#`` becomes ``0`` or ``1`` (1/2 each); action list: a listed setting to
    an unlisted neighbour in the control's order; action range: a bound one setting; action
    ANY: numeric, drop the lowest or the highest setting (a range); named, drop one random
    setting. Returns None when the drawn item admits no such move. Statistics inherited.
    """
    return _modify(plan, rng, ctx, _creep_condition, _creep_action)


# --------------------------------------------------------------------------------------
# SPECIALIZE
# --------------------------------------------------------------------------------------

def _strength_table(plan: Plan, controls: Sequence[Control]) -> np.ndarray:
    """strength[w, c] of rule w for control c (its overall strength if it has no stats)."""
    table = np.empty((len(plan), len(controls)))
    for w, rule in enumerate(plan.rules):
        for c, control in enumerate(controls):
            s = rule.stats.get(control.name)
            table[w, c] = s.strength if s is not None else rule.strength()
    return table


def _won_by_partial_match(matrix: np.ndarray, trace: Trace, ok: np.ndarray,
                          domain) -> np.ndarray:
    """ok-shaped: the winning rule of (e, t, c) does not match step (e, t) fully.

    Per control, not per step: a rule can win a control by partial match (the fallback
    of SPEC section 2) while another rule matches fully for another control. The
    evaluation's log says so (``trace.full``) when it has one; else one gather from the
    rules' value-set vectors (``matrix``, the plan's ``_rule_matrix``) tests every
    candidate at once.
    """
    logged = trace.full
    if logged is not None and logged.shape == ok.shape:
        return ok & ~logged
    out = np.zeros_like(ok)
    e, t, c = np.nonzero(ok)
    if len(e) == 0:
        return out
    winners = np.asarray(trace.winners)[e, t, c].astype(np.intp)
    readings = np.asarray(trace.readings)[e, t].astype(np.int64)
    columns = _reading_columns(domain, readings)
    full = matrix[winners[:, None], columns].all(axis=1)
    out[e, t, c] = ~full
    return out


def _reading_columns(domain, readings: np.ndarray) -> np.ndarray:
    """Per reading row, the ``_rule_vector`` column of each segment's value."""
    _, starts = _layout(domain)
    values = []
    for s, sensor in enumerate(domain.sensors):
        if isinstance(sensor, PatternSensor):
            values += [(readings[:, s] >> (sensor.length - 1 - i)) & 1
                       for i in range(sensor.length)]
        else:
            values.append(readings[:, s])
    return starts[None, :] + np.stack(values, axis=1)


def generality(domain, rule: Rule) -> float:
    """How general a rule is: the mean, over the domain's sensors, of the fraction of the
    sensor's values its condition admits (1 for the maximally general rule, about 0.5 for
    a rule SPECIALIZE made from it). Memoized per rule behaviour."""
    def make() -> float:
        total = 0.0
        for sensor in domain.sensors:
            cond = rule.conditions.get(sensor.name)
            if cond is None:
                total += 1.0
            elif isinstance(sensor, PatternSensor):
                care, _ = pattern_bits(sensor, cond)
                total += 2.0 ** -int(care).bit_count()
            else:
                total += float(condition_mask(sensor, cond).mean())
        return total / max(len(domain.sensors), 1)

    return _memo(("generality", domain, rule.body.ckey), make)


def _candidates(plan: Plan, trace: Trace, ctx: OpContext, *, partial: bool,
                low: bool) -> np.ndarray:
    """(e, t, c) rows: episode e successful, step t recorded, a plan rule won control c;
    made once per plan, trace and kind (``PlanFacts``), read-only."""
    facts = facts_of(plan, ctx)
    held = facts._candidates.get((partial, low))
    if held is not None and held[0] is trace:
        return held[1]
    cands = _find_candidates(plan, trace, facts, partial=partial, low=low)
    cands.flags.writeable = False
    facts._candidates[partial, low] = (trace, cands)
    return cands


def _find_candidates(plan: Plan, trace: Trace, facts: PlanFacts, *, partial: bool,
                     low: bool) -> np.ndarray:
    domain = facts.domain
    if trace.readings is None or trace.winners is None or trace.actions is None:
        return np.zeros((0, 3), dtype=np.int64)
    winners = np.asarray(trace.winners)
    n_e, n_t, _ = winners.shape
    logged = trace.full
    if partial and (logged is None or logged.shape != winners.shape):
        return _find_candidates_gathered(plan, trace, facts, low=low)
    success = np.asarray(trace.status)[:n_e] == SUCCESS
    table = np.zeros((1, 1))
    if low:
        # a rule wins only a control it names (SPEC section 2), so the evaluation's own
        # strengths, which the rules were given, serve (0 where a rule names no control)
        held = trace.stats
        table = np.ascontiguousarray(held[:, :, 2]) if held is not None and \
            held.shape[:2] == (len(plan), len(domain.controls)) else \
            _strength_table(plan, domain.controls)
    return candidate_rows(winners, success, np.asarray(trace.steps)[:n_e], len(plan),
                          logged if partial else np.zeros((1, 1, 1), dtype=bool), partial,
                          table, np.asarray(trace.payoffs, dtype=float)[:n_e], low)


def _find_candidates_gathered(plan: Plan, trace: Trace, facts: PlanFacts, *,
                              low: bool) -> np.ndarray:
    """``_find_candidates`` of partial wins for a trace without the kernel's full-match
    log: the rules' value sets are gathered instead (``_won_by_partial_match``)."""
    domain = facts.domain
    winners = np.asarray(trace.winners)
    n_e, n_t, _ = winners.shape
    ok = (winners >= 0) & (winners < len(plan))
    ok &= (np.asarray(trace.status)[:n_e] == SUCCESS)[:, None, None]
    ok &= (np.arange(n_t)[None, :] < np.asarray(trace.steps)[:n_e, None])[:, :, None]
    if ok.any():
        ok &= _won_by_partial_match(facts.matrix, trace, ok, domain)
    if low and ok.any():
        table = _strength_table(plan, domain.controls)
        strength = table[np.clip(winners, 0, max(len(plan) - 1, 0)),
                         np.arange(winners.shape[2])[None, None, :]]
        ok &= strength < np.asarray(trace.payoffs, dtype=float)[:n_e, None, None]
    return np.argwhere(ok)


def _specialize_linear(sensor: LinearSensor, cond, r: int) -> Condition:
    lo, hi = _span(sensor, cond)
    lo, hi = min(lo, r), max(hi, r)
    return _linear_range(sensor, lo + _ceil_half(r - lo), hi - _ceil_half(hi - r))


def _specialize_cyclic(sensor: CyclicSensor, cond, r: int, rng) -> Condition:
    n = sensor.n_values
    start, length = _arc(sensor, cond)
    if length >= n:
        lo, hi, rr = r - n // 2, r + n // 2, r
    else:
        lo, hi = start, start + length - 1
        d = (r - start) % n
        if d < length:
            rr = start + d
        else:
            lo, hi, rr = _grow_arc(n, lo, hi, d, rng)
    return _cyclic_range(sensor, lo + _ceil_half(rr - lo), hi - _ceil_half(hi - rr))


def _grow_arc(n: int, lo: int, hi: int, d: int, rng) -> tuple[int, int, int]:
    """Extend the arc lo..hi (d = reading - lo mod n lies outside) on its nearer side.

    Returns the new (lo, hi) and the reading's unwrapped position; a tie is drawn 1/2 each.
    """
    up = d - (hi - lo)
    down = n - d
    if up < down or (up == down and rng.integers(2) == 0):
        return lo, lo + d, lo + d
    return lo - down, hi, lo - down


def _specialize_structured(sensor: StructuredSensor, cond, r: int, rng) -> Condition:
    node = sensor.nodes[r]
    tops = [u for u in _nodes(sensor, cond) if node in _below(sensor, u)]
    if not tops:
        return Members((node,))
    top = min(tops, key=lambda u: _depth(sensor, u))
    target = _ceil_half(_depth(sensor, top) + _depth(sensor, node))
    ups = _ancestors(sensor, node)
    under = _below(sensor, top)
    cands = [a for a in sensor.nodes if a in ups and a in under]
    gap = min(abs(_depth(sensor, a) - target) for a in cands)
    return Members((_pick(rng, [a for a in cands if abs(_depth(sensor, a) - target) == gap]),))


def _pattern_cover(sensor: PatternSensor, cond, r: int) -> str:
    """The pattern text with the characters the reading contradicts turned into ``#``."""
    return "".join("#" if ch not in ("#", b) else ch
                   for ch, b in zip(_text(sensor, cond), sensor.text(r), strict=True))


def _specialize_pattern(sensor: PatternSensor, cond, r: int, rng) -> Condition:
    bits = sensor.text(r)
    text = list(_pattern_cover(sensor, cond, r))
    free = [i for i, ch in enumerate(text) if ch == "#"]
    if free:
        for i in rng.choice(free, size=_ceil_half(len(free)), replace=False):
            text[int(i)] = bits[int(i)]
    return Pattern("".join(text))


def _specialize_condition(sensor: Sensor, cond: Condition | None, r: int, rng) -> Condition:
    """The condition halved towards reading ``r`` (first widened to cover it if needed)."""
    if isinstance(sensor, PatternSensor):
        return _specialize_pattern(sensor, cond, r, rng)
    if isinstance(sensor, StructuredSensor):
        return _specialize_structured(sensor, cond, r, rng)
    if isinstance(sensor, LinearSensor):
        return _specialize_linear(sensor, cond, r)
    return _specialize_cyclic(sensor, cond, r, rng)


def specialize(plan: Plan, trace: Trace, rng: np.random.Generator,
               ctx: OpContext) -> Rule | None:
    """SPECIALIZE: a general rule that beat its prediction in a success, narrowed to a step.

    Candidates are (episode, step, control) of successful episodes whose winning rule for
    the control has a strength for it below the episode's payoff and is general: its
    ``generality`` is at least ``specialize_generality`` (0 turns the test off). Draws:
    one candidate (uniform); for a pattern sensor, which half (rounded up) of the ``#``
    positions get fixed to the reading's bits (uniform without replacement); for a
    structured sensor, among equally deep nodes at the middle depth (uniform); for a
    cyclic reading the rule's arc misses at equal distance on both sides, the side to
    extend (1/2 each).

    Each sensor of the domain is narrowed with probability ``specialize_sensors`` (one
    uniform draw per sensor, in sensor order; none at 1, the paper's "for each sensor"),
    else keeps the winner's condition. Narrowed: the winner's condition (or the full set
    when it names none) with both bounds moved halfway towards the reading, rounding
    towards it in index terms; a full circle of n values is the arc r - n//2 .. r + n//2.
    A reading the condition misses is first covered (linear: hull; cyclic: nearer side;
    structured: the reading node; pattern: mismatches become ``#``). Structured: the
    ancestor of the reading at the middle depth between the listed node it lies under (the
    shallowest such) and the reading. Actions: every control set to the setting taken at
    the step. Statistics: mean = the source rule's mean moved ``specialize_boost`` of the
    way to the episode's payoff (1: the payoff itself, the paper's "high initial
    strength"), variance 0. None when no candidate or a duplicate.
    """
    domain = ctx.domain
    cands = _candidates(plan, trace, ctx, partial=False, low=True)
    if len(cands) and ctx.settings.specialize_generality > 0:
        general = np.array([generality(domain, r) >= ctx.settings.specialize_generality
                            for r in plan.rules])
        cands = cands[general[trace.winners[cands[:, 0], cands[:, 1], cands[:, 2]]]]
    if len(cands) == 0:
        return None
    e, t, c = (int(x) for x in cands[int(rng.integers(len(cands)))])
    source = plan.rules[int(trace.winners[e, t, c])]
    conds: dict[str, Condition] = {}
    narrow = ctx.settings.specialize_sensors
    for s, sensor in enumerate(domain.sensors):
        cond = source.conditions.get(sensor.name)
        if narrow < 1.0 and rng.random() >= narrow:  # this sensor keeps the winner's
            _put(conds, sensor, cond)
            continue
        _put(conds, sensor, _specialize_condition(sensor, cond, int(trace.readings[e, t, s]),
                                                  rng))
    actions: dict[str, Action] = {
        control.name: Members((control.settings[int(trace.actions[e, t, k])],))
        for k, control in enumerate(domain.controls)
    }
    payoff = float(trace.payoffs[e])
    bias = ctx.settings.strength_bias
    boost = ctx.settings.specialize_boost
    stats = {}
    for name in actions:
        parent = source.stats.get(name)
        base = parent.mean if parent is not None else ctx.domain.initial_mean()
        stats[name] = ControlStats.fresh(base + boost * (payoff - base), bias, 0.0)
    return _finish(plan, ctx, conds, actions, stats, (source.id,))


# --------------------------------------------------------------------------------------
# GENERALIZE
# --------------------------------------------------------------------------------------

def _cover(sensor: Sensor, cond: Condition, r: int, rng) -> Condition:
    """The condition widened just enough to admit reading ``r``."""
    if isinstance(sensor, PatternSensor):
        return Pattern(_pattern_cover(sensor, cond, r))
    if isinstance(sensor, StructuredSensor):
        return Members(_dedupe((*_nodes(sensor, cond), sensor.nodes[r])))
    if isinstance(cond, Members):
        return Members(_dedupe((*cond.values, sensor.value(r))))
    if isinstance(sensor, LinearSensor):
        lo, hi = _span(sensor, cond)
        return _linear_range(sensor, min(lo, r), max(hi, r))
    n = sensor.n_values
    start, length = _arc(sensor, cond)
    lo, hi, _ = _grow_arc(n, start, start + length - 1, (r - start) % n, rng)
    return _cyclic_range(sensor, lo, hi)


def generalize(plan: Plan, trace: Trace, rng: np.random.Generator,
               ctx: OpContext) -> Rule | None:
    """GENERALIZE: a rule that won by partial match in a success, widened to match fully.

    Candidates are (episode, step, control) of successful episodes where a plan rule won
    the control without matching the step's readings fully (per control: another rule may
    have matched fully for another control). Draws: one candidate (uniform); for a cyclic
    reading missed by the same number of steps on both sides, the side to extend (1/2).
    Each failing condition is widened just enough: linear, the bound on the reading's side
    moves to it; cyclic, the nearer end of the arc; structured (or a list of values), the
    reading is added; pattern, the mismatching characters become ``#``. Actions and the
    mean/variance per control are the winner's. None when no candidate or a duplicate.
    """
    domain = ctx.domain
    cands = _candidates(plan, trace, ctx, partial=True, low=False)
    if len(cands) == 0:
        return None
    e, t, c = (int(x) for x in cands[int(rng.integers(len(cands)))])
    source = plan.rules[int(trace.winners[e, t, c])]
    conds = dict(source.conditions)
    for s, sensor in enumerate(domain.sensors):
        cond = conds.get(sensor.name)
        r = int(trace.readings[e, t, s])
        if cond is not None and not _admits(sensor, cond, r):
            _put(conds, sensor, _cover(sensor, cond, r, rng))
    actions = dict(source.actions)
    return _finish(plan, ctx, conds, actions, _inherit(source, actions, ctx), (source.id,))


# --------------------------------------------------------------------------------------
# MERGE
# --------------------------------------------------------------------------------------

def _hull(sensor: Sensor, a: Condition, b: Condition) -> Condition | None:
    """The smallest condition of the sensor's form admitting both (None: any)."""
    if _is_full(sensor, a) or _is_full(sensor, b):
        return None
    if isinstance(sensor, PatternSensor):
        return Pattern("".join(x if x == y else "#"
                               for x, y in zip(_text(sensor, a), _text(sensor, b), strict=True)))
    if isinstance(sensor, StructuredSensor):
        return Members(_dedupe((*_nodes(sensor, a), *_nodes(sensor, b))))
    if isinstance(sensor, LinearSensor):
        lo_a, hi_a = _span(sensor, a)
        lo_b, hi_b = _span(sensor, b)
        return _linear_range(sensor, min(lo_a, lo_b), max(hi_a, hi_b))
    start, length = _cover_arc(condition_mask(sensor, a) | condition_mask(sensor, b))
    return _cyclic_range(sensor, start, start + length - 1)


def _median(values: np.ndarray) -> float:
    """``float(np.median(values))`` of finite floats, bit for bit (the middle one, or the
    two middle ones' sum halved, as numpy's mean of two), without numpy's 170 us a call."""
    s = sorted(values.tolist())
    n = len(s)
    return s[n // 2] if n % 2 else (s[n // 2 - 1] + s[n // 2]) / 2


def _merge_pairs(facts: PlanFacts) -> tuple[list[int], list[int]]:
    """MERGE's qualifying pairs (i < j by plan index), grouped by actions in the order of
    each group's first strong rule, then row by row: the two rules of each pair."""
    if facts._pairs is not None:
        return facts._pairs
    strengths = facts.strengths
    strong = np.flatnonzero(strengths >= _median(strengths))
    groups: dict[tuple, list[int]] = {}
    akeys = facts.akeys
    for i in strong.tolist():
        groups.setdefault(akeys[i], []).append(i)
    members = [index for index in groups.values() if len(index) > 1]
    if not members:
        facts._pairs = ([], [])
        return facts._pairs
    rows = np.fromiter(chain.from_iterable(members), dtype=np.int64,
                       count=sum(map(len, members)))
    starts = np.zeros(len(members) + 1, dtype=np.int64)
    np.cumsum([len(index) for index in members], out=starts[1:])
    first, second = overlapping_pairs(facts.matrix, _segment_bounds(facts.domain), rows,
                                      starts)
    facts._pairs = (first.tolist(), second.tolist())
    return facts._pairs


def merge(plan: Plan, trace: Trace, rng: np.random.Generator, ctx: OpContext) -> Rule | None:
    """MERGE: the hull of two strong rules with the same actions and overlapping conditions.

    Strong: overall strength at or above the plan's median. Overlapping: for every sensor
    both rules name, their value sets intersect. Draws: a random order of the qualifying
    pairs (a permutation); the first pair whose hull is not already in the plan is merged.
    Hull: linear, [min lo .. max hi]; cyclic, the smallest arc covering both; structured,
    the union of the node lists (first rule's order, no duplicates); pattern, differing
    characters become ``#``; a sensor only one rule names is dropped. Actions: the first
    rule's; statistics per control: mean of the two means, the larger variance.
    ``trace`` is unused.
    """
    domain = ctx.domain
    rules = plan.rules
    if len(rules) < 2:
        return None
    first, second = _merge_pairs(facts_of(plan, ctx))
    if not len(first):
        return None
    sensors = _sensor_map(domain)
    bias = ctx.settings.strength_bias
    mean0 = domain.initial_mean()
    for p in rng.permutation(len(first)).tolist():
        a, b = rules[first[p]], rules[second[p]]
        conds: dict[str, Condition] = {}
        for name in a.conditions:
            if name in b.conditions:
                _put(conds, sensors[name], _hull(sensors[name], a.conditions[name],
                                                 b.conditions[name]))
        actions = dict(a.actions)
        stats = {}
        for name in actions:
            sa, sb = a.stats.get(name), b.stats.get(name)
            means = [s.mean if s is not None else mean0 for s in (sa, sb)]
            var = max(s.var if s is not None else 0.0 for s in (sa, sb))
            stats[name] = ControlStats.fresh(0.5 * (means[0] + means[1]), bias, var)
        rule = _finish(plan, ctx, conds, actions, stats, (a.id, b.id))
        if rule is not None:
            return rule
    return None


# --------------------------------------------------------------------------------------
# DELETE
# --------------------------------------------------------------------------------------

def delete(plan: Plan, ctx: OpContext, trace: Trace | None = None) -> Plan:
    """DELETE: shrink a plan above ``delete_trigger`` rules back to the trigger.

    Candidates (never a rule younger than ``min_age`` generations): inactive (not active
    in any episode of the latest evaluation, ``trace``, whose rules are the plan's first
    ones; without a trace: never fired),
    weak (strength below ``lo + delete_strength * (hi - lo)`` of the payoff range) or
    subsumed (another rule still in the plan, at least as strong, with the same actions and
    conditions admitting a superset for every sensor). Candidates go weakest first (ties:
    plan order) until the plan is back at the trigger. Draws nothing. The rules are shared
    with the input plan; a new ``Plan`` is returned, never an empty one.
    """
    s = ctx.settings
    rules = list(plan.rules)
    n = len(rules)
    if n <= s.delete_trigger:
        return Plan(rules)
    domain = ctx.domain
    lo, hi = domain.payoff_range
    threshold = lo + s.delete_strength * (hi - lo)
    facts = _delete_facts(rules, ctx)
    idle = np.zeros(n, dtype=bool)
    seen = 0
    if trace is not None and trace.active is not None:
        n_e, n_r, n_c = trace.active.shape  # two contiguous reductions: 4 times faster
        recent = trace.active.reshape(n_e, n_r * n_c).any(axis=0).reshape(n_r, n_c).any(1)
        seen = min(len(recent), n)
        idle[:seen] = ~recent[:seen]
    idle[seen:] = [r.fired() == 0 for r in rules[seen:]]
    akeys = facts.akeys
    ids = {k: g for g, k in enumerate(dict.fromkeys(akeys))}
    group = np.array([ids[k] for k in akeys])
    strength = facts.strengths
    young = np.array([ctx.generation - r.born < s.min_age for r in rules])
    # j subsumes i: same actions, at least as strong, a superset (tested as needed)
    alive = delete_survivors(facts.matrix, group, strength,
                             np.argsort(strength, kind="stable"), young,
                             idle | (strength < threshold), max(s.delete_trigger, 1))
    return Plan([r for r, keep in zip(rules, alive.tolist(), strict=True) if keep])


def _delete_facts(rules: list[Rule], ctx: OpContext) -> PlanFacts:
    """Facts of DELETE's rules: the context's plan extended by the rules ``modify`` added
    (the usual case), else made anew."""
    held = ctx.facts
    if held is not None and held.domain is ctx.domain and len(held.rules) <= len(rules) \
            and held.holds(rules[: len(held.rules)]):
        return held.extended(rules[len(held.rules):])
    return PlanFacts(ctx.domain, rules)


CREATIVE: dict[str, Callable[[Plan, Trace, np.random.Generator, OpContext], Rule | None]] = {
    "mutation": mutation,
    "creep": creep,
    "specialize": specialize,
    "generalize": generalize,
    "merge": merge,
}
"""The creative operators by name (the names of the ``rate_*`` settings)."""
