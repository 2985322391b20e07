"""Write plans as text in the canonical plan-file layout (the inverse of ``parse``).

Every rule gets its ``RULE`` header and a ``STATS`` line per control it names; floats are
written with ``repr`` so ``parse_plan(format_plan(p)) == p`` exactly. Anything that could
not be read back (a name with a space, a non-finite statistic) raises ``ValueError`` here
rather than producing a file that fails to load. ``save_plan`` replaces files atomically.
"""

from __future__ import annotations

import contextlib
import math
import numbers
import os
import re
import tempfile
from os import PathLike
from pathlib import Path

from samuel.errors import RuleSyntaxError, SamuelError
from samuel.lang import semantics
from samuel.lang.rule import Any, ControlStats, Members, Pattern, Plan, Range, Rule
from samuel.lang.sensors import INF

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_\-]*\Z")
_KEYWORDS = frozenset({"IF", "THEN", "AND", "ANY", "INF", "RULE", "STATS"})


def writable_name(name: object) -> bool:
    """Whether a plan file can name a sensor, control or value ``name``: letters, digits,
    ``_`` and ``-``, starting with a letter or ``_``, and not a keyword."""
    return isinstance(name, str) and bool(_NAME.match(name)) and name not in _KEYWORDS


def _name(name: str, what: str) -> str:
    if not writable_name(name):
        raise ValueError(f"cannot write {what} name {name!r}: use letters, digits, _ and -, "
                         f"starting with a letter or _, and not a keyword")
    return name


def _value(v) -> str:
    if isinstance(v, str):
        return v if v == INF else _name(v, "value")
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise ValueError(f"cannot write value {v!r}: values are numbers, names or INF")
    if isinstance(v, numbers.Integral):
        return str(int(v))
    return _float(v, "value")


def _float(x, what: str) -> str:
    if type(x) is not float:
        x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"cannot write non-finite {what} {x!r}")
    return repr(x)


def _count(n, what: str) -> str:
    if type(n) is int and n >= 0:  # the usual case, without the abstract-class checks
        return str(n)
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 0:
        raise ValueError(f"cannot write {what} {n!r}: must be a whole number >= 0")
    return str(int(n))


def _spec(spec) -> str:
    """A condition or action as written after ``is``."""
    if isinstance(spec, Any):
        return "ANY"
    if isinstance(spec, Range):
        return f"[{_value(spec.lo)} .. {_value(spec.hi)}]"
    if isinstance(spec, Members):
        if not spec.values:
            raise ValueError("cannot write an empty set of values")
        return "[" + ", ".join(_value(v) for v in spec.values) + "]"
    if isinstance(spec, Pattern):
        if not spec.text or set(spec.text) - set("01#"):
            raise ValueError(f"cannot write pattern {spec.text!r}: use 0, 1 and #")
        return f'"{spec.text}"'
    raise ValueError(f"cannot write condition {spec!r}")


def _ordered(items: dict, order: list[str] | None) -> list[str]:
    if order is None:
        return list(items)
    known = [n for n in order if n in items]
    return known + [n for n in items if n not in known]


