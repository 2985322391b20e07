"""Read plan files: text in the syntax of the paper's listings -> ``Plan`` (SPEC section 1).

The grammar is ``plan.lark`` (LALR, contextual lexer). Conditions and actions are kept as
written, so ``parse_plan(format_plan(p)) == p``. Given a domain, every condition and action
is checked while token positions are still known, so each error points at the offending
bound, value or name; lark's syntax errors are reworded into what was found and expected.
"""

from __future__ import annotations

import functools
import math
import re
import unicodedata
from importlib.resources import files
from os import PathLike

from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from samuel.errors import RuleSyntaxError, did_you_mean, quoted
from samuel.lang import semantics
from samuel.lang.rule import ANY, ControlStats, Members, Pattern, Plan, Range, Rule
from samuel.lang.sensors import INF
from samuel.textfile import read_text
from samuel.textfile import size_text as _size  # noqa: F401 - parse._size, as before

_INT = re.compile(r"[+-]?[0-9]+\Z")
_FLOAT_STATS = ("mean", "var", "strength")

MAX_COUNT = 2**53
"""The largest rule id, parent id, birth generation or counter (matched, active, fired) a
plan file may give. Counters travel to the engine through float64 arrays and back as int64
(``samuel.cps.compile``), exact only up to 2**53; ids are stored in int64 arrays and new
ids count up from the largest one, so the bound leaves them room too."""

STAT_BOUNDS = {"mean": 1e100, "var": 1e210, "strength": 1e110}
"""The largest magnitude of a rule's mean, var and strength that ``load_plan`` accepts
(``parse_plan(..., stat_bounds=True)``; plain ``parse_plan`` takes any finite number, so
that every plan round-trips). Credit assignment (``samuel.cps.decide``) moves the mean
towards payoffs (at most 1000), puts the square of the payoff minus the mean (below
1e201) into var, and sets strength to mean minus strength_bias (at most 100) times the
square root of var: so learning from numbers within the bounds stays finite, and what it
makes of them is within the bounds too (a plan learnt from a file loads again)."""

MAX_STRENGTH_BIAS = 100.0
"""The largest ``strength_bias`` a run may have (``samuel.learn.settings``): the most a
rule's strength can lie below its mean, in standard deviations."""

STAT_SLACK = 1e-4
"""How far beyond the payoff range, as a fraction of the payoffs' scale, ``Learnable``
lets a mean go: rounding. Profit sharing's ``(1 - a) m + a r`` with ``m`` and ``r`` at the
top of the range rounds up to a unit in the last place above it at some rates (for a top
of 1000, about one random rate in twelve; for a top of 1, never), and can again at each
update, until the pull of ``a`` times the excess matches it. Each update adds at most
two units (4.4e-16 of the scale), and a run gets at most 1e11 updates to one rule (1e6
generations of 1e5 episodes, the settings' limits): 4.4e-5, within the slack."""

MAX_PLAN_BYTES = 8 * 2**20
"""The largest plan file ``load_plan`` reads, so that ``/dev/zero`` or a wrong path to a
huge file fails at once (a 17 MB file of 200,000 rules took 145 s and 2.7 GB to parse).
A learned plan of ``max_rules`` 256 rules, every rule naming every value of every sensor
and control with full statistics, is at most 290 KB in the shipped domains (tracking;
a learned one of the usual rules is nearer 70 KB), and one of 4,096 rules (the most
``max_rules`` allows) 4.6 MB: 8 MB leaves room, and parses in about a minute."""
_PLAN_SIZES = " (a learned plan of 256 rules, its statistics included, is under 0.3 MB)"

_BOM = "\ufeff"

# How each terminal is named in messages, in the order they are listed.
_WORDS = {
    "SENSOR": "a sensor name", "CONTROL": "a control name", "VALUE": "a value",
    "NUMBER": "a number", "PATTERN": 'a pattern like "01#1"', "LSQB": "`[`", "ANY": "`ANY`",
    "COMMA": "`,`", "DOTDOT": "`..`", "RSQB": "`]`", "IS": "`is`",
    "STAT": "a statistic (mean, var, strength, matched, active, fired)",
    "PARENTS": "`parents`", "BORN": "`born`", "AND": "`AND`", "IF": "`IF`", "THEN": "`THEN`",
    "STATS": "`STATS`", "RULE": "`RULE`", "$END": "end of file",
}
_STAT_NAMES = ("mean", "var", "strength", "matched", "active", "fired")
_GROUPS = {"SYMBOL": "VALUE", "INF": "VALUE", "MEAN": "STAT", "VAR": "STAT",
           "STRENGTH": "STAT", "MATCHED": "STAT", "ACTIVE": "STAT", "FIRED": "STAT"}


