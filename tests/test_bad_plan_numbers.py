"""Plan files with numbers the engine cannot hold, a byte-order mark, or no end.

Each bad number is one ``RuleSyntaxError`` at its file, line and column (never a later
OverflowError, ValueError or "cannot write ..."), from ``parse_plan`` and from the
``PlanReader`` that loads checkpoints alike; good numbers read as before.
"""

from __future__ import annotations

import math
import os

import pytest

from samuel import domains
from samuel.cli import main
from samuel.cps.compile import compile_plans, write_back
from samuel.errors import RuleSyntaxError, SamuelError
from samuel.lang import parse
from samuel.lang.format import format_plan
from samuel.lang.parse import MAX_COUNT, STAT_BOUNDS, PlanReader, load_plan, parse_plan

BIG = "99999999999999999999999"
NINES = "9" * 5000
STATS = "STATS turn mean 0.5 var 0.0 strength 0.5 matched {m} active {a} fired {f}"


def error_at(text: str, fragment: str, line: int) -> RuleSyntaxError:
    """Both readers reject ``text`` with an error at ``fragment`` on ``line``."""
    with pytest.raises(RuleSyntaxError) as info:
        parse_plan(text, filename="t.plan")
    err = info.value
    column = text.splitlines()[line - 1].index(fragment) + 1
    assert (err.filename, err.line, err.column) == ("t.plan", line, column), str(err)
    assert str(err).startswith(f"t.plan:{line}:{column}: ")
    with pytest.raises(RuleSyntaxError) as again:  # the checkpoint reader's fast path
        PlanReader()(text, "t.plan")
    assert str(again.value) == str(err)
    return err


@pytest.mark.parametrize(("header", "bad"), [
    (f"RULE {BIG} born 0", BIG), (f"RULE 1 parents 2 {BIG} born 0", BIG),
    (f"RULE 1 born {BIG}", BIG), (f"RULE {2**53 + 1} born 0", str(2**53 + 1))])
def test_header_numbers_beyond_the_engine_are_rejected(header, bad):
    text = f"{header}\nIF\nTHEN turn is [0]\n" + STATS.format(m=0, a=0, f=0) + "\n"
    err = error_at(text, bad, 1)
    assert f"at most {MAX_COUNT}" in err.reason


@pytest.mark.parametrize("field", ["matched", "active", "fired"])
def test_counters_beyond_the_engine_are_rejected(field):
    counts = {"m": 0, "a": 0, "f": 0, field[0]: BIG}
    stats = STATS.format(**counts)
    text = f"RULE 1 born 0\nIF\nTHEN turn is [0]\n{stats}\n"
    err = error_at(text, BIG, 4)
    assert f"'{field}' must be at most {MAX_COUNT}" in err.reason


def test_4300_digit_integers_are_one_parse_error():
    err = error_at(f"RULE {NINES} born 0\nIF\nTHEN turn is [0]\n", NINES, 1)
    assert "(5000 characters)" in err.reason and len(str(err).splitlines()[0]) < 200
    err = error_at(f"IF range is [0 .. {NINES}]\nTHEN turn is [0]\n", NINES, 1)
    assert "too large" in err.reason
    stats = STATS.format(m=0, a=NINES, f=0)
    error_at(f"RULE 1 born 0\nIF\nTHEN turn is [0]\n{stats}\n", NINES, 4)


def test_numbers_at_the_bounds_and_leading_zeros_still_read():
    zeros = "0" * 5000
    text = (f"RULE {MAX_COUNT} parents {zeros}7 born {MAX_COUNT}\n"
            f"IF range is [{zeros}100 .. 1e308]\nTHEN turn is [0]\n"
            f"STATS turn mean -1e+100 var 1e+210 strength 1e+110 matched {MAX_COUNT} "
            f"active {zeros}3 fired 0\n")
    plan = parse_plan(text, stat_bounds=True)
    rule = plan.rules[0]
    assert (rule.id, rule.parents, rule.born) == (MAX_COUNT, (7,), MAX_COUNT)
    assert rule.conditions["range"].lo == 100 and rule.stats["turn"].active == 3
    canonical = format_plan(plan)
    assert parse_plan(canonical) == plan and format_plan(parse_plan(canonical)) == canonical
    assert PlanReader()(canonical) == plan


def test_counters_at_the_bound_cross_the_engine_exactly():
    """Why 2**53: counters reach the engine as float64, exact up to there."""
    domain = domains.make("auv")
    text = ("RULE 5 born 0\nIF\nTHEN turn is [0]\n"
            + STATS.format(m=MAX_COUNT, a=MAX_COUNT - 1, f=12345) + "\n")
    plan = parse_plan(text, domain)
    write_back([plan], compile_plans([plan], domain), domain)
    st = plan.rules[0].stats["turn"]
    assert (st.matched, st.active, st.fired) == (MAX_COUNT, MAX_COUNT - 1, 12345)


