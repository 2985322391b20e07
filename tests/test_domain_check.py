"""check_world: a domain of one's own that breaks the world-model protocol is one line
naming the breach, before the kernel runs it (the page's docking module, altered)."""

from __future__ import annotations

import importlib
import itertools
import re
from pathlib import Path

import pytest

from samuel.domains.check import check_world
from samuel.errors import DomainError

PAGE = Path(__file__).resolve().parents[1] / "docs" / "domains.md"
MODULE = re.findall(r"```python\n(.*?)```", PAGE.read_text(), re.S)[0]
_names = itertools.count()


def _domain(tmp_path, monkeypatch, *changes: tuple[str, str]):
    """The page's DockingDomain from a copy of its module with ``changes`` made."""
    text = MODULE
    for old, new in changes:
        assert old in text, old
        text = text.replace(old, new)
    name = f"dock_check_{next(_names)}"
    (tmp_path / f"{name}.py").write_text(text)
    monkeypatch.syspath_prepend(str(tmp_path))
    return importlib.import_module(name).DockingDomain()


def test_the_pages_module_passes(tmp_path, monkeypatch):
    check_world(_domain(tmp_path, monkeypatch))


def test_each_episode_starts_from_a_zeroed_state_as_in_the_kernel(tmp_path, monkeypatch):
    """A reset that leaves the time at the kernel's zero is legal: the check must not
    carry the last episode's state over."""
    domain = _domain(tmp_path, monkeypatch,
                     ("    state[S_TIME] = 0.0\n", ""),
                     ("readings[2] = min(int(state[S_TIME]), int(params[P_STEPS]))",
                      "readings[2] = int(state[S_TIME])"),
                     ('LinearSensor("time", grid(0, steps, 1))',
                      'LinearSensor("time", grid(0, steps - 1, 1))'))
    check_world(domain)


def test_a_plugin_domain_run_in_python_is_not_checked(monkeypatch):
    """A package's gym-backed domain has no compiled world model to check."""
    from samuel import domains
    from samuel.domains.gym_domain import GymDomain

    class MyCart(GymDomain.for_env("CartPole-v1")):
        name = "mycart"

    class Entry:
        value = "mycart:MyCart"

        def load(self):
            return MyCart

    monkeypatch.setattr(domains, "plugins", lambda: {"mycart": Entry()})
    assert domains.make("mycart").episode_loop != "compiled"


@pytest.mark.parametrize("changes, words", [
    ([("readings[0] = _index(seen, -20.0, 5.0, 25)", "readings[0] = 25")],
     "world_sense read 25 for sensor distance, which has 25 values (indices 0 .. 24"),
    ([("@njit(cache=True)\ndef world_sense", "def world_sense")],
     "world_sense is not compiled: the world functions must be numba @njit"),
    ([("    return RUNNING\n", "    return 7\n")], "world_step returned 7"),
    ([("        return TIMEOUT\n", "        return RUNNING\n")],
     "without ending: world_step must return TIMEOUT"),
    ([("        return 0.0\n", "        return -1.0\n"),
      ("    return 0.5 * max(0.0", "    return 2.0 + max(0.0")],
     "outside payoff_range 0 .. 1"),
    ([("    state[S_TIME] = 0.0\n", "    state[S_TIME] = undefined_name\n")],
     "its world model fails in world_reset (episode 0 of its check, at reset): "
     "TypingError: NameError: name 'undefined_name' is not defined"),
    ([("        self.state_size = 3\n", "        self.state_size = 2\n")],
     "world_reset indexes an array out of its bounds (episode 0 of its check, at reset; "
     "state holds state_size = 2 values, params 2, readings 3, action 1): IndexError"),
    ([('        return np.array([self.options["steps"], self.options["noise"]], '
       'dtype=np.float64)', '        return np.array([self.options["steps"]], '
                             'dtype=np.float64)')],
     "world_sense indexes an array out of its bounds (episode 0 of its check, decision "
     "0; state holds state_size = 3 values, params 1"),
    ([('        return np.array([self.options["steps"], self.options["noise"]], '
       'dtype=np.float64)', '        return [self.options["steps"], self.options["noise"]]')],
     "params() returned list, not a 1-D float64 numpy array"),
    ([("        self.state_size = 3\n", "")], "it has no state_size"),
    ([('LinearSensor("distance", DISTANCE)', 'LinearSensor("dock distance", DISTANCE)')],
     "sensor name 'dock distance' cannot be written in a plan file"),
    ([('LinearSensor("speed", SPEED)', 'LinearSensor("distance", SPEED)')],
     "two sensors are named 'distance'"),
    ([("    payoff_range = (0.0, 1.0)\n", "    payoff_range = (1.0, 0.0)\n")],
     "payoff_range (1, 0) must go from low to high"),
    ([("    return RUNNING\n", "    if state[S_TIME] < 5.0:\n        return RUNNING\n")],
     "world_step returned None, not a status: every path through it must return one "
     "(episode 0 of its check, decision 4)"),
    ([("    readings[2] = min(int(state[S_TIME]), int(params[P_STEPS]))",
       "    readings[2] = min(int(state[S_TIME]), len(object.__name__))")],
     "its world model fails in world_sense (episode 1 of its check, decision 0): "
     "TypingError: Untyped global name 'object'"),  # Python ran episode 0 as it is
])
def test_a_breach_of_the_protocol_is_one_line(tmp_path, monkeypatch, changes, words):
    domain = _domain(tmp_path, monkeypatch, *changes)
    with pytest.raises(DomainError) as info:
        check_world(domain)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("domain docking: ") and words in msg, msg