@functools.cache
def _parser() -> Lark:
    grammar = files("samuel.lang").joinpath("plan.lark").read_text(encoding="utf-8")
    return Lark(grammar, parser="lalr", lexer="contextual")


def parse_plan(text: str, domain: semantics.Signature | str | None = None, *,
               filename: str = "<plan>", initial_mean: float | None = None,
               strength_bias: float = 0.1, stat_bounds: bool = False,
               unstated: set[tuple[int, str]] | None = None) -> Plan:
    """Parse plan text; with ``domain``, also check every condition and action against it.

    ``stat_bounds``: also reject a mean, var or strength beyond ``STAT_BOUNDS``, which
    learning could not update without overflow (``load_plan`` sets it); with a domain
    that has a ``payoff_range``, also statistics no learning in it could give
    (``Learnable``: a mean outside the payoff range, a strength above the mean, active
    above matched, ...).

    A rule without a ``RULE`` header gets the largest id seen so far plus one; a control
    without a ``STATS`` line gets ``ControlStats.fresh(initial_mean, strength_bias)``,
    ``initial_mean`` by default the domain's starting mean (``Domain.initial_mean``, the
    middle of its payoff range, as ``samuel train`` reads plans; 0.5 without a domain).
    ``unstated``: a set to add ``(i, control)`` to for each such control of the i-th rule
    (0-based), so that ``format_plan(..., unstated=...)`` writes no statistics the file
    did not give (``samuel show`` without a domain, whose starting mean is unknown).
    Raises ``RuleSyntaxError`` (file, line, column, caret) for anything wrong. A leading
    UTF-8 byte-order mark (saved by some Windows editors) is ignored. ``domain`` may be
    a domain's name, made with its default options.
    """
    domain = semantics.signature_of(domain)
    if text.startswith(_BOM):
        text = text[1:]
    if "\r" in text:  # Windows' CR LF and old Macs' lone CR end lines as LF does (the
        # lexer counts lines at LF, and a comment runs to one)
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    try:
        tree = _parser().parse(text)
    except UnexpectedInput as e:
        raise _syntax_error(e, text, filename, domain) from None
    builder = _Builder(text, filename, domain, starting_mean(domain, initial_mean),
                       strength_bias, stat_bounds)
    plan = builder.plan(tree)
    if unstated is not None:
        unstated.update(builder.unstated)
    return plan


def starting_mean(domain: object, initial_mean: float | None) -> float:
    """``initial_mean`` if given, else the domain's starting mean, else 0.5."""
    if initial_mean is not None:
        return float(initial_mean)
    start = getattr(domain, "initial_mean", None)
    return float(start()) if callable(start) else 0.5


def load_plan(path: str | PathLike[str], domain: semantics.Signature | str | None = None,
              **kw) -> Plan:
    """Read and parse a plan file, statistics within ``STAT_BOUNDS`` (and, with a
    domain, within what learning in it can give: ``Learnable``); an unreadable
    file, or one larger than ``MAX_PLAN_BYTES`` (only that much and one byte more is
    read), raises ``SamuelError``."""
    text = read_text(path, MAX_PLAN_BYTES, "plan file", about=_PLAN_SIZES)
    kw.setdefault("filename", str(path))
    kw.setdefault("stat_bounds", True)
    return parse_plan(text, domain, **kw)


_ALL_STATS = frozenset(("mean", "var", "strength"))


def _g(x: float) -> str:
    """A bound as a message quotes it: six significant digits, ``1e6`` not ``1e+06``."""
    return re.sub(r"e([+-])0*(?=[0-9])", lambda m: "e" if m[1] == "+" else "e-", f"{x:.6g}")


