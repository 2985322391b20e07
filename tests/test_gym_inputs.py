"""What a gym domain makes of its inputs: a module-qualified id, undeclared success levels,
structured leaves, NaN observations, a failing ``gymnasium.make``."""

from __future__ import annotations

import pickle
import sys
import textwrap

import gymnasium
import numpy as np
import pytest

from samuel import domains
from samuel.cps.trace import SUCCESS, TIMEOUT
from samuel.errors import DomainError

WALK = textwrap.dedent('''
    import gymnasium as gym
    import numpy as np

    class Walk(gym.Env):
        observation_space = gym.spaces.Box(-10.0, 10.0, (1,), dtype=np.float64)
        action_space = gym.spaces.Discrete(2)

        def reset(self, seed=None, options=None):
            super().reset(seed=seed)
            self.x = 0.0
            return np.array([self.x]), {}

        def step(self, a):
            self.x += 1.0 if a == 1 else -1.0
            return np.array([self.x]), float(self.x >= 3), bool(self.x >= 3), False, {}

    gym.register("walktest/Walk-v0", entry_point=Walk, max_episode_steps=20)
''')


@pytest.fixture(scope="module")
def walk_module(tmp_path_factory):
    """A module on sys.path that registers ``walktest/Walk-v0`` when imported."""
    folder = tmp_path_factory.mktemp("envs")
    (folder / "walk_envs_test.py").write_text(WALK)
    sys.path.insert(0, str(folder))
    yield "walk_envs_test"
    sys.path.remove(str(folder))


class Bits(gymnasium.Env):
    """Three random bits, one action: a MultiBinary observation."""

    observation_space = gymnasium.spaces.MultiBinary(3)
    action_space = gymnasium.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.np_random.integers(0, 2, 3).astype(np.int8), {}

    def step(self, action):
        return self.np_random.integers(0, 2, 3).astype(np.int8), 0.0, False, False, {}


gymnasium.register("inputs-test/Bits-v0", entry_point=Bits, max_episode_steps=5)


def test_a_module_qualified_id_imports_its_module(walk_module) -> None:
    # as gymnasium.make("module:id") does: the import registers the environment
    d = domains.make(f"gym:{walk_module}:walktest/Walk-v0", return_lo=0, return_hi=1)
    assert d.name == f"gym:{walk_module}:walktest/Walk-v0" and d.max_steps == 20
    assert [c.settings for c in d.controls] == [(0, 1)]


def test_a_module_that_does_not_import_is_one_line() -> None:
    from samuel.errors import DomainImportError

    with pytest.raises(DomainImportError, match="cannot import module 'no_such_module_s30' "
                                                r"\(ModuleNotFoundError") as info:
        domains.make("gym:no_such_module_s30:x/Y-v0")
    # its own class (a DomainError still), which a Dask worker's reaches this process as
    back = pickle.loads(pickle.dumps(info.value))
    assert type(back) is DomainImportError and str(back) == str(info.value)
    assert isinstance(back, DomainError)
    with pytest.raises(DomainError, match="expected gym:MODULE:ENV_ID"):
        domains.make("gym::Y-v0")


def test_undeclared_success_is_the_top_of_the_return_range(walk_module) -> None:
    name = f"gym:{walk_module}:walktest/Walk-v0"
    d = domains.make(name, return_lo=0, return_hi=1)
    assert (d.success, d.train_success) == (1.0, 1.0)  # it was 0.0: every episode a success
    st = d.status(np.array([0.0, 1.0]), np.array([False, True]), train=False)
    assert list(st) == [TIMEOUT, SUCCESS]
    d = domains.make(name, return_lo=0, return_hi=1, success=0.5)
    assert (d.success, d.train_success) == (0.5, 0.5)  # training counts what tests count
    d = domains.make(name, return_lo=0, return_hi=1, train_success=0.25)
    assert (d.success, d.train_success) == (1.0, 0.25)


