"""bench/hill_reference.py: the numbers it climbs are the rule lines' numbers, and no other."""

from __future__ import annotations

import re

import numpy as np

from samuel.cps.rng import episode_seeds
from samuel.domains.auv import AUVDomain
from samuel.lang.format import format_plan
from samuel.lang.parse import parse_plan


def test_slots_are_the_rule_numbers_and_render_puts_them_back(bench_script):
    hill = bench_script("hill_reference")
    lines = hill.REFERENCE.read_text().split("\n")
    slots = hill.slots_of(lines, AUVDomain())
    rule_lines = [ln for ln in lines if ln.startswith("IF")]
    # every number of a rule line except the digit of a sensor name (asonar1..7)
    expected = sum(len(re.findall(r"-?\d+", re.sub(r"asonar\d", "asonar", ln)))
                   for ln in rule_lines)
    assert len(slots) == expected
    values = [int(lines[i][a:b]) for i, a, b, _ in slots]
    assert hill.render(lines, slots, values) == "\n".join(lines)
    # one value moved: only that number changes, in its own line
    k = next(j for j, (i, a, b, step) in enumerate(slots) if "THEN" in lines[i][:a])
    moved = values[:k] + [values[k] + slots[k][3]] + values[k + 1:]
    out = hill.render(lines, slots, moved).split("\n")
    changed = [i for i, (x, y) in enumerate(zip(lines, out, strict=True)) if x != y]
    assert changed == [slots[k][0]]
    assert slots[k][3] == 5  # a setting moves by the controls' step


def test_slots_in_format_plan_layout_skip_headers_stats_and_comments(bench_script):
    hill = bench_script("hill_reference")
    dom = AUVDomain()
    text = format_plan(parse_plan(hill.REFERENCE.read_text(), dom))
    lines = (text + "# a comment with 12 and 30\n").split("\n")
    slots = hill.slots_of(lines, dom)
    assert len(slots) == len(hill.slots_of(hill.REFERENCE.read_text().split("\n"), dom))
    for i, _, _, step in slots:
        assert not lines[i].startswith(("RULE", "STATS", "#"))
        assert step in (1, 5, 10)  # bearing, the controls, sonar and last-turn grids
    values = [int(lines[i][a:b]) for i, a, b, _ in slots]
    assert parse_plan(hill.render(lines, slots, values), dom).rules  # still a legal plan


def test_success_scores_legal_plans_and_flags_illegal_ones(bench_script):
    hill = bench_script("hill_reference")
    text = hill.REFERENCE.read_text()
    dom = AUVDomain(noise=0.0)
    seeds = episode_seeds(3, 0, 0, 20)
    good, bad = hill.success([dom], [text, text.replace("[0 .. 40]", "[40 .. 0]", 1)], seeds)
    assert 0.5 < good <= 1.0  # the reference plan mostly succeeds among 25 mines
    assert bad == -1.0
    assert np.isclose(hill.success([dom, dom], [text], seeds)[0], good)
