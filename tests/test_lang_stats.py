"""STATS read against a domain: statistics no learning in it could give are refused.

Bounds come from the domain's ``payoff_range`` (``samuel.lang.parse.Learnable``): a mean
in it, a var up to the square of its width, a strength at most the mean and at least the
mean less ``MAX_STRENGTH_BIAS`` standard deviations; active <= matched, fired <= active.
Without a domain, or in plain ``parse_plan``, any finite number is still taken; and every
plan samuel writes, at the most extreme settings, reads back.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from samuel import domains
from samuel.cli import main
from samuel.cps.decide import credit, credit_decayed
from samuel.errors import RuleSyntaxError
from samuel.lang.format import format_plan
from samuel.lang.parse import (
    MAX_STRENGTH_BIAS,
    STAT_SLACK,
    Learnable,
    PlanReader,
    load_plan,
    parse_plan,
)
from samuel.learn.settings import _BOUNDS

BODY = "RULE 1 born 0\nIF\nTHEN turn is [0]\n"


def full(mean=0.5, var=0.0, strength=0.5, matched=0, active=0, fired=0) -> str:
    """A STATS line as samuel writes it."""
    return (f"STATS turn mean {mean!r} var {var!r} strength {strength!r} matched {matched} "
            f"active {active} fired {fired}")


def refused(tmp_path, stats: str, fragment: str, domain: str = "auv") -> RuleSyntaxError:
    """``load_plan`` with the domain refuses it at ``fragment`` on the STATS line, and the
    checkpoint reader says the same; without a domain it reads as before."""
    text = BODY + stats + "\n"
    path = tmp_path / "x.plan"
    path.write_text(text)
    dom = domains.make(domain)
    with pytest.raises(RuleSyntaxError) as info:
        load_plan(path, dom)
    err = info.value
    assert (err.line, err.column) == (4, stats.index(fragment) + 1), str(err)
    lines = str(err).splitlines()
    assert lines[0].startswith(f"{path}:4:{err.column}: ") and lines[1] == "    " + stats
    assert lines[2] == "    " + " " * (err.column - 1) + "^"
    with pytest.raises(RuleSyntaxError) as again:
        PlanReader(dom, stat_bounds=True)(text, str(path))
    assert str(again.value) == str(err)
    assert load_plan(path) == parse_plan(text)  # no domain: today's behaviour
    assert parse_plan(text, dom) == parse_plan(text)  # plain parse_plan: any finite number
    return err


@pytest.mark.parametrize(("stats", "fragment", "words"), [
    ("STATS turn strength 1e9", "1e9",
     "strength 1e9 is outside what payoffs in 0 .. 1 can give (at most 1)"),
    ("STATS turn strength 1.5", "1.5",
     "strength 1.5 is outside what payoffs in 0 .. 1 can give (at most 1)"),
    ("STATS turn strength -3", "-3",
     "strength -3 with var 0 stands for a mean of -3, outside what payoffs in 0 .. 1 can "
     "give (at least 0)"),
    ("STATS turn strength -101 var 1", "-101",
     "strength -101 is outside what payoffs in 0 .. 1 can give (at least -100, with "
     "strength_bias at most 100)"),
    ("STATS turn mean 1.5", "1.5", "mean 1.5 is outside the payoff range 0 .. 1"),
    (full(mean=-0.25, strength=-0.25), "-0.25", "mean -0.25 is outside the payoff range"),
    ("STATS turn var 2", "2", "var 2 is outside what payoffs in 0 .. 1 can give (at most 1,"),
    (full(strength=0.75), "0.75", "strength 0.75 is above its mean 0.5: write a strength "
                                  "at most its mean (strength = mean - strength_bias x sd"),
    (full(var=0.0001, strength=-0.75), "-0.75",
     "strength -0.75 is below what its mean 0.5 and var 0.0001 can give (at least -0.5:"),
    ("STATS turn matched 5 active 10 fired 20", "10", "active 10 is above matched 5"),
    (full(matched=10, active=5, fired=20), "20", "fired 20 is above active 5"),
    ("STATS turn active 3", "3", "active 3 is above matched 0"),
])
def test_statistics_no_learning_could_give_are_refused(tmp_path, stats, fragment, words):
    err = refused(tmp_path, stats, fragment)
    assert words in err.reason, err.reason


def test_the_bounds_are_the_domains():
    """Evasion's payoffs reach 1000: what the AUV refuses, it may take."""
    auv, evasion = domains.make("auv"), domains.make("evasion")
    for stats in ("STATS turn strength 1.5", "STATS turn mean 700 var 250000 strength 650",
                  "STATS turn mean 1000 var 1e6 strength -99000"):
        parse_plan(BODY + stats, evasion, stat_bounds=True)
        with pytest.raises(RuleSyntaxError):
            parse_plan(BODY + stats, auv, stat_bounds=True)
    with pytest.raises(RuleSyntaxError, match=r"strength 1e9 is outside what payoffs in "
                                              r"0 \.\. 1000 can give \(at most 1000\)"):
        parse_plan(BODY + "STATS turn strength 1e9", evasion, stat_bounds=True)
    assert Learnable.of(auv).var_hi == 1.0 and Learnable.of(evasion).var_hi == 1e6
    assert Learnable.of(object()) is None  # a bare signature: no payoffs, no checks