def test_declared_success_levels_stay() -> None:
    d = domains.make("gym:CartPole-v1")  # TABLE
    assert (d.success, d.train_success) == (475.0, 50.0)
    assert domains.make("gym:CartPole-v1", success=400).train_success == 50.0
    d = domains.make("gym:FrozenLake-v1", return_lo=0, return_hi=1)  # reward_threshold
    assert (d.success, d.train_success) == (0.7, 0.7)
    # the threshold declares success only: training follows a success given instead
    d = domains.make("gym:FrozenLake-v1", return_lo=0, return_hi=1, success=0.5)
    assert (d.success, d.train_success) == (0.5, 0.5)


def test_a_reward_threshold_of_zero_is_declared(walk_module) -> None:
    gymnasium.register("walktest/WalkZero-v0", entry_point=f"{walk_module}:Walk",
                       max_episode_steps=20, reward_threshold=0.0)
    d = domains.make("gym:walktest/WalkZero-v0", return_lo=-1, return_hi=1)
    assert (d.success, d.train_success) == (0.0, 0.0)


def _spec(tmp_path, sensor: str):
    path = tmp_path / "spec.toml"
    path.write_text("[payoff]\nlo = 0\nhi = 1\n\n[[sensor]]\nname = \"cell\"\n"
                    "kind = \"structured\"\n" + sensor)
    return path


def test_leaves_listed_twice_are_refused(tmp_path) -> None:
    spec = _spec(tmp_path, 'leaves = ["p", "p"]\n')
    with pytest.raises(DomainError, match="leaves must be distinct, 'p' is listed 2 times"):
        domains.make("gym:FrozenLake-v1", sensors=str(spec))


def test_the_leaves_message_names_each_mismatch(tmp_path) -> None:
    leaves = ", ".join(f'"c{k}"' for k in range(15))
    spec = _spec(tmp_path, f'leaves = [{leaves}, "q"]\n'
                           f'hierarchy = {{ any = [{leaves}, "r"] }}\n')
    with pytest.raises(DomainError) as e:
        domains.make("gym:FrozenLake-v1", sensors=str(spec))
    assert "leaf q is not in the hierarchy" in str(e.value)
    assert "the hierarchy's leaf r is not among leaves" in str(e.value)


def test_a_nan_observation_is_refused_by_sensor() -> None:
    d = domains.make("gym:CartPole-v1")
    with pytest.raises(DomainError, match=r"dimension 1 \(sensor cart_velocity\) is NaN"):
        d.readings(np.array([[0.0, np.nan, 0.0, 0.0]]))
    with pytest.raises(DomainError, match="sensor pole_velocity"):
        d.readings(np.array([[0.0] * 4, [0.0, 0.0, 0.0, np.nan]]))
    assert d.readings(np.array([[0.0, np.inf, 0.0, -np.inf]])).shape == (1, 4)


def test_a_nan_in_a_dimension_no_sensor_reads_is_left_alone(tmp_path) -> None:
    spec = tmp_path / "spec.toml"
    spec.write_text('[[sensor]]\nname = "angle"\nindex = 2\nvalues = [-0.1, 0.0, 0.1]\n')
    d = domains.make("gym:CartPole-v1", sensors=str(spec))
    assert d.readings(np.array([[np.nan, np.nan, 0.1, np.nan]])).tolist() == [[2]]


def test_a_nan_in_a_bit_pattern_names_the_pattern_sensor() -> None:
    d = domains.make("gym:inputs-test/Bits-v0", return_lo=0, return_hi=1)
    with pytest.raises(DomainError, match=r"dimension 2 \(sensor bits\) is NaN"):
        d.readings(np.array([[0.0, 1.0, np.nan]]))


def test_gymnasium_make_failing_names_the_error() -> None:
    with pytest.raises(DomainError, match=r"gymnasium.make failed: KeyError: '9x9'"):
        domains.make("gym:FrozenLake-v1", return_lo=0, return_hi=1, **{"env.map_name": "9x9"})


