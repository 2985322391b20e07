"""A Gymnasium environment as samuel steps it: its own wrappers stay (only
``gymnasium.make``'s TimeLimit and env checker go), and what it does wrong (a NaN reward,
an observation of the wrong shape, an exception) is one line naming the episode and step,
never a traceback."""

from __future__ import annotations

import os

import gymnasium
import numpy as np
import pytest
from gymnasium.envs.registration import WrapperSpec
from gymnasium.wrappers import FlattenObservation, RescaleAction, TransformReward

from samuel import domains
from samuel.cli import main
from samuel.cps.evaluate import evaluate
from samuel.cps.rng import episode_seeds
from samuel.domains.gym_domain import STEPPED
from samuel.errors import SamuelError
from samuel.lang.parse import parse_plan
from samuel.lang.rule import Plan

STEPS = 10


class Ones(gymnasium.Env):
    """Reward 1 a step; the reward is the action itself with ``echo`` (a Box action)."""

    observation_space = gymnasium.spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
    action_space = gymnasium.spaces.Discrete(2)

    def __init__(self, fault: str = "", echo: bool = False):
        self.fault = fault
        if echo:
            self.action_space = gymnasium.spaces.Box(-2.0, 2.0, (1,), dtype=np.float32)
        self.echo = echo

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2, dtype=np.float32), {}

    def step(self, action):
        self.t += 1
        obs = np.zeros(2, dtype=np.float32)
        reward = float(np.asarray(action).ravel()[0]) if self.echo else 1.0
        if self.t == 4:
            if self.fault == "nan":
                reward = float("nan")
            elif self.fault == "inf":
                reward = float("inf")
            elif self.fault == "shape":
                obs = np.zeros(3, dtype=np.float32)
            elif self.fault == "raise":
                raise RuntimeError("boom inside step")
            elif self.fault == "four":  # the old gym API: done, not terminated/truncated
                return obs, reward, False, {}
        return obs, reward, False, False, {}


class Unbounded(Ones):
    """A Box action without bounds: samuel cannot make its settings by itself."""

    def __init__(self):
        super().__init__()
        self.action_space = gymnasium.spaces.Box(-np.inf, np.inf, (1,), dtype=np.float32)


class Pair(gymnasium.Env):
    """A Dict observation, for FlattenObservation."""

    observation_space = gymnasium.spaces.Dict({
        "a": gymnasium.spaces.Box(-1.0, 1.0, (2,), dtype=np.float32),
        "b": gymnasium.spaces.Box(0.0, 1.0, (1,), dtype=np.float32)})
    action_space = gymnasium.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 1.0, False, False, {}


class BareReset(Ones):
    """A reset that returns the observation alone (the old gym API)."""

    def reset(self, *, seed=None, options=None):
        return super().reset(seed=seed)[0]


gymnasium.register("samuel-fault/bare-v0", entry_point=BareReset, max_episode_steps=STEPS)
for fault in ("nan", "inf", "shape", "raise", "four"):
    gymnasium.register(f"samuel-fault/{fault}-v0", entry_point=Ones, kwargs={"fault": fault},
                       max_episode_steps=STEPS)
gymnasium.register("samuel-wrapped/Reward10-v0", max_episode_steps=STEPS,
                   entry_point=lambda: TransformReward(Ones(), lambda r: 10.0 * r))
gymnasium.register("samuel-wrapped/Flat-v0", max_episode_steps=STEPS,
                   entry_point=lambda: FlattenObservation(Pair()))
gymnasium.register("samuel-wrapped/Rescaled-v0", max_episode_steps=STEPS,
                   entry_point=lambda: RescaleAction(Ones(echo=True), np.float32(-1.0),
                                                       np.float32(1.0)))
gymnasium.register("samuel-fault/Unbounded-v0", entry_point=Unbounded,
                   max_episode_steps=STEPS)
RANGE = {"return_lo": 0.0, "return_hi": 100.0}


