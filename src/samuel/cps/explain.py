"""Why a plan did what it did: one decision of an episode, taken apart (SPEC section 2).

``explain`` re-runs an episode with frozen strengths (``evaluate(..., learn=False,
record=True)``) to get the sensor readings, the settings chosen and the winning rules at
decision ``step``; then it recomputes, in Python with ``samuel.lang.semantics``, what the
kernel computed there: every rule's match score, the match set (full or partial match), the
candidates and bids per control and setting, the conditions a candidate that does not
match fully fails, and the active rules. The chosen settings are the kernel's own; how it
chose is said too: the highest bid, a tie between equal highest bids drawn uniformly at
random (``select_setting`` with ``bid_bias`` inf, the default), or, with a finite
``bid_bias``, a draw weighted by the bids, with the chosen setting's probability.

``rule_stats`` ranks a plan's rules by strength and use, for ``samuel show --stats``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from samuel.cps.evaluate import CPSSettings, evaluate
from samuel.cps.rng import episode_seeds
from samuel.cps.trace import STATUS_NAMES
from samuel.domains.base import Domain
from samuel.errors import SamuelError, span
from samuel.lang.format import _spec, format_rule
from samuel.lang.rule import Plan, Rule
from samuel.lang.semantics import (
    Signature,
    action_mask,
    condition_mask,
    matches,
    pattern_bits,
)
from samuel.lang.sensors import Control, PatternSensor, Value, value_text

EVAL_STREAM = 9
"""Episode seeds of ``samuel eval`` and ``samuel explain``: episode E is the same in both."""

_DEFAULT_CPS = CPSSettings()


@dataclass(frozen=True)
class Reading:
    sensor: str
    kind: str
    index: int
    value: str
    """The reading as written in a plan file (a pattern sensor's bits as a string)."""


@dataclass(frozen=True)
class Unmet:
    """A condition of a rule that the decision's reading fails."""

    sensor: str
    reading: str
    """The reading as a plan writes it."""
    wants: str
    """The condition, as a plan writes it (``[180 .. INF]``)."""

    def text(self) -> str:
        return f"{self.sensor} is {self.reading}, wants {self.wants}"


@dataclass(frozen=True)
class RuleMatch:
    index: int
    """Position of the rule in the plan."""
    id: int
    score: int
    strength: float
    """The rule's overall strength: the mean over the controls it names (each control
    bids with its own, ``strengths``)."""
    text: str
    strengths: tuple[tuple[str, float], ...] = ()
    """(control, strength) for each control the rule names, in the domain's order."""
    unmet: tuple[Unmet, ...] = ()
    """The conditions the readings fail (none for a full match)."""


@dataclass(frozen=True)
class ControlDecision:
    control: str
    candidates: tuple[int, ...]
    """Rule ids that bid for the control (the top-scoring rules naming it)."""
    from_match_set: bool
    """The candidates are in the match set (else: no match-set rule names the control)."""
    bids: tuple[tuple[Value, float | None], ...]
    """(setting, bid) per setting; None: no candidate recommends it."""
    chosen: Value
    random: bool
    """No rule names the control: the setting was drawn uniformly at random."""
    active: tuple[int, ...]
    """Rule ids of the candidates recommending the chosen setting."""
    winner: int | None
    """The strongest active rule (None when random)."""
    strengths: tuple[float, ...] = ()
    """Each candidate's strength for this control, in ``candidates``' order: the bids are
    made of these, not of a two-control rule's overall strength."""
    score: int = -1
    """The candidates' common match score (-1 when random)."""
    unmet: tuple[tuple[Unmet, ...], ...] = ()
    """Each candidate's failed conditions, in ``candidates``' order (empty: it matches
    fully)."""
    selection: str = "random"
    """How the setting was chosen: ``best`` (the one highest bid), ``tie`` (one of
    ``tie`` settings with the same highest bid, drawn uniformly at random), ``weighted``
    (a finite ``bid_bias``: drawn with probability by bid, ``probability``) or ``random``
    (no rule names the control: uniform over all settings)."""
    tie: int = 0
    """How many settings share the highest bid (0 when random)."""
    probability: float = 0.0
    """The chance the chosen setting had of being drawn."""


@dataclass(frozen=True)
class Explanation:
    domain: str
    episode: int
    step: int
    steps: int
    """Decisions the episode took."""
    status: str
    payoff: float
    readings: tuple[Reading, ...]
    full_match: bool
    best_score: int
    n_sensors: int
    scores: tuple[RuleMatch, ...]
    """Every rule, best score first."""
    match_set: tuple[RuleMatch, ...]
    decisions: tuple[ControlDecision, ...]
    outcome: str = ""
    """How the episode ended in the domain's words (``Domain.outcome``: ``out of time``);
    ``status`` is the status name (``timeout``)."""
    seed: int = 0
    """The ``--seed`` of ``samuel eval`` whose episode ``episode`` this is."""

    def chosen(self) -> dict[str, Value]:
        return {d.control: d.chosen for d in self.decisions}


_ONE_VALUE_RANGE = re.compile(r"\[([^\s\[\]\"]+) \.\. \1\]")


def rule_text(rule: Rule, domain: Signature | None = None, width: int | None = None) -> str:
    """A rule's conditions and actions on one line (no statistics), cut to ``width``.

    A range of one value reads as that value (``turn is [-30]``, not ``[-30 .. -30]``,
    which a plan file keeps: both mean the same)."""
    lines = format_rule(rule, domain).splitlines()[1:]
    body = " ".join(part.strip() for part in lines
                    if not part.startswith("STATS ") and part.strip() != "IF")
    body = _ONE_VALUE_RANGE.sub(r"[\1]", body)
    if width is not None and len(body) > width:
        body = body[: max(width - 3, 1)] + "..."
    return body


def _reading(sensor, index: int) -> Reading:
    if isinstance(sensor, PatternSensor):
        value = f'"{sensor.text(index)}"'
    else:
        value = value_text(sensor.value(index))
    return Reading(sensor.name, sensor.kind, int(index), value)


def unmet_conditions(sig: Signature, rule: Rule, raw: list[int]) -> tuple[Unmet, ...]:
    """The conditions of ``rule`` that readings ``raw`` (indices, in sensor order) fail,
    as ``matches`` counts them."""
    out = []
    for sensor, x in zip(sig.sensors, raw, strict=True):
        cond = rule.conditions.get(sensor.name)
        if cond is None:
            continue
        if isinstance(sensor, PatternSensor):
            care, bits = pattern_bits(sensor, cond)
            held = (int(x) & care) == bits
        else:
            held = bool(condition_mask(sensor, cond)[int(x)])
        if not held:
            wants = _ONE_VALUE_RANGE.sub(r"[\1]", _spec(cond))
            out.append(Unmet(sensor.name, _reading(sensor, x).value, wants))
    return tuple(out)


def selection(bids: list[float | None], k_sel: int, bid_bias: float
              ) -> tuple[str, int, float]:
    """How ``select_setting`` came to setting ``k_sel``: (``best``, ``tie`` or
    ``weighted``, how many settings share the highest bid, the chosen one's chance)."""
    offered = [b for b in bids if b is not None]
    hi, lo = max(offered), min(offered)
    ties = sum(1 for b in offered if b == hi)
    if math.isinf(bid_bias) or hi == lo:
        return ("tie" if ties > 1 else "best"), ties, 1.0 / ties
    eps = 1e-6  # as select_setting weighs them
    base = 0.0 if lo > 0.0 else lo - eps * (hi - lo)
    weights = [((b - base) / (hi - base)) ** bid_bias for b in offered]
    chosen = bids[k_sel]
    own = ((chosen - base) / (hi - base)) ** bid_bias if chosen is not None else 0.0
    return "weighted", ties, own / sum(weights)


def control_bids(control: Control, rules: list[Rule], score: list[int]
                 ) -> tuple[list[int], dict[int, list[bool]], dict[int, float],
                            list[float | None]]:
    """What the kernel computes for one control at a decision whose match scores are
    ``score``: the candidates (indices of the top-scoring rules naming the control), each
    one's settings mask and strength for it, and each setting's bid (the strongest
    candidate offering it; None: none does). Empty when no rule names the control."""
    naming = [i for i, r in enumerate(rules) if control.name in r.actions]
    if not naming:
        return [], {}, {}, [None] * control.n_settings
    top = max(score[i] for i in naming)
    cands = [i for i in naming if score[i] == top]
    masks = {i: action_mask(control, rules[i].actions[control.name]) for i in cands}
    strength = {i: rules[i].stats[control.name].strength for i in cands}
    bids: list[float | None] = []
    for k in range(control.n_settings):
        offers = [strength[i] for i in cands if masks[i][k]]
        bids.append(max(offers) if offers else None)
    return cands, masks, strength, bids


def explain(domain: Domain, plan: Plan, *, seed: int = 0, episode: int = 0, step: int = 0,
            settings: CPSSettings = _DEFAULT_CPS) -> Explanation:
    """Take decision ``step`` of episode ``episode`` (seeded as in ``samuel eval``) apart."""
    if episode < 0 or step < 0:
        raise SamuelError("episode and step must be >= 0")
    seeds = episode_seeds(seed, 0, 0, episode + 1, stream=EVAL_STREAM)[episode:][None]
    plan = plan.copy()
    trace = evaluate(domain, [plan], seeds, settings=settings, learn=False, record=True)[0]
    n_steps = int(trace.steps[0])
    code = int(trace.status[0])
    status = STATUS_NAMES.get(code, str(code))
    outcome = domain.outcome(code)
    if step >= n_steps:
        last = span(0, n_steps - 1) if n_steps else "none"
        raise SamuelError(f"decision {step} is beyond the end of episode {episode}: it took "
                          f"{n_steps} decisions ({outcome}); decisions: {last}")
    assert trace.readings is not None and trace.actions is not None
    assert trace.winners is not None and trace.partial is not None
    raw = [int(x) for x in trace.readings[0, step]]
    readings = tuple(_reading(s, x) for s, x in zip(domain.sensors, raw, strict=True))
    n_s = len(domain.sensors)
    rules = plan.rules
    score = [matches(domain, r, raw) for r in rules]
    best = max(score, default=-1)
    order = [c.name for c in domain.controls]
    entries = [RuleMatch(i, r.id, score[i], r.strength(), rule_text(r, domain),
                         tuple((c, r.stats[c].strength) for c in order if c in r.stats),
                         unmet_conditions(domain, r, raw) if score[i] < n_s else ())
               for i, r in enumerate(rules)]
    ranked = tuple(sorted(entries, key=lambda m: (-m.score, -m.strength, m.index)))
    match_set = tuple(m for m in ranked if m.score == best)
    decisions = []
    for c, control in enumerate(domain.controls):
        k_sel = int(trace.actions[0, step, c])
        chosen = control.settings[k_sel]
        cands, masks, strength, bids = control_bids(control, rules, score)
        if not cands:  # no rule names the control
            decisions.append(ControlDecision(control.name, (), False,
                                             tuple((s, None) for s in control.settings),
                                             chosen, True, (), None, tie=0,
                                             probability=1.0 / control.n_settings))
            continue
        top = score[cands[0]]  # the candidates' common score
        active = [i for i in cands if masks[i][k_sel]]
        winner = None
        w_st = -math.inf
        for i in active:
            if strength[i] > w_st:
                winner, w_st = i, strength[i]
        how, ties, chance = selection(bids, k_sel, settings.bid_bias)
        decisions.append(ControlDecision(
            control.name, tuple(rules[i].id for i in cands), top == best,
            tuple(zip(control.settings, bids, strict=True)), chosen, False,
            tuple(rules[i].id for i in active),
            None if winner is None else rules[winner].id,
            tuple(strength[i] for i in cands), top,
            tuple(entries[i].unmet for i in cands), how, ties, chance))
    return Explanation(domain.name, episode, step, n_steps, status, float(trace.payoffs[0]),
                       readings, best == n_s, best, n_s, ranked, match_set, tuple(decisions),
                       outcome, seed)


SHOWN_CANDIDATES = 3
"""How many candidates that do not match fully ``format_explanation`` details (the
strongest for the control)."""

_PER_CONTROL = 4
"""Up to this many controls, the match set has a strength column per control; more, the
rule's mean over its controls."""


def _match_table(ex: Explanation, controls: list[str]) -> list[str]:
    """The match set's rows: a rule's strength for each control (``-``: it does not name
    it), or for one control or very many, one column."""
    if not ex.match_set:
        return ["  (the plan has no rules)"]
    if 1 < len(controls) <= _PER_CONTROL:
        widths = [max(len(c), 6) for c in controls]
        out = [f"  {'rule':>6}  {'score':>5}  "
               + "  ".join(f"{c:>{w}}" for c, w in zip(controls, widths, strict=True))
               + "  text"]
        for m in ex.match_set:
            own = dict(m.strengths)
            cells = [f"{own[c]:>{w}.4f}" if c in own else f"{'-':>{w}}"
                     for c, w in zip(controls, widths, strict=True)]
            out.append(f"  {m.id:>6}  {m.score:>5}  {'  '.join(cells)}  {m.text}")
        return out
    out = [f"  {'rule':>6}  {'score':>5}  {'strength':>9}  text"]
    for m in ex.match_set:
        out.append(f"  {m.id:>6}  {m.score:>5}  {m.strength:>9.4f}  {m.text}")
    if len(controls) > 1 and any(len(m.strengths) > 1 for m in ex.match_set):
        out.append("  (strength: the mean over a rule's controls; each control bids with "
                   "its own, below)")
    return out


def _how_chosen(d: ControlDecision, bid_of_chosen: float | None) -> str:
    """``a tie of 9 settings at 0.5000, drawn at random``, ``drawn with probability 0.42,
    weighted by bid``, or "" for the one highest bid."""
    if d.selection == "tie":
        return f"a tie of {d.tie} settings at {bid_of_chosen:.4f}, drawn at random"
    if d.selection == "weighted":
        return f"drawn with probability {d.probability:.2f}, weighted by bid"
    return ""


def format_explanation(ex: Explanation) -> str:
    """The explanation as text, for the command line."""
    out = [f"{ex.domain}: episode {ex.episode}, decision {ex.step} of {ex.steps} "
           f"(episode ended: {ex.outcome or ex.status}, payoff {ex.payoff:.4f})", "",
           "sensor readings:"]
    w = max((len(r.sensor) for r in ex.readings), default=1)
    for r in ex.readings:
        out.append(f"  {r.sensor:<{w}}  {r.value}")
    kind = "full match" if ex.full_match else "partial match"
    controls = [d.control for d in ex.decisions]
    per = ", with each rule's strength for each control" \
        if ex.match_set and 1 < len(controls) <= _PER_CONTROL else ""
    out += ["", f"match set: {len(ex.match_set)} rule(s), {kind} "
                f"(score {ex.best_score} of {ex.n_sensors} sensors){per}"]
    out += _match_table(ex, controls)
    for d in ex.decisions:
        out += ["", f"control {d.control}:"]
        if d.random:
            out.append("  no rule names it: setting drawn at random")
        else:
            where = "in the match set" if d.from_match_set else \
                "best-scoring rules naming it, none in the match set does"
            listed = [f"{i} ({st:.4f})" for i, st in zip(d.candidates, d.strengths, strict=True)] \
                if d.strengths else [str(i) for i in d.candidates]
            out.append(f"  candidates ({where}), with their strength for {d.control}: "
                       + ", ".join(listed))
            out += _unmet_lines(d, ex.n_sensors)
            sw = max(len(value_text(s)) for s, _ in d.bids)
            for s, bid in d.bids:
                mark = "  <- chosen" if s == d.chosen and type(s) is type(d.chosen) else ""
                shown = "-" if bid is None else f"{bid:.4f}"
                out.append(f"  bid {value_text(s):<{sw}}  {shown:>9}{mark}")
        bid = next((b for s, b in d.bids if s == d.chosen and type(s) is type(d.chosen)),
                   None)
        notes = [x for x in (_how_chosen(d, bid),) if x]
        if d.winner is not None:
            notes.append(f"winner rule {d.winner}; active: "
                         f"{', '.join(str(i) for i in d.active)}")
        out.append(f"  chosen: {value_text(d.chosen)}"
                   + (f" ({'; '.join(notes)})" if notes else ""))
    return "\n".join(out) + "\n"


def _unmet_lines(d: ControlDecision, n_sensors: int) -> list[str]:
    """The failed conditions of the strongest candidates that do not match fully, one
    line each (at most ``SHOWN_CANDIDATES``), then how many more there are."""
    if d.score >= n_sensors or not d.unmet:
        return []
    order = sorted(range(len(d.candidates)),
                   key=lambda k: (-(d.strengths[k] if d.strengths else 0.0), k))
    out = []
    for k in order[:SHOWN_CANDIDATES]:
        failed = "; ".join(u.text() for u in d.unmet[k])
        out.append(f"    rule {d.candidates[k]} (score {d.score} of {n_sensors}) fails: "
                   f"{failed}")
    if len(order) > SHOWN_CANDIDATES:
        out.append(f"    ... and {len(order) - SHOWN_CANDIDATES} more with score {d.score} "
                   f"of {n_sensors}")
    return out


def explain_json(ex: Explanation) -> dict:
    """The explanation as plain data (``samuel explain --json``): values as a plan
    writes them; every field of the text, by the names of ``Explanation``."""
    def unmet(items: tuple[Unmet, ...]) -> list[dict]:
        return [{"sensor": u.sensor, "reading": u.reading, "wants": u.wants} for u in items]

    return {
        "domain": ex.domain, "seed": ex.seed, "episode": ex.episode, "step": ex.step,
        "steps": ex.steps,
        "status": ex.status, "outcome": ex.outcome or ex.status, "payoff": ex.payoff,
        "readings": [{"sensor": r.sensor, "kind": r.kind, "index": r.index,
                      "value": r.value} for r in ex.readings],
        "full_match": ex.full_match, "best_score": ex.best_score,
        "n_sensors": ex.n_sensors,
        "match_set": [{"rule": m.id, "score": m.score, "strength": m.strength,
                       "strengths": dict(m.strengths), "text": m.text,
                       "unmet": unmet(m.unmet)} for m in ex.match_set],
        "decisions": [{
            "control": d.control, "candidates": list(d.candidates),
            "from_match_set": d.from_match_set, "strengths": list(d.strengths),
            "score": d.score, "unmet": [unmet(u) for u in d.unmet],
            "bids": [{"setting": value_text(s), "bid": b} for s, b in d.bids],
            "chosen": value_text(d.chosen), "random": d.random,
            "selection": d.selection, "tie": d.tie, "probability": d.probability,
            "active": list(d.active), "winner": d.winner} for d in ex.decisions],
    }


# ------------------------------------------------------------------------- rule statistics

@dataclass(frozen=True)
class RuleStat:
    """One rule's statistics, summed or averaged over the controls it names."""

    id: int
    strength: float
    mean: float
    sd: float
    fired: int
    active: int
    matched: int
    born: int
    text: str


def rule_stats(plan: Plan, domain: Signature | None = None,
               width: int | None = 60) -> list[RuleStat]:
    """The plan's rules, strongest first (ties: most fired, then most active, then id).

    strength is the rule's overall strength (mean over its controls); mean and sd average
    the per-control payoff mean and standard deviation; fired, active and matched are the
    most over its controls (each control counts the same decisions again: a sum would count
    a two-control rule's twice). ``width`` cuts the rule's text (None: whole).
    """
    rows = []
    for r in plan.rules:
        st = list(r.stats.values())
        n = max(len(st), 1)
        rows.append(RuleStat(
            id=r.id, strength=r.strength(), mean=sum(s.mean for s in st) / n,
            sd=sum(math.sqrt(max(s.var, 0.0)) for s in st) / n, fired=r.fired(),
            active=max((s.active for s in st), default=0),
            matched=max((s.matched for s in st), default=0),
            born=r.born, text=rule_text(r, domain, width)))
    rows.sort(key=lambda s: (-s.strength, -s.fired, -s.active, s.id))
    return rows


def format_rule_stats(rows: list[RuleStat], controls: int = 1) -> str:
    """The table of ``samuel show --stats``; with ``controls`` above 1 (some rule names
    two controls or more), a last line says how a rule's controls are combined."""
    head = (f"{'id':>6} {'strength':>9} {'mean':>8} {'sd':>8} {'fired':>7} {'active':>8} "
            f"{'matched':>8} {'born':>5}  rule")
    out = [head]
    for s in rows:
        out.append(f"{s.id:>6} {s.strength:>9.4f} {s.mean:>8.4f} {s.sd:>8.4f} {s.fired:>7} "
                   f"{s.active:>8} {s.matched:>8} {s.born:>5}  {s.text}")
    if controls > 1:
        out.append("(a rule naming several controls: strength, mean and sd are the mean "
                   "over them, fired, active and matched the most; each control bids with "
                   "its own, as its STATS line and 'samuel explain' show)")
    return "\n".join(out) + "\n"


__all__ = ["ControlDecision", "Explanation", "Reading", "RuleMatch", "RuleStat", "Unmet",
           "explain", "explain_json", "format_explanation", "format_rule_stats", "rule_stats",
           "rule_text"]
