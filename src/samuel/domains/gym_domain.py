"""Any Gymnasium environment as a SAMUEL domain: ``domains.make("gym:CartPole-v1")``.

Description
    Wraps a Gymnasium environment with Box, Discrete, MultiDiscrete or MultiBinary spaces
    so that the learning module (``samuel.learn.loop.Learner``) can learn rules for it.
    Observation dimensions become sensors (their values binned into a grid), action
    dimensions become controls (Box actions discretized into settings), the episode's
    return becomes the payoff. The environment is Python, not numba, so episodes run in
    ``samuel.cps.pyloop`` (``episode_loop = "python"``), which steps many episodes at once;
    for CartPole it uses Gymnasium's numpy-vectorized ``CartPoleVectorEnv``. An id
    ``MODULE:ENV_ID`` (``gym:my_envs:My-v0``) imports MODULE first, whose import registers
    the environment, as ``gymnasium.make`` does.

Sensors
    One per observation dimension (the observation flattened in C order; Discrete: one
    dimension; MultiBinary: one pattern sensor over all its bits), named ``x0``, ``x1``...
    unless the table below or a sensor spec file names them. A linear sensor has a grid of
    values and reads the grid value *nearest* to the observation (so the bin edges lie
    half-way between grid values; beyond the ends, the end values). Automatic grids
    (``bins`` values per dimension): evenly spaced from the low to the high bound when both
    are finite (and at most 1e6 in size), else the quantiles at (k + 1/2) / bins of
    ``samples`` observations gathered with uniformly random actions (seed ``bin_seed``),
    rounded to 3 significant digits. A Discrete dimension reads its value index.

Controls
    Discrete(n): one control ``action`` with settings 0..n-1 (the env action is
    ``start + setting``). MultiDiscrete: one control per dimension, ``a0``, ``a1``...
    Box: one control per dimension with ``action_bins`` settings evenly spaced from low to
    high (finite bounds needed, else list them in a spec file).

Payoff
    The episode's return R scaled into [0, 1] by the declared range:
    ``clip((R - return_lo) / (return_hi - return_lo), 0, 1)``. Status: SUCCESS when
    ``R >= success``; else FAILURE when the environment terminated, TIMEOUT when it was
    truncated (time limit). Evaluations that learn (``evaluate(..., learn=True)``, the
    training episodes) use ``train_success`` instead of ``success`` for the status: it is
    what the learning operators call a "successful episode" (SPECIALIZE, GENERALIZE and
    clustered crossover act only on those), and a random walk must reach it now and then
    for adaptive initialization to start (paper section 2.3.2.1). Tests with frozen
    strengths always use ``success``.

Starting state, episode end
    The environment's own: ``env.reset(seed=s)`` with the episode's seed word s, so an
    episode depends on its seed only, never on batching. An episode ends when the
    environment terminates or truncates, or after ``max_steps`` decisions (default: the
    environment's ``max_episode_steps``).

Arguments (``--set KEY=VALUE``, or keywords of ``make``)
    ``return_lo``, ``return_hi`` (float): the return range mapped to payoff [0, 1].
    ``success`` (float): return threshold of a success (default: ``TABLE``'s, else the
    environment's ``reward_threshold``, else ``return_hi``). ``train_success`` (float): the
    same for training episodes (default: ``TABLE``'s, else ``success``). ``success`` must
    lie in ``return_lo .. return_hi`` and ``train_success`` not above ``return_hi`` (no
    episode reaches a return above it), however each is given: else a DomainError naming
    both values. ``bins`` (int, 9): values per automatic sensor grid.
    ``action_bins`` (int, 5): settings per Box action dimension. ``samples`` (int, 5000)
    and ``bin_seed`` (int, 0): random-action steps for quantile grids. ``max_steps`` (int,
    0 = the environment's). ``vector`` (int, 1): use the vectorized fast path when there
    is one. ``batch`` (int, 256): at most this many episodes stepped at once. ``table``
    (int, 1): use the sensor/control names and grids of ``TABLE`` for a known
    environment (0: everything automatic). ``sensors`` (str): a sensor spec file (TOML,
    format below). ``env.KEY``: passed to ``gymnasium.make`` as keyword ``KEY`` (a string
    value is read as JSON when it parses, so ``env.sutton_barto_reward=true`` works;
    ``env.render_mode`` is refused: samuel's environments render nothing).
    Precedence: ``TABLE`` < the spec file's ``[payoff]`` < options.

Sensor spec file (TOML)
    ::

        [payoff]                 # optional: return range and success thresholds
        lo = 0
        hi = 500
        success = 475
        train_success = 50

        [[sensor]]               # one table per sensed observation dimension; a
        name = "pole_angle"      # dimension listed nowhere is not sensed
        index = 2                # flattened observation dimension (default: list order)
        kind = "linear"          # linear (default) | cyclic | structured
        values = [-0.2, -0.1, 0.0, 0.1, 0.2]   # the grid; or lo/hi/bins; or bins alone
                                               # (automatic), or nothing (bins option)

        [[sensor]]
        name = "heading"
        kind = "cyclic"          # values lo, lo + (hi-lo)/bins, ... < hi; wraps at hi
                                 # (a Discrete(n) dimension's whole numbers round the
                                 # circle: lo = 0, hi = n, bins = n; the defaults split
                                 # 0 .. n - 1 into `bins` and read n - 1 as 0)
        lo = -3.14159
        hi = 3.14159
        bins = 8

        [[sensor]]
        name = "cell"            # structured: reading k (grid value k, or Discrete value
        kind = "structured"      # k) is leaf k; hierarchy maps inner nodes to children
        leaves = ["a", "b", "c"]
        hierarchy = { any = ["left", "c"], left = ["a", "b"] }

        [[control]]              # one table per action dimension, in order
        name = "push"
        settings = ["left", "right"]   # Discrete: names of settings 0..n-1
        # values = [-2.0, 0.0, 2.0]    # Box: the settings (or bins = 5)

    Unknown keys are rejected naming the closest known one. A known key the entry does not
    use is ignored with a ``samuel.errors.SpecWarning`` naming the file, the entry and the
    key (the CLI prints one ``samuel: warning:`` line each): ``leaves`` or ``hierarchy``
    without ``kind = "structured"``; ``lo``, ``hi`` or ``bins`` beside ``values``; ``hi``
    alone on a Discrete dimension; ``values`` or ``bins`` on a Discrete or MultiDiscrete
    control; ``settings`` on a Box control, and ``bins`` beside its ``values``. Box control
    ``values`` outside the action space's bounds get the same warning and reach
    ``env.step`` as they are (an environment may clip them). They are not refused: a run
    made with such a file would no longer ``--resume``. Every name (sensor, control,
    setting, leaf, hierarchy node) must be one a plan file can hold: letters, digits, _
    and -, starting with a letter or _, and not a keyword (IF THEN AND ANY INF RULE STATS).
    Errors name the file and the table: ``spec.toml: sensor angle: bins must be ...``.
"""

from __future__ import annotations

import json
import math
import os
import tomllib
import warnings
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from samuel.cps.trace import FAILURE, SUCCESS, TIMEOUT
from samuel.domains.base import Domain, Option
from samuel.errors import (
    DomainError,
    DomainImportError,
    EvaluationError,
    SamuelError,
    SpecWarning,
    did_you_mean,
    span,
)
from samuel.lang.format import _name as _plan_name
from samuel.lang.sensors import (
    Control,
    CyclicSensor,
    LinearSensor,
    PatternSensor,
    StructuredSensor,
    value_text,
)
from samuel.textfile import read_text

PREFIX = "gym:"

DEFAULT_BINS = 9
"""Values per automatic sensor grid: odd, so a symmetric range has a value at 0."""

_CARTPOLE_SENSORS = (
    {"name": "cart_position", "values": [-2.4, -1.2, 0.0, 1.2, 2.4]},
    {"name": "cart_velocity", "values": [-1.5, -0.75, 0.0, 0.75, 1.5]},
    {"name": "pole_angle", "values": [-0.2, -0.1, -0.05, -0.02, 0.0, 0.02, 0.05, 0.1, 0.2]},
    {"name": "pole_velocity", "values": [-2.0, -1.0, -0.5, -0.2, 0.0, 0.2, 0.5, 1.0, 2.0]},
)

