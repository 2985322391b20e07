"""The Domain protocol: sensors, controls, a batched compiled world model and its critic.

A domain's world model is four numba ``njit`` functions with fixed names in one module
(``Domain.world_module``); the CPS kernel is built around them (``samuel.cps.runner``):

- ``world_reset(params, state, rng)``: random initial conditions into ``state``;
- ``world_sense(params, state, rng, readings)``: sensor readings (value indices, noise
  included) into ``readings``, one per sensor in ``Domain.sensors`` order;
- ``world_step(params, state, action, rng) -> status``: apply one setting index per control
  and advance; returns RUNNING (0), SUCCESS (1), FAILURE (2) or TIMEOUT (3);
- ``world_payoff(params, state, status) -> float``: the critic, at episode end.

``params`` is a float64 array made from the domain options, ``state`` a float64 array of
``state_size``, ``rng`` a ``samuel.cps.rng`` state. Nothing else crosses the boundary, so
no Python object is touched per step.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from samuel.errors import DomainError, did_you_mean, number_text
from samuel.lang.sensors import Control, Sensor


@dataclass(frozen=True)
class Option:
    """A domain option (``--set KEY=VALUE``): its type, default, bounds and meaning.

    ``lo`` and ``hi`` are inclusive, None for no bound; ``above`` makes ``lo`` itself
    refused (a distance or speed that must be more than 0)."""

    default: int | float
    help: str
    lo: float | None = None
    hi: float | None = None
    above: bool = False

    def bounds_text(self) -> str:
        """The accepted values as a message says them: ``5 .. 25``, ``above 0, up to
        20000``, ``at most 3``, ``only 1``; "" for none."""
        lo = None if self.lo is None else number_text(self.lo)
        hi = None if self.hi is None else number_text(self.hi)
        if lo is None:
            return "" if hi is None else f"at most {hi}"
        if self.above:
            return f"above {lo}" + ("" if hi is None else f", up to {hi}")
        if hi is None:
            return f"at least {lo}"
        return f"only {lo}" if lo == hi else f"{lo} .. {hi}"

    def accepted(self) -> str:
        """What the option takes, in words: ``a whole number in 5 .. 25``."""
        whole = type(self.default) is int
        bounds = self.bounds_text()
        if not bounds:
            return "a whole number" if whole else "a finite number"
        kind = "a whole number" if whole else "a number"
        return f"{kind} {bounds}" if bounds[0].isalpha() else f"{kind} in {bounds}"

    def parse(self, key: str, raw: object) -> int | float:
        kind = type(self.default)
        if isinstance(raw, str) and "_" in raw and kind in (int, float):
            # int() and float() take Python's digit separators: 1_0 is 10, but on a
            # command line it is a slip (10? 1.0?), so it is said rather than guessed
            raise DomainError(f"option {key}: {raw!r} is not a number (write it without _): "
                              f"{key} takes {self.accepted()}")
        try:
            if isinstance(raw, str) and kind is int:
                digits = raw.strip().lstrip("-")
                if digits.isdigit():
                    if len(digits) > 18:  # far out of any option's range
                        raise OverflowError
                    value = int(raw)
                else:  # "9.0" is 9, as TOML's 9.0 is
                    number = float(raw)
                    if not number.is_integer():  # 9.5, inf, nan
                        raise TypeError
                    value = int(number)
            elif isinstance(raw, str):
                value = kind(raw)
            elif isinstance(raw, bool):
                raise TypeError
            else:
                value = kind(raw)
                if kind is int and value != raw:
                    raise TypeError
        except OverflowError:  # 400 digits
            raise DomainError(f"option {key}={str(raw)[:24]}... is out of range: {key} takes "
                              f"{self.accepted()}") from None
        except (TypeError, ValueError):
            what = "a whole number" if kind is int else "a number"
            raise DomainError(f"option {key}: expected {what}, got {raw!r}: {key} "
                              f"takes {self.accepted()}") from None
        if not math.isfinite(value):
            raise DomainError(f"option {key}: expected a finite number, got {raw!r}: {key} "
                              f"takes {self.accepted()}")
        if self.lo is not None and (value <= self.lo if self.above else value < self.lo) \
                or self.hi is not None and value > self.hi:
            raise DomainError(f"option {key}={number_text(value)} is out of range: {key} takes "
                              f"{self.accepted()}")
        return value


class Domain:
    """Base of every domain: subclasses set the class attributes and ``params``."""

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    OPTIONS: ClassVar[dict[str, Option]] = {}
    ORDERED: ClassVar[tuple[tuple[str, str], ...]] = ()
    """Pairs of options ``(low, high)`` whose first must not exceed the second (the ends
    of a range a value is drawn from; equal ends give one fixed value)."""
    world_module: ClassVar[str] = ""
    payoff_range: ClassVar[tuple[float, float]] = (0.0, 1.0)
    success_label: ClassVar[str] = "success"
    failure_label: ClassVar[str] = "failure"
    timeout_label: ClassVar[str] = "timeout"
    """How an episode ended, in the domain's words (``outcome``): pictures, ``samuel
    trace`` and ``samuel render`` say them."""
    initial_plan: ClassVar[str | None] = None
    """File name under ``samuel/plans`` of the domain's shipped initial rules, if any."""
    learn_defaults: ClassVar[dict[str, Any]] = {}
    """Learning settings this domain learns better with than ``LearnSettings``' defaults
    (``LearnSettings.for_domain``; given settings override them)."""
    SENSOR_MEANINGS: ClassVar[dict[str, str]] = {}
    """What each sensor's readings mean, one line each, by sensor name: the sign, unit and
    bin conventions a plan writer needs (``samuel domains NAME`` prints them)."""
    CONTROL_MEANINGS: ClassVar[dict[str, str]] = {}
    """What each control's settings do, one line each, by control name (a control may
    share a sensor's name: the AUV's ``speed``)."""

    source_digest: str = ""
    """A digest of the files besides its options the domain was set up from (a gym
    domain's sensor spec), or "": a checkpoint keeps it, so that ``--resume`` notices a
    file changed since the run started instead of reading old plans with new sensors."""

    sensors: tuple[Sensor, ...]
    controls: tuple[Control, ...]
    max_steps: int
    state_size: int

    def __init__(self, **options: Any) -> None:
        self.options = self.resolve(options)
        self.setup()

    @classmethod
    def resolve(cls, options: dict[str, Any]) -> dict[str, int | float]:
        """Defaults overridden by ``options``; an unknown key or bad value raises DomainError."""
        out = {k: o.default for k, o in cls.OPTIONS.items()}
        for key, raw in options.items():
            if key not in cls.OPTIONS:
                hint = did_you_mean(key, list(cls.OPTIONS))
                if key == "sensors" and not hint:  # --sensors FILE is --set sensors=FILE
                    hint = " (--sensors FILE is for gym: domains and domains that read a " \
                           "sensor spec)"
                known = ", ".join(cls.OPTIONS) or "none"
                raise DomainError(f"domain {cls.name} has no option {key!r}{hint} "
                                  f"(options: {known})")
            out[key] = cls.OPTIONS[key].parse(key, raw)
        for lo, hi in cls.ORDERED:
            if out[lo] > out[hi]:
                raise DomainError(f"{cls.name}: {lo}={number_text(out[lo])} must not exceed "
                                  f"{hi}={number_text(out[hi])} (they are the ends of a range; "
                                  f"equal ends give one fixed value)")
        return out

    def setup(self) -> None:
        """Derive sensors, controls, sizes from ``self.options`` (subclasses override)."""

    def __reduce__(self):
        # one instance per (class, options) in an unpickling process: a worker that gets
        # the domain with every task sets it up once, and the operators' and compiler's
        # memos (keyed by the domain object) keep working across tasks
        return (_interned, (type(self), json.dumps(self.options, sort_keys=True)))

    def params(self) -> np.ndarray:
        """The float64 parameter vector the world model reads."""
        raise NotImplementedError

    def initial_plan_path(self) -> Path | None:
        if self.initial_plan is None:
            return None
        return Path(__file__).resolve().parent.parent / "plans" / self.initial_plan

    def initial_mean(self) -> float:
        """Starting mean payoff of new and seeded rules: mid-range of the payoff (SPEC 3)."""
        lo, hi = self.payoff_range
        return lo + 0.5 * (hi - lo)

    def sensor_meanings(self) -> dict[str, str]:
        """One line per sensor saying what its readings mean (``SENSOR_MEANINGS``; a
        domain whose bins its options set says them here; a sensor without one is
        missing)."""
        return dict(self.SENSOR_MEANINGS)

    def control_meanings(self) -> dict[str, str]:
        """One line per control saying what its settings do (``CONTROL_MEANINGS``)."""
        return dict(self.CONTROL_MEANINGS)

    def sensor_index(self, name: str) -> int:
        return [s.name for s in self.sensors].index(name)

    def control_index(self, name: str) -> int:
        return [c.name for c in self.controls].index(name)

    def outcome(self, status: int) -> str:
        """The end of an episode with world-model status ``status``, in the domain's words
        (``running`` for an episode under way)."""
        from samuel.cps.trace import FAILURE, STATUS_NAMES, SUCCESS, TIMEOUT

        words = {SUCCESS: self.success_label, FAILURE: self.failure_label,
                 TIMEOUT: self.timeout_label}
        return words.get(status, STATUS_NAMES.get(status, str(status)))

    def options_text(self) -> str:
        """The options that are not the defaults, `` (mines=50, drift=7)`` (empty if
        none): which world a picture or a replay shows."""
        return self.options_text_of(self.options)

    @classmethod
    def options_text_of(cls, options: dict[str, Any]) -> str:
        """``options_text`` of options as a run's settings.json holds them (keys beyond
        the defaults, a Gymnasium environment's ``env.*``, are shown as given)."""
        defaults = cls.resolve({})
        given = [f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                 for k, v in options.items() if k not in defaults or defaults[k] != v]
        return f" ({', '.join(given)})" if given else ""

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "summary": self.summary,
            "sensors": [(s.name, s.kind) for s in self.sensors],
            "controls": [(c.name, list(c.settings)) for c in self.controls],
            "options": {k: o.default for k, o in self.OPTIONS.items()},
        }


_INTERNED: dict[tuple[type, str], Domain] = {}


def _interned(cls: type[Domain], options: str) -> Domain:
    """Unpickle a domain: the process's one instance of ``cls`` with these options."""
    key = (cls, options)
    if key not in _INTERNED:
        _INTERNED[key] = cls(**json.loads(options))
    return _INTERNED[key]