def _body_lines(rule: Rule, sensors: tuple[str, ...] | None,
                controls: tuple[str, ...] | None) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The IF/THEN lines of a rule and its controls in order, kept on the rule's body for
    the last layout asked for: a checkpoint writes every rule of the population every
    generation, and most of them were written the generation before."""
    body = rule.body
    held = body.text
    if held is not None and held[0] == (sensors, controls):
        return held[1]
    lines = []
    conds = _ordered(rule.conditions, sensors)
    for i, name in enumerate(conds):
        lead = "IF " if i == 0 else "  AND "
        lines.append(f"{lead}{_name(name, 'sensor')} is {_spec(rule.conditions[name])}")
    if not conds:
        lines.append("IF")
    acts = _ordered(rule.actions, controls)
    for i, name in enumerate(acts):
        lead = "THEN " if i == 0 else "  AND "
        lines.append(f"{lead}{_name(name, 'control')} is {_spec(rule.actions[name])}")
    out = (tuple(lines), tuple(acts))
    body.text = ((sensors, controls), out)
    return out


def _names(domain: semantics.Signature | str | None):
    domain = semantics.signature_of(domain)  # a domain's name: made with its defaults
    if domain is None:
        return None, None
    return tuple(s.name for s in domain.sensors), tuple(c.name for c in domain.controls)


def format_rule(rule: Rule, domain: semantics.Signature | str | None = None) -> str:
    """One rule: header, conditions, actions, statistics; no trailing newline."""
    return _format(rule, _names(domain))


def _format(rule: Rule, layout: tuple, unstated: frozenset[str] = frozenset()) -> str:
    if not rule.actions:
        raise ValueError(f"rule {rule.id} has no actions; a rule must name a control")
    header = f"RULE {_count(rule.id, 'rule id')}"
    if rule.parents:
        header += " parents " + " ".join(_count(p, "parent id") for p in rule.parents)
    lines = [header + f" born {_count(rule.born, 'birth generation')}"]
    body, acts = _body_lines(rule, *layout)
    lines += body
    for name in acts:
        if name in unstated:
            continue
        s = rule.stats.get(name) or ControlStats()
        lines.append(f"STATS {name} mean {_float(s.mean, 'mean')} var {_float(s.var, 'var')} "
                     f"strength {_float(s.strength, 'strength')} "
                     f"matched {_count(s.matched, 'matched')} "
                     f"active {_count(s.active, 'active')} fired {_count(s.fired, 'fired')}")
    return "\n".join(lines)


def format_plan(plan: Plan, domain: semantics.Signature | str | None = None, *,
                unstated: set[tuple[int, str]] | frozenset = frozenset()) -> str:
    """The whole plan, one blank line between rules; conditions and actions in the domain's
    sensor and control order when a domain is given, else in each rule's own order.
    ``unstated``: ``(i, control)`` pairs whose ``STATS`` line is left out (the controls a
    file gave none for: ``parse_plan(..., unstated=...)``), so that they are read again
    with the starting strength of the domain they are loaded with."""
    if not plan.rules:
        return ""
    layout = _names(domain)
    left_out: dict[int, set[str]] = {}
    for i, control in unstated:
        left_out.setdefault(i, set()).add(control)
    return "\n\n".join(_format(r, layout, frozenset(left_out.get(i, ())))
                         for i, r in enumerate(plan.rules)) + "\n"


def format_plans(plans: list[Plan], domain: semantics.Signature | str | None = None
                 ) -> list[str]:
    """``format_plan`` of each plan; a rule object several plans hold is formatted once.
    After reproduction, offspring hold their parents' rule objects: in a checkpoint of an
    AUV run at generation 50, 8,267 rules were 5,003 objects, and writing the numbers
    (``repr`` of three floats per control) is most of the work."""
    layout = _names(domain)
    done: dict[int, str] = {}
    out = []
    for plan in plans:
        texts = []
        for r in plan.rules:
            text = done.get(id(r))
            if text is None:
                text = done[id(r)] = _format(r, layout)
            texts.append(text)
        out.append("\n\n".join(texts) + "\n" if texts else "")
    return out


def save_plan(plan: Plan, path: str | PathLike[str],
              domain: semantics.Signature | str | None = None) -> None:
    """Write a plan file atomically: a temporary file in the same directory, fsync, rename.

    A reader never sees a half-written plan; a failure leaves the old file in place and
    raises ``SamuelError`` naming the path. The text is read back first (``load_plan``'s
    checks, with the domain if given): a plan that would not load again (two rules of one
    id, a strength above its mean) is refused, not written.
    """
    from samuel.lang.parse import parse_plan

    domain = semantics.signature_of(domain)
    text = format_plan(plan, domain)
    path = Path(path)
    try:
        parse_plan(text, domain, filename=str(path), stat_bounds=True)
    except RuleSyntaxError as e:
        where = f"line {e.line}: " if e.line is not None else ""
        raise SamuelError(f"not writing plan file {path}: it would not load again "
                          f"({where}{e.reason})") from None
    try:
        mode = path.stat().st_mode & 0o777
    except OSError:
        mode = 0o644
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp",
                                   dir=path.parent if str(path.parent) else ".")
    except OSError as e:
        raise SamuelError(f"cannot write plan file {path}: {e.strerror or e}") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(e, OSError):
            raise SamuelError(f"cannot write plan file {path}: {e.strerror or e}") from None
        raise
    with contextlib.suppress(OSError):  # make the rename itself durable, where possible
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
