"""SAMUEL's own domains as Gymnasium environments: ``gymnasium.make("samuel/AUV-v0")``.

Importing this module registers ``samuel/Reach-v0`` (the built-in ``reach``) and, for
each of ``auv``, ``evasion``, ``dogfight``, ``tracking`` found in
``samuel.domains.REGISTRY`` at import time, ``samuel/AUV-v0``, ``samuel/Evasion-v0``,
``samuel/Dogfight-v0``, ``samuel/Tracking-v0`` (``ENV_IDS``). Without the import,
``gymnasium.make("samuel.domains.gym_env:samuel/AUV-v0")`` imports it for you. Domain
options are keyword arguments: ``gymnasium.make("samuel/AUV-v0", mines=50, drift=7)``.
``SamuelEnv(domain)`` wraps any compiled ``Domain`` (an instance or a registered name).

Observations
    A ``Dict`` keyed by sensor name, in the domain's sensor order (an insertion-ordered
    Dict, not sorted), one entry per sensor:

    - linear and cyclic sensors: ``Box(lo, hi, shape=(1,), float32)`` holding the sensor's
      *value* (``sensor.values[reading]``, e.g. a range of 1200.0, a bearing of 12.0).
      A linear sensor with a "nothing sensed" value (sonar) reports it as
      ``NONE = max + step`` (its largest grid value plus the last grid step; see
      ``none_reading``), and its Box goes up to that value;
    - structured sensors: ``Discrete(n_nodes)`` holding the node index of the reading
      (``sensor.nodes[i]`` names it; readings are leaves);
    - pattern sensors: ``MultiBinary(length)``, the bits as written in a plan (leftmost
      character, the most significant bit, first).

    Read back (``obs_to_readings``, what ``samuel.Policy`` does with such a Dict), a
    number reads as the nearest of the sensor's values; on a linear sensor ``inf`` reads
    "nothing sensed" (without one, the last value) and ``-inf`` the first value. NaN, or
    anything but numbers (the string ``"INF"``), is refused with a ``ValueError``.

    Flattened order (``flatten``, ``flat_names``): the sensors in domain order, one float
    per linear, cyclic or structured sensor (the value, or the node index), ``length``
    floats per pattern sensor (its bits). ``gymnasium.spaces.flatten`` also follows
    domain order but one-hot encodes the Discrete entries.

Actions
    ``MultiDiscrete([n_settings of each control])``: one setting index per control, in the
    domain's control order (``domain.controls[c].settings[index]`` is the setting).

Rewards, episode end
    0 at every step but the last, which gets the critic's payoff. ``terminated`` for every
    end of the domain's own, its TIMEOUT too (the AUV out of fuel, a dogfight's draw,
    tracking's lost prey): the time is one of the sensors and the critic pays for the
    end, so it is part of the task, not a cut-off. ``truncated`` only where the runner's
    own cap of ``max_steps`` decisions ends an episode the domain has not ended (status
    ``timeout``; the domains here end theirs first). ``info`` holds ``status`` (name),
    ``payoff``, ``steps`` and ``seed_word`` (the episode's seed word, a ``numpy.uint64``:
    a vector environment stacks it into a uint64 array, where a Python int of 2**63 or
    more would overflow); after the episode has ended, ``step`` raises until
    ``reset``, as after a ``reset`` that raised (``reset(options=...)`` is refused):
    "call reset()". (Until 2026-12-25 every TIMEOUT was ``truncated``.)

Registration
    With ``disable_env_checker=True``: ``gymnasium.make`` adds no ``PassiveEnvChecker``
    (``OrderEnforcing<SamuelEnv>``). Once its first ``reset`` had raised, that wrapper
    failed every later ``step`` with a ``TypeError`` of its own (it compares the first
    step's data with the first reset's, which it never got), whatever the environment
    did; ``gymnasium.make(ID, disable_env_checker=False)`` still adds it. The environments
    pass ``gymnasium.utils.env_checker.check_env`` (the tests run it).

Randomness
    ``reset(seed=s)`` starts the episode whose xoshiro state is
    ``samuel.cps.rng.episode_states([s])``, the state ``samuel.cps.evaluate.evaluate``
    gives an episode with seed word s; ``reset()`` without a seed draws the next seed word
    from the env's ``np_random``. Two environments reset with the same seed roll out
    identically under the same actions. (The compiled kernel draws its decisions' tie
    breaks from the same stream; with a ``samuel.Policy`` outside, they come from the
    policy's generator, so episodes agree in distribution, and draw for draw when the
    plan never needs a random tie-break.)

Rendering
    ``render_mode="rgb_array"``: the episode so far, drawn by the domain's scene as
    ``samuel render`` draws it (``samuel.viz.render.picture``; a domain of one's own
    without a scene: its readings and settings over the episode); a domain with
    ``render_rgb(params, state, readings)`` draws itself. ``bar_chart`` is a generic
    picture made with numpy alone: one bar per sensor, its height the reading's position
    among the sensor's values (pattern sensors: a row of bit squares), and a progress bar
    of the decisions taken below (until 2026-12-25 it was what ``render`` returned).
"""

