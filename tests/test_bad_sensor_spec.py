"""Bad gym sensor spec files and domain options: one DomainError naming the file and the
table or key that is wrong (exit status 2 from the CLI), never a Python traceback."""

from __future__ import annotations

import re
import warnings

import gymnasium
import numpy as np
import pytest

from samuel import domains
from samuel.cli import main
from samuel.domains.gym_domain import load_spec
from samuel.errors import DomainError, SpecWarning
from samuel.lang.format import format_plan
from samuel.lang.parse import parse_plan

ENV = "gym:CartPole-v1"


def spec_error(tmp_path, text: str | bytes) -> str:
    """The message of making CartPole with the spec ``text``; it names the file."""
    path = tmp_path / "SPEC.toml"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    with pytest.raises(DomainError) as info:
        domains.make(ENV, sensors=str(path))
    message = str(info.value)
    assert str(path) in message, message
    return message.replace(str(path), "SPEC.toml")


WRONG_TYPES = [
    ('[[sensor]]\nname = "x0"\nindex = "abc"\n',
     "SPEC.toml: sensor x0: index must be a whole number >= 0, got 'abc'"),
    ('[[sensor]]\nname = "x0"\nindex = [1]\n',
     "SPEC.toml: sensor x0: index must be a whole number >= 0, got [1]"),
    ('[[sensor]]\nname = "x0"\nindex = -1\n',
     "SPEC.toml: sensor x0: index must be a whole number >= 0, got -1"),
    ('[[sensor]]\nname = "x0"\nbins = "x"\n',
     "SPEC.toml: sensor x0: bins must be a whole number 1 .. 64, got 'x'"),
    ('[[sensor]]\nname = "x0"\nbins = 2.5\n',
     "SPEC.toml: sensor x0: bins must be a whole number 1 .. 64, got 2.5"),
    ('[[sensor]]\nname = "x0"\nkind = "cyclic"\nlo = "a"\n',
     "SPEC.toml: sensor x0: lo must be a finite number, got 'a'"),
    ('[[sensor]]\nname = "x0"\nhi = inf\n',
     "SPEC.toml: sensor x0: hi must be a finite number, got inf"),
    ('[[sensor]]\nkind = "ring"\n',
     "SPEC.toml: [[sensor]] 1: kind must be linear, cyclic or structured, got 'ring'"),
    ('[[sensor]]\nname = "c"\nkind = "structured"\nvalues = [1, 2]\nleaves = ["a", "b"]\n'
     'hierarchy = { any = 5 }\n',
     "SPEC.toml: sensor c: hierarchy any must be a non-empty list of child names, got 5"),
    ('[[sensor]]\nname = "c"\nkind = "structured"\nvalues = [1, 2]\nleaves = ["a", "b"]\n'
     'hierarchy = 5\n',
     "SPEC.toml: sensor c: hierarchy must be a table of node = [children], got 5"),
    ('[[sensor]]\nname = "c"\nkind = "structured"\nvalues = [1, 2]\nleaves = ["a", "b"]\n'
     'hierarchy = { any = ["x", "a"], x = ["y", "b"], y = ["x"] }\n',
     "SPEC.toml: sensor c: hierarchy has a cycle: x -> y -> x"),
    ('[[control]]\nname = "push"\nsettings = ["a", "a"]\n',
     "SPEC.toml: control push: settings must be distinct, got a more than once"),
    ('[[control]]\nname = "push"\nsettings = [true, false]\n',
     "SPEC.toml: control push: settings must be names or finite numbers, got True"),
    ('[[control]]\nname = "push"\nsettings = "ab"\n',
     "SPEC.toml: control push: settings must be a non-empty list of names, got 'ab'"),
]


@pytest.mark.parametrize(("text", "message"), WRONG_TYPES)
def test_a_wrong_type_or_value_is_named_with_file_and_entry(tmp_path, text, message):
    assert spec_error(tmp_path, text) == message


