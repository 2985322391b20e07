"""One episode, decision by decision: the readings, the settings and the rules that acted.

``replay`` runs episode ``episode`` of ``samuel eval --seed S`` with frozen strengths
(``evaluate(..., record=True)``) and returns the trace CPS keeps (paper section 2.2):
at each decision the sensor readings, each control's setting, the rule that won it
(``None``: no rule named the control and the setting was drawn at random), and whether
the match was partial. ``samuel trace`` prints it as a table, ``samuel explain`` takes one
of its decisions apart.
"""

from __future__ import annotations

from dataclasses import dataclass

from samuel.cps.evaluate import CPSSettings, evaluate
from samuel.cps.explain import _DEFAULT_CPS, EVAL_STREAM, Reading, _reading
from samuel.cps.rng import episode_seeds
from samuel.cps.trace import STATUS_NAMES
from samuel.domains.base import Domain
from samuel.errors import SamuelError
from samuel.lang.rule import Plan
from samuel.lang.sensors import Value, value_text


@dataclass(frozen=True)
class Decision:
    step: int
    readings: tuple[Reading, ...]
    settings: tuple[Value, ...]
    """One per control, in the domain's order."""
    winners: tuple[int | None, ...]
    """Rule id that won each control; None: drawn at random (no rule names it)."""
    partial: bool
    """No rule matched every sensor (the match set is the best partial matches)."""
    full: tuple[bool, ...] | None = None
    """Per control: its winner matched every sensor (a control no fully matching rule
    names is decided by partial matches even when another control's rule matches
    fully). None where the episode loop does not record it (Python domains)."""


@dataclass(frozen=True)
class EpisodeReplay:
    domain: str
    seed: int
    episode: int
    status: str
    payoff: float
    sensors: tuple[str, ...]
    controls: tuple[str, ...]
    decisions: tuple[Decision, ...]
    outcome: str = ""
    """How it ended in the domain's words (``Domain.outcome``: "hit a mine")."""
    options: str = ""
    """The domain's options that are not its defaults (``Domain.options_text``)."""


def replay(domain: Domain, plan: Plan, *, seed: int = 0, episode: int = 0,
           settings: CPSSettings = _DEFAULT_CPS) -> EpisodeReplay:
    """Every decision of episode ``episode`` (seeded as in ``samuel eval --seed``)."""
    if episode < 0:
        raise SamuelError("episode must be >= 0")
    seeds = episode_seeds(seed, 0, 0, episode + 1, stream=EVAL_STREAM)[episode:][None]
    trace = evaluate(domain, [plan.copy()], seeds, settings=settings, learn=False,
                     record=True)[0]
    assert trace.readings is not None and trace.actions is not None
    assert trace.winners is not None and trace.partial is not None
    ids = [r.id for r in plan.rules]
    decisions = []
    for t in range(int(trace.steps[0])):
        readings = tuple(_reading(s, int(x))
                         for s, x in zip(domain.sensors, trace.readings[0, t], strict=True))
        chosen = tuple(c.settings[int(k)]
                       for c, k in zip(domain.controls, trace.actions[0, t], strict=True))
        won = tuple(None if int(w) < 0 else ids[int(w)] for w in trace.winners[0, t])
        full = None if trace.full is None else tuple(bool(f) for f in trace.full[0, t])
        decisions.append(Decision(t, readings, chosen, won, bool(trace.partial[0, t]), full))
    code = int(trace.status[0])
    return EpisodeReplay(domain.name, seed, episode, STATUS_NAMES.get(code, str(code)),
                         float(trace.payoffs[0]), tuple(s.name for s in domain.sensors),
                         tuple(c.name for c in domain.controls), tuple(decisions),
                         domain.outcome(code), domain.options_text())


def format_replay(r: EpisodeReplay) -> str:
    """The replay as a table: a decision a line, readings then each control's setting
    and, in brackets, the rule that won it (``random``: no rule named it); ``*`` marks a
    setting decided by a partial match (where the loop does not record that per control,
    the decision's step: no rule matched fully)."""
    head = [*r.sensors, *r.controls]
    rows = []
    for d in r.decisions:
        marks = ["*" if d.full is not None and w is not None and not f else ""
                 for w, f in zip(d.winners, d.full or [True] * len(d.winners), strict=True)]
        acted = [f"{value_text(v)} ({'random' if w is None else f'rule {w}'}){m}"
                 for v, w, m in zip(d.settings, d.winners, marks, strict=True)]
        step = str(d.step) + ("*" if d.full is None and d.partial else "")
        rows.append([step, *(x.value for x in d.readings), *acted])
    widths = [max([len("step"), *(len(row[0]) for row in rows)])]
    widths += [max([len(h), *(len(row[k + 1]) for row in rows)]) for k, h in enumerate(head)]
    ended = r.outcome or r.status  # the domain's words, as samuel render says them
    lines = [f"{r.domain}{r.options}: episode {r.episode} of --seed {r.seed}: {ended} after "
             f"{len(r.decisions)} decisions, payoff {r.payoff:.4f} "
             f"(*: decided by a partial match)",
             "  ".join(h.rjust(w) for h, w in zip(["step", *head], widths, strict=True))]
    for row in rows:
        lines.append("  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True)))
    return "\n".join(lines) + "\n"


def replay_json(r: EpisodeReplay) -> dict:
    """The replay as plain data (``samuel trace --json``): readings and settings as the
    plan language writes them."""
    return {"domain": r.domain, "seed": r.seed, "episode": r.episode, "status": r.status,
            "outcome": r.outcome or r.status,
            "payoff": r.payoff, "sensors": list(r.sensors), "controls": list(r.controls),
            "decisions": [{"step": d.step, "readings": [x.value for x in d.readings],
                           "settings": [value_text(v) for v in d.settings],
                           "winners": list(d.winners), "partial": d.partial,
                           "full": None if d.full is None else list(d.full)}
                          for d in r.decisions]}
