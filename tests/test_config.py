"""Run configuration files: strict reading, flags over the file, the saved config.toml."""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from samuel.cli import main
from samuel.errors import ConfigError, DomainError, SamuelError
from samuel.learn.settings import LearnSettings
from samuel.run.config import (
    RunConfig,
    dump_config,
    parse_config,
    read_config,
    resolve,
    toml_value,
    write_config,
)


def run(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 1
    out, err = capsys.readouterr()
    return code, out, err


def assert_usage_error(code: int, err: str) -> str:
    """Exit status 2, no traceback, one line starting 'samuel: error:'."""
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("samuel: error: "), err
    return lines[0]


EXAMPLE = """\
domain = "reach"
seed = 3
generations = 2
population = 6
workers = 1
[options]
size = 7
[learn]
episodes = 3
psp_rate = 0.02
test_episodes = 10
bid_bias = inf
"""


@pytest.fixture
def example(tmp_path) -> Path:
    p = tmp_path / "run.toml"
    p.write_text(EXAMPLE)
    return p


def test_example_resolves(example):
    cfg = resolve(read_config(example))
    assert cfg.domain == "reach"
    assert cfg.options == {"size": 7, "steps": 0, "noise": 0.0}
    assert cfg.workers == 1 and cfg.init_rules is None and not cfg.adaptive
    assert cfg.learn == LearnSettings(seed=3, generations=2, population=6, episodes=3,
                                      psp_rate=0.02, test_episodes=10)
    assert math.isinf(cfg.learn.bid_bias)


def test_flags_override_file(example):
    cfg = resolve(read_config(example), options={"size": "9", "noise": "0.1"},
                  learn={"seed": 5, "generations": 1}, workers=2, out="elsewhere")
    assert cfg.options["size"] == 9 and cfg.options["noise"] == 0.1
    assert (cfg.learn.seed, cfg.learn.generations, cfg.learn.population) == (5, 1, 6)
    assert cfg.learn.psp_rate == 0.02
    assert cfg.workers == 2 and cfg.out == "elsewhere"
    assert resolve(read_config(example), workers=None).workers == 1  # None: not given


def test_domain_from_command_line_or_file():
    assert resolve(parse_config(""), domain="reach").domain == "reach"
    with pytest.raises(ConfigError, match="no domain"):
        resolve(parse_config(""))
    with pytest.raises(ConfigError, match="no domain"):
        resolve(None)


def test_a_domains_learn_defaults_apply_unless_given():
    """``Domain.learn_defaults`` (the AUV's ``specialize_sensors`` and ``blame_decay``) under
    the file and flags."""
    from samuel.domains.auv import AUVDomain
    from samuel.domains.reach import ReachDomain

    # the measured values (docs/learning.md): Table 1 and 2 were run with these
    assert AUVDomain.learn_defaults == {"specialize_sensors": 0.02, "blame_decay": 0.3}
    assert not ReachDomain.learn_defaults
    auv = resolve(parse_config(""), domain="auv").learn
    assert auv == LearnSettings(**AUVDomain.learn_defaults)
    assert LearnSettings.for_domain(AUVDomain(), seed=4) == auv.replace(seed=4)
    assert resolve(parse_config("[learn]\nspecialize_sensors = 1.0\nblame_decay = 1.0"),
                   domain="auv").learn == LearnSettings()
    assert resolve(parse_config(""), domain="auv",
                   learn={"specialize_sensors": 0.5}).learn.specialize_sensors == 0.5
    assert resolve(parse_config(""), domain="reach").learn == LearnSettings()
    for name, decay in (("evasion", 0.3), ("dogfight", 1.0)):
        learn = resolve(parse_config(""), domain=name).learn
        assert (learn.specialize_sensors, learn.baseline_sd, learn.blame_decay) == (0.5, 0.0,
                                                                                    decay)
        assert learn.replace(specialize_sensors=1.0, baseline_sd=1.0,
                             blame_decay=1.0) == LearnSettings()
    assert resolve(parse_config(""), domain="tracking").learn == LearnSettings()


# --------------------------------------------------------------------------------- errors

@pytest.mark.parametrize("text, words", [
    ("popluation = 5", ["'popluation'", "did you mean 'population'"]),
    ("psp_rate = 0.1", ["'psp_rate'", "[learn]"]),
    ('domain = "reach"\nsize = 9', ["'size'", "[options]"]),
    ("[learn]\npsp_rat = 0.1", ["'psp_rat'", "did you mean 'psp_rate'"]),
    ("[learn]\npsp_rate = 2.0", ["psp_rate", "range"]),
    ("[learn]\npopulation = 10.5", ["population", "a whole number"]),
    ("[learn]\nclustering = 1", ["clustering", "true or false"]),
    ("seed = -1", ["seed", "range"]),
    ('seed = "3"', ["seed", "a whole number"]),
    ("seed = 3\n[learn]\nseed = 4", ["seed", "twice"]),
    ("workers = 0", ["workers", "range"]),
    ("workers = 5000", ["workers", "1 to 1024"]),
    ("workers = true", ["workers", "integer"]),
    ('backend = "thread"', ["backend", "'thread'", "'threads'"]),
    ("backend = 2", ["backend", "string"]),
    ('scheduler = "ucx://10.0.0.1:8786"', ["scheduler", "'ucx://10.0.0.1:8786'",
                                           "samuel takes tcp://HOST:PORT"]),
    ('scheduler = "tcp://10.0.0.1"', ["scheduler", "no :PORT"]),
    ("adaptive = 1", ["adaptive", "true or false"]),
    ("domain = 5", ["domain", "string"]),
    ('domain = "raech"', ["'raech'", "did you mean 'reach'"]),
    ('domain = "reach"\n[options]\nsise = 9', ["'sise'", "did you mean 'size'"]),
    ('domain = "reach"\n[options]\nsize = 99', ["size", "range"]),
    ('domain = "reach"\n[options]\nsize = "9"', ["size", "number"]),
    ("options = 3", ["options", "table"]),
    ("seed = ", ["not a valid TOML file"]),
    ("[learn]\n[learn.nested]\nx = 1", ["'nested'"]),
])
def test_bad_file_names_file_and_key(tmp_path, text, words):
    p = tmp_path / "bad.toml"
    p.write_text(text + "\n")
    with pytest.raises(SamuelError) as info:
        read_config(p)
    msg = str(info.value)
    assert msg.startswith(f"{p}: "), msg
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_file_options_checked_against_command_line_domain(tmp_path):
    p = tmp_path / "opts.toml"
    p.write_text("[options]\nsise = 9\n")
    cfg = read_config(p)  # no domain named yet: checked when it is known
    with pytest.raises(DomainError) as info:
        resolve(cfg, domain="reach")
    assert str(info.value).startswith(f"{p}: ") and "did you mean 'size'" in str(info.value)


def test_unreadable_file(tmp_path):
    with pytest.raises(SamuelError, match="cannot read config file"):
        read_config(tmp_path / "missing.toml")
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe")
    with pytest.raises(SamuelError, match="not UTF-8"):
        read_config(tmp_path / "bin.toml")


def test_cli_bad_config_exit_2(capsys, tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('domain = "reach"\n[learn]\nmax_rulez = 10\n')
    code, _, err = run(capsys, "train", "--config", str(p), "--out", str(tmp_path / "o"))
    line = assert_usage_error(code, err)
    assert str(p) in line and "'max_rulez'" in line and "did you mean 'max_rules'" in line
    assert not (tmp_path / "o").exists()
    code, _, err = run(capsys, "train", "--out", str(tmp_path / "o"))  # no domain at all
    line = assert_usage_error(code, err)
    assert "domain" in line


# ----------------------------------------------------------------------------- round trip

def test_dump_reads_back_equal(tmp_path):
    cfg = RunConfig(domain="reach", options={"size": 11, "steps": 0, "noise": 0.25},
                    learn=LearnSettings(seed=7, bid_bias=math.inf, psp_rate=1e-05,
                                        clustering=False, baseline_sd=3.0),
                    workers=3, scheduler="local", backend="threads",
                    init_rules='odd "name"\\x.plan',
                    adaptive=False, out="runs/x", quiet=True)
    path = write_config(tmp_path, cfg)
    assert path == tmp_path / "config.toml"
    assert resolve(read_config(path)) == cfg
    adaptive = replace(cfg, init_rules=None, adaptive=True)
    assert resolve(read_config(write_config(tmp_path, adaptive))) == adaptive
    text = path.read_text()
    assert "bid_bias = inf" in text and "psp_rate = 1e-05" in text
    assert tomllib.loads(text)["learn"]["baseline_sd"] == 3.0


@given(st.one_of(st.floats(), st.integers(-2**63, 2**63 - 1), st.booleans(), st.text()))
def test_toml_value_round_trips(value):
    back = tomllib.loads(f"x = {toml_value(value)}\n")["x"]
    if isinstance(value, float) and math.isnan(value):
        assert math.isnan(back)
    else:
        assert back == value and type(back) is type(value)


def test_run_folder_config_gives_same_run(tmp_path, example):
    first = tmp_path / "first"
    assert main(["train", "--config", str(example), "--out", str(first), "--quiet"]) == 0
    saved = first / "config.toml"
    assert (first / "settings.json").exists()
    cfg = resolve(read_config(saved))
    assert cfg == resolve(read_config(example), out=str(first), quiet=True)
    again = tmp_path / "again"
    assert main(["train", "--config", str(saved), "--out", str(again)]) == 0
    assert (again / "best.plan").read_text() == (first / "best.plan").read_text()
    assert (again / "log.csv").read_text() == (first / "log.csv").read_text()
    assert dump_config(resolve(read_config(again / "config.toml"))) == \
        dump_config(resolve(read_config(saved), out=str(again)))


def test_gym_options_with_strings_and_dotted_keys_read_back(tmp_path):
    """A gym: run's options (an env.* keyword) survive config.toml and --resume."""
    cfg = resolve(parse_config('domain = "gym:CartPole-v1"\n[options]\n'
                               '"env.max_episode_steps" = 200\n'))
    assert cfg.options["env.max_episode_steps"] == 200
    path = write_config(tmp_path, cfg)
    assert '"env.max_episode_steps" = 200' in path.read_text()
    assert resolve(read_config(path)) == cfg


def test_init_rules_and_adaptive_are_one_or_the_other(tmp_path):
    with pytest.raises(ConfigError, match="contradict"):
        resolve(None, domain="reach", init_rules="x.plan", adaptive=True)
    cfg = tmp_path / "c.toml"
    cfg.write_text('domain = "reach"\nadaptive = true\n')
    with pytest.raises(ConfigError, match="contradict"):
        resolve(read_config(cfg), init_rules="x.plan")
    assert resolve(read_config(cfg)).adaptive


def test_a_number_of_5000_digits_is_one_message(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('domain = "reach"\n[learn]\nseed = ' + "9" * 5000 + "\n")
    with pytest.raises(ConfigError, match="not a valid TOML file"):
        read_config(cfg)


@pytest.mark.parametrize("key, value, words", [
    ("psp_rate", -1.0, "setting psp_rate=-1 is out of range: psp_rate takes a number in 0 .. 1"),
    ("bid_bias", -2.0, "setting bid_bias=-2 is out of range: bid_bias takes a number at least 0"),
    ("min_age", -1, "min_age takes a whole number in 0 .. 1000000"),
    ("min_age", 1.5, "setting min_age: expected a whole number, got 1.5"),
    ("clustering", 1, "setting clustering: expected true or false, got 1"),
    ("max_rules", 1, "setting delete_trigger=64 must not exceed max_rules=1"),
])
def test_a_learning_setting_out_of_range_says_what_it_takes(key, value, words):
    with pytest.raises(ConfigError) as err:
        LearnSettings(**{key: value})
    assert words in str(err.value)