class Learnable:
    """What learning can make of a rule's statistics in a domain with payoffs in lo .. hi.

    Profit sharing (``samuel.cps.decide._share``) moves a mean towards each payoff at a
    rate in 0 .. 1, so it stays in lo .. hi, and var towards the square of the payoff
    minus the old mean, so it stays in 0 .. (hi - lo)**2; strength is the mean less
    ``strength_bias`` (0 .. ``MAX_STRENGTH_BIAS``) standard deviations. The operators
    only copy these, average two means and take the larger var (MERGE), or move a mean
    towards a payoff (SPECIALIZE), and set counters to 0. A rule is active only at
    decisions where it matched, and fires (is credited) once per episode it was active
    in, so active <= matched and fired <= active. ``check`` says what breaks these, give
    or take rounding (``STAT_SLACK``); every plan and checkpoint samuel writes passes.
    """

    __slots__ = ("lo", "hi", "tol", "var_hi", "var_top", "strength_lo", "strength_least",
                 "range", "payoffs")

    def __init__(self, lo: float, hi: float) -> None:
        self.lo, self.hi = lo, hi
        self.tol = tol = STAT_SLACK * max(hi - lo, abs(lo), abs(hi))
        self.var_hi = (hi - lo) ** 2  # what a message quotes; the var of a payoff from a
        # mean up to tol outside the range is up to this, which rounds up as a mean does:
        self.var_top = (hi - lo + tol) ** 2 * (1.0 + STAT_SLACK)
        self.strength_lo = lo - MAX_STRENGTH_BIAS * (hi - lo)
        self.strength_least = lo - tol - MAX_STRENGTH_BIAS * math.sqrt(self.var_top) - tol
        self.range = f"{_g(lo)} .. {_g(hi)}"
        self.payoffs = f"payoffs in {self.range}"

    @staticmethod
    def of(domain: object) -> Learnable | None:
        """For a domain's ``payoff_range``; None for a signature without one."""
        try:
            lo, hi = (float(x) for x in getattr(domain, "payoff_range", None))
        except (TypeError, ValueError):
            return None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            return None
        return Learnable(lo, hi)

    def check(self, mean: float, var: float, strength: float, matched: int, active: int,
              fired: int, given=_ALL_STATS, text: dict[str, str] | None = None
              ) -> tuple[str, str] | None:
        """None, or the field that learning could not give (``mean``, ``var``,
        ``strength``, ``active`` or ``fired``) and what is wrong. Only the mean, var and
        strength in ``given`` are checked (a mean left out and derived from the strength
        counts as the strength's); ``text``: how the numbers were written."""
        lo, hi, tol = self.lo, self.hi, self.tol
        if lo - tol <= mean <= hi + tol and var <= self.var_top and \
                mean - MAX_STRENGTH_BIAS * math.sqrt(var) - tol <= strength <= mean + tol \
                and active <= matched and fired <= active:
            return None  # the usual case: no message to build
        written = text or {}
        m, v, s = (written.get(k) or _g(x) for k, x in (("mean", mean), ("var", var),
                                                         ("strength", strength)))
        if "mean" in given and not lo - tol <= mean <= hi + tol:
            return "mean", (f"mean {m} is outside the payoff range {self.range} (learning "
                            f"averages payoffs, so a mean stays within it)")
        if "var" in given and var > self.var_top:
            return "var", (f"var {v} is outside what {self.payoffs} can give (at most "
                           f"{_g(self.var_hi)}, the square of their range)")
        if "strength" in given:
            if strength > hi + tol:
                return "strength", (f"strength {s} is outside what {self.payoffs} can give "
                                    f"(at most {_g(hi)})")
            if strength < self.strength_least:
                return "strength", (f"strength {s} is outside what {self.payoffs} can give "
                                    f"(at least {_g(self.strength_lo)}, with strength_bias "
                                    f"at most {_g(MAX_STRENGTH_BIAS)})")
            if "mean" not in given and not lo - tol <= mean <= hi + tol:  # mean from it
                return "strength", (f"strength {s} with var {v} stands for a mean of "
                                    f"{_g(mean)}, outside what {self.payoffs} can give (at "
                                    f"{'least' if mean < lo else 'most'} "
                                    f"{_g(lo if mean < lo else hi)})")
            if strength > mean + tol:
                return "strength", (f"strength {s} is above its mean {m}: write a "
                                    f"strength at most its mean (strength = mean - "
                                    f"strength_bias x sd, which learning keeps)")
            least = mean - MAX_STRENGTH_BIAS * math.sqrt(var)
            if strength < least - tol:
                return "strength", (f"strength {s} is below what its mean {m} and var {v} "
                                    f"can give (at least {_g(least)}: the mean less "
                                    f"{_g(MAX_STRENGTH_BIAS)} standard deviations, the "
                                    f"largest strength_bias)")
        if active > matched:
            return "active", (f"active {active} is above matched {matched}: a rule is "
                              f"active only at decisions where it matched")
        if fired > active:
            return "fired", (f"fired {fired} is above active {active}: a rule fires (is "
                             f"credited) once per episode in which it was active, so at "
                             f"most as often")
        return None


def _fill_stats(actions: dict, stats: dict[str, ControlStats], initial_mean: float,
                strength_bias: float) -> None:
    """Fresh statistics for each control a rule names without a ``STATS`` line."""
    for control in actions:
        if control not in stats:
            stats[control] = ControlStats.fresh(initial_mean, strength_bias)


