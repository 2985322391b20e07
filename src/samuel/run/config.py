"""Run configuration files (``samuel train --config FILE``): strict TOML, saved with the run.

Layout (every key optional; command-line flags override the file)::

    # the settings of the command line, by the flag's name (dashes as underscores)
    domain = "reach"          # DOMAIN
    seed = 3                  # --seed
    generations = 50          # --generations
    population = 100          # --population
    episodes = 20             # --episodes
    workers = 4               # --workers (default: every core)
    scheduler = "local"       # --scheduler (Dask)
    backend = "threads"       # --backend: "pool" (the default) or "threads"
    init_rules = "my.plan"    # --init-rules (a path, relative to the current folder)
    adaptive = false          # --adaptive
    out = "runs/reach-s3"     # --out
    quiet = false             # --quiet

    [options]                 # domain options (--set KEY=VALUE)
    size = 11

    [learn]                   # any field of LearnSettings (samuel.learn.settings)
    psp_rate = 0.02

``seed``, ``generations``, ``population`` and ``episodes`` are learning settings too: they
may be given at the top level (like their flags) or in ``[learn]``, not both. A run folder
keeps the resolved configuration as ``config.toml`` in this layout (every option and setting
spelt out, ``init_rules`` and a ``sensors`` spec file as absolute paths), and ``--config
DIR/config.toml`` gives the same run again, from any folder.

Strict: an unknown key, a wrong type or a value out of range is one ``ConfigError`` naming
the file and the key, with the closest valid key for a misspelling.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from os import PathLike
from pathlib import Path
from typing import Any

from samuel.errors import ConfigError, SamuelError, did_you_mean
from samuel.learn.settings import LearnSettings

FLAG_SETTINGS = ("seed", "generations", "population", "episodes")
"""Learning settings that have a command-line flag, written at the top level."""

_RUN_KEYS: dict[str, type] = {"domain": str, "workers": int, "scheduler": str,
                              "backend": str, "init_rules": str, "adaptive": bool,
                              "out": str, "quiet": bool}
_TABLES = ("options", "learn")
_LEARN_NAMES = tuple(f.name for f in fields(LearnSettings))


@dataclass(frozen=True)
class RunConfig:
    """Everything ``samuel train`` needs to start a run, resolved (defaults filled in)."""

    domain: str
    options: dict[str, Any] = field(default_factory=dict)
    learn: LearnSettings = field(default_factory=LearnSettings)
    workers: int | None = None
    scheduler: str | None = None
    backend: str | None = None
    init_rules: str | None = None
    adaptive: bool = False
    out: str | None = None
    quiet: bool = False


@dataclass
class ConfigFile:
    """What one config file says (only the keys it gives), already type-checked."""

    path: str
    run: dict[str, Any] = field(default_factory=dict)
    options: dict[str, Any] = field(default_factory=dict)
    learn: dict[str, Any] = field(default_factory=dict)


# ------------------------------------------------------------------------------- reading

def _kind(value: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            dict: "a table", list: "an array"}.get(type(value), type(value).__name__)


def _check_run_key(where: str, key: str, value: Any) -> None:
    want = _RUN_KEYS[key]
    ok = isinstance(value, want) and not (want is int and isinstance(value, bool))
    if not ok:
        name = {str: "a string", int: "an integer", bool: "true or false"}[want]
        raise ConfigError(f"{where}: {key} must be {name}, got {_kind(value)} ({value!r})")
    if key == "workers":
        from samuel.run.backends import MAX_WORKERS
        if not 1 <= value <= MAX_WORKERS:
            raise ConfigError(f"{where}: workers={value} is out of range "
                              f"(1 to {MAX_WORKERS})")
    if want is str and not value.strip():
        raise ConfigError(f"{where}: {key} must not be empty")
    if key == "scheduler":
        from samuel.run.backends import check_scheduler

        try:
            check_scheduler(value)
        except SamuelError as e:
            raise ConfigError(f"{where}: scheduler: {e}") from None
    if key == "backend":
        from samuel.run.backends import BACKENDS

        if value not in BACKENDS:
            raise ConfigError(f"{where}: backend={value!r} is not one of "
                              f"{', '.join(map(repr, BACKENDS))}")


def _top_level_hint(key: str, domain: str | None) -> str:
    if key in _LEARN_NAMES:
        return " (it is a learning setting: put it in the [learn] table)"
    if domain is not None:
        from samuel import domains

        try:
            opts = domains.domain_class(domain).OPTIONS
        except SamuelError:
            opts = {}
        if key in opts:
            return f" (it is an option of domain {domain}: put it in the [options] table)"
    return did_you_mean(key, [*_RUN_KEYS, *FLAG_SETTINGS, *_TABLES])


def parse_config(text: str, path: str = "<config>") -> ConfigFile:
    """Check a config file's text: keys, types and ranges of everything it names."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not a valid TOML file: {e}") from None
    except ValueError as e:  # a number of more than 4,300 digits
        raise ConfigError(f"{path}: not a valid TOML file: {str(e).split(':')[0]}") from None
    cfg = ConfigFile(path)
    domain = data.get("domain") if isinstance(data.get("domain"), str) else None
    for key, value in data.items():
        if key in _RUN_KEYS:
            _check_run_key(path, key, value)
            cfg.run[key] = value
        elif key in FLAG_SETTINGS:
            cfg.learn[key] = value
        elif key in _TABLES:
            if not isinstance(value, dict):
                raise ConfigError(f"{path}: {key} must be a table ([{key}]), "
                                  f"got {_kind(value)}")
        else:
            raise ConfigError(f"{path}: unknown key {key!r}{_top_level_hint(key, domain)}")
    for key, value in data.get("learn", {}).items():
        if key in cfg.learn:
            raise ConfigError(f"{path}: {key} is given twice, at the top level and in "
                              f"[learn]")
        if key not in _LEARN_NAMES:
            raise ConfigError(f"{path}: unknown key {key!r} in [learn]"
                              f"{did_you_mean(key, list(_LEARN_NAMES))}")
        cfg.learn[key] = value
    try:
        LearnSettings.from_dict(cfg.learn)
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from None
    for key, value in data.get("options", {}).items():
        if not isinstance(value, (int, float, str, bool)):  # the domain checks the type
            raise ConfigError(f"{path}: option {key} must be a number, string or boolean, "
                              f"got {_kind(value)} ({value!r})")
        cfg.options[key] = value
    if domain is not None:
        _check_options(path, domain, cfg.options)
    return cfg