TABLE: dict[str, dict[str, Any]] = {
    "CartPole-v1": {"return_lo": 0.0, "return_hi": 500.0, "success": 475.0,
                    "train_success": 50.0, "sensors": _CARTPOLE_SENSORS,
                    "controls": ({"name": "push", "settings": ["left", "right"]},)},
    "CartPole-v0": {"return_lo": 0.0, "return_hi": 200.0, "success": 195.0,
                    "train_success": 50.0, "sensors": _CARTPOLE_SENSORS,
                    "controls": ({"name": "push", "settings": ["left", "right"]},)},
    "MountainCar-v0": {"return_lo": -200.0, "return_hi": 0.0, "success": -110.0,
                       "train_success": -199.0,
                       "sensors": ({"name": "position"}, {"name": "velocity"}),
                       "controls": ({"name": "push",
                                     "settings": ["left", "none", "right"]},)},
    "MountainCarContinuous-v0": {"return_lo": -100.0, "return_hi": 100.0, "success": 90.0,
                                 "train_success": 0.0,
                                 "sensors": ({"name": "position"}, {"name": "velocity"}),
                                 "controls": ({"name": "force", "bins": 5},)},
    "Acrobot-v1": {"return_lo": -500.0, "return_hi": 0.0, "success": -100.0,
                   "train_success": -499.0,
                   "sensors": tuple({"name": n} for n in (
                       "cos1", "sin1", "cos2", "sin2", "speed1", "speed2")),
                   "controls": ({"name": "torque", "settings": ["minus", "zero", "plus"]},)},
    "Pendulum-v1": {"return_lo": -1700.0, "return_hi": 0.0, "success": -200.0,
                    "train_success": -800.0,
                    "sensors": ({"name": "cos"}, {"name": "sin"}, {"name": "speed"}),
                    "controls": ({"name": "torque", "bins": 5},)},
}
"""Defaults for a few classic-control environments: return range, success thresholds
(``success`` is Gymnasium's ``reward_threshold`` where it has one; ``train_success`` is
the level a training episode must reach to count as a success), sensor names and grids,
control names. Where a random walk reaches ``train_success`` now and then, adaptive
initialization starts from nothing (CartPole: about 5 % of episodes; Acrobot-v1's -499, 3 %
of 200). MountainCar-v0's -199 is reaching the flag at all, which a random walk did in none
of 1,000 episodes (``samuel eval gym:MountainCar-v0`` of ``IF / THEN push is ANY`` with
``--set success=-199``): it needs a seeded population (``--init-rules``), and ``samuel
train`` says so when no training episode succeeds.
The CartPole grids are finer near 0 for the pole, where the decisions matter. CartPole's
``train_success`` of 50 (a random walk reaches it in about 5 % of episodes) was chosen by
measurement (``bench/bench_cartpole.py``, seeds 0-9, default learning settings): median
10 generations to solve, against 16 with 100."""

VECTOR_STATE_COPY = frozenset({"CartPole-v0", "CartPole-v1"})
"""Environments whose ``vector_entry_point`` env keeps its state as ``state[:, i]`` of the
single env's ``state`` (and ``steps``/``prev_done``): the fast path starts each of its
episodes from the state a single env reaches with ``reset(seed=s)``."""

_SENSOR_KEYS = ("name", "index", "kind", "values", "lo", "hi", "bins", "leaves", "hierarchy")
_CONTROL_KEYS = ("name", "settings", "values", "bins")
_PAYOFF_KEYS = {"lo": "return_lo", "hi": "return_hi", "success": "success",
                "train_success": "train_success"}
_TOP_KEYS = ("sensor", "control", "payoff")
_SENSOR_KINDS = ("linear", "cyclic", "structured")
MAX_SPEC_BYTES = 2**20
"""The largest sensor spec file ``load_spec`` reads (a spec is a few hundred bytes)."""


def _register_own(env_id: str) -> None:
    """samuel's own environments (``samuel/...``) are registered by importing them."""
    if env_id.startswith("samuel/"):
        import samuel.domains.gym_env  # noqa: F401


class ReturnRangeMissing(DomainError):
    """No return range is declared: the domain cannot score episodes (``samuel show``,
    which only reads plans, sets it up with a stand-in range)."""


def _import_env_module(env_id: str) -> str:
    """The id without its module: ``"pkg.envs:My-v0"`` imports ``pkg.envs`` (whose import
    registers the environment, as ``gymnasium.make("pkg.envs:My-v0")`` does) and gives
    ``"My-v0"``; an id without a module is returned as it is."""
    module, sep, plain = env_id.partition(":")
    if not sep:
        return env_id
    if not module or not plain:
        raise DomainError(f"gym:{env_id}: expected gym:MODULE:ENV_ID or gym:ENV_ID")
    import importlib

    try:
        importlib.import_module(module)
    except Exception as e:  # ImportError, or the module's own error while importing
        import os

        from samuel.errors import one_line

        hint = ""
        top = module.split(".")[0]
        if isinstance(e, ModuleNotFoundError) and e.name == top and (
                os.path.exists(f"{top}.py") or os.path.isdir(top)):
            hint = (f"; {top} is in this folder, which the samuel command does not import "
                    f"from: run python -m samuel ..., or set PYTHONPATH=.")
        raise DomainImportError(f"gym:{env_id}: cannot import module {module!r} "
                          f"({one_line(e)}){hint}") from None
    return plain


def _gym():
    try:
        import gymnasium
    except ImportError as e:  # pragma: no cover - a core dependency
        raise DomainError("gym: domains need the gymnasium package (pip install gymnasium)") \
            from e
    return gymnasium


# -- the spec file ----------------------------------------------------------------------------


def _check_keys(where: str, table: dict, known: tuple[str, ...] | list[str]) -> None:
    for key in table:
        if key not in known:
            raise DomainError(f"{where}: unknown key {key!r}{did_you_mean(key, list(known))} "
                              f"(keys: {', '.join(known)})")


def _warn_ignored(notes: list[str]) -> None:
    """One ``SpecWarning`` per note (``FILE: sensor NAME: KEY is ignored: ...``): keys a
    spec entry's kind does not use were, and are, ignored; refusing them now would stop
    ``--resume`` of a run made with the file. Given once the whole spec has been built, so
    a spec that is refused gets its error alone."""
    for note in notes:
        warnings.warn(note, SpecWarning, stacklevel=3)


def _sensor_notes(at: str, t: dict, skind: str, dim_kind: str) -> list[str]:
    """What a [[sensor]] table gives that its kind does not use (``_build_sensors`` reads
    a structured sensor's leaves and hierarchy only, ``values`` before lo, hi and bins,
    and a Discrete dimension's whole numbers unless lo or bins is given)."""
    notes = []
    if skind != "structured":
        notes += [f'{at}: {key} is ignored: it is for kind = "structured" (this sensor is '
                  f'{skind})' for key in ("leaves", "hierarchy") if key in t]
    if skind != "cyclic" and "values" in t:  # a cyclic one's values are refused
        notes += [f"{at}: {key} is ignored: values gives the grid" for key in
                  ("lo", "hi", "bins") if key in t]
    elif skind != "cyclic" and dim_kind == "discrete" and "hi" in t and \
            "lo" not in t and "bins" not in t:
        notes.append(f"{at}: hi is ignored: a Discrete observation dimension reads its "
                     f"whole numbers unless lo or bins is given")
    return notes


def _entry(source: str, key: str, i: int, table: dict) -> str:
    """How messages name the i-th ``[[key]]`` table of a spec: by its name when it has a
    (checked) one, else by its place."""
    name = table.get("name")
    return f"{source}: {key} {name}" if isinstance(name, str) else f"{source}: [[{key}]] {i + 1}"


def _check_name(value: Any, where: str, what: str) -> str:
    """A name a plan file can hold (the rule of ``samuel.lang.format``), else DomainError."""
    if not isinstance(value, str):
        raise DomainError(f"{where}: {what} must be a string, got {value!r}")
    try:
        return _plan_name(value, what)
    except ValueError:
        raise DomainError(f"{where}: {what} {value!r} cannot be written in a plan file: use "
                          f"letters, digits, _ and -, starting with a letter or _, and not "
                          f"a keyword (IF, THEN, AND, ANY, INF, RULE, STATS)") from None


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and \
        math.isfinite(value)


