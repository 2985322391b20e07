"""SAMUEL's domains as Gymnasium environments (samuel.domains.gym_env)."""

from __future__ import annotations

import re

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


def test_inf_reads_nothing_sensed_nan_and_text_are_refused() -> None:
    """A hand-built AUV observation: ``inf`` on a sonar cell is "nothing sensed" (as 210,
    the cell's ``none_reading``, is), not a mine at range 0; NaN or the text "INF" is an
    error that names the cell."""
    d = domains.make("auv")
    names = [s.name for s in d.sensors]
    obs = readings_to_obs(d, np.zeros(len(d.sensors), dtype=np.int64))
    for k in range(1, 8):
        cell = f"asonar{k}"
        i = names.index(cell)
        none = d.sensors[i].n_values - 1
        assert d.sensors[i].value(none) == "INF"
        for v in (210.0, 1000.0, float("inf"), np.float32("inf"), 1e20, 1e308,
                  np.float32(3e38), np.array([np.inf], dtype=np.float32), np.array([[np.inf]])):
            assert obs_to_readings(d, {**obs, cell: v})[i] == none
        for v in (-np.inf, -1e9, -1e300, np.array([-np.inf], dtype=np.float32)):  # the first
            assert obs_to_readings(d, {**obs, cell: v})[i] == 0
        for v, shown in ((float("nan"), "nan"), (np.array([np.nan], dtype=np.float32), "nan"),
                         ("INF", "'INF'"), (np.array(["INF"]), "'INF'"), (None, "None")):
            with pytest.raises(ValueError, match=re.escape(f"sensor {cell} reads a number, "
                                                           f"got {shown}")):
                obs_to_readings(d, {**obs, cell: v})
    i = names.index("range")  # no "nothing sensed": inf is the last value, as 1e9 is
    last = d.sensors[i].n_values - 1
    assert obs_to_readings(d, {**obs, "range": np.inf})[i] == last
    assert obs_to_readings(d, {**obs, "range": 1e9})[i] == last
    assert obs_to_readings(d, {**obs, "range": -np.inf})[i] == 0
    i = names.index("bearing")  # cyclic: far turns round the clock wrap back
    assert [obs_to_readings(d, {**obs, "bearing": v})[i] for v in (12, 24, 36e6, -11, 13)] \
        == [11, 11, 11, 0, 0]


def test_other_sensor_kinds_refuse_nan_inf_and_text() -> None:
    d = domains.make("reach")
    corner = d.sensors[3].index("corner")
    obs = readings_to_obs(d, np.array([2, 3, 9, corner, 4]))
    for name, v, words in (
            ("bearing", np.inf, "sensor bearing is cyclic: it reads a finite number, got inf"),
            ("bearing", -np.inf, "sensor bearing is cyclic: it reads a finite number, got -inf"),
            ("bearing", np.nan, "sensor bearing reads a number, got nan"),
            ("bearing", "3", "sensor bearing reads a number, got '3'"),
            ("bearing", [1.0, 2.0], "sensor bearing reads 1 number, got 2"),
            ("distance", np.array([], dtype=np.float32), "sensor distance reads 1 number, got 0"),
            ("zone", np.nan, "sensor zone reads a node index (a whole number), got nan"),
            ("zone", np.inf, "sensor zone reads a node index (a whole number), got inf"),
            ("zone", 2.7, "sensor zone reads a node index (a whole number), got 2.7"),
            ("zone", "nowhere", "sensor zone reads a node of its hierarchy (anywhere, "
                                "border, inside, near, corner, side, border-near, middle, "
                                "inside-near), got 'nowhere'"),
            ("zone", "Corner", "sensor zone reads a node of its hierarchy"),
            ("walls", [1, np.nan, 0, 1], "sensor walls reads 4 bits (numbers, nonzero is 1), "
                                         "got [1.0, nan, 0.0, 1.0]"),
            ("walls", ["1", "0", "0", "1"], "sensor walls reads 4 bits"),
            ("walls", "101", "sensor walls reads 4 bits (as text, 4 of 0 and 1), got '101'"),
            ("walls", "10x1", "sensor walls reads 4 bits (as text, 4 of 0 and 1), got '10x1'"),
            ("walls", " 1001", "sensor walls reads 4 bits (as text, 4 of 0 and 1)")):
        with pytest.raises(ValueError, match=re.escape(words)):
            obs_to_readings(d, {**obs, name: v})
    # what still reads: a bearing once round the circle (period 8), a whole-number float
    # node index, nonzero bits as 1, bits as the plan text writes them
    r = obs_to_readings(d, {**obs, "bearing": 11.0, "zone": float(corner),
                            "walls": np.array([True, False, False, 2])})
    assert list(r) == [2, 3, 9, corner, 4]
    walls = d.sensors[2]
    for reading in range(walls.n_values):
        text = walls.text(reading)
        assert obs_to_readings(d, {**obs, "walls": text})[2] == reading
        assert obs_to_readings(d, {**obs, "walls": np.str_(text)})[2] == reading
    zone = d.sensors[3]  # a structured sensor reads its nodes' names too
    for node in zone.nodes:
        assert obs_to_readings(d, {**obs, "zone": node})[3] == zone.index(node)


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
    # the domain's own time limit is part of the task (time is a sensor, the critic pays)
    assert term and not trunc and info["status"] == "timeout"
    assert rewards[:-1] == [0.0] * (len(rewards) - 1)
    assert 0.0 < rewards[-1] < 0.5 and rewards[-1] == info["payoff"]
    assert len(rewards) == env.domain.steps
    capped = SamuelEnv("reach")  # the runner's cap, before the domain's end: a cut-off
    capped.domain.max_steps = 5
    capped.reset(seed=0)
    ends = [capped.step(stay)[2:4] for _ in range(5)]
    assert ends == [(False, False)] * 4 + [(False, True)]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(stay)
    with pytest.raises(ValueError, match="not in"):
        env.reset(seed=0)
        env.step(np.array([5]))
    with pytest.raises(ValueError, match=r"reset takes no options \(got \['size'\]\)"):
        env.reset(seed=0, options={"size": 5})
    env.reset(seed=0, options={})  # nothing to drop