def _check_options(where: str, domain: str, options: dict[str, Any]) -> dict[str, Any]:
    from samuel import domains

    try:
        cls = domains.domain_class(domain)
        for key, value in options.items():  # a number option written as a string or bool
            declared = cls.OPTIONS.get(key)
            if declared is not None and isinstance(value, (str, bool)):
                raise ConfigError(f"option {key} must be a number, got {_kind(value)} "
                                  f"({value!r})")
        return cls.resolve(options)
    except SamuelError as e:
        raise type(e)(f"{where}: {e}") from None


def read_config(path: str | PathLike[str]) -> ConfigFile:
    """Read and check a config file; an unreadable file raises ``SamuelError``."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as e:
        raise SamuelError(f"cannot read config file {path}: {e.strerror or e}") from None
    except UnicodeDecodeError:
        raise SamuelError(f"cannot read config file {path}: not UTF-8 text") from None
    return parse_config(text, str(path))


def resolve(file: ConfigFile | None, *, domain: str | None = None,
            options: dict[str, Any] | None = None, learn: dict[str, Any] | None = None,
            **run: Any) -> RunConfig:
    """Merge a config file with command-line values (given ones win) into a ``RunConfig``.

    ``run`` takes the other top-level keys (workers, scheduler, backend, init_rules,
    adaptive, out, quiet); a value of None means "not given on the command line".
    """
    file = file or ConfigFile("<none>")
    for key in run:
        if key not in _RUN_KEYS or key == "domain":
            raise TypeError(f"resolve() got an unexpected keyword {key!r}")
    merged: dict[str, Any] = dict(file.run)
    merged.update({k: v for k, v in run.items() if v is not None})
    name = domain if domain is not None else merged.pop("domain", None)
    merged.pop("domain", None)
    if name is None:
        raise ConfigError("no domain: name one on the command line or as domain = \"...\" "
                          "in the config file")
    if merged.get("init_rules") and merged.get("adaptive"):
        raise ConfigError("init_rules (--init-rules) and adaptive (--adaptive) contradict "
                          "each other: one seeds the population with a plan file, the other "
                          "with the maximally general rule; give one of them")
    if file.options and domain is not None:  # the file's options, against the CLI's domain
        _check_options(file.path, name, file.options)
    from samuel import domains

    cls = domains.domain_class(name)
    resolved = cls.resolve({**file.options, **(options or {})})
    settings = LearnSettings.for_domain(cls, **{**file.learn, **(learn or {})})
    return RunConfig(domain=name, options=resolved, learn=settings, **merged)


# ------------------------------------------------------------------------------- writing

def _toml_string(s: str) -> str:
    out = ['"']
    for ch in s:
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ch in "\b\t\n\f\r":
            out.append({"\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def toml_value(value: Any) -> str:
    """One TOML value: a string, boolean, integer or float (``inf`` and ``nan`` included)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _toml_string(value)
    raise TypeError(f"cannot write {value!r} as a TOML value")