def test_a_binary_spec_file_is_not_utf8(tmp_path):
    message = spec_error(tmp_path, b"[[sensor]]\nname = \"\xd0\x28\"\n")
    assert message == "SPEC.toml:2:9: sensor spec is not UTF-8 text (byte 0xd0): save it as UTF-8"


def test_a_byte_order_mark_and_a_size_cap(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b'\xef\xbb\xbf[[sensor]]\nname = "angle"\nindex = 2\n')
    assert load_spec(path)["sensor"][0]["name"] == "angle"
    path.write_text("# padding\n" * 110_000)
    with pytest.raises(DomainError,
                       match=r"bom\.toml is 1,100,000 bytes: a sensor spec is at most 1 MB"):
        load_spec(path)


UNWRITABLE = [
    ('[[sensor]]\nname = "IF"\n', "sensor name 'IF'"),
    ('[[sensor]]\nname = "a b"\n', "sensor name 'a b'"),
    ('[[sensor]]\nname = ""\n', "sensor name ''"),
    ('[[sensor]]\nname = "9lives"\n', "sensor name '9lives'"),
    ('[[control]]\nname = "THEN"\nsettings = ["l", "r"]\n', "control name 'THEN'"),
    ('[[control]]\nname = "push"\nsettings = ["ANY", "IF"]\n', "setting 'ANY'"),
    ('[[control]]\nname = "push"\nsettings = ["l", "INF"]\n', "setting 'INF'"),
    ('[[sensor]]\nname = "c"\nkind = "structured"\nvalues = [1, 2]\nleaves = ["a", "b c"]\n',
     "leaf 'b c'"),
    ('[[sensor]]\nname = "c"\nkind = "structured"\nvalues = [1, 2]\nleaves = ["a", "b"]\n'
     'hierarchy = { AND = ["a", "b"] }\n', "hierarchy node 'AND'"),
]


@pytest.mark.parametrize(("text", "what"), UNWRITABLE)
def test_names_a_plan_file_cannot_hold_are_refused(tmp_path, text, what):
    message = spec_error(tmp_path, text)
    assert re.match(r"SPEC\.toml: (\[\[(sensor|control)\]\] 1|sensor c|control push): ", message)
    assert f"{what} cannot be written in a plan file" in message


def test_a_name_that_is_not_a_string(tmp_path):
    assert spec_error(tmp_path, '[[sensor]]\nname = 5\n') == \
        "SPEC.toml: [[sensor]] 1: sensor name must be a string, got 5"
    assert spec_error(tmp_path, '[[sensor]]\nname = "c"\nkind = "structured"\n'
                                'values = [1, 2]\nleaves = [1, 2]\n') == \
        "SPEC.toml: sensor c: leaf must be a string, got 1"


def test_messages_that_need_the_environment_name_the_file_too(tmp_path):
    assert spec_error(tmp_path, '[[sensor]]\nname = "x0"\nbins = 100\n') == \
        "SPEC.toml: sensor x0: bins must be a whole number 1 .. 64, got 100"
    assert spec_error(tmp_path, '[[sensor]]\nindex = 9\n') == \
        "SPEC.toml: [[sensor]] 1: index 9 is not an observation dimension of " \
        "gym:CartPole-v1 (0 .. 3)"
    assert spec_error(tmp_path, '[[sensor]]\nname = "x0"\nkind = "cyclic"\nlo = 1\nhi = 0\n') \
        == "SPEC.toml: sensor x0: a cyclic sensor needs finite lo < hi"
    assert spec_error(tmp_path, '[[sensor]]\nname = "a"\nindex = 0\n'
                                '[[sensor]]\nname = "a"\nindex = 1\n') == \
        "SPEC.toml: sensor names must be distinct, got ['a', 'a']"
    assert spec_error(tmp_path, '[[control]]\nname = "p"\n[[control]]\nname = "q"\n') == \
        "SPEC.toml: 2 [[control]] tables for the 1 action dimensions of gym:CartPole-v1"
    assert spec_error(tmp_path, '[[control]]\nname = "p"\nsettings = ["a", "b", "c"]\n') == \
        "SPEC.toml: control p: settings must list 2 names"
    assert spec_error(tmp_path, '[[sensor]]\nname = "c"\nkind = "structured"\n'
                                'values = [0, 1, 2]\nleaves = ["any", "b", "c"]\n') == \
        "SPEC.toml: sensor c: a leaf may not be named any without a hierarchy: the " \
        "leaves go under a root named any (name the leaf otherwise, or give the hierarchy)"