def test_a_compile_error_names_the_source_line(tmp_path, monkeypatch):
    code = "readings[2] = min(int(state[S_TIME]), len(object.__name__))"
    domain = _domain(tmp_path, monkeypatch, (
        "readings[2] = min(int(state[S_TIME]), int(params[P_STEPS]))", code))
    with pytest.raises(DomainError, match=r"\.py, line \d+: " + re.escape(code) + r"\)$"):
        check_world(domain)


def test_learning_stops_at_a_payoff_outside_the_payoff_range(tmp_path, monkeypatch):
    """A payoff that only good plans reach passes check_world's random walks; the run
    stops at the first one, before a checkpoint or plan holds statistics that would not
    read back."""
    from samuel.learn.loop import Learner, initial_population
    from samuel.learn.settings import LearnSettings

    d = _domain(tmp_path, monkeypatch)
    lo, hi = d.payoff_range
    d.payoff_range = (lo, lo + 0.5 * (hi - lo))  # successes (payoff hi) now lie beyond it
    s = LearnSettings(population=8, episodes=10, generations=30, seed=1, test_episodes=0)
    learner = Learner(d, s, initial_population(d, s))
    with pytest.raises(DomainError, match=r"payoff 1 is outside the domain's "
                                          r"payoff_range 0 \.\. 0\.5"):
        learner.run()


def test_learning_stops_at_a_nan_payoff(tmp_path, monkeypatch):
    """NaN is in no range: a payoff that only good plans reach as NaN stops the run
    (it filled log.csv with nan and left a checkpoint that would not load)."""
    from samuel.learn.loop import Learner, initial_population
    from samuel.learn.settings import LearnSettings

    d = _domain(tmp_path, monkeypatch, ("    if status == SUCCESS:\n        return 1.0\n",
                                        "    if status == SUCCESS:\n        return np.nan\n"))
    s = LearnSettings(population=8, episodes=10, generations=30, seed=1, test_episodes=0)
    with pytest.raises(DomainError, match=r"payoff nan is outside"):
        Learner(d, s, initial_population(d, s)).run()


def test_what_python_refuses_and_numba_computes_is_left_to_the_compiled_run(tmp_path,
                                                                             monkeypatch):
    """math.sqrt of a negative number raises in Python and is nan in numba: a world that
    clamps that nan away is fine compiled and must pass."""
    domain = _domain(tmp_path, monkeypatch, (
        "    state[S_TIME] += 1.0\n",
        "    state[S_TIME] += 1.0 + min(0.0, math.sqrt(-1e-17) if True else 0.0) * 0.0\n"),
        ("import numpy as np\n", "import math\n\nimport numpy as np\n"))
    check_world(domain)