def toml_table(items: dict[str, Any]) -> list[str]:
    lines = []
    for key, value in items.items():
        if not key or not key.isascii() or '"' in key or "\\" in key:
            raise ValueError(f"cannot write TOML key {key!r}")
        bare = key.replace("_", "").replace("-", "").isalnum()
        lines.append(f"{key if bare else chr(34) + key + chr(34)} = {toml_value(value)}")
    return lines


def dump_config(cfg: RunConfig) -> str:
    """The TOML text of a resolved configuration (the layout of this module's docstring)."""
    learn = cfg.learn.to_dict()
    top: dict[str, Any] = {"domain": cfg.domain}
    top.update({k: learn.pop(k) for k in FLAG_SETTINGS})
    if cfg.workers is not None:
        top["workers"] = cfg.workers
    if cfg.scheduler is not None:
        top["scheduler"] = cfg.scheduler
    if cfg.backend is not None:
        top["backend"] = cfg.backend
    if cfg.init_rules is not None:
        top["init_rules"] = cfg.init_rules
    top["adaptive"] = cfg.adaptive
    if cfg.out is not None:
        top["out"] = cfg.out
    top["quiet"] = cfg.quiet
    lines = ["# samuel run configuration: samuel train --config THIS_FILE "
             "(command-line flags override it)", *toml_table(top), "", "[options]",
             *toml_table(cfg.options), "", "[learn]", *toml_table(learn)]
    return "\n".join(lines) + "\n"


def write_config(out: str | PathLike[str], cfg: RunConfig) -> Path:
    """Write ``OUT/config.toml`` atomically; returns its path."""
    from samuel.run.checkpoint import write_atomic

    path = Path(out) / "config.toml"
    Path(out).mkdir(parents=True, exist_ok=True)
    write_atomic(path, dump_config(cfg))
    return path



def differences(cfg: ConfigFile, domain: str, options: dict[str, Any]) -> dict[str, tuple]:
    """How a run folder's ``config.toml`` (``cfg``) departs from the run itself, whose
    checkpoint holds ``domain`` and its resolved ``options``: {key: (config.toml's, the
    run's)}, with key "domain" for another domain; empty when they agree. A hand-edited
    ``config.toml`` does not change a run (``--resume`` continues it from its
    checkpoint), so what reads the folder says so rather than mixing the two."""
    name = cfg.run.get("domain")
    if name != domain:
        return {"domain": (name, domain)}
    from samuel import domains

    said = domains.domain_class(domain).resolve(cfg.options)
    # keys of one side only are options added or removed since the run began, not edits
    return {k: (said[k], options[k]) for k in sorted(set(said) & set(options))
            if said[k] != options[k]}


def differences_text(apart: dict[str, tuple]) -> str:
    """``differences`` as words: "mines=50 in config.toml, 25 in the run; ..."."""
    return "; ".join(f"{k}={a} in config.toml, {b} in the run" for k, (a, b) in apart.items())
