"""The rule language: sensors, controls, conditions, actions, rules, plans and plan files."""

from samuel.lang.rule import (
    ANY,
    Action,
    Any,
    Condition,
    ControlStats,
    Members,
    Pattern,
    Plan,
    Range,
    Rule,
)
from samuel.lang.sensors import (
    INF,
    Control,
    CyclicSensor,
    LinearSensor,
    PatternSensor,
    StructuredSensor,
)

_FILES = {"parse_plan": "parse", "load_plan": "parse", "format_plan": "format",
          "save_plan": "format", "format_rule": "format"}
"""Plan-file functions, imported on first use (the parser loads lark)."""


def __getattr__(name: str):
    if name in _FILES:
        from importlib import import_module

        return getattr(import_module(f"samuel.lang.{_FILES[name]}"), name)
    raise AttributeError(f"module 'samuel.lang' has no attribute {name!r}")


__all__ = [
    "ANY", "INF", "Action", "Any", "Condition", "Control", "ControlStats", "CyclicSensor",
    "LinearSensor", "Members", "Pattern", "PatternSensor", "Plan", "Range", "Rule",
    "StructuredSensor", "format_plan", "format_rule", "load_plan", "parse_plan", "save_plan",
]