def _check_whole(value: Any, where: str, what: str, lo: int, hi: int | None = None) -> None:
    """A whole number (2.0 too, as before) in lo .. hi, else DomainError."""
    whole = isinstance(value, int) or isinstance(value, float) and value.is_integer()
    if isinstance(value, bool) or not whole or value < lo or hi is not None and value > hi:
        bound = f"{lo} .. {hi}" if hi is not None else f">= {lo}"
        raise DomainError(f"{where}: {what} must be a whole number {bound}, got {value!r}")


def _check_sensor_table(where: str, t: dict) -> None:
    """The types and ranges of one [[sensor]] table (what needs the environment is
    checked by ``GymDomain._build_sensors``)."""
    if "index" in t:
        _check_whole(t["index"], where, "index", 0)
    if "kind" in t and t["kind"] not in _SENSOR_KINDS:
        raise DomainError(f"{where}: kind must be linear, cyclic or structured, got "
                          f"{t['kind']!r}")
    if "bins" in t:
        _check_whole(t["bins"], where, "bins", 1, 64)
    for key in ("lo", "hi"):
        if key in t and not _number(t[key]):
            raise DomainError(f"{where}: {key} must be a finite number, got {t[key]!r}")
    if "values" in t:
        _grid(t["values"], where)
    if "leaves" in t:
        leaves = _nonempty_list(t, "leaves", where)
        for leaf in leaves:
            _check_name(leaf, where, "leaf")
        twice = sorted({x for x in leaves if leaves.count(x) > 1})
        if twice:
            raise DomainError(f"{where}: leaves must be distinct, {twice[0]!r} is listed "
                              f"{leaves.count(twice[0])} times")
    if "hierarchy" in t:
        tree = t["hierarchy"]
        if not isinstance(tree, dict):
            raise DomainError(f"{where}: hierarchy must be a table of node = [children], "
                              f"got {tree!r}")
        for node, kids in tree.items():
            _check_name(node, where, "hierarchy node")
            if not isinstance(kids, list) or not kids:
                raise DomainError(f"{where}: hierarchy {node} must be a non-empty list of "
                                  f"child names, got {kids!r}")
            for kid in kids:
                _check_name(kid, f"{where}: hierarchy {node}", "child")
        cycle = _cycle(tree)
        if cycle:
            raise DomainError(f"{where}: hierarchy has a cycle: {' -> '.join(cycle)}")


def _cycle(tree: dict[str, list[str]]) -> list[str] | None:
    """A path node -> ... -> node of the hierarchy, or None when it is a DAG."""
    done: set[str] = set()
    for root in tree:
        if root in done:
            continue
        path, on_path = [root], {root}
        todo = [iter(tree.get(root, ()))]  # depth first, without recursion
        while todo:
            kid = next(todo[-1], None)
            if kid is None:
                todo.pop()
                done.add(path[-1])
                on_path.discard(path.pop())
            elif kid in on_path:
                return path[path.index(kid):] + [kid]
            elif kid not in done:
                path.append(kid)
                on_path.add(kid)
                todo.append(iter(tree.get(kid, ())))
    return None


def _nonempty_list(t: dict, key: str, where: str) -> list:
    """``t[key]``, which must be a non-empty list (its items are checked by the caller)."""
    items = t[key]
    if not isinstance(items, list) or not items:
        raise DomainError(f"{where}: {key} must be a non-empty list of names, got {items!r}")
    return items


def _check_control_table(where: str, t: dict) -> None:
    """The types and ranges of one [[control]] table."""
    if "settings" in t:
        settings = _nonempty_list(t, "settings", where)
        for v in settings:
            if isinstance(v, str):
                _check_name(v, where, "setting")
            elif not _number(v):
                raise DomainError(f"{where}: settings must be names or finite numbers, got "
                                  f"{v!r}")
        repeated = [str(v) for k, v in enumerate(settings) if v in settings[:k]]
        if repeated:
            raise DomainError(f"{where}: settings must be distinct, got {repeated[0]} "
                              f"more than once")
    if "values" in t:
        values = _grid(t["values"], where)
        if len(values) > 64:
            raise DomainError(f"{where}: {len(values)} values (at most 64 settings)")
    if "bins" in t:
        _check_whole(t["bins"], where, "bins", 1, 64)


def _digest(path: str | Path) -> str:
    """SHA-256 of a spec file's bytes (``Domain.source_digest``)."""
    import hashlib

    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as e:
        raise DomainError(f"cannot read sensor spec {path}: {e.strerror or e}") from None


def load_spec(path: str | Path) -> dict[str, Any]:
    """Read and check a sensor spec file; errors name the file, the table and the bad key."""
    try:
        data = tomllib.loads(read_text(path, MAX_SPEC_BYTES, "sensor spec", DomainError))
    except tomllib.TOMLDecodeError as e:
        raise DomainError(f"sensor spec {path}: {e}") from None
    _check_keys(str(path), data, _TOP_KEYS)
    for key, known, check in (("sensor", _SENSOR_KEYS, _check_sensor_table),
                              ("control", _CONTROL_KEYS, _check_control_table)):
        entries = data.get(key, [])
        if not isinstance(entries, list) or not all(isinstance(t, dict) for t in entries):
            raise DomainError(f"{path}: {key} must be a list of tables ([[{key}]])")
        for i, t in enumerate(entries):
            _check_keys(f"{path}: [[{key}]] {i + 1}", t, known)
            if "name" in t:
                _check_name(t["name"], f"{path}: [[{key}]] {i + 1}", f"{key} name")
            check(_entry(str(path), key, i, t), t)
    payoff = data.get("payoff", {})
    if not isinstance(payoff, dict):
        raise DomainError(f"{path}: payoff must be a table ([payoff])")
    _check_keys(f"{path}: [payoff]", payoff, list(_PAYOFF_KEYS))
    for k, v in payoff.items():
        if not _number(v):
            raise DomainError(f"{path}: [payoff] {k} must be a finite number, got {v!r}")
    if "lo" in payoff and "hi" in payoff and not payoff["hi"] > payoff["lo"]:
        how = "reversed" if payoff["hi"] < payoff["lo"] else "empty"
        raise DomainError(f"{path}: [payoff] the return range is {how} (lo = {payoff['lo']}, "
                          f"hi = {payoff['hi']}): hi must exceed lo")
    return data


# -- grids --------------------------------------------------------------------------------------


def _round(x: float, digits: int = 3) -> float:
    if x == 0 or not math.isfinite(x):
        return 0.0
    return float(round(x, digits - 1 - int(math.floor(math.log10(abs(x))))))


def _grid(values: Any, where: str) -> tuple[int | float, ...]:
    if not isinstance(values, (list, tuple)) or not values or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in values):
        raise DomainError(f"{where}: values must be a non-empty list of finite numbers")
    if list(values) != sorted(set(values)):
        raise DomainError(f"{where}: values must be strictly increasing")
    return tuple(values)


def _even(lo: float, hi: float, n: int) -> tuple[float, ...]:
    if n == 1:
        return (_round(0.5 * (lo + hi), 4),)
    out: list[float] = []
    for v in np.linspace(lo, hi, n):
        r = _round(float(v), 4)
        if not out or r > out[-1]:
            out.append(r)
    return tuple(out)


def _quantiles(column: np.ndarray, n: int) -> tuple[float, ...]:
    qs = np.quantile(column, (np.arange(n) + 0.5) / n)
    out: list[float] = []
    for q in qs:
        r = _round(float(q))
        if not out or r > out[-1]:
            out.append(r)
    return tuple(out)


@dataclass(frozen=True)
class _Reader:
    """How one sensor reads its observation dimension(s)."""

    kind: str  # "nearest", "cyclic", "structured", "pattern"
    dim: int
    values: np.ndarray  # grid (nearest/structured) or (lo, step, n) for cyclic
    nodes: np.ndarray | None = None  # structured: node index of leaf k
    dims: tuple[int, ...] = ()  # pattern: the bit dimensions, most significant first


