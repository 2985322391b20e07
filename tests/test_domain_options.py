"""Every option of every built-in domain: what it accepts, and one clear message for what
it refuses (``DomainError``, exit 2 from the CLI) naming the option, the value and the
accepted values."""

from __future__ import annotations

import math

import pytest

from samuel.cli import main
from samuel.domains import domain_class, make
from samuel.errors import DomainError

ACCEPTED = {
    ("auv", "mines"): "a whole number in 0 .. 500",
    ("auv", "drift"): "a number in 0 .. 50",
    ("auv", "noise"): "a number in 0 .. 5",
    ("evasion", "noise"): "a number in 0 .. 10",
    ("evasion", "min_range"): "a number in 100 .. 20000",
    ("evasion", "max_range"): "a number in 100 .. 20000",
    ("evasion", "min_speed"): "a number above 300, up to 3000",
    ("evasion", "max_speed"): "a number above 300, up to 3000",
    ("dogfight", "noise"): "a number in 0 .. 10",
    ("dogfight", "min_range"): "a number above 0, up to 20000",
    ("dogfight", "max_range"): "a number above 0, up to 20000",
    ("tracking", "noise"): "a number in 0 .. 10",
    ("tracking", "min_range"): "a number above 0, up to 10000",
    ("tracking", "max_range"): "a number above 0, up to 10000",
    ("reach", "size"): "a whole number in 5 .. 25",
    ("reach", "steps"): "a whole number in 0 .. 2000",
    ("reach", "noise"): "a number in 0 .. 1",
}
"""The contract: what each option takes (README and the domains' docstrings agree)."""

BUILT_IN = ("auv", "evasion", "dogfight", "tracking", "reach")


def test_the_table_names_every_option_of_every_built_in_domain():
    named = {(d, k) for d in BUILT_IN for k in domain_class(d).OPTIONS}
    assert named == set(ACCEPTED)
    for (d, key), words in ACCEPTED.items():
        assert domain_class(d).OPTIONS[key].accepted() == words


def refused(domain: str, **options) -> str:
    with pytest.raises(DomainError) as info:
        make(domain, **options)
    text = str(info.value)
    assert "\n" not in text
    return text


@pytest.mark.parametrize("domain, key", sorted(ACCEPTED))
def test_values_outside_the_bounds_are_refused_naming_option_value_and_bounds(domain, key):
    o = domain_class(domain).OPTIONS[key]
    whole = type(o.default) is int
    below = o.lo if o.above else o.lo - (1 if whole else 0.5)
    above = o.hi + (1 if whole else 0.5)
    for bad in (below, above):
        text = refused(domain, **{key: bad})
        shown = str(int(bad)) if float(bad).is_integer() else str(bad)
        assert f"option {key}={shown} is out of range: {key} takes {ACCEPTED[domain, key]}" \
            == text
    for bad in (math.nan, math.inf, -math.inf, "nan", "inf"):
        assert ACCEPTED[domain, key] in refused(domain, **{key: bad})
    assert "expected" in refused(domain, **{key: "many"})


@pytest.mark.parametrize("domain, key", sorted(ACCEPTED))
def test_the_defaults_and_the_ends_of_the_bounds_are_accepted(domain, key):
    o = domain_class(domain).OPTIONS[key]
    assert make(domain).options[key] == o.default
    lo = o.lo + (1 if type(o.default) is int else 0.5) if o.above else o.lo
    pair = next((p for p in domain_class(domain).ORDERED if key in p), (key,))
    for value in (lo, o.hi):  # the other end of a pair alike: equal ends are accepted
        assert make(domain, **dict.fromkeys(pair, value)).options[key] == value


def test_a_start_on_top_of_the_other_is_refused():
    """min_range=0 put the prey or the adversary on the learner (bearing undefined)."""
    assert refused("tracking", min_range=0) == ("option min_range=0 is out of range: "
                                                "min_range takes a number above 0, up to 10000")
    assert "above 0" in refused("dogfight", min_range=0.0)
    assert "above 0" in refused("dogfight", min_range=-5, max_range=-1)
    assert make("dogfight", min_range=1, max_range=1).options["min_range"] == 1