class Bits(gymnasium.Env):
    observation_space = gymnasium.spaces.MultiBinary(3)
    action_space = gymnasium.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(3, dtype=np.int8), {}

    def step(self, action):
        return np.zeros(3, dtype=np.int8), 0.0, False, False, {}


gymnasium.register("samuel-spec/Bits-v0", entry_point=Bits, max_episode_steps=5)


def test_keys_that_would_be_ignored_are_refused(tmp_path):
    """A cyclic sensor's values and a MultiBinary observation's keys but its name: each
    used to be dropped without a word."""
    assert spec_error(tmp_path, '[[sensor]]\nname = "x0"\nkind = "cyclic"\n'
                                'values = [1, 2, 3]\n') == \
        "SPEC.toml: sensor x0: a cyclic sensor's values are lo + k (hi - lo) / bins, k = 0 " \
        ".. bins - 1: give lo, hi and bins, not values"
    path = tmp_path / "one.toml"  # lo = hi stays what it was: one value, as values = [1]
    path.write_text('[[sensor]]\nname = "x0"\nlo = 1\nhi = 1\nbins = 3\n')
    assert domains.make(ENV, sensors=str(path)).sensors[0].values == (1.0,)
    path = tmp_path / "bits.toml"
    for text, words in (
            ('[[sensor]]\nname = "b"\nkind = "cyclic"\n', "which takes only a name, not kind"),
            ('[[sensor]]\nname = "b"\n[[sensor]]\nname = "c"\n',
             "give one [[sensor]] table (with its name), not 2")):
        path.write_text(text)
        with pytest.raises(DomainError, match=re.escape(words)) as info:
            domains.make("gym:samuel-spec/Bits-v0", sensors=str(path), return_lo=0,
                         return_hi=1)
        assert str(path) in str(info.value)
    path.write_text('[[sensor]]\nname = "b"\n')
    d = domains.make("gym:samuel-spec/Bits-v0", sensors=str(path), return_lo=0, return_hi=1)
    assert [s.name for s in d.sensors] == ["b"]


def test_good_names_still_write_and_read_back(tmp_path):
    path = tmp_path / "ok.toml"
    path.write_text('[[sensor]]\nname = "pole-angle_2"\nindex = 2\nvalues = [-0.1, 0.0, 0.1]\n'
                    '[[sensor]]\nname = "x"\nindex = 0.0\nbins = 3.0\n'
                    '[[control]]\nname = "_push"\nsettings = ["left-1", "right_2"]\n')
    d = domains.make(ENV, sensors=str(path))
    assert d.sensors[1].values == (-4.8, 0.0, 4.8)  # whole floats work as before
    plan = parse_plan("IF pole-angle_2 is [0.0 .. 0.1] THEN _push is [right_2]\n", d)
    assert parse_plan(format_plan(plan, d), d) == plan