def test_a_reset_that_raised_leaves_no_episode_to_step() -> None:
    """As gymnasium.make makes it: step after a refused reset says "call reset()" (it went
    on with the episode before), and a good reset then steps. Gymnasium's
    PassiveEnvChecker, which the registration leaves out, raised a TypeError of its own
    on every step once its first reset had raised."""
    stay = np.array([4])
    env = gymnasium.make("samuel/Reach-v0")
    with pytest.raises(ValueError, match="reset takes no options"):
        env.reset(options={"size": 5})
    with pytest.raises(RuntimeError, match=r"its reset raised\): call reset\(\)"):
        env.step(stay)
    env.reset(seed=1)
    assert env.step(stay)[1:4] == (0.0, False, False)
    env.step(stay)
    with pytest.raises(ValueError, match="reset takes no options"):
        env.reset(seed=2, options={"size": 5})
    with pytest.raises(RuntimeError, match=r"call reset\(\)"):
        env.step(stay)
    assert "PassiveEnvChecker" not in str(env)
    env.close()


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
    assert not np.array_equal(img, env.render())  # the walk went on
    assert SamuelEnv("reach").render() is None


def test_render_draws_the_episode_as_samuel_render_does() -> None:
    """The picture is the domain's scene of the episode so far (the frame samuel render
    draws of the same states), not a bar chart of the readings."""
    from samuel.viz.render import Episode, picture

    env = SamuelEnv("auv", render_mode="rgb_array")
    env.reset(seed=4)
    states, seen, actions = [env._state.copy()], [env.readings], []
    for _ in range(6):
        a = np.array([8, 6])
        env.step(a)
        states.append(env._state.copy())
        seen.append(env.readings)
        actions.append(a)
    img = env.render()
    assert img.shape != gym_env.bar_chart(env.domain, env.readings).shape
    assert img.shape[0] > 300 and img.dtype == np.uint8
    ep = Episode(env.domain, env.domain.params(), np.array(states),
                 np.array(seen), np.array(actions),
                 0, 0.0, 4, -1)
    assert np.array_equal(img, picture(ep))  # the same states, the same picture
    with pytest.raises(ValueError, match="render_mode"):
        SamuelEnv("reach", render_mode="human")


def test_every_frame_of_an_episode_has_one_size() -> None:
    """Video recorders need frames of one shape: the episode's first picture fixes it,
    though the view (the track so far) grows; the next episode fits its own."""
    env = SamuelEnv("dogfight", render_mode="rgb_array")
    env.reset(seed=1)
    shapes = {env.render().shape}
    for _ in range(12):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        shapes.add(env.render().shape)
        if terminated or truncated:
            break
    assert len(shapes) == 1, shapes


def test_a_vector_environment_stacks_the_seed_words() -> None:
    """``info["seed_word"]`` is a numpy uint64, so a vector environment stacks words of
    2**63 and more (about half of those ``reset()`` draws) without overflow."""
    env = SamuelEnv("reach")
    _, info = env.reset(seed=2**64 - 1)
    assert info["seed_word"] == 2**64 - 1 and isinstance(info["seed_word"], np.uint64)
    venv = gymnasium.make_vec("samuel/Reach-v0", num_envs=2, vectorization_mode="sync")
    _, infos = venv.reset(seed=[2**64 - 2, 3])
    assert infos["seed_word"].dtype == np.uint64
    assert list(infos["seed_word"]) == [2**64 - 2, 3]
    for _ in range(40):  # ends and unseeded auto-resets on the way
        venv.step(venv.action_space.sample())
    venv.close()


def test_module_colon_id_imports_the_registration() -> None:
    env = gymnasium.make("samuel.domains.gym_env:samuel/Reach-v0")
    assert env.unwrapped.domain.name == "reach"