def mean_return(domain, plan: Plan) -> float:
    seeds = episode_seeds(0, 0, 0, 3)[None]
    trace = evaluate(domain, [plan], seeds, learn=False, record=False)[0]
    return float(trace.mean_return())


def _chain(env) -> list[str]:
    names = []
    while env is not None:
        names.append(type(env).__name__)
        env = getattr(env, "env", None)
    return names


def test_gymnasium_makes_time_limit_goes_and_the_environments_wrappers_stay() -> None:
    env = domains.make("gym:samuel-wrapped/Reward10-v0", **RANGE).make_env(**STEPPED)
    assert _chain(env) == ["OrderEnforcing", "TransformReward", "Ones"]
    # a registration's additional wrappers go outside make's TimeLimit: they stay, and
    # the TimeLimit still goes (max_steps 100 outlives the registration's 20)
    gymnasium.register("samuel-wrapped/ClippedCartPole-v0", max_episode_steps=20,
                       entry_point="gymnasium.envs.classic_control:CartPoleEnv",
                       additional_wrappers=(WrapperSpec(
                           "ClipReward", "gymnasium.wrappers:ClipReward",
                           {"min_reward": 0.0, "max_reward": 0.5}),))
    d = domains.make("gym:samuel-wrapped/ClippedCartPole-v0", max_steps=100, return_lo=0,
                     return_hi=50)
    assert _chain(d.make_env(**STEPPED)) == ["ClipReward", "OrderEnforcing", "CartPoleEnv"]
    seeds = episode_seeds(0, 0, 0, 20)[None]
    trace = evaluate(d, [Plan([])], seeds, learn=False, record=False)[0]
    assert trace.mean_return() == pytest.approx(0.5 * trace.steps.mean())  # clipped
    spin = d.sensors[3]  # the pole's angular velocity: push the way it falls
    values = spin.values
    half = len(values) // 2
    plan = parse_plan(f"IF {spin.name} is [{values[half]} .. {values[-1]}] THEN "
                      f"{d.controls[0].name} is [1]\n\nIF {spin.name} is [{values[0]} .. "
                      f"{values[half - 1]}] THEN {d.controls[0].name} is [0]\n", d)
    steps = evaluate(d, [plan], seeds, learn=False, record=False)[0].steps
    assert steps.max() > 20 and steps.max() <= 100, steps


def test_a_reward_wrapper_is_kept() -> None:
    plain = domains.make("gym:samuel-fault/nan-v0", **RANGE)  # the same Ones, before step 4
    wrapped = domains.make("gym:samuel-wrapped/Reward10-v0", **RANGE)
    assert mean_return(wrapped, Plan([])) == 10.0 * STEPS
    assert plain.max_steps == wrapped.max_steps == STEPS


def test_an_action_wrapper_is_kept() -> None:
    """RescaleAction: the controls read -1..1, and the top setting reaches the environment
    as 2 (before, the bare environment got the 1 itself)."""
    d = domains.make("gym:samuel-wrapped/Rescaled-v0", **RANGE)
    top = d.controls[0].settings[-1]
    assert float(top) == 1.0
    plan = parse_plan(f"IF THEN {d.controls[0].name} is [{top}]\n", d)
    assert mean_return(d, plan) == pytest.approx(2.0 * STEPS)


def test_an_observation_wrapper_is_kept() -> None:
    d = domains.make("gym:samuel-wrapped/Flat-v0", **RANGE)
    assert len(d.sensors) == 3
    assert mean_return(d, Plan([])) == STEPS