# ----------------------------------------------------------------------------- many plans

_NUM = r"[+-]?[0-9]+(?:\.[0-9]+)?(?:[eE][+-]?[0-9]+)?"  # the grammar's NUMBER
_HEADER = re.compile(r"RULE ([0-9]+)(?: parents((?: [0-9]+)+))? born ([0-9]+)\Z")
_STATS_LINE = re.compile(rf"STATS (\S+) mean ({_NUM}) var ({_NUM}) strength ({_NUM}) "
                         r"matched ([0-9]+) active ([0-9]+) fired ([0-9]+)\Z")
_BODY_LEADS = ("IF", "THEN ", "  AND ")


def _int(text: str) -> int:
    """``int(text)`` of an optionally signed string of digits with few significant digits
    (leading zeros do not count against Python's limit on converting long strings)."""
    digits = text.lstrip("+-").lstrip("0") or "0"
    return -int(digits) if text.startswith("-") else int(digits)


def _count_ok(digits: str) -> bool:
    """Whether a string of digits is a count ``_Builder.count`` accepts (<= MAX_COUNT)."""
    return len(digits.lstrip("0")) <= 16 and _int(digits) <= MAX_COUNT


class PlanReader:
    """``parse_plan`` for many texts that share rules, such as a checkpoint's population.

    Text in ``format_plan``'s layout is read rule by rule: each distinct IF/THEN body is
    parsed and checked once, and headers and STATS lines are matched directly, since
    lark's lexer and parser take nine tenths of ``parse_plan``'s time. A text in any other
    layout, or one with an error, is read by ``parse_plan`` whole, so the result and any
    error are always ``parse_plan``'s. A 60-generation AUV checkpoint (100 plans, 8,098
    rules, 1,126 distinct bodies) loads in 2.6 s instead of 14.8 s. ``stat_bounds`` as
    in ``parse_plan`` (a checkpoint sets it).
    """

    def __init__(self, domain: semantics.Signature | None = None, *,
                 initial_mean: float | None = None, strength_bias: float = 0.1,
                 stat_bounds: bool = False) -> None:
        self.domain = domain
        self.initial_mean = starting_mean(domain, initial_mean)
        self.strength_bias = strength_bias
        self.stat_bounds = stat_bounds
        self._learnable = Learnable.of(domain) if stat_bounds else None
        self._bodies: dict[str, tuple[dict, dict] | None] = {}

    def __call__(self, text: str, filename: str = "<plan>") -> Plan:
        plan = self._canonical(text) if text.endswith("\n") else None
        if plan is None:
            plan = parse_plan(text, self.domain, filename=filename,
                              initial_mean=self.initial_mean, strength_bias=self.strength_bias,
                              stat_bounds=self.stat_bounds)
        return plan

    def _canonical(self, text: str) -> Plan | None:
        rules = []
        for chunk in text[:-1].split("\n\n"):
            rule = self._rule(chunk.split("\n"))
            if rule is None:
                return None
            rules.append(rule)
        if len({r.id for r in rules}) != len(rules):
            return None  # two rules with one id: parse_plan says where
        return Plan(rules)

    def _rule(self, lines: list[str]) -> Rule | None:
        head = _HEADER.match(lines[0])
        if head is None:
            return None
        k = 1
        while k < len(lines) and not lines[k].startswith("STATS "):
            if not lines[k].startswith(_BODY_LEADS):
                return None
            k += 1
        body = self._body("\n".join(lines[1:k]))
        if body is None:
            return None
        conditions, actions = body
        stats: dict[str, ControlStats] = {}
        for line in lines[k:]:
            m = _STATS_LINE.match(line)
            if m is None or m[1] not in actions or m[1] in stats:
                return None
            mean, var, strength = float(m[2]), float(m[3]), float(m[4])
            if not all(map(math.isfinite, (mean, var, strength))) or var < 0 or \
                    not all(map(_count_ok, m.groups()[4:])):
                return None
            values = {"mean": mean, "var": var, "strength": strength}
            if self.stat_bounds and any(abs(values[k]) > b for k, b in STAT_BOUNDS.items()):
                return None  # parse_plan names the number
            counts = _int(m[5]), _int(m[6]), _int(m[7])
            if self._learnable is not None and \
                    self._learnable.check(mean, var, strength, *counts) is not None:
                return None  # parse_plan says what
            stats[m[1]] = ControlStats(mean, var, strength, *counts)
        _fill_stats(actions, stats, self.initial_mean, self.strength_bias)
        numbers = [head[1], head[3], *(head[2].split() if head[2] else ())]
        if not all(map(_count_ok, numbers)):
            return None
        parents = tuple(_int(p) for p in head[2].split()) if head[2] else ()
        return Rule(dict(conditions), dict(actions), stats, id=_int(head[1]),
                    parents=parents, born=_int(head[3]))

    def _body(self, text: str) -> tuple[dict, dict] | None:
        """The conditions and actions of one rule's IF/THEN lines (None: not just one
        rule, or an error), parsed once per text."""
        if text not in self._bodies:
            try:
                plan = parse_plan(text, self.domain)
            except RuleSyntaxError:
                plan = None
            self._bodies[text] = None if plan is None or len(plan.rules) != 1 else \
                (plan.rules[0].conditions, plan.rules[0].actions)
        return self._bodies[text]


