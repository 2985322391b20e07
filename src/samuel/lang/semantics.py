"""What conditions and actions mean for a given domain: the value sets they stand for.

A condition over a linear, cyclic or structured sensor is a set of value indices; a pattern
condition is a (care, bits) pair. ``check_*`` raise ``Problem`` naming which part of the
condition is wrong, so the parser can point at its column.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from typing import Protocol

import numpy as np

from samuel.errors import QUOTED_WIDTH, did_you_mean, quoted
from samuel.lang.rule import Action, Any, Condition, Members, Pattern, Range, Rule
from samuel.lang.sensors import (
    INF,
    Control,
    CyclicSensor,
    LinearSensor,
    PatternSensor,
    Sensor,
    StructuredSensor,
    Value,
    value_text,
)


class Signature(Protocol):
    """What the rule language needs of a domain: its sensors and controls, in order."""

    sensors: Sequence[Sensor]
    controls: Sequence[Control]


class Problem(Exception):
    """A condition or action that is illegal for its sensor or control.

    ``part`` says where: ``"lo"``/``"hi"`` for range bounds, an int for the i-th listed
    value, ``None`` for the whole item.
    """

    def __init__(self, message: str, part: str | int | None = None, *,
                 ranged: bool = False) -> None:
        super().__init__(message)
        self.message = message
        self.part = part
        self.ranged = ranged  # a value outside a sensor's range, which the domain's
        # options may set: where the plan is read, ``in_domain`` says them


def with_options(sig: object) -> str:
    """`` with size=5`` (`` with its default options``): what a domain was set up with,
    for a value outside a sensor's range, which options may set; "" for a signature that
    is not a domain."""
    text = getattr(sig, "options_text", None)
    if not callable(text):
        return ""
    given = str(text()).strip()
    if given.startswith("(") and given.endswith(")"):
        return f" with {given[1:-1]}"
    return " with its default options" if getattr(sig, "OPTIONS", None) else ""


def in_domain(sig: object) -> str:
    """`` in reach with size=5``: the domain a sensor's range is read in ("" for a
    signature without a name)."""
    name = getattr(sig, "name", None)
    return f" in {name}{with_options(sig)}" if isinstance(name, str) and name else ""


def signature_of(domain: Signature | str | None) -> Signature | None:
    """A domain given by its name (``"auv"``) made with its default options (a Gymnasium
    one without a return range with a stand-in: ``domains.make_to_read``); anything
    else as given. The plan functions take either, as ``samuel.Policy`` does."""
    if isinstance(domain, str):
        from samuel import domains

        return domains.make_to_read(domain)
    return domain


def _said(value: Value) -> str:
    """A value as a message says it: a name quoted ('ahead'), a number as written (cut
    if very long), INF as the keyword."""
    if isinstance(value, str) and value != INF:
        return quoted(value)
    text = value_text(value)
    return text if len(text) <= QUOTED_WIDTH else f"{text[:QUOTED_WIDTH]}..."


def sensor_named(sig: Signature, name: str) -> Sensor:
    for s in sig.sensors:
        if s.name == name:
            return s
    names = [s.name for s in sig.sensors]
    hint = did_you_mean(name, names) or f" (the sensors: {', '.join(names)})"
    if any(c.name == name for c in sig.controls):
        raise Problem(f"{quoted(name)} is a control, not a sensor: conditions name "
                      f"sensors{hint}")
    raise Problem(f"unknown sensor {quoted(name)}{hint}")


def control_named(sig: Signature, name: str) -> Control:
    for c in sig.controls:
        if c.name == name:
            return c
    names = [c.name for c in sig.controls]
    hint = did_you_mean(name, names) or f" (the controls: {', '.join(names)})"
    if any(s.name == name for s in sig.sensors):
        raise Problem(f"{quoted(name)} is a sensor, not a control: actions name "
                      f"controls{hint}")
    raise Problem(f"unknown control {quoted(name)}{hint}")


_ALL_NAMES = 30
"""Names (nodes, settings) a message lists all of, up to this many: a list cut would hide
the one wanted. Numbers, in order, are cut to their ends (1, 2, 3, ..., 11, 12)."""


def _legal(sensor: Sensor | Control) -> str:
    names = sensor.settings if isinstance(sensor, Control) else sensor.value_names()
    shown = [value_text(v) for v in names]
    named = any(isinstance(v, str) and v != INF for v in names)
    if len(shown) > (_ALL_NAMES if named else 8):
        shown = shown[:3] + ["..."] + shown[-2:]
    return ", ".join(shown)


def _inf_hint(sensor: LinearSensor | CyclicSensor, value: str) -> str:
    """For ``inf`` or ``Inf``: the keyword is ``INF`` (keywords are upper case)."""
    if value.upper() != INF:
        return ""
    try:
        sensor.index(INF)
    except (KeyError, ValueError):
        return (f" (INF, in capitals, stands for 'nothing sensed', a value "
                f"{quoted(sensor.name)} does not have)")
    return " (did you mean INF? keywords are upper case)"


def _index(sensor: LinearSensor | CyclicSensor | StructuredSensor, value: Value, part) -> int:
    try:
        return sensor.index(value)
    except (KeyError, ValueError):
        pass
    if isinstance(value, str) and not isinstance(sensor, StructuredSensor) and value != INF:
        raise Problem(f"{_said(value)} is not a value of {sensor.kind} sensor "
                      f"{quoted(sensor.name)}{_inf_hint(sensor, value)}; values: "
                      f"{_legal(sensor)}", part)
    if value == INF:
        raise Problem(f"INF is only an upper bound, on a sensor with a 'nothing sensed' value "
                      f"({quoted(sensor.name)} has none)", part)
    if isinstance(sensor, StructuredSensor):
        hint = did_you_mean(str(value), list(sensor.nodes))
        raise Problem(f"{_said(value)} is not a node of {quoted(sensor.name)}{hint}; "
                      f"nodes: {_legal(sensor)}", part)
    if isinstance(sensor, LinearSensor):
        lo, hi = sensor.values[0], sensor.values[-1]
        if isinstance(value, (int, float)) and not lo <= value <= hi:
            span = f"only {value_text(lo)}" if lo == hi else \
                f"{value_text(lo)} .. {value_text(hi)}"
            raise Problem(f"{_said(value)} is out of range for {quoted(sensor.name)}: "
                          f"{span}", part, ranged=True)
    raise Problem(f"{_said(value)} is not a value of {sensor.kind} sensor "
                  f"{quoted(sensor.name)}; values: {_legal(sensor)}", part)


def _frozen(mask: np.ndarray) -> np.ndarray:
    mask.flags.writeable = False
    return mask


@lru_cache(maxsize=1 << 16)
def condition_mask(sensor: Sensor, cond: Condition) -> np.ndarray:
    """The set of value indices a condition admits, as a read-only boolean array.

    Not for pattern sensors. Cached: operators and the compiler ask again and again.
    """
    return _frozen(_condition_mask(sensor, cond))


def _condition_mask(sensor: Sensor, cond: Condition) -> np.ndarray:
    if isinstance(sensor, PatternSensor):
        raise TypeError("pattern conditions compile to (care, bits)")
    n = sensor.n_values
    mask = np.zeros(n, dtype=bool)
    if isinstance(cond, Any):
        mask[:] = True
        return mask
    if isinstance(sensor, (LinearSensor, CyclicSensor)) and isinstance(cond, Members):
        if not cond.values:
            raise Problem(f"empty list of values for {quoted(sensor.name)}")
        for i, v in enumerate(cond.values):
            mask[_index(sensor, v, i)] = True
        return mask
    if isinstance(sensor, LinearSensor):
        if not isinstance(cond, Range):
            raise Problem(f"linear sensor {quoted(sensor.name)} takes a range [lo .. hi]")
        lo = _index(sensor, cond.lo, "lo")
        hi = _index(sensor, cond.hi, "hi")
        if cond.lo == INF:
            raise Problem("INF is only an upper bound", "lo")
        if lo > hi:
            raise Problem(f"empty range: {value_text(cond.lo)} is above {value_text(cond.hi)} "
                          f"(only cyclic sensors wrap around)", "lo")
        mask[lo : hi + 1] = True
        return mask
    if isinstance(sensor, CyclicSensor):
        if not isinstance(cond, Range):
            raise Problem(f"cyclic sensor {quoted(sensor.name)} takes a range [lo .. hi]")
        lo = _index(sensor, cond.lo, "lo")
        hi = _index(sensor, cond.hi, "hi")
        if lo <= hi:
            mask[lo : hi + 1] = True
        else:
            mask[lo:] = True
            mask[: hi + 1] = True
        return mask
    # structured
    if not isinstance(cond, Members):
        raise Problem(f"structured sensor {quoted(sensor.name)} takes a list of nodes "
                      f"[a, b, ...]")
    if not cond.values:
        raise Problem(f"empty list of nodes for {quoted(sensor.name)}")
    for i, v in enumerate(cond.values):
        _index(sensor, v, i)
        for node in sensor.below(str(v)):
            mask[sensor.index(node)] = True
    return mask


@lru_cache(maxsize=1 << 16)
def pattern_bits(sensor: PatternSensor, cond: Condition) -> tuple[int, int]:
    """(care, bits) of a pattern condition: it admits reading x when x & care == bits."""
    if isinstance(cond, Any):
        return 0, 0
    if not isinstance(cond, Pattern):
        raise Problem(f'pattern sensor {quoted(sensor.name)} takes a string over 0, 1, # '
                      f'like "01#1"')
    text = cond.text
    if len(text) != sensor.length or set(text) - set("01#"):
        raise Problem(f"pattern for {quoted(sensor.name)} must be {sensor.length} characters "
                      f"of 0, 1, # (got {quoted(text)})")
    care = bits = 0
    for ch in text:
        care = (care << 1) | (ch != "#")
        bits = (bits << 1) | (ch == "1")
    return care, bits


@lru_cache(maxsize=1 << 16)
def action_mask(control: Control, action: Action) -> np.ndarray:
    """The settings an action recommends, as a read-only boolean array (cached)."""
    return _frozen(_action_mask(control, action))


def _action_mask(control: Control, action: Action) -> np.ndarray:
    mask = np.zeros(control.n_settings, dtype=bool)
    if isinstance(action, Any):
        mask[:] = True
        return mask
    if isinstance(action, Range) and control.numeric:
        lo, hi = action.lo, action.hi
        for k, name in (("lo", lo), ("hi", hi)):
            if name not in control.settings or isinstance(name, str):
                raise Problem(f"{_said(name)} is not a setting of {quoted(control.name)}; "
                              f"settings: {_legal(control)}", k)
        if lo > hi:
            raise Problem(f"empty range: {value_text(lo)} is above {value_text(hi)} (a range "
                          f"of settings does not wrap around)", "lo")
        for i, s in enumerate(control.settings):
            mask[i] = lo <= s <= hi
        return mask
    if not isinstance(action, Members):
        raise Problem(f"control {quoted(control.name)} takes a list of settings [a, b] or ANY")
    if not action.values:
        raise Problem(f"empty list of settings for {quoted(control.name)}")
    for i, v in enumerate(action.values):
        try:
            mask[control.index(v)] = True
        except KeyError:
            hint = did_you_mean(str(v), [str(s) for s in control.settings])
            raise Problem(f"{_said(v)} is not a setting of {quoted(control.name)}{hint}; "
                          f"settings: {_legal(control)}", i) from None
    return mask


def check_condition(sensor: Sensor, cond: Condition) -> None:
    """Raise ``Problem`` if the condition is not legal for the sensor."""
    if isinstance(sensor, PatternSensor):
        pattern_bits(sensor, cond)
    else:
        condition_mask(sensor, cond)


def check_rule(sig: Signature, rule: Rule) -> None:
    """Raise ``Problem`` for the first illegal condition or action of a rule."""
    for name, cond in rule.conditions.items():
        check_condition(sensor_named(sig, name), cond)
    for name, act in rule.actions.items():
        action_mask(control_named(sig, name), act)


def matches(sig: Signature, rule: Rule, readings: Sequence[int]) -> int:
    """Match score of a rule for readings (one index per sensor, in domain order).

    The score counts the sensors whose condition holds; a sensor the rule does not name
    counts as held, so a full match scores ``len(sig.sensors)`` (SPEC section 2).
    """
    score = 0
    for sensor, x in zip(sig.sensors, readings, strict=True):
        cond = rule.conditions.get(sensor.name)
        if cond is None:
            score += 1
        elif isinstance(sensor, PatternSensor):
            care, bits = pattern_bits(sensor, cond)
            score += (int(x) & care) == bits
        else:
            score += bool(condition_mask(sensor, cond)[int(x)])
    return score