def run(capsys, *argv: str) -> tuple[int, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, err


@pytest.mark.parametrize("fault, code, words", [
    ("nan", 2, "step 4: the environment's reward is nan; samuel needs finite rewards"),
    ("inf", 2, "step 4: the environment's reward is inf; samuel needs finite rewards"),
    ("shape", 2, "step 4: the environment's observation has shape (3,), not its "
                 "observation space's (2,)"),
    ("raise", 1, "step 4: the environment's step raised RuntimeError: boom inside step"),
    ("four", 2, "step 4: the environment's step returned 4 values, not the 5 of "
                "Gymnasium's API (obs, reward, terminated, truncated, info)"),
    ("bare", 2, "at reset: the environment's reset returned a ndarray, not the tuple of "
                "Gymnasium's API (obs, info)"),
])
def test_an_environment_fault_is_one_line_naming_episode_and_step(capsys, tmp_path, fault,
                                                                  code, words) -> None:
    plan = tmp_path / "empty.plan"
    plan.write_text("")
    name = f"gym:samuel-fault/{fault}-v0"
    given = ("--set", "return_lo=0", "--set", "return_hi=100")
    for argv in (("eval", name, str(plan), *given, "--episodes", "2"),
                 ("trace", name, str(plan), *given),
                 ("train", name, *given, "--generations", "1", "--population", "4",
                  "--episodes", "2", "--workers", "1", "--quiet", "--out",
                  str(tmp_path / "run"))):
        got, err = run(capsys, *argv)
        lines = [t for t in err.splitlines() if t.startswith("samuel: error: ")]
        assert got == code and len(lines) == 1, err
        assert lines[0].startswith(f"samuel: error: {name}, episode seed ")
        assert words in lines[0], lines[0]


def test_a_misspelt_id_of_a_module_is_suggested_with_its_module(capsys, tmp_path,
                                                                 monkeypatch) -> None:
    (tmp_path / "faults_mod_test.py").write_text(
        "import gymnasium\n"
        "gymnasium.register('FaultsModOnly-v0', entry_point='gymnasium.envs.classic_control"
        ".cartpole:CartPoleEnv', max_episode_steps=5)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    code, err = run(capsys, "domains", "gym:faults_mod_test:FaultsModOnlx-v0")
    assert code == 2
    assert "(did you mean 'faults_mod_test:FaultsModOnly-v0'?)" in err, err


def test_an_unbounded_box_action_names_its_control() -> None:
    with pytest.raises(SamuelError) as info:
        domains.make("gym:samuel-fault/Unbounded-v0", **RANGE)
    assert str(info.value) == ("gym:samuel-fault/Unbounded-v0: control a0: unbounded Box "
                               "action: list its settings as values in a sensor spec file")


def test_cartpole_takes_its_own_time_limit_on_the_vector_path_too() -> None:
    runs = [domains.make("gym:CartPole-v1", **{"env.max_episode_steps": 30, "vector": v})
            for v in (1, 0)]
    plan = Plan([])
    assert runs[0].max_steps == 30
    seeds = episode_seeds(0, 0, 0, 20)[None]
    steps = [evaluate(d, [plan], seeds, learn=False, record=False)[0].steps for d in runs]
    assert steps[0].max() <= 30 and list(steps[0]) == list(steps[1])


def test_a_module_in_this_folder_is_hinted_and_python_m_samuel_imports_it(tmp_path):
    """The samuel command does not import from the current folder (python -m does): the
    message says so, and ``python -m samuel`` takes the same command."""
    import subprocess
    import sys
    from pathlib import Path

    (tmp_path / "here_envs.py").write_text(
        "import gymnasium\n"
        "from gymnasium.envs.classic_control import CartPoleEnv\n"
        "gymnasium.register('HereCart-v0', entry_point=CartPoleEnv, max_episode_steps=20)\n")
    script = Path(sys.executable).parent / "samuel"
    argv = ["domains", "gym:here_envs:HereCart-v0", "--set", "return_lo=0", "--set",
            "return_hi=20"]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    got = subprocess.run([str(script), *argv], cwd=tmp_path, capture_output=True, text=True,
                         env=env, timeout=120)
    assert got.returncode == 2 and "Traceback" not in got.stderr, got.stderr
    assert "here_envs is in this folder, which the samuel command does not import from: " \
           "run python -m samuel" in got.stderr
    got = subprocess.run([sys.executable, "-m", "samuel", *argv], cwd=tmp_path,
                         capture_output=True, text=True, env=env, timeout=120)
    assert got.returncode == 0, got.stderr
    assert got.stdout.startswith("gym:here_envs:HereCart-v0: the Gymnasium environment")