# ----------------------------------------------------------------------------- syntax errors

_KEYWORDS = {"RULE": "RULE", "PARENTS": "parents", "BORN": "born", "IF": "IF",
             "THEN": "THEN", "AND": "AND", "IS": "is", "ANY": "ANY", "INF": "INF",
             "STATS": "STATS", **{name.upper(): name for name in _STAT_NAMES}}
"""Each keyword's terminal and spelling, for a word that is one but for its case."""


def _keyword_case(word: str, expected: set[str]) -> str:
    """' (keywords are case-sensitive: write `THEN`)' for ``then`` where `THEN` fits."""
    for terminal, keyword in _KEYWORDS.items():
        if terminal in expected and word != keyword and word.lower() == keyword.lower():
            return f" (keywords are case-sensitive: write `{keyword}`)"
    return ""


def _expected(names) -> str:
    names = set(names)
    if "SYMBOL" in names:
        names.discard("NUMBER")
    words = {_WORDS.get(_GROUPS.get(n, n), n) for n in names}
    words = sorted(words, key=lambda w: list(_WORDS.values()).index(w)
                   if w in _WORDS.values() else len(_WORDS))
    if not words:
        return "nothing"
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " or " + words[-1]


def _accepts(e: UnexpectedToken) -> set[str]:
    """The terminals that could really come next.

    LALR merges states, so ``e.expected`` may list terminals that only fit elsewhere (after
    a condition it would offer `STATS`); the interactive parser tries each one.
    """
    try:
        return set(e.interactive_parser.accepts())
    except Exception:  # fall back to lark's own, coarser set
        return set(e.expected)


def _accepts_before(text: str, pos: int) -> set[str] | None:
    """What could come at ``pos``, where the lexer found a character nothing starts with.

    The text before ``pos`` lexes into whole tokens, so feeding it to an interactive parser
    gives the exact set (the lexer's own ``allowed`` has the same LALR imprecision).
    """
    try:
        ip = _parser().parse_interactive(text[:pos])
        ip.exhaust_lexer()
        return set(ip.accepts())
    except Exception:
        return None


_WORD_TYPES = ("SENSOR", "CONTROL", "SYMBOL")


def _found(tok: Token) -> str:
    if tok.type == "$END":
        return "end of file"
    if tok.type in _WORD_TYPES:
        return quoted(tok)
    if tok.type == "NUMBER":
        return f"number {_shown(tok)}"
    if tok.type == "PATTERN":
        return f"pattern {_shown(tok)}"
    return f"`{tok}`"


def _open_rule(e: UnexpectedToken) -> tuple[int, bool] | None:
    """The line the rule being read when the parser stopped begins on, and whether it has
    its `THEN` yet; None if no rule was begun (the error is between rules)."""
    try:
        stack = list(e.interactive_parser.parser_state.value_stack)
    except AttributeError:
        return None
    items = []
    for item in reversed(stack):  # the current rule's parts, after the finished rules
        if isinstance(item, Tree) and (item.data == "rule" or str(item.data).startswith("__")):
            break
        items.append(item)
    items.reverse()
    first = next((t for item in items for t in ([item] if isinstance(item, Token) else
                                                 item.scan_values(lambda v: isinstance(
                                                     v, Token)))), None)
    if first is None:
        return None
    has_then = any(isinstance(item, Token) and item.type == "THEN" or
                   isinstance(item, Tree) and item.data in ("body", "actions", "action")
                   for item in items)
    return first.line, has_then


_NAMED = re.compile(r"\b(IF|THEN|STATS)\s+([A-Za-z_][A-Za-z0-9_\-]*)")