from __future__ import annotations

import importlib
import math
from collections import OrderedDict
from functools import lru_cache
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from samuel import domains
from samuel.cps.rng import episode_states
from samuel.cps.trace import RUNNING, STATUS_NAMES, TIMEOUT
from samuel.domains.base import Domain
from samuel.lang.sensors import CyclicSensor, LinearSensor, PatternSensor, StructuredSensor

ENV_IDS: dict[str, str] = {
    "reach": "samuel/Reach-v0",
    "auv": "samuel/AUV-v0",
    "evasion": "samuel/Evasion-v0",
    "dogfight": "samuel/Dogfight-v0",
    "tracking": "samuel/Tracking-v0",
}
"""Domain name -> Gymnasium id (registered for the names present in the registry)."""

_NUMERIC = "biuf"
"""numpy dtype kinds an observation entry may hold: bool, int, uint, float."""


def none_reading(sensor: LinearSensor) -> float:
    """The observation value of a linear sensor's "nothing sensed" reading: max + step."""
    vals = sensor.values
    step = (vals[-1] - vals[-2]) if len(vals) > 1 else 1
    return float(vals[-1] + step)


@lru_cache(maxsize=1024)
def _value_table(sensor) -> np.ndarray:
    """The observation values of a linear or cyclic sensor, by reading (read-only: cached,
    sensors are frozen)."""
    vals = [float(v) for v in sensor.values]
    if isinstance(sensor, LinearSensor) and sensor.none_value:
        vals.append(none_reading(sensor))
    table = np.asarray(vals, dtype=np.float64)
    table.flags.writeable = False
    return table


@lru_cache(maxsize=1024)
def _period(sensor: CyclicSensor) -> float:
    """The circumference of a cyclic sensor's values (0: a single value, nothing wraps)."""
    table = _value_table(sensor)
    return float((table[-1] - table[0]) + (table[-1] - table[-2])) if len(table) > 1 else 0.0


def _shown(v: Any) -> str:
    """An observation entry as an error message shows it: ``nan``, ``'INF'``, ``[1, 0]``."""
    if isinstance(v, (np.ndarray, np.generic)):
        v = v.item() if v.size == 1 else v.tolist()
    return repr(v)


def _number(s, v: Any) -> float:
    """The one number the entry of a linear, cyclic or structured sensor holds."""
    a = np.asarray(v)
    if a.dtype.kind not in _NUMERIC:
        raise ValueError(f"sensor {s.name} reads a number, got {_shown(v)}")
    if a.size != 1:
        raise ValueError(f"sensor {s.name} reads 1 number, got {a.size}: {_shown(v)}")
    return float(a.item())


def observation_space(domain: Domain) -> spaces.Dict:
    """The Dict observation space of a domain (see the module docstring)."""
    out: OrderedDict[str, spaces.Space] = OrderedDict()
    for s in domain.sensors:
        if isinstance(s, (LinearSensor, CyclicSensor)):
            vals = _value_table(s)
            out[s.name] = spaces.Box(np.float32(vals.min()), np.float32(vals.max()),
                                     shape=(1,), dtype=np.float32)
        elif isinstance(s, StructuredSensor):
            out[s.name] = spaces.Discrete(s.n_values)
        elif isinstance(s, PatternSensor):
            out[s.name] = spaces.MultiBinary(s.length)
        else:  # pragma: no cover - the four kinds are all there is
            raise TypeError(f"sensor {s.name}: unknown kind")
    return spaces.Dict(out)