@pytest.mark.parametrize("key", ["mean", "var", "strength"])
def test_statistics_whose_credit_arithmetic_overflows_are_rejected(tmp_path, key):
    values = {"mean": "0.5", "var": "0.0", "strength": "0.5", key: "1e300"}
    stats = " ".join(f"{k} {v}" for k, v in values.items())
    text = f"RULE 1 born 0\nIF\nTHEN turn is [0]\nSTATS turn {stats} matched 0 active 0 " \
           f"fired 0\n"
    path = tmp_path / "t.plan"
    path.write_text(text)
    with pytest.raises(RuleSyntaxError) as info:
        load_plan(path)
    err = info.value
    assert (err.line, err.column) == (4, text.splitlines()[3].index("1e300") + 1)
    assert str(err).startswith(f"{path}:4:") and f"{key} must be at most" in err.reason
    with pytest.raises(RuleSyntaxError, match=f"{key} must be at most"):
        parse_plan(text, stat_bounds=True)
    with pytest.raises(RuleSyntaxError, match=f"{key} must be at most"):
        PlanReader(stat_bounds=True)(text, "t.plan")  # as a checkpoint reads it
    # plain parse_plan (in-memory plans) still takes any finite number
    assert PlanReader()(text) == parse_plan(text)
    assert parse_plan(text).rules[0].stats["turn"].values()[:3] == \
        tuple(float(values[k]) for k in ("mean", "var", "strength"))
    # the audit's line: the first number too large is the one reported
    with pytest.raises(RuleSyntaxError, match=r":3:17: mean must be at most 1e100"):
        parse_plan("IF\nTHEN turn is [0]\nSTATS turn mean 1e300 var 1e300 strength 1e300\n",
                   stat_bounds=True)


def test_the_statistics_bounds_are_closed_under_credit_assignment():
    """One profit-sharing update (``samuel.cps.decide._share``) from the extremes the
    parser accepts, with the largest payoff and strength_bias: finite, and within bounds."""
    for m0 in (-STAT_BOUNDS["mean"], STAT_BOUNDS["mean"]):
        for payoff in (-1000.0, 1000.0):
            for a in (0.01, 1.0):
                mean = (1 - a) * m0 + a * payoff
                var = (1 - a) * STAT_BOUNDS["var"] + a * (m0 - payoff) ** 2
                strength = mean - 100.0 * math.sqrt(var)
                assert abs(mean) <= STAT_BOUNDS["mean"] and var <= STAT_BOUNDS["var"]
                assert abs(strength) <= STAT_BOUNDS["strength"]


def test_a_value_that_overflows_to_infinity_is_rejected():
    err = error_at("IF range is [0 .. 1e400]\nTHEN turn is [0]\n", "1e400", 1)
    assert "number 1e400 is too large" in err.reason


def test_a_byte_order_mark_is_ignored(tmp_path):
    text = "IF range is [0 .. 100]\nTHEN turn is [0]\n"
    plain = parse_plan(text)
    assert parse_plan("\ufeff" + text) == plain
    path = tmp_path / "windows.plan"
    path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert load_plan(path) == plain
    with pytest.raises(RuleSyntaxError) as info:  # columns as an editor shows them
        parse_plan("\ufeffIF range is [0 .. x y]\nTHEN turn is [0]\n", filename="w.plan")
    assert (info.value.line, info.value.column) == (1, "IF range is [0 .. x y]".index("y") + 1)


def test_an_endless_or_huge_plan_file_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(parse, "MAX_PLAN_BYTES", 1000)
    path = tmp_path / "huge.plan"
    path.write_text("# padding\n" * 101)
    with pytest.raises(SamuelError, match=r"^plan file .*huge\.plan is 1,010 bytes: a plan "
                                          r"file is at most 1000 bytes \(a learned plan of "
                                          r"256 rules, .*\); is it the right file\?$"):
        load_plan(path)
    path.write_text("# padding\n" * 100)
    assert len(load_plan(path)) == 0
    if os.path.exists("/dev/zero"):
        with pytest.raises(SamuelError, match="plan file /dev/zero is larger than 1000 bytes"):
            load_plan("/dev/zero")
    assert parse.MAX_PLAN_BYTES == 1000 and parse._size(64 * 2**20) == "64 MB"


def test_the_plan_size_limit_refuses_a_huge_plan_at_once_and_says_its_size(tmp_path, capsys):
    """The CLI's every plan read goes through load_plan's limit: a 17 MB plan of short
    rules (the walkthrough's took 145 s in show) is refused before it is parsed."""
    assert 4 * 2**20 <= parse.MAX_PLAN_BYTES <= 16 * 2**20
    path = tmp_path / "huge.plan"
    rule = "IF bearing is [1 .. 3] THEN turn is [0] AND speed is [10]\n\n"
    with open(path, "w") as f:
        f.write(rule * (17_400_000 // len(rule) + 1))
    for args in (["show", str(path)], ["eval", "auv", str(path)],
                 ["train", "auv", "--init-rules", str(path), "--out", str(tmp_path / "r")],
                 ["explain", "auv", str(path)], ["trace", "auv", str(path)]):
        assert main(args) == 2, args
        err = capsys.readouterr().err
        assert err == (f"samuel: error: plan file {path} is 16.6 MB: a plan file is at most "
                       f"8 MB (a learned plan of 256 rules, its statistics included, is under "
                       f"0.3 MB); is it the right file?\n"), args


@pytest.mark.parametrize("text", [f"RULE {BIG} born 0\nIF\nTHEN turn is [0]\n",
                                  f"IF range is [0 .. {NINES}] THEN turn is [0]\n",
                                  "IF\nTHEN turn is [0]\nSTATS turn mean 1e300 var 1e300 "
                                  "strength 1e300\n"])
def test_the_cli_reports_bad_numbers_in_one_message(tmp_path, capsys, text):
    path = tmp_path / "bad.plan"
    path.write_text(text)
    for args in (["show", str(path)], ["show", str(path), "--domain", "auv"],
                 ["train", "auv", "--init-rules", str(path), "--generations", "1",
                  "--population", "2", "--episodes", "1", "--workers", "1", "--quiet",
                  "--out", str(tmp_path / "run")]):
        assert main(args) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"samuel: error: {path}:") and "Traceback" not in err