def test_a_reversed_return_range_says_so(tmp_path, capsys):
    assert spec_error(tmp_path, "[payoff]\nlo = 500\nhi = 0\n") == \
        "SPEC.toml: [payoff] the return range is reversed (lo = 500, hi = 0): hi must exceed lo"
    with pytest.raises(DomainError, match=r"return range is reversed \(return_lo=600\.0 is "
                                          r"above return_hi=500\.0\)"):
        domains.make(ENV, return_lo=600)
    with pytest.raises(DomainError, match=r"return range is empty"):
        domains.make(ENV, return_lo=500)
    with pytest.raises(DomainError, match="no return range is declared"):
        domains.make("gym:FrozenLake-v1")
    assert main(["train", ENV, "--set", "return_lo=600", "--generations", "1",
                 "--population", "4", "--episodes", "2", "--workers", "1", "--quiet",
                 "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "return range is reversed" in err and "no return range" not in err


def test_env_render_mode_is_refused(tmp_path, capsys):
    with pytest.raises(DomainError, match="option env.render_mode: samuel chooses"):
        domains.make(ENV, **{"env.render_mode": "human"})
    plan = tmp_path / "empty.plan"
    plan.write_text("")
    assert main(["eval", ENV, str(plan), "--set", "env.render_mode=human",
                 "--episodes", "2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "env.render_mode" in err


def test_the_cli_reports_a_bad_spec_in_one_message(tmp_path, capsys):
    spec = tmp_path / "SPEC.toml"
    spec.write_text('[[sensor]]\nname = "x0"\nindex = "abc"\n')
    plan = tmp_path / "empty.plan"
    plan.write_text("")
    for how in (["--sensors", str(spec)], ["--set", f"sensors={spec}"]):
        assert main(["eval", ENV, str(plan), *how, "--episodes", "2"]) == 2
        assert capsys.readouterr().err == \
            f"samuel: error: {spec}: sensor x0: index must be a whole number >= 0, got 'abc'\n"


def _warned(tmp_path, env: str, text: str, **options) -> tuple[list[str], object]:
    """The SpecWarnings (``SPEC.toml: ...``) of making ``env`` with the spec ``text``,
    and the domain."""
    path = tmp_path / "SPEC.toml"
    path.write_text(text)
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        d = domains.make(env, sensors=str(path), **options)
    said = [str(w.message).replace(str(path), "SPEC.toml") for w in got
            if issubclass(w.category, SpecWarning)]
    return said, d


def test_keys_an_entry_does_not_use_are_ignored_with_a_warning(tmp_path):
    """Refusing them would stop --resume of runs made with such a file: each ignored key
    gets one warning naming the file, the entry and the key; the domain is what it was."""
    text = ('[[sensor]]\nname = "angle"\nindex = 2\nvalues = [-0.1, 0.0, 0.1]\nlo = -1\n'
            'bins = 5\nleaves = ["a", "b", "c"]\n'
            '[[sensor]]\nname = "spin"\nindex = 3\nkind = "cyclic"\nlo = -1\nhi = 1\nbins = 4\n'
            'hierarchy = { any = ["x"] }\n'
            '[[control]]\nname = "push"\nsettings = ["l", "r"]\nvalues = [0, 1]\nbins = 2\n')
    said, d = _warned(tmp_path, ENV, text)
    assert said == [
        'SPEC.toml: sensor angle: leaves is ignored: it is for kind = "structured" (this '
        'sensor is linear)',
        "SPEC.toml: sensor angle: lo is ignored: values gives the grid",
        "SPEC.toml: sensor angle: bins is ignored: values gives the grid",
        'SPEC.toml: sensor spin: hierarchy is ignored: it is for kind = "structured" (this '
        'sensor is cyclic)',
        "SPEC.toml: control push: values is ignored: it is for a Box action (this one is "
        "Discrete: settings names its settings)",
        "SPEC.toml: control push: bins is ignored: it is for a Box action (this one is "
        "Discrete: settings names its settings)"]
    plain, _ = _warned(tmp_path, ENV, '[[sensor]]\nname = "angle"\nindex = 2\n'
                       'values = [-0.1, 0.0, 0.1]\n[[sensor]]\nname = "spin"\nindex = 3\n'
                       'kind = "cyclic"\nlo = -1\nhi = 1\nbins = 4\n'
                       '[[control]]\nname = "push"\nsettings = ["l", "r"]\n')
    assert plain == []
    path = tmp_path / "SPEC.toml"
    path.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SpecWarning)
        again = domains.make(ENV, sensors=str(path))
    assert again.sensors == d.sensors and again.controls == d.controls
    import hashlib  # the digest --resume compares is the file's, as before

    assert d.source_digest == hashlib.sha256(path.read_bytes()).hexdigest()
    said, _ = _warned(tmp_path, "gym:Pendulum-v1", '[[control]]\nname = "torque"\n'
                      'settings = ["a", "b"]\nvalues = [-2.0, 0.0, 2.0]\nbins = 4\n')
    assert said == [
        "SPEC.toml: control torque: settings is ignored: it is for a Discrete or "
        "MultiDiscrete action (this one is Box: values, or bins, gives its settings)",
        "SPEC.toml: control torque: bins is ignored: values gives the settings"]
    said, _ = _warned(tmp_path, "gym:FrozenLake-v1", '[[sensor]]\nname = "cell"\nhi = 5\n',
                      return_lo=0, return_hi=1)
    assert said == ["SPEC.toml: sensor cell: hi is ignored: a Discrete observation dimension "
                    "reads its whole numbers unless lo or bins is given"]


def test_a_refused_spec_gets_its_error_alone(tmp_path):
    path = tmp_path / "SPEC.toml"
    path.write_text('[[sensor]]\nname = "angle"\nindex = 2\nvalues = [-0.1, 0.0, 0.1]\n'
                    'bins = 5\n[[sensor]]\nname = "angle"\nindex = 3\n')
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        with pytest.raises(DomainError, match="sensor names must be distinct"):
            domains.make(ENV, sensors=str(path))
    assert [w for w in got if issubclass(w.category, SpecWarning)] == []


def test_box_values_outside_the_bounds_are_a_warning(tmp_path):
    """They reach env.step as they are (Pendulum clips them): a warning, since a run made
    with them would otherwise no longer resume."""
    said, d = _warned(tmp_path, "gym:Pendulum-v1", '[[control]]\nname = "torque"\n'
                      'values = [-3.0, 0.0, 2.0, 2.5]\n')
    assert said == ["SPEC.toml: control torque: values -3, 2.5 outside the action space's "
                    "bounds -2 .. 2 reach env.step as they are (an environment may clip "
                    "them, or refuse them)"]
    assert d.controls[0].settings == (-3.0, 0.0, 2.0, 2.5)  # as before
    said, _ = _warned(tmp_path, "gym:MountainCarContinuous-v0", '[[control]]\nname = "f"\n'
                      'values = [-1.0, 0.1, 1.0]\n')  # float32 bounds, float32 values
    assert said == []
    said, _ = _warned(tmp_path, "gym:MountainCarContinuous-v0", '[[control]]\nname = "f"\n'
                      'values = [-1.5, 0.0]\n')
    assert said == ["SPEC.toml: control f: value -1.5 outside the action space's bounds "
                    "-1 .. 1 reach env.step as they are (an environment may clip them, or "
                    "refuse them)"]


def test_the_command_line_prints_a_spec_warning_as_one_line(tmp_path, capsys):
    path = tmp_path / "SPEC.toml"
    path.write_text('[[sensor]]\nname = "angle"\nindex = 2\nvalues = [-0.1, 0.0, 0.1]\n'
                    'bins = 5\n')
    code = main(["domains", ENV, "--sensors", str(path)])
    err = capsys.readouterr().err
    assert code == 0, err
    assert err.splitlines() == [f"samuel: warning: {path}: sensor angle: bins is ignored: "
                                f"values gives the grid"]
    assert main(["domains", ENV, "--sensors", str(path)]) == 0  # each call, not once
    assert capsys.readouterr().err == err
