"""Sensors and controls: the four sensor kinds of the rule language (paper section 2.2.1).

A sensor reading is always a small integer, the *index* of a value: linear and cyclic
sensors index their value grid (a linear sensor with a "nothing sensed" value has it as the
last index), structured sensors index their nodes, pattern sensors read the bit string as
an integer (leftmost character = most significant bit). Conditions compile to the set of
indices they admit, so one decision kernel serves every sensor kind.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import numpy as np

Number = int | float
Value = int | float | str

INF = "INF"
"""Upper bound of a linear range that admits the sensor's "nothing sensed" value."""


def grid(lo: Number, hi: Number, step: Number) -> tuple[Number, ...]:
    """The values lo, lo+step, ..., hi; integers stay integers."""
    n = int(round((hi - lo) / step)) + 1
    values = [lo + i * step for i in range(n)]
    if all(isinstance(v, int) for v in (lo, hi, step)):
        return tuple(int(v) for v in values)
    return tuple(round(float(v), 10) for v in values)


def _value_text(value: Value) -> str:
    return value if isinstance(value, str) else repr(value)


@dataclass(frozen=True)
class LinearSensor:
    """Linearly ordered numeric values; a condition is a range ``[lo .. hi]``.

    ``none_value`` (for example sonar's "nothing sensed") is an extra value above the grid,
    written ``INF`` as an upper bound (SPEC section 1).
    """

    name: str
    values: tuple[Number, ...]
    none_value: bool = False
    kind: str = field(default="linear", init=False)

    def __post_init__(self) -> None:
        if len(self.values) < 1 or list(self.values) != sorted(set(self.values)):
            raise ValueError(f"sensor {self.name}: values must be strictly increasing")

    @property
    def n_values(self) -> int:
        return len(self.values) + (1 if self.none_value else 0)

    def value_names(self) -> tuple[Value, ...]:
        return tuple(self.values) + ((INF,) if self.none_value else ())

    def index(self, value: Value) -> int:
        """Index of a legal bound; raises KeyError for an illegal one."""
        if value == INF:
            if self.none_value:
                return len(self.values)
            raise KeyError(value)
        if isinstance(value, str):
            raise KeyError(value)
        for i, v in enumerate(self.values):
            if v == value:
                return i
        raise KeyError(value)

    def value(self, index: int) -> Value:
        return self.value_names()[index]

    def bin(self, x: float) -> int:
        """Index of the grid value nearest to a raw measurement (clipped to the grid)."""
        arr = np.asarray(self.values, dtype=float)
        return int(np.abs(arr - x).argmin())


@dataclass(frozen=True)
class CyclicSensor:
    """Values on a circle (a clock bearing); any pair is a legal range and ``[11 .. 1]`` wraps."""

    name: str
    values: tuple[Number, ...]
    kind: str = field(default="cyclic", init=False)

    @property
    def n_values(self) -> int:
        return len(self.values)

    def value_names(self) -> tuple[Value, ...]:
        return tuple(self.values)

    def index(self, value: Value) -> int:
        if isinstance(value, str):
            raise KeyError(value)
        for i, v in enumerate(self.values):
            if v == value:
                return i
        raise KeyError(value)

    def value(self, index: int) -> Value:
        return self.values[index]


@dataclass(frozen=True)
class StructuredSensor:
    """Values are nodes of a hierarchy, a DAG: a node may have several parents.

    ``children`` maps each inner node to its children; every node appears as a key or as a
    child. A condition is a list of nodes and admits a reading that lies under one of them
    (a node lies under itself).
    """

    name: str
    children: tuple[tuple[str, tuple[str, ...]], ...]
    kind: str = field(default="structured", init=False)

    @staticmethod
    def of(name: str, hierarchy: dict[str, list[str] | tuple[str, ...]]) -> StructuredSensor:
        return StructuredSensor(name, tuple((k, tuple(v)) for k, v in hierarchy.items()))

    @cached_property
    def nodes(self) -> tuple[str, ...]:
        seen: dict[str, None] = {}
        for parent, kids in self.children:
            seen.setdefault(parent, None)
            for kid in kids:
                seen.setdefault(kid, None)
        return tuple(seen)

    @property
    def n_values(self) -> int:
        return len(self.nodes)

    def value_names(self) -> tuple[Value, ...]:
        return self.nodes

    def index(self, value: Value) -> int:
        if not isinstance(value, str):
            raise KeyError(value)
        return self._node_index[value]

    @cached_property
    def _node_index(self) -> dict[str, int]:
        return {n: i for i, n in enumerate(self.nodes)}

    def value(self, index: int) -> Value:
        return self.nodes[index]

    def leaves(self) -> tuple[str, ...]:
        inner = {p for p, _ in self.children}
        return tuple(n for n in self.nodes if n not in inner)

    @lru_cache(maxsize=4096)  # noqa: B019 - sensors are few, frozen and live for the run
    def parents(self, node: str) -> tuple[str, ...]:
        return tuple(p for p, kids in self.children if node in kids)

    def roots(self) -> tuple[str, ...]:
        return tuple(n for n in self.nodes if not self.parents(n))

    @lru_cache(maxsize=4096)  # noqa: B019
    def below(self, node: str) -> frozenset[str]:
        """The node and all its descendants."""
        kids = dict(self.children)
        out: set[str] = set()
        stack = [node]
        while stack:
            n = stack.pop()
            if n not in out:
                out.add(n)
                stack.extend(kids.get(n, ()))
        return frozenset(out)

    @lru_cache(maxsize=4096)  # noqa: B019
    def ancestors(self, node: str) -> frozenset[str]:
        """The node and everything above it."""
        out: set[str] = set()
        stack = [node]
        while stack:
            n = stack.pop()
            if n not in out:
                out.add(n)
                stack.extend(self.parents(n))
        return frozenset(out)

    def depth(self, node: str) -> int:
        """Length of the longest path from a root down to the node."""
        ps = self.parents(node)
        return 0 if not ps else 1 + max(self.depth(p) for p in ps)


@dataclass(frozen=True)
class PatternSensor:
    """Fixed-length strings over {0, 1}; a condition is a string over {0, 1, #}."""

    name: str
    length: int
    kind: str = field(default="pattern", init=False)

    def __post_init__(self) -> None:
        if not 1 <= self.length <= 62:
            raise ValueError(f"sensor {self.name}: pattern length must be 1..62")

    @property
    def n_values(self) -> int:
        return 1 << self.length

    def text(self, reading: int) -> str:
        return format(reading, f"0{self.length}b")


Sensor = LinearSensor | CyclicSensor | StructuredSensor | PatternSensor


@dataclass(frozen=True)
class Control:
    """A control variable with numeric or named settings (paper section 2.1.2)."""

    name: str
    settings: tuple[Value, ...]

    def __post_init__(self) -> None:
        if not 1 <= len(self.settings) <= 64:
            raise ValueError(f"control {self.name}: 1 to 64 settings")
        if len(set(self.settings)) != len(self.settings):
            raise ValueError(f"control {self.name}: settings must be distinct")

    @property
    def n_settings(self) -> int:
        return len(self.settings)

    @property
    def numeric(self) -> bool:
        return all(not isinstance(s, str) for s in self.settings)

    def index(self, value: Value) -> int:
        for i, s in enumerate(self.settings):
            if s == value and isinstance(s, str) == isinstance(value, str):
                return i
        raise KeyError(value)


def value_text(value: Value) -> str:
    """How a value is written in a plan file."""
    return _value_text(value)