def _role(word: str, text: str, domain: object) -> str | None:
    """Whether ``word`` names a sensor or a control: by the domain's names, else by
    where the file names it elsewhere (after `IF`: a sensor; after `THEN` or `STATS`: a
    control); None if neither tells."""
    if domain is not None:
        if any(s.name == word for s in getattr(domain, "sensors", ())):
            return "sensor"
        if any(c.name == word for c in getattr(domain, "controls", ())):
            return "control"
    roles = {"sensor" if m[1] == "IF" else "control" for m in _NAMED.finditer(text)
             if m[2] == word}
    return roles.pop() if len(roles) == 1 else None


_IS_NEXT = re.compile(r"[ \t]*is(?![A-Za-z0-9_\-])")


def _missing(tok: Token, text: str, domain: object, open_rule: tuple[int, bool] | None
             ) -> str:
    """The hint for a name where `AND` (or `THEN`) was due: ' (missing `AND`?)'."""
    has_then = open_rule is not None and open_rule[1]
    if has_then:  # after a finished action: another action lacks its AND
        return " (missing `AND`?)"
    if _IS_NEXT.match(text, tok.end_pos or 0):  # `name is ...` after a finished condition
        role = _role(str(tok), text, domain)
        if role == "sensor":
            return " (missing `AND`?)"
        if role == "control":
            return " (missing `THEN`?)"
        return " (missing `AND` or `THEN`?)"
    return " (missing `THEN`?)"


def _incomplete(tok: Token, expected: set[str], open_rule: tuple[int, bool] | None) -> str:
    """'; the rule begun at line 1 has no `THEN`' where the next rule (or the end of the
    file) comes before a rule is finished."""
    if open_rule is None or tok.type not in ("IF", "RULE", "STATS", "$END"):
        return ""
    begun, has_then = open_rule
    if not has_then and "THEN" in expected:
        return f": the rule begun at line {begun} has no `THEN`"
    if has_then and "CONTROL" in expected:
        return f": the rule begun at line {begun} has no action after its `THEN`"
    return ""


def _non_ascii(char: str) -> str:
    """' (EN DASH): names are plain ASCII ...' for a character outside ASCII: a look-alike
    of a letter, dash, quote or space that an editor or a copy from a document put in."""
    if char.isascii():
        return ""
    name = unicodedata.name(char, f"U+{ord(char):04X}")
    category = unicodedata.category(char)
    if category.startswith("Z"):
        return f" ({name}): words are separated by plain spaces"
    if category in ("Pi", "Pf") or "QUOTATION" in name:
        return f' ({name}): a pattern is quoted with plain " ("01#1"), a list of values ' \
               f'is in [ ]'
    return f" ({name}): names are plain ASCII letters, digits, _ and -"


def _syntax_error(e: UnexpectedInput, text: str, filename: str,
                  domain: object = None) -> RuleSyntaxError:
    line, column = e.line, e.column
    if isinstance(e, UnexpectedToken):
        tok = e.token
        if tok.type == "$END":
            line, column = tok.end_line, tok.end_column
        expected = _accepts(e)
        open_rule = _open_rule(e)
        message = f"expected {_expected(expected)}, found {_found(tok)}"
        case = _keyword_case(str(tok), expected) if tok.type in _WORD_TYPES else ""
        if case:
            message += case
        elif tok.type in _WORD_TYPES:
            if "MEAN" in expected:
                message += did_you_mean(str(tok), _STAT_NAMES)
            elif "AND" in expected:
                message += _missing(tok, text, domain, open_rule)
        else:
            message += _incomplete(tok, expected, open_rule)
    elif isinstance(e, UnexpectedCharacters):
        char = e.char
        rest = text[e.pos_in_stream:].split("\n", 1)[0]
        if char == '"' and '"' not in rest[1:]:
            message = 'unterminated pattern: missing closing "'
        else:
            message = f"unexpected character {char!r}" + _non_ascii(char)
            allowed = _accepts_before(text, e.pos_in_stream) or e.allowed
            if allowed:
                message += f"; expected {_expected(allowed)}"
    else:  # UnexpectedEOF
        assert isinstance(e, UnexpectedEOF)
        lines = text.splitlines() or [""]
        line, column = len(lines), len(lines[-1]) + 1
        message = f"unexpected end of file; expected {_expected(e.expected)}"
    if not isinstance(line, int) or line < 1:
        line, column = 1, 1
    return RuleSyntaxError(message, filename=filename, line=line, column=column, source=text)


# ----------------------------------------------------------------------------- tree -> Plan

def _shown(tok: Token) -> str:
    """A number as quoted in a message: a very long one shortened."""
    text = str(tok)
    return text if len(text) <= 40 else f"{text[:20]}...{text[-8:]} ({len(text)} characters)"