# -- the domain -----------------------------------------------------------------------------


_GENERIC_OPTIONS: dict[str, Option] = {
    "return_lo": Option(0.0, "return mapped to payoff 0"),
    "return_hi": Option(0.0, "return mapped to payoff 1 (must exceed return_lo)"),
    "success": Option(0.0, "return at or above which an episode is a success (default: "
                      "the environment's reward_threshold, else return_hi)"),
    "train_success": Option(0.0, "the same, for the training episodes' status (default: "
                            "success)"),
    "bins": Option(DEFAULT_BINS, "values per automatic sensor grid", 1, 64),
    "action_bins": Option(5, "settings per Box action dimension", 1, 64),
    "samples": Option(5000, "random-action steps for quantile grids", 10, 10**7),
    "bin_seed": Option(0, "seed of the random-action sampling", 0, 2**62),
    "max_steps": Option(0, "decision limit; 0 = the environment's max_episode_steps",
                        0, 10**7),
    "vector": Option(1, "1: use the vectorized fast path when there is one", 0, 1),
    "batch": Option(256, "episodes stepped at once, at most", 1, 100000),
    "table": Option(1, "1: use TABLE's names and grids for a known environment", 0, 1),
}


def _parse_env_value(raw: Any) -> Any:
    if isinstance(raw, str):
        try:
            return json.loads(raw)
        except ValueError:
            return raw
    return raw


