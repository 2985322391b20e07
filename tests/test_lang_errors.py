"""Plan-file errors: each names file, line and column, shows a caret, and says what is wrong."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest

from samuel import domains
from samuel.cli import main
from samuel.errors import SHOWN_WIDTH, RuleSyntaxError, SamuelError
from samuel.lang.parse import parse_plan
from samuel.lang.sensors import (
    Control,
    CyclicSensor,
    LinearSensor,
    PatternSensor,
    StructuredSensor,
    grid,
)

DOMAIN = SimpleNamespace(
    sensors=(
        LinearSensor("time", grid(0, 20, 1)),
        LinearSensor("asonar4", grid(0, 200, 10), none_value=True),
        CyclicSensor("bearing", tuple(range(1, 13))),
        StructuredSensor.of("zone", {"anywhere": ["open", "border"],
                                     "border": ["edge", "corner"]}),
        PatternSensor("walls", 4),
    ),
    controls=(Control("turn", grid(-30, 30, 15)),
              Control("speed", ("low", "medium", "high"))),
)


def error(text: str, domain=DOMAIN) -> RuleSyntaxError:
    with pytest.raises(RuleSyntaxError) as info:
        parse_plan(text, domain, filename="test.plan")
    return info.value


def at(err: RuleSyntaxError, text: str, fragment: str, line: int = 1) -> None:
    """The error is on ``line`` at the first occurrence of ``fragment`` there, with a caret."""
    source_line = text.splitlines()[line - 1]
    column = source_line.index(fragment) + 1
    assert (err.line, err.column) == (line, column), str(err)
    shown = str(err).splitlines()
    assert shown[0].startswith(f"test.plan:{line}:{column}: ")
    assert shown[1] == "    " + source_line
    assert shown[2] == "    " + " " * (column - 1) + "^"


def test_control_byte_is_shown_printable_under_its_caret():
    text = "IF asonar1 is [\x01 .. 10] THEN turn is [0]"
    err = error(text)
    shown = str(err).splitlines()
    assert "'\\x01'" in shown[0]  # the message names it, escaped
    assert shown[1] == "    " + text.replace("\x01", "\ufffd")
    assert shown[1].isprintable()
    assert shown[2] == "    " + " " * text.index("\x01") + "^"


@pytest.mark.parametrize("byte", ["\x0b", "\x0c", "\x1c", "\x85", "\u2028"])
def test_line_breaks_the_lexer_does_not_count_keep_the_caret(byte):
    text = f"IF asonar1 is [{byte} .. 10] THEN turn is [0]"
    err = error(text)
    shown = str(err).splitlines()
    assert err.line == 1
    assert shown[1] == "    " + text.replace(byte, "\ufffd")  # the whole line, not cut
    assert shown[2] == "    " + " " * (err.column - 1) + "^"


def test_unknown_sensor_suggests_the_closest():
    text = "IF bearing is [1 .. 2] AND asonar44 is [10 .. 20] THEN turn is [0]"
    err = error(text)
    assert "unknown sensor 'asonar44'" in err.reason
    assert "did you mean 'asonar4'?" in err.reason
    at(err, text, "asonar44")


def test_unknown_control_suggests_the_closest():
    text = "IF\nTHEN speed is ANY AND trun is [0]"
    err = error(text)
    assert "unknown control 'trun'" in err.reason and "did you mean 'turn'?" in err.reason
    at(err, text, "trun", line=2)


def test_value_out_of_range_points_at_the_bound():
    text = "IF asonar4 is [180 .. 300] THEN turn is [0]"
    err = error(text)
    assert "300" in err.reason and "out of range" in err.reason
    at(err, text, "300")


def test_value_between_grid_points():
    text = "IF asonar4 is [185 .. INF] THEN turn is [0]"
    err = error(text)
    assert err.reason == ("185 is not a value of linear sensor 'asonar4'; values: 0, 10, 20, "
                          "..., 200, INF")
    at(err, text, "185")


def test_inf_needs_a_nothing_sensed_value():
    text = "IF time is [2 .. INF] THEN turn is [0]"
    err = error(text)
    assert "INF" in err.reason and "('time' has none)" in err.reason
    at(err, text, "INF")


def test_empty_linear_range():
    text = "IF asonar4 is [190 .. 10] THEN turn is [0]"
    err = error(text)
    assert "empty range" in err.reason
    at(err, text, "190")


def test_unknown_node_suggests_the_closest():
    text = "IF zone is [edge, cornr] THEN turn is [0]"
    err = error(text)
    assert "'cornr' is not a node of 'zone'" in err.reason
    assert "did you mean 'corner'?" in err.reason
    at(err, text, "cornr")


def test_pattern_of_the_wrong_length():
    text = 'IF walls is "011" THEN turn is [0]'
    err = error(text)
    assert "4 characters" in err.reason
    at(err, text, '"011"')


def test_pattern_with_a_bad_character_points_at_it():
    text = 'IF walls is "01x1" THEN turn is [0]'
    err = error(text, None)
    assert "0, 1 and #" in err.reason
    at(err, text, "x")


def test_illegal_setting_of_a_named_control():
    text = "IF THEN speed is [low, fast]"
    err = error(text)
    assert "'fast' is not a setting of 'speed'" in err.reason
    at(err, text, "fast")


def test_same_sensor_twice():
    text = "IF bearing is [1 .. 2]\n  AND bearing is [3 .. 4]\nTHEN turn is [0]"
    err = error(text, None)
    assert "sensor 'bearing' appears twice" in err.reason and "line 1" in err.reason
    at(err, text, "bearing", line=2)


def test_same_control_twice():
    text = "IF THEN turn is [0] AND turn is [15]"
    err = error(text, None)
    assert "control 'turn' appears twice" in err.reason
    assert err.column == text.rindex("turn") + 1


def test_missing_then():
    text = "IF bearing is [2 .. 6]\n   turn is [-30]"
    err = error(text)
    assert err.reason == "expected `AND` or `THEN`, found 'turn' (missing `THEN`?)"
    at(err, text, "turn", line=2)


def test_a_forgotten_and_between_actions_is_not_a_missing_then():
    text = "IF bearing is [1 .. 3]\nTHEN turn is [0]\n  speed is [low]"
    err = error(text)
    assert err.reason.endswith("found 'speed' (missing `AND`?)"), err.reason
    assert "THEN`?" not in err.reason
    at(err, text, "speed", line=3)


@pytest.mark.parametrize("domain", [DOMAIN, None])
def test_a_forgotten_and_between_conditions_is_not_a_missing_then(domain):
    text = "IF bearing is [1 .. 3]\n  asonar4 is [INF]\nTHEN turn is [0]"
    err = error(text, domain)
    if domain is None:  # no domain, nor the file, says whether asonar4 is a sensor
        assert err.reason.endswith("(missing `AND` or `THEN`?)"), err.reason
    else:
        assert err.reason == "expected `AND` or `THEN`, found 'asonar4' (missing `AND`?)"
    at(err, text, "asonar4", line=2)


def test_without_a_domain_the_file_tells_a_control_from_a_sensor():
    text = "IF bearing is [1 .. 3] THEN turn is [0]\n\nIF bearing is [4 .. 5] turn is [0]"
    assert error(text, None).reason.endswith("(missing `THEN`?)")
    text = "IF walls is ANY THEN turn is [0]\n\nIF bearing is [4 .. 5] walls is ANY " \
           "THEN turn is [0]"
    assert error(text, None).reason.endswith("(missing `AND`?)")


def test_a_rule_without_then_before_the_next_rule_names_its_line():
    text = "IF bearing is [1 .. 3]\n\nIF THEN turn is [0]"
    err = error(text)
    assert err.reason == ("expected `AND` or `THEN`, found `IF`: the rule begun at line 1 "
                          "has no `THEN`")
    at(err, text, "IF", line=3)
    text = "IF THEN turn is [0]\n\nRULE 7\nIF bearing is [1 .. 3]\nRULE 8 IF THEN turn is [0]"
    assert error(text).reason.endswith(": the rule begun at line 3 has no `THEN`")


def test_a_rule_without_actions_before_the_next_rule_names_its_line():
    text = "IF bearing is [1 .. 3] THEN\n\nIF THEN turn is [0]"
    err = error(text)
    assert err.reason == ("expected a control name, found `IF`: the rule begun at line 1 "
                          "has no action after its `THEN`")


def test_rule_without_actions():
    text = "IF bearing is [2 .. 6] THEN\n"
    err = error(text)
    assert err.reason == ("expected a control name, found end of file: the rule begun at "
                          "line 1 has no action after its `THEN`")
    assert (err.line, err.column) == (1, len(text))


def test_unfinished_set():
    text = "IF bearing is [2 THEN turn is [0]"
    err = error(text)
    assert err.reason == "expected a value, `,`, `..` or `]`, found `THEN`"
    at(err, text, "THEN")


def test_empty_set():
    text = "IF zone is [ ] THEN turn is [0]"
    err = error(text, None)
    assert "empty set" in err.reason
    at(err, text, "[")


def test_stats_for_a_control_without_action():
    text = "IF THEN turn is [0]\nSTATS speed mean 0.5"
    err = error(text, None)
    assert "STATS for 'speed'" in err.reason
    at(err, text, "speed", line=2)


def test_stats_counter_must_be_whole():
    text = "THEN turn is [0]\nSTATS turn fired 1.5"
    err = error(text, None)
    assert "'fired' must be a whole number" in err.reason
    at(err, text, "1.5", line=2)


def test_unknown_statistic():
    text = "THEN turn is [0]\nSTATS turn mean 0.5 strenght 0.4"
    err = error(text, None)
    assert err.reason.startswith("expected a statistic (mean, var, strength")
    assert err.reason.endswith("found 'strenght' (did you mean 'strength'?)")
    at(err, text, "strenght", line=2)


def test_unexpected_character():
    text = "IF bearing is [1 .. 2] THEN turn is [0] % comment"
    err = error(text)
    assert err.reason.startswith("unexpected character '%'; expected `AND`")
    at(err, text, "%")


def test_errors_are_samuel_and_value_errors():
    err = error("IF THEN")
    assert isinstance(err, SamuelError) and isinstance(err, ValueError)


def test_expected_set_is_exact_after_a_condition():
    # LALR alone would also offer STATS and RULE here: they only fit after an action.
    text = "IF bearing is [1 .. 2] % x"
    assert error(text).reason == "unexpected character '%'; expected `AND` or `THEN`"


def test_keywords_are_whole_words():
    text = "RULE 4 parents 1 bornn 3\nIF THEN turn is [0]"
    err = error(text)
    assert err.reason == "expected a number, `born`, `IF` or `THEN`, found 'bornn'"
    at(err, text, "bornn")


def test_a_long_line_is_shown_cut_around_the_column():
    """A JSON file given as a plan is one long line: about 100 characters of it are shown,
    with ``...`` where cut, the caret under the right character."""
    text = json.dumps({"format": "samuel-checkpoint", "population": ["RULE 1 born 0\n" * 3000]})
    assert len(text) > 42000
    shown = str(error(text)).splitlines()
    assert shown[0] == "test.plan:1:1: unexpected character '{'; expected `IF`, `THEN`, " \
                       "`RULE` or end of file"
    assert shown[1] == "    " + text[:SHOWN_WIDTH] + "..." and shown[2] == "    ^"
    assert len(shown) == 3
    middle = "IF asonar4 is [0 .. 10]" + " " * 300 + "AND bearing is [1 .. 2] x THEN turn is [0]"
    middle += " " * 300 + "# the end"
    err = error(middle)
    assert (err.line, err.column) == (1, middle.index(" x ") + 2)
    line, caret = str(err).splitlines()[1:]
    assert line.startswith("    ...") and line.endswith("...")
    assert len(line) == 4 + 3 + SHOWN_WIDTH + 3
    assert caret.index("^") == line.index(" x ") + 1
    tail = "IF asonar4 is [0 .. 10] THEN turn is [0]" + " " * 300 + "x"  # at the end
    line, caret = str(error(tail)).splitlines()[1:]
    assert line == "    ..." + tail[-SHOWN_WIDTH:] and caret.index("^") == len(line) - 1
    exact = "IF asonar4 is [0 .. 10] THEN turn is [0]" + " " * 59 + "x"  # 100: all of it
    assert len(exact) == SHOWN_WIDTH
    at(error(exact), exact, "x")


def test_the_cli_shows_a_json_file_cut(tmp_path, capsys):
    path = tmp_path / "checkpoint.json"
    path.write_text(json.dumps({"population": ["RULE 1 born 0\nIF\nTHEN move is ANY\n"] * 999}))
    assert main(["show", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:1:1: unexpected character" in err and max(map(len, err.splitlines())) < 200


@pytest.mark.parametrize(("text", "word", "hint"), [
    ("IF asonar4 is [180 .. inf] THEN turn is [0]", "inf",
     "'inf' is not a value of linear sensor 'asonar4' (did you mean INF? keywords are upper "
     "case); values: 0, 10, 20, ..., 200, INF"),
    ("IF asonar4 is [180 .. Inf] THEN turn is [0]", "Inf", "(did you mean INF?"),
    ("IF time is [2 .. inf] THEN turn is [0]", "inf",
     "(INF, in capitals, stands for 'nothing sensed', a value 'time' does not have)"),
    ("IF asonar4 is any THEN turn is [0]", "any", "write `ANY`"),
    ("IF THEN turn is Any", "Any", "write `ANY`"),
    ("if asonar4 is [0 .. 10] THEN turn is [0]", "if", "write `IF`"),
    ("IF asonar4 is [0 .. 10] then turn is [0]", "then", "write `THEN`"),
    ("IF asonar4 is [0 .. 10]\n  and bearing is [1 .. 2] THEN turn is [0]", "and",
     "write `AND`"),
    ("IF THEN turn is [0] and speed is [low]", "and", "write `AND`"),
    ("IF asonar4 IS [0 .. 10] THEN turn is [0]", "IS", "write `is`"),
    ("rule 1 born 0\nIF THEN turn is [0]", "rule", "write `RULE`"),
    ("RULE 1 Born 0\nIF THEN turn is [0]", "Born", "write `born`"),
    ("IF THEN turn is [0]\nstats turn mean 0.5", "stats", "write `STATS`"),
    ("IF THEN turn is [0]\nSTATS turn Mean 0.5", "Mean", "write `mean`"),
])
def test_a_keyword_in_the_wrong_case_is_named(text, word, hint):
    err = error(text)
    assert hint in err.reason, err.reason
    assert "missing" not in err.reason  # not "(missing `THEN`?)" for a lower-case then
    line = next(i for i, t in enumerate(text.splitlines(), 1) if word in t.split()
                or f"{word}]" in t)
    at(err, text, word, line=line)


def test_a_control_named_in_a_condition_is_called_a_control():
    auv = domains.make("auv")
    text = "IF turn is [0] THEN speed is ANY"
    err = error(text, auv)
    assert err.reason == ("'turn' is a control, not a sensor: conditions name sensors (did "
                          "you mean 'last-turn'?)")
    at(err, text, "turn")
    err = error("IF speed is [low] THEN turn is [0]")  # closest sensor: none
    assert err.reason.startswith("'speed' is a control, not a sensor: conditions name "
                                 "sensors (the sensors: time, asonar4,")


def test_a_sensor_named_in_an_action_is_called_a_sensor():
    text = "IF THEN bearing is [1]"
    err = error(text)
    assert err.reason == ("'bearing' is a sensor, not a control: actions name controls (the "
                          "controls: turn, speed)")
    at(err, text, "bearing")
    auv = domains.make("auv")
    assert error("IF THEN last-turn is [0]", auv).reason == (
        "'last-turn' is a sensor, not a control: actions name controls (did you mean "
        "'turn'?)")


def test_a_plan_for_a_larger_grid_says_the_smaller_grids_range_and_options(capsys, tmp_path):
    """reach's distance and time sensors follow size and steps: a plan written for size 9
    read with size=5 names the rule's line, the sensor, the range there and the options,
    in one line (then the rule with a caret, as every plan error), exit 2."""
    path = tmp_path / "nine.plan"
    path.write_text("IF distance is [0 .. 3]\nTHEN move is [east]\n\n"
                    "IF distance is [5 .. 8]\nTHEN move is [north]\n")
    assert main(["eval", "reach", str(path), "--set", "size=5"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0] == (f"samuel: error: {path}:4:17: 5 is out of range for 'distance': 0 .. 4 in "
                      f"reach with size=5")
    assert err[1:] == ["    IF distance is [5 .. 8]", "    " + " " * 16 + "^"]
    with pytest.raises(RuleSyntaxError, match=r"(?m)42 is out of range for 'time': 0 \.\. 41 in "
                                              r"reach with its default options$"):
        parse_plan("IF time is [40 .. 42] THEN move is [east]", domains.make("reach"))
    with pytest.raises(RuleSyntaxError, match=r"(?m)3 is out of range for 'time': 0 \.\. 1 in "
                                              r"reach with steps=1$"):
        parse_plan("IF time is [0 .. 3] THEN move is [east]", domains.make("reach", steps=1))


def test_a_plan_that_runs_in_a_smaller_grid_than_it_was_read_for_says_the_options():
    """Parsed for size 9, run with size=5 (the Python API): the same words."""
    from samuel.policy import Policy

    plan = parse_plan("IF distance is [5 .. 8] THEN move is [north]", "reach")
    with pytest.raises(RuleSyntaxError, match=r"^plan: rule 1 does not fit domain reach with "
                                              r"size=5: 5 is out of range for 'distance': 0 "
                                              r"\.\. 4$"):
        Policy(plan, domains.make("reach", size=5))


def test_a_huge_word_is_quoted_by_its_start(tmp_path, capsys):
    path = tmp_path / "long.plan"
    path.write_text("IF THEN turn is [0] " + "x" * 5_000_000 + "\n")
    assert main(["show", str(path)]) == 2
    err = capsys.readouterr().err
    assert len(err) < 1000
    assert "found '" + "x" * 40 + "...' (missing `AND`?)" in err.splitlines()[0]
    text = "IF THEN turn is [" + "y" * 100 + "]"
    reason = error(text).reason
    assert reason.startswith("'" + "y" * 40 + "...' is not a setting of 'turn'"), reason


@pytest.mark.parametrize(("text", "reason"), [
    ("IF bearing is [ahead] THEN turn is [0]",
     "'ahead' is not a value of cyclic sensor 'bearing'; values: 1, 2, 3, ..., 11, 12"),
    ("IF zone is [cornr] THEN turn is [0]",
     "'cornr' is not a node of 'zone' (did you mean 'corner'?); nodes: anywhere, open, "
     "border, edge, corner"),
    ("IF THEN speed is [fsat]",
     "'fsat' is not a setting of 'speed'; settings: low, medium, high"),
    ("IF THEN speed is [hihg]",
     "'hihg' is not a setting of 'speed' (did you mean 'high'?); settings: low, medium, high"),
    ("IF time is [3 .. 1] THEN turn is [0]",
     "empty range: 3 is above 1 (only cyclic sensors wrap around)"),
])
def test_value_messages_quote_names_and_list_the_values(text, reason):
    assert error(text).reason == reason


def test_every_node_is_listed_up_to_thirty():
    nodes = [f"n{i}" for i in range(29)]
    domain = SimpleNamespace(sensors=(StructuredSensor.of("s", {"root": nodes}),),
                             controls=(Control("c", (0, 1)),))
    reason = error("IF s is [n99] THEN c is [0]", domain).reason
    assert reason.endswith("nodes: root, " + ", ".join(nodes)), reason


@pytest.mark.parametrize("text", ["", "# only a comment\n\n   \n# another\n"])
@pytest.mark.parametrize("extra", [[], ["--domain", "auv"], ["--stats"]])
def test_show_says_a_plan_without_rules_has_none(tmp_path, capsys, text, extra):
    path = tmp_path / "empty.plan"
    path.write_text(text)
    assert main(["show", str(path), *extra]) == 0
    out, err = capsys.readouterr()
    assert err == f"samuel: note: {path} has no rules\n"
    assert out == "" if "--stats" not in extra else out.count("\n") == 1  # the header


def test_a_not_utf8_byte_is_placed_in_characters_as_an_editor_shows_it(tmp_path, capsys):
    path = tmp_path / "latin.plan"
    # the byte follows 12 characters in 17 bytes; a lone CR (an old Mac's) ends line 1
    path.write_bytes("IF THEN turn is [0]\r# ünïcode ✓ ".encode() + b"\xe9\n")
    assert main(["show", str(path)]) == 2
    assert capsys.readouterr().err == (f"samuel: error: {path}:2:13: plan file is not UTF-8 "
                                       f"text (byte 0xe9): save it as UTF-8\n")


def test_cr_only_line_ends_read_as_line_ends():
    text = "IF bearing is [1 .. 3] THEN turn is [0]\r# a comment\rIF bearin is [1 .. 3] " \
           "THEN turn is [0]\r"
    err = error(text)
    assert (err.line, err.column) == (3, 4), str(err)
    assert str(err).splitlines()[1] == "    IF bearin is [1 .. 3] THEN turn is [0]"
    good = text.replace("bearin ", "bearing ")
    assert len(parse_plan(good, DOMAIN).rules) == 2  # the comment ended at its CR
    assert parse_plan(good, DOMAIN) == parse_plan(good.replace("\r", "\n"), DOMAIN)
    assert parse_plan(good.replace("\r", "\r\n"), DOMAIN) == parse_plan(good, DOMAIN)


def test_an_unterminated_pattern_says_so():
    text = 'IF walls is "0101 THEN turn is [0]'
    err = error(text)
    assert err.reason == 'unterminated pattern: missing closing "'
    at(err, text, '"')


@pytest.mark.parametrize(("text", "char", "note"), [
    ("IF last\u2013turn is [0 .. 10] THEN turn is [0]", "\u2013",
     "'\u2013' (EN DASH): names are plain ASCII letters, digits, _ and -"),
    ("IF b\u00e9aring is [1 .. 3] THEN turn is [0]", "\u00e9",
     "'\u00e9' (LATIN SMALL LETTER E WITH ACUTE): names are plain ASCII letters, digits, _ "
     "and -"),
    ("IF THEN turn is [0]\u00a0AND speed is [low]", "\u00a0",
     "'\\xa0' (NO-BREAK SPACE): words are separated by plain spaces"),
    ("IF bearing is \u201c[4 .. 5]\u201d THEN turn is [0]", "\u201c",
     "'\u201c' (LEFT DOUBLE QUOTATION MARK): a pattern is quoted with plain \""),
])
def test_a_non_ascii_look_alike_is_named(text, char, note):
    err = error(text)
    assert err.reason.startswith("unexpected character " + note), err.reason
    assert err.column == text.index(char) + 1