@pytest.mark.parametrize("name", ["auv", "evasion"])
def test_the_extremes_learning_reaches_are_taken(name):
    dom = domains.make(name)
    lo, hi = dom.payoff_range
    top = (hi - lo) ** 2
    extremes = [full(mean=lo, strength=lo), full(mean=hi, strength=hi),
                full(mean=lo, var=top, strength=lo - MAX_STRENGTH_BIAS * (hi - lo)),
                full(mean=hi, var=top, strength=hi), full(matched=7, active=7, fired=7),
                full(matched=2**53, active=3, fired=0)]
    text = "\n\n".join(f"RULE {i} born 0\nIF\nTHEN turn is [0]\n{s}"
                       for i, s in enumerate(extremes, 1)) + "\n"
    plan = parse_plan(text, dom, stat_bounds=True)
    assert format_plan(plan) == text
    assert PlanReader(dom, stat_bounds=True)(text) == plan


def test_max_strength_bias_is_the_settings_bound():
    assert _BOUNDS["strength_bias"][1] == MAX_STRENGTH_BIAS
    assert _BOUNDS["psp_rate"] == (0.0, 1.0) and _BOUNDS["blame_decay"] == (0.0, 1.0)
    assert _BOUNDS["specialize_boost"] == (0.0, 1.0)  # SPECIALIZE moves a mean, 0..1 of
    # the way, towards a payoff


@pytest.mark.parametrize(("lo", "hi"), [(0.0, 1.0), (0.0, 1000.0), (-1700.0, 0.0),
                                        (-3.0, 7.0)])
def test_credit_assignment_stays_within_the_bounds(lo, hi):
    """The compiled profit sharing (``samuel.cps.decide``) from the extremes, at many
    rates (one plan each; some near 2**-53, where rounding creeps up fastest) and every
    bias, after successes and decayed failures, payoffs at the ends of the range: within
    what is accepted, a mean beyond the range by at most two units in the last place per
    update, so that the 1e11 updates of a run at the settings' limits stay in
    ``STAT_SLACK``. With payoffs in 0 .. 1, not at all."""
    bounds = Learnable(lo, hi)
    draw = np.random.default_rng(5)
    rates = [1.0, 0.5, 0.3, 0.01, 1e-3, 1e-9, *np.exp(draw.uniform(-30.0, 0.0, 20)),
             *(2.0**-53 * draw.uniform(0.25, 4.0, 10))]
    starts = [(lo, 0.0), (hi, 0.0), (hi, (hi - lo) ** 2), (lo, (hi - lo) ** 2)]
    shape = (len(rates), len(starts), 1)
    mean = np.array([[[m] for m, _ in starts]] * len(rates))
    var = np.array([[[v] for _, v in starts]] * len(rates))
    strength, fired = mean.copy(), np.zeros(shape, dtype=np.int64)
    last_active = np.full((len(starts), 1), 3, dtype=np.int64)
    worst = 0.0
    steps = 2000
    for step in range(steps):
        payoff = (hi, lo, hi, hi, lo)[step % 5] if step < 800 else (hi, lo)[step >= 1600]
        bias = (0.0, 0.1, MAX_STRENGTH_BIAS)[step % 3]
        for p, a in enumerate(rates):
            if step % 2 or step >= 800:
                credit(p, last_active, len(starts), payoff, mean, var, strength, fired, a,
                       bias)
            else:  # a failure after 7 decisions: rate a * 0.5 ** 4
                credit_decayed(p, last_active, 7, len(starts), payoff, mean, var, strength,
                               fired, a, bias, 0.5)
        worst = max(worst, float((mean - hi).max()), float((lo - mean).max()))
        if step % 100 == 99:
            for st in zip(mean.ravel(), var.ravel(), strength.ravel(), strict=True):
                assert bounds.check(*map(float, st), 0, 0, 0) is None, (lo, hi, st)
    unit = math.ulp(max(abs(lo), abs(hi)))
    assert worst <= 2 * unit * steps
    assert 1e11 * 2 * 2.0**-52 < STAT_SLACK
    if (lo, hi) == (0.0, 1.0):
        assert worst <= 0.0


@pytest.mark.parametrize("domain", ["auv", "evasion", "dogfight", "tracking", "reach"])
def test_every_plan_samuel_writes_reads_back(tmp_path, domain):
    """A short run at the extremes of the settings (strength_bias 100, psp_rate 1, blame
    decaying after failures, roulette bids): its best plan and every plan of its
    checkpoint load with the domain, by both readers."""
    config = tmp_path / "extreme.toml"
    config.write_text("[learn]\nstrength_bias = 100.0\npsp_rate = 1.0\nblame_decay = 0.2\n"
                      "bid_bias = 1.0\nspecialize_boost = 0.5\n")
    out = tmp_path / "run"
    assert main(["train", domain, "--config", str(config), "--generations", "3",
                 "--population", "6", "--episodes", "4", "--workers", "1", "--quiet",
                 "--out", str(out)]) == 0
    dom = domains.make(domain)
    load_plan(out / "best.plan", dom)
    state = json.loads((out / "checkpoint.json").read_text())
    for text in state["population"]:
        plan = parse_plan(text, dom, stat_bounds=True)  # the checks of a plan file
        assert PlanReader(dom, stat_bounds=True)(text) == plan