class GymDomain(Domain):
    """A Gymnasium environment as a domain (see the module docstring).

    Not used directly: ``domain_class("gym:ID")`` makes a subclass bound to the
    environment id (``env_id``), with the option defaults of ``TABLE``.
    """

    __doc__ = __doc__

    env_id: ClassVar[str] = ""
    episode_loop: ClassVar[str] = "python"
    world_module = ""
    payoff_range = (0.0, 1.0)
    success_label = "solved"
    declared_success: ClassVar[frozenset[str]] = frozenset()
    """Which of ``success`` and ``train_success`` the environment or ``TABLE`` declares."""
    table_key: ClassVar[str] = ""
    """The id without its module (``MODULE:ENV_ID`` gives ``ENV_ID``): its ``TABLE`` row."""
    OPTIONS = _GENERIC_OPTIONS

    # -- construction -------------------------------------------------------------------

    @staticmethod
    @cache
    def for_env(env_id: str) -> type[GymDomain]:
        """The domain class of one environment id (an unknown id raises DomainError)."""
        gym = _gym()
        _register_own(env_id)
        plain = _import_env_module(env_id)
        try:
            spec = gym.spec(plain)
        except Exception as e:  # gymnasium.error.Error subclasses, NameNotFound...
            known = [k for k in gym.registry if "/" not in k]
            module = env_id[: len(env_id) - len(plain)]  # "MODULE:" or ""
            raise DomainError(f"unknown Gymnasium environment {env_id!r}"
                              f"{did_you_mean(plain, known, prefix=module)} ({e})") from None
        opts = dict(_GENERIC_OPTIONS)
        row = TABLE.get(plain, {})
        threshold = spec.reward_threshold
        declared = set()
        for key in ("return_lo", "return_hi", "success", "train_success"):
            default = row.get(key)  # a threshold of 0.0 is one (Pusher's)
            if default is None and key == "success" and threshold is not None:
                default = float(threshold)
            if default is not None:
                opts[key] = Option(float(default), _GENERIC_OPTIONS[key].help)
                declared.add(key)
        name = f"{PREFIX}{env_id}"
        cls = type(f"GymDomain[{env_id}]", (GymDomain,), {
            "env_id": env_id, "name": name, "OPTIONS": opts,
            "declared_success": frozenset(declared & {"success", "train_success"}),
            "table_key": plain,
            "summary": f"the Gymnasium environment {env_id}",
            "__module__": __name__,
        })
        return cls

    @classmethod
    def resolve(cls, options: dict[str, Any]) -> dict[str, Any]:
        """Defaults < the spec file's ``[payoff]`` < ``options``; ``env.*`` pass through."""
        options = dict(options)
        sensors = options.pop("sensors", "") or ""
        if not isinstance(sensors, (str, Path)):
            raise DomainError(f"option sensors: expected a file name, got {sensors!r}")
        env_kw = {k: _parse_env_value(v) for k, v in options.items() if k.startswith("env.")}
        for k in env_kw:
            if k == "env.":
                raise DomainError("option env.KEY needs a KEY")
            if k == "env.render_mode":
                raise DomainError("option env.render_mode: samuel chooses the render mode "
                                  "of its environments itself (they render nothing); "
                                  "remove env.render_mode")
            options.pop(k)
        if sensors:
            spec = load_spec(sensors)
            for key, opt in _PAYOFF_KEYS.items():
                if key in spec.get("payoff", {}) and opt not in options:
                    options[opt] = float(spec["payoff"][key])
        out: dict[str, Any] = super().resolve(options)
        # thresholds neither the environment, TABLE, the spec file nor the options give:
        # a success is an episode that reaches the top of the declared return range, and
        # training counts what the tests count (0.0 made every episode of an environment
        # with returns >= 0 a success)
        if "success" not in options and "success" not in cls.declared_success:
            out["success"] = out["return_hi"]
        if "train_success" not in options and "train_success" not in cls.declared_success:
            out["train_success"] = out["success"]
        if sensors:  # only when given, so the usual options stay all numbers; absolute,
            # so a run's config.toml and checkpoint read it from any folder
            out["sensors"] = os.path.abspath(sensors)
        out.update(env_kw)
        return out

    def __reduce__(self):
        # the class is made at run time: rebuild it by id in the unpickling process
        return (_rebuild, (self.env_id, dict(self.options), self.source_digest))

    def env_kwargs(self) -> dict[str, Any]:
        return {k[4:]: v for k, v in self.options.items() if k.startswith("env.")}

    def make_env(self, **extra: Any):
        """A fresh environment with this domain's ``env.*`` keywords."""
        _register_own(self.env_id)
        return _gym().make(self.env_id, **{**self.env_kwargs(), **extra})

    def setup(self) -> None:
        o = self.options
        self.return_lo, self.return_hi = float(o["return_lo"]), float(o["return_hi"])
        if self.return_hi < self.return_lo:
            raise DomainError(
                f"{self.name}: the return range is reversed (return_lo={self.return_lo} is "
                f"above return_hi={self.return_hi}): return_hi must exceed return_lo "
                f"(--set, or lo and hi in the sensor spec's [payoff] table)")
        if self.return_hi == self.return_lo != 0:
            raise DomainError(
                f"{self.name}: the return range is empty (return_lo = return_hi = "
                f"{self.return_lo}): return_hi must exceed return_lo")
        self.success = float(o["success"])
        self.train_success = float(o["train_success"])
        spec = load_spec(o["sensors"]) if o.get("sensors") else {}
        if o.get("sensors"):
            self.source_digest = _digest(o["sensors"])
        row = TABLE.get(self.table_key, {}) if int(o["table"]) else {}
        try:
            env = self.make_env()
        except DomainError:
            raise
        except Exception as e:
            from samuel.errors import one_line

            raise DomainError(f"{self.name}: gymnasium.make failed: {one_line(e)}") from None
        try:
            self.observation_space = env.observation_space
            self.action_space = env.action_space
            limit = int(o["max_steps"]) or (env.spec.max_episode_steps if env.spec else None)
        finally:
            env.close()
        # what no option can mend first, then each missing option (one message, not three)
        self._obs_layout()
        self._check_action_space()
        if not self.return_hi > self.return_lo:
            told = getattr(env.spec, "reward_threshold", None) if env.spec else None
            if isinstance(told, (int, float)):
                choose = (f"set both to the lowest and highest return an episode can give "
                          f"(its reward_threshold, a solved return, is {told:g})")
            else:  # nothing to suggest: no number here would be more than a guess
                choose = ("samuel cannot tell them and the environment declares no "
                          "reward_threshold, so you must choose both: the lowest and "
                          "highest return an episode can give")
            raise ReturnRangeMissing(
                f"{self.name}: no return range is declared (return_lo={self.return_lo}, "
                f"return_hi={self.return_hi}): {choose}, --set return_lo=LO --set "
                f"return_hi=HI, or give them in the sensor spec's [payoff] table")
        self._check_success_levels()
        if not limit:
            raise DomainError(f"{self.name} has no max_episode_steps: set --set max_steps=N")
        self.max_steps = int(limit)
        self.state_size = 0
        source = str(o["sensors"]) if o.get("sensors") else ""
        sensor_specs = list(spec.get("sensor", row.get("sensors", ())))
        control_specs = list(spec.get("control", row.get("controls", ())))
        self._build_sensors(sensor_specs, source if "sensor" in spec else "")
        self._build_controls(control_specs, source if "control" in spec else "")
        self._batches: dict[tuple[str, int], Any] = {}

    def _check_success_levels(self) -> None:
        """``success`` within the return range, ``train_success`` not above it: a level
        above ``return_hi`` (the highest return an episode can give) no episode reaches,
        and one below ``return_lo`` makes an episode scored payoff 0 a success."""
        lo, hi = self.return_lo, self.return_hi
        for key, level in (("success", self.success), ("train_success", self.train_success)):
            if level > hi:
                episode = "training episode" if key == "train_success" else "episode"
                why = (f"is above return_hi={hi:g}, the highest return an episode can "
                       f"give, so no {episode} could succeed")
                fix = f"at most {hi:g}, or raise return_hi"
            elif level < lo and key == "success":
                why = (f"is below return_lo={lo:g}, the return scored payoff 0, so an "
                       f"episode of the lowest payoff would succeed")
                fix = f"at least {lo:g}, or lower return_lo"
            else:
                continue
            raise DomainError(f"{self.name}: {key}={level:g}{self._origin(key)} {why}: "
                              f"give {key} {fix} (--set {key}=R, or {key} in the sensor "
                              f"spec's [payoff] table)")

    def _origin(self, key: str) -> str:
        """Where a success level nobody gave comes from (TABLE, the environment's
        reward_threshold), as ``" (...)"``; "" when it may have been given."""
        opt = type(self).OPTIONS[key]
        if key not in self.declared_success or float(self.options[key]) != opt.default:
            return ""
        if key in TABLE.get(self.table_key, {}):
            return f" (samuel's default for {self.table_key})"
        return " (the environment's reward_threshold)"

    def params(self) -> np.ndarray:
        return np.zeros(0)

    # -- sensors ----------------------------------------------------------------------------

    def _check_action_space(self) -> None:
        gym = _gym()
        sp = self.action_space
        if not isinstance(sp, (gym.spaces.Discrete, gym.spaces.MultiDiscrete, gym.spaces.Box)):
            raise DomainError(f"{self.name}: action space {sp} is not supported "
                              f"(Box, Discrete or MultiDiscrete)")

    def _obs_layout(self):
        """(number of flattened dims, low, high, kind) of the observation space."""
        gym = _gym()
        sp = self.observation_space
        if isinstance(sp, gym.spaces.Box):
            low = np.asarray(sp.low, dtype=float).ravel()
            high = np.asarray(sp.high, dtype=float).ravel()
            return low.size, low, high, "box"
        if isinstance(sp, gym.spaces.Discrete):
            return 1, np.array([float(sp.start)]), np.array([float(sp.start + sp.n - 1)]), \
                "discrete"
        if isinstance(sp, gym.spaces.MultiDiscrete):
            nvec = np.asarray(sp.nvec).ravel()
            start = np.asarray(sp.start).ravel().astype(float)
            return nvec.size, start, start + nvec - 1, "discrete"
        if isinstance(sp, gym.spaces.MultiBinary):
            n = int(np.prod(sp.shape))
            return n, np.zeros(n), np.ones(n), "binary"
        own = ""
        if self.env_id.startswith("samuel/"):
            from samuel.domains.gym_env import ENV_IDS

            name = next((k for k, v in ENV_IDS.items() if v == self.env_id), None)
            own = f"; it is samuel's own domain: samuel train {name}" if name else ""
        raise DomainError(f"{self.name}: observation space {sp} is not supported "
                          f"(Box, Discrete, MultiDiscrete or MultiBinary){own}")

    def _sample(self) -> np.ndarray:
        """Flattened observations of ``samples`` steps with uniformly random actions."""
        n = int(self.options["samples"])
        seed = int(self.options["bin_seed"])
        env = self.make_env()
        try:
            env.action_space.seed(seed)
            obs, _ = env.reset(seed=seed)
            rows = [np.asarray(obs, dtype=float).ravel()]
            k = 0
            while len(rows) < n:
                obs, _, term, trunc, _ = env.step(env.action_space.sample())
                rows.append(np.asarray(obs, dtype=float).ravel())
                if term or trunc:
                    k += 1
                    obs, _ = env.reset(seed=seed + k)
                    rows.append(np.asarray(obs, dtype=float).ravel())
        finally:
            env.close()
        return np.array(rows)

    def _where(self, source: str, key: str, i: int, table: dict) -> str:
        """How messages name the i-th sensor or control table: in the spec file ``source``
        (as ``load_spec`` does), or the domain's own (``TABLE``, or automatic)."""
        if source:
            return _entry(source, key, i, table)
        return f"{self.name}: {key} {table.get('name', i + 1)}"

    def _build_sensors(self, specs: list[dict[str, Any]], source: str = "") -> None:
        """The sensors and their readers from the [[sensor]] tables (from the spec file
        ``source``, already checked by ``load_spec``, or from ``TABLE``)."""
        n_dims, low, high, kind = self._obs_layout()
        where = f"{source}: [[sensor]]" if source else f"{self.name} sensors"
        if kind == "binary":
            if n_dims > 62:
                raise DomainError(f"{self.name}: MultiBinary observations of more than 62 "
                                  f"bits are not supported")
            if len(specs) > 1:
                raise DomainError(f"{where}: a MultiBinary observation is one pattern "
                                  f"sensor of its {n_dims} bits: give one [[sensor]] table "
                                  f"(with its name), not {len(specs)}")
            extra = sorted(set(specs[0]) - {"name"}) if specs else []
            if extra:
                raise DomainError(f"{where} 1: a MultiBinary observation is one pattern "
                                  f"sensor of its {n_dims} bits, which takes only a name, "
                                  f"not {', '.join(extra)}")
            name = specs[0].get("name", "bits") if specs else "bits"
            self.sensors = (PatternSensor(name, n_dims),)
            self._readers = (_Reader("pattern", 0, np.zeros(0), dims=tuple(range(n_dims))),)
            self.sensed_dims = tuple(range(n_dims))
            return
        if not specs:
            specs = [{} for _ in range(n_dims)]
        samples: np.ndarray | None = None
        sensors, readers, dims = [], [], []
        notes: list[str] = []
        bins_default = int(self.options["bins"])
        for i, sp in enumerate(specs):
            sp = dict(sp)
            _check_keys(f"{where} {i + 1}", sp, _SENSOR_KEYS)
            at = self._where(source, "sensor", i, sp)
            dim = int(sp.get("index", i))
            if not 0 <= dim < n_dims:
                raise DomainError(f"{at}: index {dim} is not an observation dimension of "
                                  f"{self.name} ({span(0, n_dims - 1)})")
            if dim in dims:
                raise DomainError(f"{at}: dimension {dim} is sensed twice")
            name = str(sp.get("name", f"x{dim}"))
            if not source:
                at = f"{self.name}: sensor {name}"
            skind = sp.get("kind", "linear")
            if skind not in _SENSOR_KINDS:
                raise DomainError(f"{at}: kind must be linear, cyclic or structured, got "
                                  f"{skind!r}")
            bins = int(sp.get("bins", bins_default))
            if not 1 <= bins <= 64:
                raise DomainError(f"{at}: bins must be 1 .. 64")
            lo_b, hi_b = float(low[dim]), float(high[dim])
            if source:
                notes += _sensor_notes(at, sp, skind, kind)
            if skind == "cyclic":
                if "values" in sp:  # the reader needs an even grid round the circle
                    raise DomainError(f"{at}: a cyclic sensor's values are lo + k (hi - lo) "
                                      f"/ bins, k = 0 .. bins - 1: give lo, hi and bins, "
                                      f"not values")
                lo = float(sp.get("lo", lo_b))
                hi = float(sp.get("hi", hi_b))
                if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
                    raise DomainError(f"{at}: a cyclic sensor needs finite lo < hi")
                step = (hi - lo) / bins
                values = tuple(_round(lo + k * step, 4) for k in range(bins))
                if list(values) != sorted(set(values)):
                    raise DomainError(f"{at}: too many bins for lo .. hi")
                sensors.append(CyclicSensor(name, values))
                readers.append(_Reader("cyclic", dim, np.array([lo, step, bins])))
                dims.append(dim)
                continue
            if "values" in sp:
                values = _grid(sp["values"], at)
            elif kind == "discrete" and "lo" not in sp and "bins" not in sp:
                values = tuple(int(v) for v in range(int(lo_b), int(hi_b) + 1))
            elif "lo" in sp or "hi" in sp:
                lo, hi = float(sp.get("lo", lo_b)), float(sp.get("hi", hi_b))
                if not (math.isfinite(lo) and math.isfinite(hi) and hi >= lo):
                    raise DomainError(f"{at}: needs finite lo <= hi")
                values = _even(lo, hi, bins)
            elif math.isfinite(lo_b) and math.isfinite(hi_b) and hi_b - lo_b <= 1e6:
                values = _even(lo_b, hi_b, bins)
            else:
                if samples is None:
                    samples = self._sample()
                values = _quantiles(samples[:, dim], bins)
            grid = np.asarray(values, dtype=float)
            if skind == "structured":
                leaves = sp.get("leaves")
                hierarchy = sp.get("hierarchy", {})
                if not isinstance(leaves, list) or len(leaves) != len(values):
                    raise DomainError(f"{at}: a structured sensor needs leaves, one "
                                      f"per value ({len(values)})")
                if not isinstance(hierarchy, dict):
                    raise DomainError(f"{at}: hierarchy must be a table")
                tree = {str(k): [str(c) for c in v] for k, v in hierarchy.items()}
                if not tree:
                    if "any" in [str(x) for x in leaves]:  # the root it would go under
                        raise DomainError(f"{at}: a leaf may not be named any without a "
                                          f"hierarchy: the leaves go under a root named "
                                          f"any (name the leaf otherwise, or give the "
                                          f"hierarchy)")
                    tree = {"any": [str(x) for x in leaves]}
                sensor = StructuredSensor.of(name, tree)
                inner = {p for p, _ in sensor.children}
                named = {str(x) for x in leaves}
                problems = [f"leaf {x} is not in the hierarchy" for x in leaves
                            if str(x) not in sensor.nodes]
                problems += [f"leaf {x} is an inner node of the hierarchy" for x in leaves
                             if str(x) in inner]
                problems += [f"the hierarchy's leaf {x} is not among leaves"
                             for x in sensor.nodes if x not in inner and x not in named]
                if problems:
                    raise DomainError(f"{at}: the leaves must be the hierarchy's leaves: "
                                      + "; ".join(problems))
                nodes = np.array([sensor.index(str(x)) for x in leaves], dtype=np.int64)
                sensors.append(sensor)
                readers.append(_Reader("structured", dim, grid, nodes=nodes))
            else:
                sensors.append(LinearSensor(name, values))
                readers.append(_Reader("nearest", dim, grid))
            dims.append(dim)
        names = [s.name for s in sensors]
        if len(set(names)) != len(names):
            raise DomainError(f"{source or where}: sensor names must be distinct, got "
                              f"{names}")
        self.sensors = tuple(sensors)
        self._readers = tuple(readers)
        self.sensed_dims = tuple(dims)
        _warn_ignored(notes)

    def readings(self, obs: Any) -> np.ndarray:
        """Sensor readings (value indices), int64 (M, S), of M observations."""
        arr = np.asarray(obs, dtype=float)
        m = arr.shape[0] if arr.ndim > 0 else 1
        flat = arr.reshape(m, -1)
        # NaN would read as an end of the grid, silently; the sensed dimensions are
        # looked at only when the cheap test over the whole array finds one
        if np.isnan(flat).any() and np.isnan(flat[:, list(self.sensed_dims)]).any():
            col = np.argwhere(np.isnan(flat[:, list(self.sensed_dims)]))[0][1]
            dim = self.sensed_dims[col]
            sensor = next(sn for sn, rd in zip(self.sensors, self._readers, strict=True)
                          if dim in (rd.dims if rd.kind == "pattern" else (rd.dim,)))
            raise DomainError(f"{self.name}: observation dimension {dim} (sensor "
                              f"{sensor.name}) is NaN")
        out = np.empty((m, len(self._readers)), dtype=np.int64)
        for s, rd in enumerate(self._readers):
            if rd.kind == "pattern":
                bits = flat[:, list(rd.dims)] > 0.5
                weights = (1 << np.arange(len(rd.dims) - 1, -1, -1)).astype(np.int64)
                out[:, s] = bits.astype(np.int64) @ weights
                continue
            x = flat[:, rd.dim]
            if rd.kind == "cyclic":
                lo, step, n = rd.values
                k = np.floor((x - lo) / step + 0.5)
                out[:, s] = np.mod(np.nan_to_num(k), n).astype(np.int64)
                continue
            edges = 0.5 * (rd.values[:-1] + rd.values[1:])
            k = np.searchsorted(edges, x, side="left").astype(np.int64)
            out[:, s] = k if rd.nodes is None else rd.nodes[k]
        return out

    def reading(self, obs: Any) -> np.ndarray:
        """The readings of one observation, int64 (S,)."""
        return self.readings(np.asarray(obs)[None])[0]

    # -- controls ---------------------------------------------------------------------------

    def _build_controls(self, specs: list[dict[str, Any]], source: str = "") -> None:
        """The controls from the [[control]] tables (from the spec file ``source``, already
        checked by ``load_spec``, or from ``TABLE``)."""
        gym = _gym()
        sp = self.action_space
        where = f"{source}: [[control]]" if source else f"{self.name} controls"
        for i, t in enumerate(specs):
            _check_keys(f"{where} {i + 1}", t, _CONTROL_KEYS)
        if isinstance(sp, gym.spaces.Discrete):
            counts, starts, kind = [int(sp.n)], [int(sp.start)], "discrete"
        elif isinstance(sp, gym.spaces.MultiDiscrete):
            counts = [int(n) for n in np.asarray(sp.nvec).ravel()]
            starts = [int(s) for s in np.asarray(sp.start).ravel()]
            kind = "multidiscrete"
        elif isinstance(sp, gym.spaces.Box):
            low = np.asarray(sp.low, dtype=float).ravel()
            high = np.asarray(sp.high, dtype=float).ravel()
            counts, starts, kind = [0] * low.size, [0] * low.size, "box"
        else:  # pragma: no cover - setup checked it (_check_action_space)
            raise DomainError(f"{self.name}: action space {sp} is not supported "
                              f"(Box, Discrete or MultiDiscrete)")
        n = len(counts)
        if specs and len(specs) != n:
            raise DomainError(f"{source or where}: {len(specs)} [[control]] tables for the "
                              f"{n} action dimensions of {self.name}")
        specs = specs or [{} for _ in range(n)]
        controls, tables = [], []
        notes: list[str] = []
        default_name = "action" if kind == "discrete" else None
        for i, t in enumerate(specs):
            name = str(t.get("name", default_name or f"a{i}"))
            at = self._where(source, "control", i, t) if source else \
                f"{self.name}: control {name}"
            if source:
                notes += self._control_notes(at, t, kind, i)
            if kind == "box":
                if "values" in t:
                    values = _grid(t["values"], at)
                else:
                    if not (math.isfinite(low[i]) and math.isfinite(high[i])):
                        raise DomainError(f"{at}: unbounded Box action: list its "
                                          f"settings as values in a sensor spec file")
                    values = _even(low[i], high[i], int(t.get("bins",
                                                             self.options["action_bins"])))
                controls.append(self._control(at, name, values))
                tables.append(np.asarray(values, dtype=float))
            else:
                if "settings" in t:
                    names = t["settings"]
                    if not isinstance(names, list) or len(names) != counts[i]:
                        raise DomainError(f"{at}: settings must list {counts[i]} "
                                          f"names")
                    settings = tuple(names)
                else:
                    settings = tuple(range(starts[i], starts[i] + counts[i]))
                if counts[i] > 64:
                    raise DomainError(f"{at}: {counts[i]} settings (at most 64)")
                controls.append(self._control(at, name, settings))
                tables.append(np.arange(starts[i], starts[i] + counts[i]))
        self.controls = tuple(controls)
        self._action_kind = kind
        self._action_tables = tables
        _warn_ignored(notes)

    def _control_notes(self, at: str, t: dict, kind: str, i: int) -> list[str]:
        """What a [[control]] table gives that its action does not use (a Box action
        reads values, else bins; a Discrete or MultiDiscrete one settings), and Box values
        outside the action space's bounds, which reach ``env.step`` as they are (a warning,
        not an error: runs made with such a file, against an environment that clips its
        actions, would no longer resume)."""
        if kind != "box":
            space = "Discrete" if kind == "discrete" else "MultiDiscrete"
            return [f"{at}: {key} is ignored: it is for a Box action (this one is "
                    f"{space}: settings names its settings)" for key in ("values", "bins")
                    if key in t]
        notes = []
        if "settings" in t:
            notes.append(f"{at}: settings is ignored: it is for a Discrete or MultiDiscrete "
                         f"action (this one is Box: values, or bins, gives its settings)")
        if "values" in t and "bins" in t:
            notes.append(f"{at}: bins is ignored: values gives the settings")
        if "values" in t:
            sp = self.action_space
            lo, hi = sp.low.ravel()[i], sp.high.ravel()[i]
            sent = np.asarray(t["values"], dtype=float).astype(sp.dtype)  # as env.step
            out = [v for v, x in zip(t["values"], sent, strict=True) if x < lo or x > hi]
            if out:
                which = "value" if len(out) == 1 else "values"
                notes.append(f"{at}: {which} {', '.join(f'{v:g}' for v in out)} outside "
                             f"the action space's bounds {float(lo):g} .. {float(hi):g} "
                             f"reach env.step as they are (an environment may clip them, "
                             f"or refuse them)")
        return notes

    @staticmethod
    def _control(at: str, name: str, settings: tuple) -> Control:
        try:
            return Control(name, settings)
        except ValueError as e:  # settings not 1 to 64 or not distinct
            raise DomainError(f"{at}: {str(e).removeprefix(f'control {name}: ')}") from None

    def sensor_meanings(self) -> dict[str, str]:
        """Which observation dimension each sensor reads, and how (``Domain.sensor_meanings``;
        what the dimension is, the environment's documentation says)."""
        out = {}
        for sensor, rd in zip(self.sensors, self._readers, strict=True):
            if rd.kind == "pattern":
                out[sensor.name] = (f"observation dimensions {span(rd.dims[0], rd.dims[-1])}, "
                                    f"one bit each (1: above 0.5), the first leftmost")
            elif rd.kind == "cyclic":
                out[sensor.name] = (f"observation dimension {rd.dim}, its nearest value on a "
                                    f"circle (beyond the last value it wraps to the first)")
            elif rd.kind == "structured":
                pairs = ", ".join(f"{leaf} {value_text(v)}" for leaf, v in zip(
                    (sensor.nodes[int(k)] for k in rd.nodes), rd.values.tolist(), strict=True))
                out[sensor.name] = (f"observation dimension {rd.dim}, the leaf of its nearest "
                                    f"value: {pairs}")
            else:
                out[sensor.name] = (f"observation dimension {rd.dim}, its nearest value "
                                    f"(beyond the ends, the end value)")
        return out

    def control_meanings(self) -> dict[str, str]:
        """Which action dimension each control sets, and to what (``control_meanings``)."""
        out = {}
        for i, (control, table) in enumerate(zip(self.controls, self._action_tables,
                                                 strict=True)):
            if self._action_kind == "box":
                out[control.name] = f"action dimension {i}: the setting's value, as it is"
                continue
            first = int(table[0])
            where = "the action" if self._action_kind == "discrete" else \
                f"action dimension {i}"
            out[control.name] = (f"{where}: the k-th setting (from 0) sends {first} + k"
                                 if first else f"{where}: the k-th setting (from 0) sends k")
        return out

    def env_actions(self, choice: np.ndarray) -> np.ndarray:
        """The batched environment actions (M, ...) for setting indices ``choice`` (M, C)."""
        choice = np.asarray(choice, dtype=np.int64)
        m = choice.shape[0]
        if self._action_kind == "discrete":
            return self._action_tables[0][choice[:, 0]].astype(np.int64)
        cols = [t[choice[:, c]] for c, t in enumerate(self._action_tables)]
        if self._action_kind == "multidiscrete":
            return np.stack(cols, axis=1).astype(np.int64).reshape(
                (m, *self.action_space.shape))
        return np.stack(cols, axis=1).astype(self.action_space.dtype).reshape(
            (m, *self.action_space.shape))

    def env_action(self, choice: np.ndarray) -> Any:
        """The environment action of one decision (setting indices, one per control)."""
        a = self.env_actions(np.asarray(choice, dtype=np.int64)[None])[0]
        return int(a) if self._action_kind == "discrete" else a

    # -- outcomes ---------------------------------------------------------------------------

    def payoff(self, returns: np.ndarray) -> np.ndarray:
        """Episode returns scaled into [0, 1] by the declared range."""
        span = self.return_hi - self.return_lo
        return np.clip((np.asarray(returns, dtype=float) - self.return_lo) / span, 0.0, 1.0)

    def status(self, returns: np.ndarray, terminated: np.ndarray, train: bool) -> np.ndarray:
        """SUCCESS / FAILURE / TIMEOUT of ended episodes (``train``: the training bar)."""
        bar = self.train_success if train else self.success
        returns = np.asarray(returns, dtype=float)
        return np.where(returns >= bar, SUCCESS,
                        np.where(np.asarray(terminated, bool), FAILURE, TIMEOUT)).astype(
            np.int64)

    # -- batches of episodes (samuel.cps.pyloop) -----------------------------------------

    @property
    def batch_size(self) -> int:
        return int(self.options["batch"])

    def episode_batch(self, n: int) -> EpisodeBatch:
        """A reusable batch of ``n`` episode slots (cached per size; not pickled)."""
        fast = bool(self.options["vector"]) and self.env_id in VECTOR_STATE_COPY
        key = ("vector" if fast else "single", n)
        if key not in self._batches:
            self._batches[key] = (_CartPoleVector if fast else _SingleEnvs)(self, n)
        return self._batches[key]

    def close(self) -> None:
        for b in self._batches.values():
            b.close()
        self._batches.clear()


