"""Compile plans to the arrays the decision kernel reads, and write learned statistics back.

DESIGN: a condition is a set of values. For linear, cyclic and structured sensors the set
is a column of ``cond[p, offset[s] + v, r]`` (1 if rule r of plan p admits value v of
sensor s), laid out so one sensor reading selects a contiguous row over rules. Pattern
sensors compile to (care, bits) words. An action is a bitmask over the control's
settings; 0 means the rule does not name the control. The arrays are derived and thrown
away after use: the Plan objects stay the source of truth.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from functools import lru_cache
from itertools import chain

import numpy as np
from numba import njit, uint64

from samuel.errors import RuleSyntaxError, SamuelError
from samuel.lang.rule import Action, Condition, ControlStats, Plan, Rule
from samuel.lang.semantics import (
    Problem,
    Signature,
    action_mask,
    check_rule,
    condition_mask,
    pattern_bits,
    with_options,
)
from samuel.lang.sensors import Control, PatternSensor, Sensor

STAT_FIELDS = tuple(f.name for f in fields(ControlStats))
"""The statistics of a rule for one control, in ``ControlStats.values()`` order."""
COUNTERS = ("matched", "active", "fired")
"""The integer fields of ``STAT_FIELDS``."""


@dataclass
class CompiledPlans:
    """A population slice as arrays (shapes use P plans, R rules, S sensors, C controls).

    ``cond`` is ragged over the sensors: sensor s's values are rows ``offset[s]`` to
    ``offset[s] + n_values - 1`` (N rows in all), so a plan's table holds each sensor's
    own values, not S times the largest sensor's (AUV: 365 rows, not 12 x 161).
    """

    cond: np.ndarray  # uint8 (P, N, R)
    care: np.ndarray  # uint64 (P, S_pattern, R)
    bits: np.ndarray  # uint64 (P, S_pattern, R)
    slot: np.ndarray  # int64 (S,): -1 for table sensors, else index into care/bits
    offset: np.ndarray  # int64 (S,): a table sensor's first row of cond/cbits (else 0)
    act: np.ndarray  # uint64 (P, C, R)
    n_settings: np.ndarray  # int64 (C,)
    mean: np.ndarray  # float64 (P, R, C)
    var: np.ndarray
    strength: np.ndarray
    matched: np.ndarray  # int64 (P, R, C)
    active: np.ndarray
    fired: np.ndarray
    n_rules: np.ndarray  # int64 (P,)
    cbits: np.ndarray  # uint64 (P, N, W): ``cond`` packed, bit r % 64 of word r // 64
    nbits: np.ndarray  # uint64 (P, C, W): the rules that name each control, packed

    def words(self) -> np.ndarray:
        """Scratch for ``decide``: (2, words per plan) uint64."""
        return np.zeros((2, self.cbits.shape[-1]), dtype=np.uint64)


@lru_cache(maxsize=65536)
def _cond_set(sensor: Sensor, cond: Condition) -> np.ndarray:
    return condition_mask(sensor, cond).astype(np.uint8)


@lru_cache(maxsize=256)
def _all_set(sensor: Sensor) -> np.ndarray:
    """The value flags of a condition the rule does not name: every value."""
    return np.ones(sensor.n_values, dtype=np.uint8)


@lru_cache(maxsize=65536)
def _pattern(sensor: PatternSensor, cond: Condition) -> tuple[int, int]:
    return pattern_bits(sensor, cond)


@lru_cache(maxsize=65536)
def _act_bits(control: Control, action: Action) -> int:
    mask = action_mask(control, action)
    return sum(1 << int(k) for k in np.flatnonzero(mask))


class _Columns:
    """Every rule body compiled for one signature, one row each: ``cond`` (its N rows of
    value flags), ``care``/``bits`` (its pattern words) and ``act`` (its setting bits).

    A plan's arrays are gathered from these rows by index. Most rules of a generation
    were compiled in the one before, so a rule costs a lookup: its ``Body`` keeps its
    row (``Body.compiled``), and bodies with equal conditions and actions share one row.
    """

    LIMIT = 1 << 16  # rows; a full table is replaced by an empty one

    def __init__(self, sig: Signature) -> None:
        self.sig = sig
        self.token = object()  # what a Body holds: not the table, which a full one frees
        sensors = list(sig.sensors)
        self.slot = np.full(len(sensors), -1, dtype=np.int64)
        self.offset = np.zeros(len(sensors), dtype=np.int64)
        n_pat = n_rows = 0
        for i, s in enumerate(sensors):
            if isinstance(s, PatternSensor):
                self.slot[i] = n_pat
                n_pat += 1
            else:
                self.offset[i] = n_rows
                n_rows += s.n_values
        self.n_rows = max(n_rows, 1)
        self._slots = self.slot.tolist()
        self.index: dict[tuple, int] = {}
        self.n = 0
        self.cond = np.zeros((0, self.n_rows), dtype=np.uint8)
        self.care = np.zeros((0, max(n_pat, 1)), dtype=np.uint64)
        self.bits = np.zeros_like(self.care)
        self.act = np.zeros((0, len(sig.controls)), dtype=np.uint64)

    def row(self, rule: Rule) -> int:
        body = rule.body
        held = body.compiled
        if held is not None and held[0] is self.token:
            return held[1]
        key = (body.ckey, body.akey)
        i = self.index.get(key)
        if i is None:
            i = self.index[key] = self._add(rule)
        body.compiled = (self.token, i)
        return i

    def _add(self, rule: Rule) -> int:
        try:  # once per new body: a plan built in Python, or parsed without its domain,
            check_rule(self.sig, rule)  # may name what the domain lacks, which the
        except Problem as e:  # columns below would silently drop
            name = getattr(self.sig, "name", "")
            given = with_options(self.sig) if e.ranged else ""
            raise RuleSyntaxError(f"rule {rule.id} does not fit domain {name}{given}: "
                                  f"{e.message}", filename="plan") from None
        i = self.n
        if i == len(self.cond):
            grow = max(64, len(self.cond))
            self.cond = np.concatenate([self.cond, np.zeros((grow, self.n_rows), np.uint8)])
            for name in ("care", "bits", "act"):
                old = getattr(self, name)
                setattr(self, name, np.concatenate([old, np.zeros((grow, old.shape[1]),
                                                                   np.uint64)]))
        conditions = rule.conditions
        parts = []  # the table sensors' value flags, in row order: one assignment
        for sensor, j in zip(self.sig.sensors, self._slots, strict=True):
            c = conditions.get(sensor.name)
            if j >= 0:
                if c is not None:
                    self.care[i, j], self.bits[i, j] = _pattern(sensor, c)
            else:
                parts.append(_all_set(sensor) if c is None else _cond_set(sensor, c))
        if parts:  # the row's width is the table sensors' values, in this order
            self.cond[i] = np.concatenate(parts)
        actions = rule.actions
        for j, control in enumerate(self.sig.controls):
            a = actions.get(control.name)
            if a is not None:
                self.act[i, j] = np.uint64(_act_bits(control, a))
        self.n += 1
        return i


_TABLES: dict[int, _Columns] = {}
_TABLES_LIMIT = 8  # signatures; the oldest table goes first


def _table(sig: Signature) -> _Columns:
    """The table of ``sig`` (a table holds its signature, so ``id(sig)`` stays its own)."""
    table = _TABLES.get(id(sig))
    if table is None or table.n >= _Columns.LIMIT:
        if table is None and len(_TABLES) >= _TABLES_LIMIT:
            del _TABLES[next(iter(_TABLES))]
        table = _TABLES[id(sig)] = _Columns(sig)
    return table


@njit(cache=True)
def _gather(rows, at_p, at_r, t_cond, t_care, t_bits, t_act, cond, care, bits, act, cbits,
            nbits):
    """Rule i of the batch is table row ``rows[i]``, rule ``at_r[i]`` of plan ``at_p[i]``:
    copy its columns into place and set its bit in the packed tables."""
    for i in range(rows.shape[0]):
        src = rows[i]
        p = at_p[i]
        r = at_r[i]
        w = r >> 6
        bit = uint64(1) << uint64(r & 63)
        for v in range(t_cond.shape[1]):
            if t_cond[src, v]:
                cond[p, v, r] = 1
                cbits[p, v, w] |= bit
        for j in range(t_care.shape[1]):
            care[p, j, r] = t_care[src, j]
            bits[p, j, r] = t_bits[src, j]
        for c in range(t_act.shape[1]):
            m = t_act[src, c]
            act[p, c, r] = m
            if m != 0:
                nbits[p, c, w] |= bit


@njit(cache=True)
def _scatter_stats(rows, at_p, at_r, t_act, values, mean, var, strength, matched, active,
                   fired):
    """Rule i's statistics (``values[i, c]``, ``STAT_FIELDS`` order) into place; those of
    a control the rule does not name are multiplied by 0 (its slot stays 0)."""
    for i in range(rows.shape[0]):
        p = at_p[i]
        r = at_r[i]
        for c in range(values.shape[1]):
            k = 1.0 if t_act[rows[i], c] != 0 else 0.0  # x * 1.0 is x, bit for bit
            mean[p, r, c] = values[i, c, 0] * k
            var[p, r, c] = values[i, c, 1] * k
            strength[p, r, c] = values[i, c, 2] * k
            matched[p, r, c] = np.int64(values[i, c, 3] * k)
            active[p, r, c] = np.int64(values[i, c, 4] * k)
            fired[p, r, c] = np.int64(values[i, c, 5] * k)


MAX_PLAN_RULES = 2**15 - 1
"""The most rules a plan may have: the step logs record winners as 16-bit rule indices."""


def compile_plans(plans: Sequence[Plan], sig: Signature) -> CompiledPlans:
    """Arrays for ``plans`` over the domain signature ``sig`` (conditions must be legal).

    Every rule's columns are a row of the signature's table (``_Columns``), compiled once
    per body; the plans' arrays are gathered from those rows in one compiled pass.
    """
    table = _table(sig)
    n_p, n_c = len(plans), len(sig.controls)
    r_max = max(max((len(p.rules) for p in plans), default=0), 1)
    if r_max > MAX_PLAN_RULES:  # step logs hold rule indices as int16
        raise SamuelError(f"a plan of {r_max} rules: the performance module takes at most "
                          f"{MAX_PLAN_RULES:,} (learning keeps plans to max_rules, at most "
                          f"4,096)")
    n_w = (r_max + 63) // 64
    cond = np.zeros((n_p, table.n_rows, r_max), dtype=np.uint8)
    care = np.zeros((n_p, table.care.shape[1], r_max), dtype=np.uint64)
    bits = np.zeros_like(care)
    act = np.zeros((n_p, n_c, r_max), dtype=np.uint64)
    cbits = np.zeros((n_p, table.n_rows, n_w), dtype=np.uint64)
    nbits = np.zeros((n_p, n_c, n_w), dtype=np.uint64)
    stats = {f: np.zeros((n_p, r_max, n_c), dtype=np.int64 if f in COUNTERS
                         else np.float64) for f in STAT_FIELDS}
    n_rules = np.array([len(p.rules) for p in plans], dtype=np.int64)
    rules = [rule for plan in plans for rule in plan.rules]
    if rules:
        rows = np.fromiter(map(table.row, rules), dtype=np.int64, count=len(rules))
        at_p = np.repeat(np.arange(n_p, dtype=np.int64), n_rules)
        at_r = np.arange(len(rules), dtype=np.int64) - np.repeat(np.cumsum(n_rules) - n_rules,
                                                                 n_rules)
        _gather(rows, at_p, at_r, table.cond, table.care, table.bits, table.act, cond, care,
                bits, act, cbits, nbits)
        # statistics of the controls a rule names (rules x controls x STAT_FIELDS)
        names = [c.name for c in sig.controls]
        unnamed = (0.0,) * len(STAT_FIELDS)
        flat = chain.from_iterable(
            st.values() if (st := rule.stats.get(name)) is not None else unnamed
            for rule in rules for name in names)
        values = np.fromiter(flat, dtype=np.float64, count=len(rules) * n_c * len(STAT_FIELDS))
        _scatter_stats(rows, at_p, at_r, table.act,
                       values.reshape(len(rules), n_c, len(STAT_FIELDS)),
                       *(stats[f] for f in STAT_FIELDS))
    n_settings = np.array([c.n_settings for c in sig.controls], dtype=np.int64)
    return CompiledPlans(cond, care, bits, table.slot, table.offset, act, n_settings,
                         stats["mean"], stats["var"], stats["strength"], stats["matched"],
                         stats["active"], stats["fired"], n_rules, cbits, nbits)


def write_back(plans: Sequence[Plan], compiled: CompiledPlans, sig: Signature) -> None:
    """Copy the learned statistics from the arrays into the plans' rules (Lamarckian)."""
    names = [c.name for c in sig.controls]
    for p, plan in enumerate(plans):
        n = len(plan.rules)
        mean, var, strength, matched, active, fired = (
            getattr(compiled, f)[p, :n].tolist() for f in STAT_FIELDS)
        for r, rule in enumerate(plan.rules):
            for j, name in enumerate(names):
                st = rule.stats.get(name)
                if st is None:
                    continue
                st.mean, st.var, st.strength = mean[r][j], var[r][j], strength[r][j]
                st.matched, st.active, st.fired = matched[r][j], active[r][j], fired[r][j]