def action_space(domain: Domain) -> spaces.MultiDiscrete:
    return spaces.MultiDiscrete([c.n_settings for c in domain.controls])


def readings_to_obs(domain: Domain, readings: np.ndarray) -> dict[str, Any]:
    """The Dict observation of sensor readings (value indices)."""
    obs: dict[str, Any] = OrderedDict()
    for s, x in zip(domain.sensors, readings, strict=True):
        x = int(x)
        if isinstance(s, (LinearSensor, CyclicSensor)):
            obs[s.name] = np.array([_value_table(s)[x]], dtype=np.float32)
        elif isinstance(s, StructuredSensor):
            obs[s.name] = np.int64(x)
        else:
            obs[s.name] = np.array([(x >> (s.length - 1 - i)) & 1 for i in range(s.length)],
                                   dtype=np.int8)
    return obs


def obs_to_readings(domain: Domain, obs: dict[str, Any]) -> np.ndarray:
    """Sensor readings (value indices, int64) of a Dict observation: the inverse of
    ``readings_to_obs``. A pattern sensor also reads its bits as text (``"1001"``, as
    plans and ``samuel trace`` write them), a structured sensor the name of a node. A
    number reads as the nearest of the sensor's values (cyclic sensors wrap;
    ``none_reading`` and above read "nothing sensed"). On a linear sensor ``inf`` reads as
    the last value ("nothing sensed" if the sensor has it), ``-inf`` as the first. NaN,
    ``inf`` on any other sensor, a non-number (the string ``"INF"``), a structured node
    index that is not a whole number, or the wrong count of numbers or bits raise one
    ``ValueError`` naming the sensor and the value."""
    out = np.empty(len(domain.sensors), dtype=np.int64)
    for i, s in enumerate(domain.sensors):
        if s.name not in obs:
            raise KeyError(f"observation has no sensor {s.name!r}")
        v = obs[s.name]
        if isinstance(s, (LinearSensor, CyclicSensor)):
            x = _number(s, v)
            table = _value_table(s)
            if not math.isfinite(x):  # the cheap check first; the rare cases below
                if x != x:
                    raise ValueError(f"sensor {s.name} reads a number, got {_shown(v)}")
                if isinstance(s, CyclicSensor):
                    raise ValueError(f"sensor {s.name} is cyclic: it reads a finite number, "
                                     f"got {_shown(v)}")
                out[i] = len(table) - 1 if x > 0 else 0
                continue
            if isinstance(s, CyclicSensor) and len(table) > 1:
                period = _period(s)
                x = table[0] + math.fmod(x - table[0], period)  # exact: 1e20 wraps too
                d = np.abs((table - x + 0.5 * period) % period - 0.5 * period)
            else:  # clipped first: beyond 1e19 every distance would round alike
                d = np.abs(table - min(max(x, table[0]), table[-1]))
            out[i] = int(d.argmin())
        elif isinstance(s, StructuredSensor):
            if isinstance(v, str):  # a node's name, as plans and samuel trace write it
                if v not in s.nodes:
                    raise ValueError(f"sensor {s.name} reads a node of its hierarchy "
                                     f"({', '.join(s.nodes)}), got {_shown(v)}")
                out[i] = s.index(v)
                continue
            x = _number(s, v)
            if not x.is_integer():  # NaN and inf are not either
                raise ValueError(f"sensor {s.name} reads a node index (a whole number), got "
                                 f"{_shown(v)}")
            out[i] = int(x)
        else:
            if isinstance(v, str):  # the plan language's and ``PatternSensor.text``'s form
                if len(v) != s.length or set(v) - {"0", "1"}:
                    raise ValueError(f"sensor {s.name} reads {s.length} bits (as text, "
                                     f"{s.length} of 0 and 1), got {_shown(v)}")
                out[i] = int(v, 2)
                continue
            bits = np.asarray(v).ravel()
            if len(bits) != s.length:
                raise ValueError(f"sensor {s.name} reads {s.length} bits, got {len(bits)}")
            if bits.dtype.kind not in _NUMERIC or not np.isfinite(bits).all():
                raise ValueError(f"sensor {s.name} reads {s.length} bits (numbers, nonzero "
                                 f"is 1), got {_shown(bits)}")
            out[i] = int(sum(int(b != 0) << (s.length - 1 - k) for k, b in enumerate(bits)))
    return out