_REBUILT: dict[str, GymDomain] = {}


def _rebuild(env_id: str, options: dict[str, Any], digest: str = "") -> GymDomain:
    """Unpickle a domain: one instance per (id, options) and process, so a worker that
    gets the domain with every task sets it up (and opens its environments) once. A
    worker that reads the sensor spec after it was edited (started or restarted mid-run)
    refuses it: its readings would not be the parent's."""
    key = json.dumps([env_id, options], sort_keys=True, default=str)
    if key not in _REBUILT:
        with warnings.catch_warnings():  # the parent process warned of them already
            warnings.simplefilter("ignore", SpecWarning)
            domain = GymDomain.for_env(env_id)(**options)
        if domain.source_digest != digest:
            raise DomainError(f"{domain.name}: the sensor spec {options.get('sensors')} "
                              f"has changed since this run set up its domain; restore it")
        _REBUILT[key] = domain
    return _REBUILT[key]


def make_gym_domain(name: str, **options: Any) -> GymDomain:
    """``make_gym_domain("gym:CartPole-v1", ...)`` (the ``gym:`` prefix is optional)."""
    env_id = name[len(PREFIX):] if name.startswith(PREFIX) else name
    return GymDomain.for_env(env_id)(**options)


# -- episode batches ------------------------------------------------------------------------


