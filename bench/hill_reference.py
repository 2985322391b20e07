"""Hill-climb a plan's numbers in AUV conditions: how far a reactive plan can go there.

The measurement of docs/learning.md, "What this world allows among drifting mines": every
number in the plan's conditions and actions is moved by one or two grid steps of its sensor
or control in turn (10 units for a sonar or last-turn bound, 1 for a bearing, 5 for a
setting); a move is kept when it raises the success rate, strengths frozen, on a fixed set
of ``--episodes`` episodes by more than a quarter point, for up to ``--rounds`` rounds. With
``--table1`` the success is the mean over Table 1's four conditions (25 / 50 mines, fixed
and drifting at ``--drift``), ``--episodes`` each. The plan found is written to ``--out``
and scored on 1,000 fresh episodes per condition, ``episode_seeds(424242, 0, 0, 1000)``
(not the episodes of ``samuel eval --seed 424242``, whose stream differs). Plans in either
layout (a rule a line, or ``format_plan``'s, as in a run's ``best.plan``) can be climbed. A
local climb of one plan's numbers: what it finds is a lower bound on what a reactive plan
can reach, not a ceiling. Usage: ``python bench/hill_reference.py [--plan P] [--drift 7]
[--mines 25] [--table1] [--episodes 1500] [--rounds 6] [--out runs/hill.plan]``.
"""

from __future__ import annotations

import argparse
import math
import re
from pathlib import Path

import numpy as np

from samuel.cps.evaluate import evaluate
from samuel.cps.rng import episode_seeds
from samuel.domains.auv import AUVDomain
from samuel.errors import SamuelError
from samuel.lang.parse import parse_plan

REFERENCE = Path(__file__).resolve().parents[1] / "src/samuel/plans/auv_reference.plan"


_KEYWORD = re.compile(r"\b(IF|AND|THEN)\b")


def _grid_step(values) -> int:
    """The smallest gap between consecutive numeric values (1 when there is none)."""
    nums = sorted(v for v in values if isinstance(v, int | float) and math.isfinite(v))
    gaps = [int(round(b - a)) for a, b in zip(nums, nums[1:], strict=False) if b > a]
    return max(1, min(gaps)) if gaps else 1


def slots_of(lines: list[str], domain: AUVDomain) -> list[tuple[int, int, int, int]]:
    """(line, start, end, step) of every number in the plan's conditions and actions.

    Rule text in either layout (one line, or ``format_plan``'s IF / AND / THEN lines); the
    step of a number is the grid step of the sensor or control it belongs to. Headers
    (``RULE``), ``STATS`` lines, comments and the names' own digits are not numbers to climb.
    """
    grids = {x.name: _grid_step(x.values) for x in domain.sensors if hasattr(x, "values")}
    grids |= {c.name: _grid_step(c.settings) for c in domain.controls}
    out = []
    in_rule = False
    for i, raw in enumerate(lines):
        line = raw.split("#", 1)[0]
        head = line.strip()
        if head.startswith(("IF", "THEN")):
            in_rule = True
        elif not head.startswith("AND"):
            in_rule = False
        if not in_rule:
            continue
        cuts = [m.end() for m in _KEYWORD.finditer(line)] + [len(line)]
        starts = [m.start() for m in _KEYWORD.finditer(line)][1:] + [len(line)]
        for lo, hi in zip(cuts, starts, strict=False):
            words = line[lo:hi].split()
            if not words or words[0] not in grids:
                continue
            name_end = line.index(words[0], lo) + len(words[0])
            for m in re.finditer(r"-?\d+", line[name_end:hi]):
                out.append((i, name_end + m.start(), name_end + m.end(), grids[words[0]]))
    return out


def render(lines: list[str], slots, values: list[int]) -> str:
    """The plan text with each slot's number replaced by its value."""
    out = list(lines)
    pairs = sorted(zip(slots, values, strict=True), key=lambda t: (-t[0][0], -t[0][1]))
    for (i, a, b, _), v in pairs:
        out[i] = out[i][:a] + str(v) + out[i][b:]
    return "\n".join(out)


def success(domains: list[AUVDomain], texts: list[str], seeds: np.ndarray) -> list[float]:
    """Mean over ``domains`` of each plan text's success on ``seeds`` (strengths frozen);
    -1 for an illegal text."""
    rates = np.mean([_success(d, texts, seeds) for d in domains], axis=0)
    return [float(r) for r in rates]


def _success(domain: AUVDomain, texts: list[str], seeds: np.ndarray) -> list[float]:
    """Success rate of each plan text in one condition; -1 for an illegal one."""
    plans, legal = [], []
    for text in texts:
        try:
            plans.append(parse_plan(text, domain))
            legal.append(True)
        except SamuelError:
            legal.append(False)
    traces = iter(evaluate(domain, plans, np.repeat(seeds[None], len(plans), axis=0),
                           learn=False, record=False) if plans else [])
    return [next(traces).success_rate() if ok else -1.0 for ok in legal]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plan", default=str(REFERENCE))
    ap.add_argument("--drift", type=float, default=7.0)
    ap.add_argument("--mines", type=int, default=25)
    ap.add_argument("--table1", action="store_true",
                    help="the mean over Table 1's four conditions, not one condition")
    ap.add_argument("--episodes", type=int, default=1500)
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--out", default="runs/hill.plan")
    args = ap.parse_args()
    if args.episodes < 1 or args.rounds < 0:
        ap.error("--episodes must be >= 1 and --rounds >= 0")
    conditions = ([(25, 0.0), (50, 0.0), (25, args.drift), (50, args.drift)] if args.table1
                  else [(args.mines, args.drift)])
    try:
        domains = [AUVDomain(mines=m, drift=d) for m, d in conditions]
        lines = Path(args.plan).read_text().split("\n")
        parse_plan("\n".join(lines), domains[0], filename=args.plan)
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text("\n".join(lines))  # the start, so a bad --out fails before the climb
    except (SamuelError, OSError) as e:
        ap.error(str(e))
    slots = slots_of(lines, domains[0])
    values = [int(lines[i][a:b]) for i, a, b, _ in slots]
    seeds = episode_seeds(11, 0, 0, args.episodes)
    best = success(domains, [render(lines, slots, values)], seeds)[0]
    print(f"start {best:.4f} ({len(slots)} numbers)", flush=True)
    for rnd in range(args.rounds):
        improved = False
        for k, (_, _, _, step) in enumerate(slots):
            cands = [values[:k] + [values[k] + d * step] + values[k + 1:] for d in (-2, -1, 1, 2)]
            scores = success(domains, [render(lines, slots, v) for v in cands], seeds)
            j = int(np.argmax(scores))
            if scores[j] > best + 0.0025:
                best, values, improved = scores[j], cands[j], True
        print(f"round {rnd}: {best:.4f} on its own episodes", flush=True)
        if not improved:
            break
    text = render(lines, slots, values)
    out.write_text(text)
    fresh = episode_seeds(424242, 0, 0, 1000)
    shown = conditions if args.table1 else sorted({(args.mines, 0.0), (args.mines, args.drift)})
    for mines, drift in shown:
        rate = success([AUVDomain(mines=mines, drift=drift)], [text], fresh)[0]
        print(f"fresh, {mines} mines, drift {drift}: {rate:.3f}")


if __name__ == "__main__":
    main()
