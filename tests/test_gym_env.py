"""SAMUEL's domains as Gymnasium environments (samuel.domains.gym_env)."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from samuel import domains
from samuel.cps.evaluate import evaluate
from samuel.cps.trace import SUCCESS, TIMEOUT
from samuel.domains import gym_env
from samuel.domains.gym_env import (
    ENV_IDS,
    REGISTERED,
    SamuelEnv,
    flat_names,
    flatten,
    none_reading,
    obs_to_readings,
    readings_to_obs,
)
from samuel.lang.parse import parse_plan
from samuel.lang.sensors import LinearSensor

# Walks straight to the goal: one rule per bearing, one setting each, so no decision ever
# needs a random tie-break (the episode is then the kernel's, draw for draw).
GREEDY = "\n".join(f"IF bearing is [{b} .. {b}] THEN move is [{m}]" for b, m in (
    (1, "north"), (2, "north"), (3, "east"), (4, "east"), (5, "south"), (6, "south"),
    (7, "west"), (8, "west"))) + "\n"


def test_ids_for_the_registered_domains() -> None:
    assert "samuel/Reach-v0" in REGISTERED
    for name, env_id in ENV_IDS.items():
        assert (env_id in REGISTERED) == (name in domains.REGISTRY)
        if name in domains.REGISTRY:
            assert env_id in gymnasium.registry
    assert set(ENV_IDS.values()) >= {"samuel/AUV-v0", "samuel/Evasion-v0",
                                     "samuel/Dogfight-v0", "samuel/Tracking-v0"}
    assert gym_env.register_envs() == REGISTERED  # idempotent


@pytest.mark.parametrize("env_id", REGISTERED)
def test_env_checker_passes(env_id: str) -> None:
    env = gymnasium.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    env.close()


def test_domain_options_are_keywords() -> None:
    env = gymnasium.make("samuel/Reach-v0", size=7, steps=30)
    d = env.unwrapped.domain
    assert d.size == 7 and d.steps == 30
    assert env.observation_space["distance"].high[0] == 6.0
    with pytest.raises(domains.DomainError, match="no option 'sise'"):
        gymnasium.make("samuel/Reach-v0", sise=7)


def test_spaces_layout() -> None:
    env = SamuelEnv("reach")
    d = env.domain
    sp = env.observation_space
    assert list(sp.spaces) == [s.name for s in d.sensors]  # domain order, not sorted
    assert isinstance(sp["bearing"], gymnasium.spaces.Box)
    assert (sp["bearing"].low[0], sp["bearing"].high[0]) == (1.0, 8.0)
    assert sp["bearing"].dtype == np.float32 and sp["bearing"].shape == (1,)
    assert sp["zone"] == gymnasium.spaces.Discrete(9)
    assert sp["walls"] == gymnasium.spaces.MultiBinary(4)
    assert env.action_space == gymnasium.spaces.MultiDiscrete([5])
    assert flat_names(d) == ["bearing", "distance", "walls[0]", "walls[1]", "walls[2]",
                             "walls[3]", "zone", "time"]
    readings = np.array([2, 3, 9, d.sensors[3].index("corner"), 4])
    obs = readings_to_obs(d, readings)
    assert obs["bearing"][0] == 3.0  # the value, not the index
    assert list(obs["walls"]) == [1, 0, 0, 1]
    assert obs["zone"] == d.sensors[3].index("corner")
    assert sp.contains(obs)
    assert list(obs_to_readings(d, obs)) == list(readings)
    assert list(flatten(d, obs)) == [3.0, 3.0, 1, 0, 0, 1, 4.0, 4.0]


def test_nothing_sensed_is_max_plus_step() -> None:
    class Sonar:
        sensors = (LinearSensor("sonar", (0, 10, 20), none_value=True),)

    s = Sonar.sensors[0]
    assert none_reading(s) == 30.0
    space = gym_env.observation_space(Sonar)
    assert space["sonar"].high[0] == 30.0
    obs = readings_to_obs(Sonar, np.array([3]))
    assert obs["sonar"][0] == 30.0
    assert obs_to_readings(Sonar, obs)[0] == 3
    assert obs_to_readings(Sonar, {"sonar": np.array([99.0])})[0] == 3
    assert obs_to_readings(Sonar, {"sonar": np.array([12.0])})[0] == 1


def _rollout(env, seed: int, actions_seed: int, n: int = 60):
    rng = np.random.default_rng(actions_seed)
    obs, _ = env.reset(seed=seed)
    out = [flatten(env.unwrapped.domain, obs)]
    for _ in range(n):
        obs, r, term, trunc, info = env.step(rng.integers(env.action_space.nvec))
        out.append(np.append(flatten(env.unwrapped.domain, obs), [r, term, trunc]))
        if term or trunc:
            obs, _ = env.reset()
            out.append(flatten(env.unwrapped.domain, obs))
    return np.concatenate(out)


def test_same_seed_same_rollout_different_seed_different() -> None:
    a = _rollout(gymnasium.make("samuel/Reach-v0", noise=0.3), 5, 1)
    b = _rollout(gymnasium.make("samuel/Reach-v0", noise=0.3), 5, 1)
    c = _rollout(gymnasium.make("samuel/Reach-v0", noise=0.3), 6, 1)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_reward_at_the_end_terminated_and_truncated() -> None:
    env = SamuelEnv("reach")
    stay = np.array([4])
    obs, info = env.reset(seed=0)
    assert info["status"] == "running"
    rewards, done = [], False
    while not done:
        obs, r, term, trunc, info = env.step(stay)
        rewards.append(r)
        done = term or trunc
    assert trunc and not term and info["status"] == "timeout"
    assert rewards[:-1] == [0.0] * (len(rewards) - 1)
    assert 0.0 < rewards[-1] < 0.5 and rewards[-1] == info["payoff"]
    assert len(rewards) == env.domain.steps
    with pytest.raises(RuntimeError, match="reset"):
        env.step(stay)
    with pytest.raises(ValueError, match="not in"):
        env.reset(seed=0)
        env.step(np.array([5]))


def test_episodes_match_the_compiled_kernel_when_no_tie_breaks() -> None:
    from samuel.policy import Policy

    env = SamuelEnv("reach", noise=0.2)
    d = env.domain
    plan = parse_plan(GREEDY, d)
    seeds = np.arange(1, 41, dtype=np.uint64)
    trace = evaluate(d, [plan.copy()], seeds[None], learn=False, record=False)[0]
    policy = Policy(plan, d)
    for e, s in enumerate(seeds):
        obs, _ = env.reset(seed=int(s))
        steps, done = 0, False
        while not done:
            obs, r, term, trunc, info = env.step(policy(obs))
            steps += 1
            done = term or trunc
        assert steps == trace.steps[e]
        assert r == pytest.approx(trace.payoffs[e])
        assert term == (trace.status[e] == SUCCESS)
        assert trunc == (trace.status[e] == TIMEOUT)


def test_render_rgb_array() -> None:
    env = gymnasium.make("samuel/Reach-v0", render_mode="rgb_array")
    env.reset(seed=2)
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    env.step(np.array([0]))
    assert not np.array_equal(img, env.render())  # the progress bar moved
    assert SamuelEnv("reach").render() is None
    with pytest.raises(ValueError, match="render_mode"):
        SamuelEnv("reach", render_mode="human")


def test_module_colon_id_imports_the_registration() -> None:
    env = gymnasium.make("samuel.domains.gym_env:samuel/Reach-v0")
    assert env.unwrapped.domain.name == "reach"