class EpisodeBatch:
    """``n`` episode slots stepped together (the protocol ``samuel.cps.pyloop`` uses).

    ``reset(seeds)`` starts ``len(seeds) <= n`` episodes and returns their readings;
    ``step(choice, alive, train)`` applies the setting indices of the alive rows and
    returns ``(readings, status, payoff)``: status RUNNING (0) or how the episode ended at
    this step, payoff meaningful where it ended. Rows not alive are ignored.
    """

    def __init__(self, domain: GymDomain, n: int) -> None:
        self.domain = domain
        self.n = n
        self.returns = np.zeros(n)
        self.t = 0
        self.m = 0
        self.seeds = np.zeros(n, dtype=np.int64)
        self.resetting = False

    def _where(self, i: int) -> str:
        """Slot ``i``'s episode and the step being taken, or its reset."""
        when = "at reset" if self.resetting else f"step {self.t + 1}"
        return f"{self.domain.name}, episode seed {int(self.seeds[i])}, {when}"

    def _finish(self, obs, reward, terminated, truncated, alive, train):
        d = self.domain
        m = self.m
        alive = np.asarray(alive[:m], dtype=bool)
        reward = np.asarray(reward[:m], dtype=float)
        bad = np.flatnonzero(alive & ~np.isfinite(reward))
        if len(bad):  # a NaN would make every payoff, mean and statistic NaN
            raise DomainError(f"{self._where(int(bad[0]))}: the environment's reward is "
                              f"{reward[bad[0]]}; samuel needs finite rewards (the payoff "
                              f"is the return scaled by return_lo and return_hi)")
        self.t += 1
        self.returns[:m][alive] += reward[alive]
        terminated = np.asarray(terminated[:m], dtype=bool)
        ended = alive & (terminated | np.asarray(truncated[:m], dtype=bool)
                         | (self.t >= d.max_steps))
        status = np.zeros(m, dtype=np.int64)
        payoff = np.zeros(m)
        if ended.any():
            r = self.returns[:m][ended]
            status[ended] = d.status(r, terminated[ended], train)
            payoff[ended] = d.payoff(r)
        return d.readings(np.asarray(obs)[:m]), status, payoff

    def close(self) -> None:
        pass