def _tokens(tree: Tree) -> list[Token]:
    return [c for c in tree.children if isinstance(c, Token)]


def _trees(tree: Tree) -> list[Tree]:
    return [c for c in tree.children if isinstance(c, Tree)]


class _Builder:
    """Turns the parse tree into rules, checking what the grammar cannot."""

    def __init__(self, text, filename, domain, initial_mean, strength_bias,
                 stat_bounds=False) -> None:
        self.text, self.filename, self.domain = text, filename, domain
        self.initial_mean, self.strength_bias = initial_mean, strength_bias
        self.stat_bounds = stat_bounds
        self.learnable = Learnable.of(domain) if stat_bounds else None
        self.unstated: set[tuple[int, str]] = set()  # (rule index, control): no STATS

    def error(self, message: str, tok: Token, shift: int = 0) -> RuleSyntaxError:
        return RuleSyntaxError(message, filename=self.filename, line=tok.line,
                               column=tok.column + shift, source=self.text)

    def check(self, fn, where: dict, *args):
        """Run a semantics check; turn its ``Problem`` into an error at the right token."""
        try:
            return fn(*args)
        except semantics.Problem as p:
            said = p.message + (semantics.in_domain(self.domain) if p.ranged else "")
            raise self.error(said, where.get(p.part, where[None])) from None

    def plan(self, tree: Tree) -> Plan:
        rules: list[Rule] = []
        last_id = 0
        lines: dict[int, int] = {}  # rule id: line of the rule that has it
        headers = [next((p for p in node.children if p.data == "header"), None)
                   for node in tree.children]
        given = set()  # the ids RULE lines give or name as parents, anywhere in the file:
        # no fresh id takes one (nor makes a false lineage)
        for header in headers:
            if header is None:
                continue
            toks = [header.children[1]] + [t for part in header.children[2:]
                                           if part.data == "parents"
                                           for t in _tokens(part)[1:]]
            given.update(_int(t) for t in toks  # a malformed one is said in its turn
                         if _INT.match(t) and _count_ok(t.lstrip("+-")))
        for node, header in zip(tree.children, headers, strict=True):
            fresh = last_id + 1
            while fresh in given:
                fresh += 1
            self.index = len(rules)
            rule = self.rule(node, fresh)
            if rule.id in lines and header is not None:  # a headless rule gets a fresh id
                tok = header.children[1]
                raise self.error(f"rule id {rule.id} is the id of the rule at line "
                                 f"{lines[rule.id]} too: each rule of a plan needs its own "
                                 f"(a pasted copy: give it a new id, or drop its RULE line)",
                                 tok)
            first = next(node.scan_values(lambda v: isinstance(v, Token)), None)
            lines[rule.id] = first.line if first is not None else 0
            last_id = max(last_id, rule.id)
            rules.append(rule)
        return Plan(rules)

    def rule(self, tree: Tree, next_id: int) -> Rule:
        ident, parents, born = next_id, (), 0
        conditions: dict = {}
        actions: dict = {}
        stats: dict[str, ControlStats] = {}
        seen: dict[str, dict[str, Token]] = {"sensor": {}, "control": {}}
        for part in tree.children:
            if part.data == "header":
                ident, parents, born = self.header(part)
            elif part.data == "body":
                for group in _trees(part):
                    kind, into = (("sensor", conditions) if group.data == "conditions"
                                  else ("control", actions))
                    for item in _trees(group):
                        self.item(item, into, seen[kind], kind)
            else:
                self.stats(part, actions, stats)
        self.unstated.update((self.index, c) for c in actions if c not in stats)
        _fill_stats(actions, stats, self.initial_mean, self.strength_bias)
        return Rule(conditions, actions, stats, id=ident, parents=parents, born=born)

    def count(self, tok: Token, what: str) -> int:
        if not _INT.match(tok) or tok.startswith("-") and tok.strip("-0"):
            raise self.error(f"{what} must be a whole number >= 0, found {_shown(tok)}", tok)
        if not _count_ok(tok.lstrip("+-")):
            raise self.error(f"{what} must be at most {MAX_COUNT} (2**53), found "
                             f"{_shown(tok)}", tok)
        return _int(tok)

    def header(self, tree: Tree) -> tuple[int, tuple[int, ...], int]:
        ident = self.count(tree.children[1], "a rule id")
        parents: tuple[int, ...] = ()
        born = 0
        for part in tree.children[2:]:
            nums = _tokens(part)[1:]
            if part.data == "parents":
                parents = tuple(self.count(t, "a parent id") for t in nums)
            else:
                born = self.count(nums[0], "a birth generation")
        return ident, parents, born

    def item(self, tree: Tree, into: dict, seen: dict, kind: str) -> None:
        name_tok, _, spec = tree.children
        name = str(name_tok)
        if name in into:
            first = seen[name].line
            raise self.error(f"{kind} {quoted(name)} appears twice in this rule (first on line "
                             f"{first})", name_tok)
        seen[name] = name_tok
        value, where = self.spec(spec)
        if self.domain is not None:
            if kind == "sensor":
                target = self.check(semantics.sensor_named, {None: name_tok}, self.domain, name)
                self.check(semantics.check_condition, where, target, value)
            else:
                target = self.check(semantics.control_named, {None: name_tok}, self.domain, name)
                self.check(semantics.action_mask, where, target, value)
        into[name] = value

    def spec(self, tree: Tree):
        """A condition or action value and where its parts are: {"lo"/"hi"/i/None: token}."""
        toks = _tokens(tree)
        where: dict = {None: toks[0]} if toks else {}
        if tree.data == "any":
            return ANY, where
        if tree.data == "pattern":
            tok = toks[0]
            text = str(tok)[1:-1]
            bad = [i for i, ch in enumerate(text) if ch not in "01#"]
            if bad or not text:
                raise self.error(f"a pattern is a string of 0, 1 and # (got {_shown(tok)})", tok,
                                 1 + (bad[0] if bad else 0))
            return Pattern(text), where
        if tree.data == "empty":
            raise self.error("empty set: list at least one value inside `[ ]`", toks[0])
        values = [self.value(v) for v in _trees(tree)]
        value_toks = [v.children[0] for v in _trees(tree)]
        if tree.data == "range":
            where.update(lo=value_toks[0], hi=value_toks[1])
            return Range(values[0], values[1]), where
        where.update(enumerate(value_toks))
        return Members(tuple(values)), where

    def value(self, tree: Tree):
        tok = tree.children[0]
        if tok.type == "INF":
            return INF
        if tok.type == "SYMBOL":
            return str(tok)
        if not math.isfinite(float(tok)):  # also bounds the digits of an integer for int()
            raise self.error(f"number {_shown(tok)} is too large (at most about 1.8e308 in "
                             f"magnitude)", tok)
        return _int(tok) if _INT.match(tok) else float(tok)

    def stats(self, tree: Tree, actions: dict, into: dict) -> None:
        _, control_tok, *fields = tree.children
        control = str(control_tok)
        if control not in actions:
            raise self.error(f"STATS for {quoted(control)}, but the rule has no action for "
                             f"{quoted(control)}", control_tok)
        if control in into:
            raise self.error(f"second STATS line for {quoted(control)} in this rule",
                             control_tok)
        got: dict[str, float | int] = {}
        toks: dict[str, Token] = {}
        for field in fields:
            key_tok, num_tok = field.children
            key = str(key_tok)
            if key in got:
                raise self.error(f"{key} given twice for {quoted(control)}", key_tok)
            toks[key] = num_tok
            if key in _FLOAT_STATS:
                got[key] = float(num_tok)
                if not math.isfinite(got[key]):
                    raise self.error(f"{key} must be a finite number", num_tok)
                if key == "var" and got[key] < 0:
                    raise self.error("var must not be negative", num_tok)
                bound = STAT_BOUNDS[key]
                if self.stat_bounds and abs(got[key]) > bound:
                    limit = f"{bound:.0e}".replace("e+", "e")
                    raise self.error(f"{key} must be at most {limit} in magnitude (learning "
                                     f"from it would overflow), found {_shown(num_tok)}",
                                     num_tok)
            else:
                got[key] = self.count(num_tok, f"{key!r}")
        var = got.pop("var", 0.0)
        if "mean" in got:
            mean = got.pop("mean")
        elif "strength" in got:  # a strength alone: the mean it stands for, so that
            # learning, which derives strength from mean and var, starts from it too
            mean = got["strength"] + self.strength_bias * math.sqrt(var)
        else:
            mean = self.initial_mean
        if "strength" not in got:  # as ControlStats.fresh, tolerating rounding below 0
            got["strength"] = mean - self.strength_bias * math.sqrt(max(var, 0.0))
        stats = ControlStats(mean=mean, var=var, **got)
        if self.learnable is not None:
            bad = self.learnable.check(*stats.values(), given=toks.keys(),
                                       text={k: _shown(t) for k, t in toks.items()})
            if bad is not None:
                raise self.error(bad[1], toks.get(bad[0], control_tok))
        into[control] = stats