def test_a_worker_refuses_a_sensor_spec_edited_since_the_domain_was_set_up(tmp_path) -> None:
    import pickle

    from samuel.domains import gym_domain

    spec = tmp_path / "spec.toml"
    spec.write_text('[[sensor]]\nname = "angle"\nindex = 2\nvalues = [-0.1, 0.0, 0.1]\n')
    blob = pickle.dumps(domains.make("gym:CartPole-v1", sensors=str(spec)))
    gym_domain._REBUILT.clear()  # as in a fresh worker
    assert pickle.loads(blob).sensors[0].values == (-0.1, 0.0, 0.1)
    gym_domain._REBUILT.clear()
    spec.write_text('[[sensor]]\nname = "angle"\nindex = 2\nvalues = [-0.2, 0.0, 0.2]\n')
    with pytest.raises(DomainError, match="has changed since this run set up its domain"):
        pickle.loads(blob)


def _refused(match: str, **options) -> str:
    with pytest.raises(DomainError, match=match) as info:
        domains.make("gym:CartPole-v1", **options)
    return str(info.value)


def test_a_success_level_outside_the_return_range_is_refused(tmp_path) -> None:
    """success above return_hi no episode reaches; below return_lo an episode of payoff 0
    succeeds: refused, naming both values, however each was given."""
    said = _refused(r"success=600 is above return_hi=500", success=600)
    assert said.startswith("gym:CartPole-v1: success=600 is above return_hi=500, ")
    assert "give success at most 500, or raise return_hi" in said
    _refused(r"success=475 \(samuel's default for CartPole-v1\) is above return_hi=400",
             return_hi=400)
    _refused(r"success=-5 is below return_lo=0.*give success at least 0", success=-5)
    _refused(r"train_success=501 is above return_hi=500.*no training episode",
             train_success=501)
    with pytest.raises(DomainError, match=r"success=0.7 \(the environment's reward_threshold\) "
                                          r"is above return_hi=0.5"):
        domains.make("gym:FrozenLake-v1", return_lo=0, return_hi=0.5)
    spec = tmp_path / "spec.toml"  # the spec's [payoff] table, and options over it
    spec.write_text("[payoff]\nhi = 400\n")
    _refused(r"success=475 .* above return_hi=400", sensors=str(spec))
    assert domains.make("gym:CartPole-v1", sensors=str(spec), success=400).success == 400
    spec.write_text("[payoff]\nsuccess = 600\n")
    _refused(r"success=600 is above return_hi=500", sensors=str(spec))
    assert domains.make("gym:CartPole-v1", sensors=str(spec), return_hi=600).success == 600
    # the edges stay, and a training level below the range (every training episode of
    # some payoff a success) is left as it was
    d = domains.make("gym:CartPole-v1", success=500, train_success=-10)
    assert (d.success, d.train_success) == (500.0, -10.0)
    assert domains.make("gym:CartPole-v1", success=0).success == 0.0
    with pytest.raises(DomainError, match="return range is reversed"):  # said first
        domains.make("gym:CartPole-v1", return_lo=600)


def test_reading_a_plan_needs_no_success_level_in_a_stand_in_range() -> None:
    """make_to_read's stand-in range (0 .. 1) is below FrozenLake's threshold of 0.7 only
    in the domain it makes to read plans with, which never scores an episode."""
    d = domains.make_to_read("gym:Taxi-v4")  # reward_threshold 8
    assert (d.return_hi, d.success) == (1.0, 1.0)
    with pytest.raises(DomainError, match="success=8 .* above return_hi=1"):
        domains.make_to_read("gym:Taxi-v4", return_lo=0, return_hi=1)  # a range given


def test_the_missing_range_says_the_user_chooses_it() -> None:
    with pytest.raises(DomainError) as info:
        domains.make("gym:CliffWalking-v1")
    said = str(info.value)
    assert "declares no reward_threshold, so you must choose both" in said
    assert "500" not in said
    with pytest.raises(DomainError, match=r"\(its reward_threshold, a solved return, is 8\)"):
        domains.make("gym:Taxi-v4")