def flat_names(domain: Domain) -> list[str]:
    """Names of the entries of ``flatten``: the sensor name, ``name[k]`` for bit k."""
    out = []
    for s in domain.sensors:
        if isinstance(s, PatternSensor):
            out += [f"{s.name}[{k}]" for k in range(s.length)]
        else:
            out.append(s.name)
    return out


def flatten(domain: Domain, obs: dict[str, Any]) -> np.ndarray:
    """A Dict observation as one float32 vector in the order of ``flat_names``."""
    parts = [np.asarray(obs[s.name], dtype=np.float32).ravel() for s in domain.sensors]
    return np.concatenate(parts) if parts else np.zeros(0, dtype=np.float32)


def _world(domain: Domain):
    mod = importlib.import_module(domain.world_module)
    return mod.world_reset, mod.world_sense, mod.world_step, mod.world_payoff


class SamuelEnv(gymnasium.Env):
    """A compiled SAMUEL domain as a Gymnasium environment (see the module docstring).

    ``domain``: a ``Domain`` instance or a registered name; ``options``: the domain's
    options (only with a name).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, domain: str | Domain = "reach", render_mode: str | None = None,
                 **options: Any) -> None:
        if isinstance(domain, str):
            domain = domains.make(domain, **options)
        elif options:
            raise TypeError("options go with a domain name, not a Domain instance")
        if getattr(domain, "episode_loop", "compiled") != "compiled":
            raise TypeError(f"domain {domain.name} has no compiled world model")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, "
                             f"got {render_mode!r}")
        self.domain = domain
        self.render_mode = render_mode
        self.observation_space = observation_space(domain)
        self.action_space = action_space(domain)
        self._reset, self._sense, self._step, self._payoff = _world(domain)
        self._params = domain.params()
        self._state = np.zeros(domain.state_size, dtype=np.float64)
        self._readings = np.zeros(len(domain.sensors), dtype=np.int64)
        self._rng: np.ndarray | None = None
        self._t = 0
        self._status = RUNNING
        self._done = True
        self.seed_word: int | None = None
        self._frame_size: tuple[float, float] | None = None

    def _obs(self) -> dict[str, Any]:
        return readings_to_obs(self.domain, self._readings)

    def _info(self, payoff: float | None = None) -> dict[str, Any]:
        info: dict[str, Any] = {"status": STATUS_NAMES[self._status], "steps": self._t,
                                "seed_word": None if self.seed_word is None
                                else np.uint64(self.seed_word)}
        if payoff is not None:
            info["payoff"] = payoff
        return info

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self._done = True  # a reset that raises leaves no episode to step on with
        if options:  # they would be dropped without a word
            raise ValueError(f"reset takes no options (got {sorted(options)}): a domain's "
                             f"options go to gymnasium.make(ID, KEY=VALUE), and hold for "
                             f"every episode")
        super().reset(seed=seed)
        if seed is not None:
            word = int(seed) % (1 << 64)
        else:
            word = int(self.np_random.integers(0, 1 << 64, dtype=np.uint64))
        self.seed_word = word
        self._rng = episode_states(np.array([word], dtype=np.uint64))[0].copy()
        self._state[:] = 0.0
        self._reset(self._params, self._state, self._rng)
        self._sense(self._params, self._state, self._rng, self._readings)
        self._t = 0
        self._status = RUNNING
        self._done = False
        self._payoff_now = 0.0
        self._frame_size: tuple[float, float] | None = None
        if self.render_mode is not None:  # the episode so far, for render's picture
            self._states = [self._state.copy()]
            self._seen = [self._readings.copy()]
            self._actions: list[np.ndarray] = []
        return self._obs(), self._info()

    def step(self, action):
        if self._done or self._rng is None:
            raise RuntimeError("the episode has ended (or never started, or its reset raised): "
                               "call reset()")
        a = np.asarray(action, dtype=np.int64).reshape(-1)
        n = self.action_space.nvec
        if a.shape != n.shape or (a < 0).any() or (a >= n).any():
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        st = int(self._step(self._params, self._state, a.copy(), self._rng))
        self._t += 1
        if self.render_mode is not None:
            self._actions.append(a.copy())
            self._states.append(self._state.copy())
        capped = st == RUNNING and self._t >= self.domain.max_steps
        if capped:
            st = TIMEOUT
        self._status = st
        if st == RUNNING:
            self._sense(self._params, self._state, self._rng, self._readings)
            if self.render_mode is not None:
                self._seen.append(self._readings.copy())
            return self._obs(), 0.0, False, False, self._info()
        self._done = True
        payoff = float(self._payoff(self._params, self._state, st))
        self._payoff_now = payoff
        # the final observation: what the sensors read in the final state
        self._sense(self._params, self._state, self._rng.copy(), self._readings)
        if self.render_mode is not None:
            self._seen.append(self._readings.copy())
        return self._obs(), payoff, not capped, capped, self._info(payoff)

    @property
    def readings(self) -> np.ndarray:
        """The current sensor readings (value indices)."""
        return self._readings.copy()

    def render(self):
        """The episode so far as ``samuel render`` draws it (the domain's scene: the AUV's
        mine field, the planes' tracks, ...), as a uint8 RGB array; a domain with
        ``render_rgb(params, state, readings)`` draws itself."""
        if self.render_mode != "rgb_array":
            return None
        draw = getattr(self.domain, "render_rgb", None)
        if draw is not None:
            return draw(self._params, self._state, self._readings)
        if self._rng is None:  # before the first reset: nothing has happened yet
            return bar_chart(self.domain, self._readings, 0.0)
        from samuel.viz.render import GIF_DPI, Episode, picture

        controls = len(self.domain.controls)
        ep = Episode(self.domain, self._params, np.array(self._states),
                     np.array(self._seen), np.array(self._actions, dtype=np.int64).reshape(
                         len(self._actions), controls),
                     self._status, self._payoff_now, int(self.seed_word or 0), -1)
        frame = picture(ep, size=self._frame_size)
        if self._frame_size is None:  # the episode's first picture sets every frame's size
            self._frame_size = (frame.shape[1] / GIF_DPI, frame.shape[0] / GIF_DPI)
        return frame

    def close(self) -> None:
        pass


def bar_chart(domain: Domain, readings: np.ndarray, progress: float = 0.0,
              height: int = 120, bar: int = 24, gap: int = 8) -> np.ndarray:
    """A generic uint8 RGB picture of sensor readings (see the module docstring)."""
    n = max(len(domain.sensors), 1)
    width = gap + n * (bar + gap)
    img = np.full((height + 16, width, 3), 255, dtype=np.uint8)
    top, bottom = 6, height - 4
    colours = {"linear": (52, 101, 164), "cyclic": (78, 154, 6), "structured": (204, 0, 0),
               "pattern": (117, 80, 123)}
    for i, s in enumerate(domain.sensors):
        x0 = gap + i * (bar + gap)
        img[top:bottom, x0:x0 + bar] = (230, 230, 230)
        colour = colours.get(s.kind, (0, 0, 0))
        r = int(readings[i])
        if isinstance(s, PatternSensor):
            cell = max((bottom - top) // max(s.length, 1), 1)
            for k in range(s.length):
                if (r >> (s.length - 1 - k)) & 1:
                    y0 = top + k * cell
                    img[y0:y0 + cell - 1, x0:x0 + bar] = colour
            continue
        frac = (r + 1) / max(s.n_values, 1)
        h = int(round(frac * (bottom - top)))
        img[bottom - h:bottom, x0:x0 + bar] = colour
    p = int(round(min(max(progress, 0.0), 1.0) * (width - 2 * gap)))
    img[height + 4:height + 12, gap:width - gap] = (220, 220, 220)
    img[height + 4:height + 12, gap:gap + p] = (40, 40, 40)
    return img


def register_envs() -> list[str]:
    """Register the ids of ``ENV_IDS`` for the domains in the registry; returns them."""
    done = []
    for name, env_id in ENV_IDS.items():
        if name not in domains.REGISTRY:
            continue
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="samuel.domains.gym_env:SamuelEnv",
                               kwargs={"domain": name}, disable_env_checker=True)
        done.append(env_id)
    return done


REGISTERED = register_envs()
"""The ids registered when this module was imported."""

__all__ = ["ENV_IDS", "REGISTERED", "SamuelEnv", "action_space", "bar_chart", "flat_names",
           "flatten", "none_reading", "obs_to_readings", "observation_space",
           "readings_to_obs", "register_envs"]