STEPPED = {"max_episode_steps": -1, "disable_env_checker": True}
"""How the stepped environments are made: ``gymnasium.make`` without its ``TimeLimit``
(the decision limit is samuel's, ``max_steps``) and its ``PassiveEnvChecker``. Every
wrapper of the environment's own stays (an entry point's ``TransformReward``,
``RescaleAction``, ``FlattenObservation``, a registration's ``additional_wrappers``): its
spaces, which the sensors and controls are built from, are theirs."""


_RESET_RETURNS = ("obs", "info")
_STEP_RETURNS = ("obs", "reward", "terminated", "truncated", "info")


class _SingleEnvs(EpisodeBatch):
    """Generic: one environment per slot, made as ``STEPPED`` says."""

    def __init__(self, domain: GymDomain, n: int) -> None:
        super().__init__(domain, n)
        self.envs = [domain.make_env(**STEPPED) for _ in range(n)]
        self.obs: np.ndarray | None = None
        self.shape = tuple(domain.observation_space.shape or ())

    def _call(self, i: int, what: str, fn, *args, **kwargs):
        """``fn(...)`` of slot ``i``'s environment; what it raises is named as the
        environment's, with the episode and step (one line, exit status 1)."""
        try:
            return fn(*args, **kwargs)
        except SamuelError:
            raise
        except Exception as e:  # noqa: BLE001 - the user's environment, in one line
            from samuel.errors import one_line

            raise EvaluationError(f"{self._where(i)}: the environment's {what} raised "
                                  f"{one_line(e)}") from e

    def _returned(self, i: int, what: str, got, names: tuple[str, ...]) -> tuple:
        """What ``reset``/``step`` returned, checked to be the tuple Gymnasium's API
        gives (``names``): a 4-tuple step (the old gym API) would not unpack here."""
        api = f"Gymnasium's API ({', '.join(names)})"
        if not isinstance(got, tuple):
            raise DomainError(f"{self._where(i)}: the environment's {what} returned a "
                              f"{type(got).__name__}, not the tuple of {api}")
        if len(got) != len(names):
            raise DomainError(f"{self._where(i)}: the environment's {what} returned "
                              f"{len(got)} values, not the {len(names)} of {api}")
        return got

    def _reward(self, i: int, r) -> float:
        try:
            return float(r)
        except (TypeError, ValueError):
            raise DomainError(f"{self._where(i)}: the environment's reward is {r!r}, not a "
                              f"number") from None

    def _observation(self, i: int, o) -> np.ndarray:
        o = np.asarray(o)
        if o.shape != self.shape:  # it would be misread (or fail to broadcast) further on
            raise DomainError(f"{self._where(i)}: the environment's observation has shape "
                              f"{o.shape}, not its observation space's {self.shape}")
        return o

    def reset(self, seeds: np.ndarray) -> np.ndarray:
        self.m = m = len(seeds)
        self.t = 0
        self.returns[:] = 0.0
        self.seeds[:m] = seeds
        self.resetting = True
        try:
            obs = [self._observation(i, self._returned(
                i, "reset", self._call(i, "reset", self.envs[i].reset, seed=int(seeds[i])),
                _RESET_RETURNS)[0]) for i in range(m)]
        finally:
            self.resetting = False
        self.obs = np.stack(obs)
        return self.domain.readings(self.obs)

    def step(self, choice: np.ndarray, alive: np.ndarray, train: bool):
        assert self.obs is not None
        m = self.m
        actions = self.domain.env_actions(choice[:m])
        reward = np.zeros(m)
        term = np.zeros(m, dtype=bool)
        trunc = np.zeros(m, dtype=bool)
        discrete = self.domain._action_kind == "discrete"
        for i in np.flatnonzero(alive[:m]):
            a = int(actions[i]) if discrete else actions[i]
            o, r, te, tr, _ = self._returned(i, "step", self._call(i, "step",
                                                                   self.envs[i].step, a),
                                             _STEP_RETURNS)
            self.obs[i] = self._observation(i, o)
            reward[i] = self._reward(i, r)
            term[i], trunc[i] = bool(te), bool(tr)
        return self._finish(self.obs, reward, term, trunc, alive, train)

    def close(self) -> None:
        for env in self.envs:
            env.close()


class _CartPoleVector(EpisodeBatch):
    """CartPole through ``make_vec(..., vectorization_mode="vector_entry_point")``.

    Each slot starts from the state a single CartPole reaches with ``reset(seed=s)``, so
    an episode depends on its seed only. The vector env's NEXT_STEP autoreset only
    touches rows whose episode has ended, which are ignored from then on.
    """

    def __init__(self, domain: GymDomain, n: int) -> None:
        super().__init__(domain, n)
        gym = _gym()
        kw = domain.env_kwargs()
        kw.pop("max_episode_steps", None)  # in domain.max_steps already; the limit below
        self.vec = gym.make_vec(domain.env_id, num_envs=n,
                                vectorization_mode="vector_entry_point",
                                max_episode_steps=domain.max_steps + 1, **kw)
        self.single = domain.make_env().unwrapped
        self.vec.reset(seed=0)

    def reset(self, seeds: np.ndarray) -> np.ndarray:
        self.m = m = len(seeds)
        self.t = 0
        self.returns[:] = 0.0
        self.seeds[:m] = seeds
        u = self.vec.unwrapped
        for i in range(m):
            self.single.reset(seed=int(seeds[i]))
            u.state[:, i] = self.single.state
        u.state[:, m:] = u.state[:, :1]
        u.steps[:] = 0
        u.prev_done[:] = False
        u.steps_beyond_terminated = None
        return self.domain.readings(u.state.T[:m].astype(np.float32))

    def step(self, choice: np.ndarray, alive: np.ndarray, train: bool):
        actions = np.zeros(self.n, dtype=np.int64)
        actions[: self.m] = self.domain.env_actions(choice[: self.m])
        obs, reward, term, trunc, _ = self.vec.step(actions)
        return self._finish(obs, reward, term, trunc, alive, train)

    def close(self) -> None:
        self.vec.close()
        self.single.close()


__all__ = ["GymDomain", "TABLE", "EpisodeBatch", "load_spec", "make_gym_domain", "PREFIX"]