def test_a_missile_that_would_drop_at_once_is_refused():
    """A missile at or below the drop speed (300 m/s) dropped in the first tick: every
    episode an escape whatever the plan."""
    assert "min_speed takes a number above 300, up to 3000" in refused("evasion",
                                                                       min_speed=300)
    assert "max_speed=250" in refused("evasion", max_speed=250)
    with pytest.raises(DomainError, match=r"min_speed=350 must be above the drop speed, 400"):
        domain_class("evasion")(cfg={"drop_speed": 400.0}, min_speed=350)


def test_the_values_the_docs_and_tests_use_stay_valid():
    assert make("auv", mines=0).options["mines"] == 0
    assert make("auv", mines=50, drift=7).options["drift"] == 7.0
    fixed = make("evasion", min_range=2000, max_range=2000, min_speed=600, max_speed=600)
    assert fixed.options["min_speed"] == fixed.options["max_speed"] == 600  # paper's fixed
    assert make("reach", size=25, steps=1).steps == 1
    assert make("reach", size=5, noise=1.0).noise == 1.0


@pytest.mark.parametrize("domain, sets", [
    ("evasion", {"min_range": 3000, "max_range": 2000}),
    ("evasion", {"min_speed": 900, "max_speed": 600}),
    ("dogfight", {"min_range": 5000}),
    ("tracking", {"max_range": 100}),
])
def test_a_reversed_pair_is_one_message_naming_both(domain, sets):
    text = refused(domain, **sets)
    lo, hi = domain_class(domain).ORDERED[0 if "range" in next(iter(sets)) else 1]
    assert text.startswith(f"{domain}: {lo}=") and f"must not exceed {hi}=" in text


@pytest.mark.parametrize("raw", ["1_0", "1_000", "9_", "0.5_0"])
def test_python_digit_separators_are_refused(raw):
    """int() and float() read 1_0 as 10; on a command line it is a slip, so it is said."""
    key = "noise" if "." in raw else "size"
    text = refused("reach", **{key: raw})
    assert f"option {key}: {raw!r} is not a number (write it without _)" in text


@pytest.mark.parametrize("raw, size", [("9", 9), ("9.0", 9), (" 11 ", 11), ("1e1", 10),
                                       (9.0, 9)])
def test_a_whole_number_is_read_however_it_is_written(raw, size):
    """The command line's "9.0" is 9, as a config file's TOML 9.0 is."""
    assert make("reach", size=raw).options["size"] == size


@pytest.mark.parametrize("raw", ["9.5", "nan", "inf", "nine", 9.5])
def test_a_whole_number_option_refuses_a_fraction(raw):
    text = refused("reach", size=raw)
    assert "option size: expected a whole number, got" in text or "finite" in text, text


def test_digit_separators_on_the_command_line_exit_2(capsys):
    assert main(["domains", "reach", "--set", "size=1_0"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("samuel: error: option size: '1_0' is not a number (write it without _): "
                   "size takes a whole number in 5 .. 25")


def test_a_degenerate_range_on_the_command_line_exits_2(capsys):
    for argv in (["domains", "tracking", "--set", "min_range=0"],
                 ["domains", "dogfight", "--set", "min_range=0", "--set", "max_range=0"],
                 ["domains", "evasion", "--set", "min_speed=100"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "is out of range" in err and "above" in err


def test_domains_lists_the_bounds_as_the_messages_say_them(capsys):
    assert main(["domains", "dogfight"]) == 0
    out = capsys.readouterr().out
    assert "(above 0, up to 20000) least starting distance" in out
    assert main(["domains", "reach"]) == 0
    assert "(5 .. 25) side of the square grid" in capsys.readouterr().out


def test_digit_separators_in_the_other_number_flags_exit_2_too(capsys, tmp_path):
    """--episodes 1_000 was 1000 (argparse's int()) while --set size=1_0 is refused: the
    command line reads numbers one way."""
    plan = tmp_path / "p.plan"
    plan.write_text("IF\nTHEN move is ANY\n")
    for argv in (["eval", "reach", str(plan), "--episodes", "1_0"],
                 ["reproduce", "table1", "--drift", "3_5"]):
        with pytest.raises(SystemExit) as info:  # argparse's own usage error
            main(argv)
        assert info.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and ("'1_0'" in err or "'3_5'" in err), err
