"""Compile plans to the arrays the decision kernel reads, and write learned statistics back.

DESIGN: a condition is a set of values. For linear, cyclic and structured sensors the set
is a row of ``cond[p, s, v, r]`` (1 if rule r of plan p admits value v of sensor s), laid
out so one sensor reading selects a contiguous row over rules. Pattern sensors compile to
(care, bits) words. An action is a bitmask over the control's settings; 0 means the rule
does not name the control. The arrays are derived and thrown away after use: the Plan
objects stay the source of truth.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from functools import lru_cache
from itertools import chain

import numpy as np

from samuel.lang.rule import Action, Condition, ControlStats, Plan
from samuel.lang.semantics import Signature, action_mask, condition_mask, pattern_bits
from samuel.lang.sensors import Control, PatternSensor, Sensor

STAT_FIELDS = tuple(f.name for f in fields(ControlStats))
"""The statistics of a rule for one control, in ``ControlStats.values()`` order."""
COUNTERS = ("matched", "active", "fired")
"""The integer fields of ``STAT_FIELDS``."""


@dataclass
class CompiledPlans:
    """A population slice as arrays (shapes use P plans, R rules, S sensors, C controls)."""

    cond: np.ndarray  # uint8 (P, S, V, R)
    care: np.ndarray  # uint64 (P, S_pattern, R)
    bits: np.ndarray  # uint64 (P, S_pattern, R)
    slot: np.ndarray  # int64 (S,): -1 for table sensors, else index into care/bits
    act: np.ndarray  # uint64 (P, C, R)
    n_settings: np.ndarray  # int64 (C,)
    mean: np.ndarray  # float64 (P, R, C)
    var: np.ndarray
    strength: np.ndarray
    matched: np.ndarray  # int64 (P, R, C)
    active: np.ndarray
    fired: np.ndarray
    n_rules: np.ndarray  # int64 (P,)
    cbits: np.ndarray | None = None  # uint64 (P, S, V, W): ``cond`` packed, 64 rules a word
    nbits: np.ndarray | None = None  # uint64 (P, C, W): the rules that name each control

    def __post_init__(self) -> None:
        if self.cbits is None:
            self.cbits = pack_rules(self.cond.astype(bool))
        if self.nbits is None:
            self.nbits = pack_rules(self.act != 0)

    def words(self) -> np.ndarray:
        """Scratch for ``decide``: (2, words per plan) uint64."""
        return np.zeros((2, self.cbits.shape[-1]), dtype=np.uint64)


def pack_rules(flags: np.ndarray) -> np.ndarray:
    """Boolean (..., R) to uint64 (..., ceil(R / 64)): bit r % 64 of word r // 64."""
    r = flags.shape[-1]
    n_w = max((r + 63) // 64, 1)
    padded = np.zeros(flags.shape[:-1] + (64 * n_w,), dtype=bool)
    padded[..., :r] = flags
    packed = np.packbits(padded, axis=-1, bitorder="little")
    return np.ascontiguousarray(packed).view("<u8").astype(np.uint64)


@lru_cache(maxsize=65536)
def _cond_set(sensor: Sensor, cond: Condition) -> np.ndarray:
    return condition_mask(sensor, cond).astype(np.uint8)


@lru_cache(maxsize=65536)
def _pattern(sensor: PatternSensor, cond: Condition) -> tuple[int, int]:
    return pattern_bits(sensor, cond)


@lru_cache(maxsize=65536)
def _act_bits(control: Control, action: Action) -> int:
    mask = action_mask(control, action)
    return sum(1 << int(k) for k in np.flatnonzero(mask))


@dataclass(frozen=True)
class _Layout:
    """Where each sensor goes in the arrays, for one signature."""

    slot: np.ndarray
    n_pat: int
    v_max: int


_LAYOUTS: dict[int, tuple[Signature, _Layout]] = {}
_COLUMNS: dict[tuple, tuple[Signature, tuple[np.ndarray, ...]]] = {}
_COLUMNS_LIMIT = 1 << 16


def _layout(sig: Signature) -> _Layout:
    held = _LAYOUTS.get(id(sig))
    if held is not None and held[0] is sig:
        return held[1]
    sensors = list(sig.sensors)
    slot = np.full(len(sensors), -1, dtype=np.int64)
    n_pat = 0
    for i, s in enumerate(sensors):
        if isinstance(s, PatternSensor):
            slot[i] = n_pat
            n_pat += 1
    v_max = max([s.n_values for s in sensors if not isinstance(s, PatternSensor)] + [1])
    layout = _Layout(slot, n_pat, v_max)
    _LAYOUTS[id(sig)] = (sig, layout)
    return layout


def _columns(sig: Signature, layout: _Layout, rule) -> tuple[np.ndarray, ...]:
    """One rule's column of every array: cond (S, V), care and bits (S_pattern,), act (C,).

    Memoized by the rule's conditions and actions: most rules of a generation were
    compiled in the one before.
    """
    body = rule.body
    key = (id(sig), body.ckey, body.akey)
    hit = _COLUMNS.get(key)
    if hit is not None and hit[0] is sig:  # an id can be reused once a domain is freed
        return hit[1]
    sensors, controls = sig.sensors, sig.controls
    cond = np.zeros((len(sensors), layout.v_max), dtype=np.uint8)
    care = np.zeros(max(layout.n_pat, 1), dtype=np.uint64)
    bits = np.zeros_like(care)
    act = np.zeros(len(controls), dtype=np.uint64)
    for i, sensor in enumerate(sensors):
        c = rule.conditions.get(sensor.name)
        j = layout.slot[i]
        if j >= 0:
            if c is not None:
                care[j], bits[j] = _pattern(sensor, c)
        elif c is None:
            cond[i, : sensor.n_values] = 1
        else:
            cond[i, : sensor.n_values] = _cond_set(sensor, c)
    for j, control in enumerate(controls):
        a = rule.actions.get(control.name)
        if a is not None:
            act[j] = np.uint64(_act_bits(control, a))
    if len(_COLUMNS) >= _COLUMNS_LIMIT:
        _COLUMNS.clear()
    _COLUMNS[key] = (sig, (cond, care, bits, act))
    return cond, care, bits, act


def compile_plans(plans: Sequence[Plan], sig: Signature) -> CompiledPlans:
    """Arrays for ``plans`` over the domain signature ``sig`` (conditions must be legal).

    Every rule's columns (memoized) are gathered into one array per kind and scattered
    into place in one step: the cost per rule is a lookup, not a numpy call.
    """
    layout = _layout(sig)
    controls = list(sig.controls)
    n_p, n_s, n_c = len(plans), len(sig.sensors), len(controls)
    r_max = max(max((len(p.rules) for p in plans), default=0), 1)
    cond = np.zeros((n_p, n_s, layout.v_max, r_max), dtype=np.uint8)
    care = np.zeros((n_p, max(layout.n_pat, 1), r_max), dtype=np.uint64)
    bits = np.zeros_like(care)
    act = np.zeros((n_p, n_c, r_max), dtype=np.uint64)
    stats = {f: np.zeros((n_p, r_max, n_c), dtype=np.int64 if f in COUNTERS
                         else np.float64) for f in STAT_FIELDS}
    n_rules = np.array([len(p.rules) for p in plans], dtype=np.int64)
    rules = [rule for plan in plans for rule in plan.rules]
    if rules:
        columns = [_columns(sig, layout, rule) for rule in rules]
        at_p = np.repeat(np.arange(n_p), n_rules)
        at_r = np.concatenate([np.arange(n) for n in n_rules])
        cond.transpose(0, 3, 1, 2)[at_p, at_r] = np.array([col[0] for col in columns])
        care.transpose(0, 2, 1)[at_p, at_r] = np.array([col[1] for col in columns])
        bits.transpose(0, 2, 1)[at_p, at_r] = np.array([col[2] for col in columns])
        acts = np.array([col[3] for col in columns])
        act.transpose(0, 2, 1)[at_p, at_r] = acts
        # statistics of the controls a rule names (rules x controls x STAT_FIELDS)
        names = [c.name for c in controls]
        unnamed = (0.0,) * len(STAT_FIELDS)
        flat = chain.from_iterable(
            st.values() if named and (st := rule.stats.get(name)) is not None else unnamed
            for rule, flags in zip(rules, acts.tolist(), strict=True)
            for name, named in zip(names, flags, strict=True))
        table = np.fromiter(flat, dtype=np.float64, count=len(rules) * n_c * len(STAT_FIELDS))
        table = table.reshape(len(rules), n_c, len(STAT_FIELDS))
        for k, f in enumerate(STAT_FIELDS):
            stats[f][at_p, at_r] = table[:, :, k]
    n_settings = np.array([c.n_settings for c in controls], dtype=np.int64)
    return CompiledPlans(cond, care, bits, layout.slot, act, n_settings, stats["mean"],
                         stats["var"], stats["strength"], stats["matched"], stats["active"],
                         stats["fired"], n_rules)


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
