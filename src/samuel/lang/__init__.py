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

__all__ = [
    "ANY", "INF", "Action", "Any", "Condition", "Control", "ControlStats", "CyclicSensor",
    "LinearSensor", "Members", "Pattern", "PatternSensor", "Plan", "Range", "Rule",
    "StructuredSensor",
]
