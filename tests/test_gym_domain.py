"""Any Gymnasium environment as a domain (samuel.domains.gym_domain) and the Python loop."""

from __future__ import annotations

import csv
import json
import pickle

import gymnasium
import numpy as np
import pytest

from samuel import domains
from samuel.cli import main
from samuel.cps.evaluate import CPSSettings, evaluate
from samuel.cps.rng import episode_seeds
from samuel.cps.trace import FAILURE, SUCCESS, TIMEOUT
from samuel.domains.gym_domain import GymDomain, load_spec
from samuel.errors import DomainError
from samuel.lang.format import format_plan
from samuel.lang.parse import parse_plan
from samuel.lang.rule import Plan, general_rule
from samuel.learn.loop import Learner, initial_population
from samuel.learn.settings import LearnSettings
from samuel.run.backends import SerialBackend

CRUDE = ("IF pole_velocity is [0.2 .. 2.0] THEN push is [right]\n"
         "IF pole_velocity is [-2.0 .. 0.0] THEN push is [left]\n")


class Bits(gymnasium.Env):
    """A toy: 3 random bits; reward 1 when setting a0 equals the first bit; 10 steps."""

    observation_space = gymnasium.spaces.MultiBinary(3)
    action_space = gymnasium.spaces.MultiDiscrete([2, 3])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.bits = self.np_random.integers(0, 2, 3).astype(np.int8)
        return self.bits.copy(), {}

    def step(self, action):
        r = float(int(action[0]) == int(self.bits[0]))
        self.bits = self.np_random.integers(0, 2, 3).astype(np.int8)
        return self.bits.copy(), r, False, False, {}


gymnasium.register("samuel-test/Bits-v0", entry_point=Bits, max_episode_steps=10)


def _seeds(n_p: int, n_e: int, seed: int = 0) -> np.ndarray:
    return np.stack([episode_seeds(seed, 0, p, n_e) for p in range(n_p)])


def test_cartpole_domain_layout() -> None:
    d = domains.make("gym:CartPole-v1")
    assert d.name == "gym:CartPole-v1" and d.env_id == "CartPole-v1"
    assert [s.name for s in d.sensors] == ["cart_position", "cart_velocity", "pole_angle",
                                          "pole_velocity"]
    assert [c.name for c in d.controls] == ["push"]
    assert d.controls[0].settings == ("left", "right")
    assert d.max_steps == 500 and d.payoff_range == (0.0, 1.0)
    assert (d.return_lo, d.return_hi, d.success) == (0.0, 500.0, 475.0)
    obs = np.array([[0.1, -0.3, 0.012, 0.9], [-3.0, 9.0, -0.5, -0.11]])
    r = d.readings(obs)
    angle = d.sensors[2].values
    assert angle[r[0, 2]] == 0.02 and angle[r[1, 2]] == -0.2  # nearest grid value, clipped
    assert d.sensors[3].values[r[0, 3]] == 1.0 and d.sensors[3].values[r[1, 3]] == -0.2
    assert list(d.env_actions(np.array([[0], [1]]))) == [0, 1]
    assert list(d.payoff(np.array([0, 250, 500, 600]))) == [0.0, 0.5, 1.0, 1.0]
    st = d.status(np.array([480, 300, 300]), np.array([False, True, False]), train=False)
    assert list(st) == [SUCCESS, FAILURE, TIMEOUT]
    assert list(d.status(np.array([60.0]), np.array([True]), train=True)) == [SUCCESS]
    assert domains.domain_class("gym:CartPole-v1") is type(d)
    assert pickle.loads(pickle.dumps(d)).sensors == d.sensors


def test_unknown_environment_and_option() -> None:
    with pytest.raises(DomainError, match="did you mean 'CartPole-v1'"):
        domains.make("gym:CartPol-v1")
    with pytest.raises(DomainError, match="no option 'succes'.*did you mean 'success'"):
        domains.make("gym:CartPole-v1", succes=400)
    with pytest.raises(DomainError, match="no return range"):
        domains.make("gym:FrozenLake-v1")


def test_discrete_observations_and_a_declared_range() -> None:
    d = domains.make("gym:FrozenLake-v1", return_lo=0, return_hi=1, success=1,
                     train_success=1)
    assert [s.name for s in d.sensors] == ["x0"] and d.sensors[0].values == tuple(range(16))
    assert d.controls[0].settings == (0, 1, 2, 3)
    assert d.max_steps == 100
    plan = Plan([general_rule(["action"])])
    tr = evaluate(d, [plan], _seeds(1, 50), learn=False)[0]
    assert set(np.unique(tr.status)) <= {SUCCESS, FAILURE, TIMEOUT}
    assert tr.readings[0, 0, 0] == 0  # FrozenLake starts in cell 0


def test_automatic_bins_from_bounds_and_from_samples() -> None:
    a = domains.make("gym:CartPole-v1", table=0, bins=5, samples=2000)
    b = domains.make("gym:CartPole-v1", table=0, bins=5, samples=2000)
    assert [s.name for s in a.sensors] == ["x0", "x1", "x2", "x3"]
    assert a.sensors[0].values == (-4.8, -2.4, 0.0, 2.4, 4.8)  # finite bounds: even grid
    vel = a.sensors[1].values  # infinite bounds: quantiles of random-action samples
    assert len(vel) == 5 and vel[0] < 0 < vel[-1]
    assert a.sensors == b.sensors  # deterministic (bin_seed)
    assert domains.make("gym:CartPole-v1", table=0, bins=5, samples=2000,
                        bin_seed=1).sensors[1] != vel
    assert a.controls[0].name == "action" and a.controls[0].settings == (0, 1)


def test_box_actions_are_discretized() -> None:
    d = domains.make("gym:Pendulum-v1")
    assert d.controls[0].name == "torque"
    assert d.controls[0].settings == (-2.0, -1.0, 0.0, 1.0, 2.0)
    a = d.env_actions(np.array([[0], [4]]))
    assert a.shape == (2, 1) and a.dtype == np.float32 and list(a[:, 0]) == [-2.0, 2.0]
    tr = evaluate(d, [Plan([general_rule(["torque"])])], _seeds(1, 2), learn=False)[0]
    assert list(tr.steps) == [200, 200] and (tr.payoffs > 0).all()


def test_pattern_sensor_and_multidiscrete_controls() -> None:
    d = domains.make("gym:samuel-test/Bits-v0", return_lo=0, return_hi=10, success=8,
                     train_success=8)
    assert d.sensors[0].kind == "pattern" and d.sensors[0].length == 3
    assert [c.settings for c in d.controls] == [(0, 1), (0, 1, 2)]
    assert list(d.readings(np.array([[1, 0, 1], [0, 1, 1]]))[:, 0]) == [5, 3]
    plan = parse_plan('IF bits is "1##" THEN a0 is [1] AND a1 is ANY\n'
                      'IF bits is "0##" THEN a0 is [0]\n', d)
    tr = evaluate(d, [plan], _seeds(1, 5), learn=False)[0]
    assert list(tr.payoffs) == [1.0] * 5 and list(tr.status) == [SUCCESS] * 5


def test_sensor_spec_file(tmp_path) -> None:
    spec = tmp_path / "cp.toml"
    spec.write_text("""
[payoff]
lo = 0
hi = 400
success = 300
train_success = 40

[[sensor]]
name = "angle"
index = 2
values = [-0.1, 0.0, 0.1]

[[sensor]]
name = "spin"
index = 3
kind = "structured"
values = [-1.0, 0.0, 1.0]
leaves = ["left", "still", "right"]
hierarchy = { moving = ["left", "right"], any = ["moving", "still"] }

[[sensor]]
name = "where"
index = 0
kind = "cyclic"
lo = -2.4
hi = 2.4
bins = 4

[[control]]
name = "push"
settings = ["l", "r"]
""")
    d = domains.make("gym:CartPole-v1", sensors=str(spec))
    assert [s.name for s in d.sensors] == ["angle", "spin", "where"]
    assert [s.kind for s in d.sensors] == ["linear", "structured", "cyclic"]
    assert (d.return_hi, d.success, d.train_success) == (400.0, 300.0, 40.0)
    assert domains.make("gym:CartPole-v1", sensors=str(spec), success=200).success == 200
    r = d.readings(np.array([[2.3, 0.0, 0.04, -0.7]]))[0]
    assert d.sensors[0].values[r[0]] == 0.0
    assert d.sensors[1].nodes[r[1]] == "left"
    assert d.sensors[2].values[r[2]] == -2.4  # 2.3 wraps round to -2.4
    plan = parse_plan("IF spin is [moving] AND where is [1.2 .. -2.4] THEN push is [r]\n", d)
    assert format_plan(plan, d)
    evaluate(d, [plan], _seeds(1, 3), learn=False)

    bad = tmp_path / "bad.toml"
    bad.write_text('[[sensor]]\nname = "a"\nvalus = [1, 2]\n')
    with pytest.raises(DomainError, match="unknown key 'valus'.*did you mean 'values'"):
        load_spec(bad)
    with pytest.raises(DomainError, match="cannot read sensor spec"):
        domains.make("gym:CartPole-v1", sensors=str(tmp_path / "none.toml"))


def test_vector_fast_path_gives_the_single_env_results() -> None:
    fast = domains.make("gym:CartPole-v1")
    slow = domains.make("gym:CartPole-v1", vector=0)
    plan = parse_plan(CRUDE + "THEN push is ANY\nSTATS push mean 0.1 var 0.0 strength 0.1\n",
                      fast)
    seeds = _seeds(3, 8)
    a = evaluate(fast, [plan.copy() for _ in range(3)], seeds)
    b = evaluate(slow, [plan.copy() for _ in range(3)], seeds)
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x.steps, y.steps) and np.array_equal(x.readings, y.readings)
        assert np.array_equal(x.payoffs, y.payoffs) and np.array_equal(x.actions, y.actions)


def test_results_do_not_depend_on_batching_and_credit_follows_psp() -> None:
    d = domains.make("gym:CartPole-v1")
    small = domains.make("gym:CartPole-v1", batch=2)
    plans = [Plan([general_rule(["push"])]) for _ in range(5)]
    seeds = _seeds(5, 6, seed=3)
    together = evaluate(d, [p.copy() for p in plans], seeds)
    alone = [evaluate(d, [p.copy()], seeds[i:i + 1])[0] for i, p in enumerate(plans)]
    chunked = evaluate(small, [p.copy() for p in plans], seeds)
    for x, y, z in zip(together, alone, chunked, strict=True):
        assert np.array_equal(x.payoffs, y.payoffs) and np.array_equal(x.readings, y.readings)
        assert np.array_equal(x.payoffs, z.payoffs)
    frozen = evaluate(small, [p.copy() for p in plans], seeds, learn=False)
    assert np.array_equal(frozen[2].payoffs, together[2].payoffs)  # one rule: no bids to move
    plan = plans[0].copy()
    tr = evaluate(d, [plan], seeds[:1], settings=CPSSettings(psp_rate=0.1))[0]
    mean, var = 0.5, 0.0
    for r in tr.payoffs:  # profit sharing after every episode, in order
        mean, var = 0.9 * mean + 0.1 * r, 0.9 * var + 0.1 * (mean - r) ** 2
    st = plan.rules[0].stats["push"]
    assert st.fired == 6 and st.mean == pytest.approx(mean)
    assert st.active == tr.steps.sum() and tr.active[:, 0, 0].all()


class _ThreeWorkers(SerialBackend):
    """Serial, but says it has three workers: the population is split into three tasks."""

    workers = 3


def test_grouping_plans_into_tasks_changes_nothing_but_speed() -> None:
    d = domains.make("gym:CartPole-v1")
    s = LearnSettings(population=6, episodes=3, generations=3, test_interval=3,
                      test_episodes=5, seed=4)
    runs = []
    for backend in (None, _ThreeWorkers()):
        learner = Learner(d, s, initial_population(d, s), backend=backend)
        learner.run()
        runs.append((learner.history, [format_plan(p, d) for p in learner.population]))
    assert runs[0] == runs[1]


def test_learning_on_cartpole_from_the_general_rule() -> None:
    """A small budget (about 10 s): the tested champion's mean return goes from a random
    walk's (about 22) to well above 150. Measured when written: 473, 486, 494 (seeds 1-3);
    at population 30 x 10 episodes x 15 generations it was too noisy to test (22 to 499)."""
    d = domains.make("gym:CartPole-v1")
    assert d.train_success == 50
    s = LearnSettings(population=100, episodes=20, generations=12, test_interval=12,
                      test_episodes=50, seed=1)
    learner = Learner(d, s, initial_population(d, s))
    learner.run()
    first, last = learner.history[0], learner.history[-1]
    assert first["test_payoff"] * 500 < 40
    assert last["test_payoff"] * 500 > 150


def test_cli_train_and_eval(tmp_path, capsys) -> None:
    spec = tmp_path / "s.toml"
    spec.write_text('[[sensor]]\nname = "angle"\nindex = 2\nvalues = [-0.1, 0.0, 0.1]\n'
                    '[[sensor]]\nname = "spin"\nindex = 3\nvalues = [-1.0, 0.0, 1.0]\n')
    out = tmp_path / "run"
    assert main(["train", "gym:CartPole-v1", "--sensors", str(spec), "--generations", "1",
                 "--population", "4", "--episodes", "2", "--workers", "1", "--out",
                 str(out), "--quiet"]) == 0
    text = (out / "best.plan").read_text()
    assert "push" in text
    rows = list(csv.DictReader((out / "log.csv").open()))
    for row in rows:  # every generation of a 1-generation run is tested
        assert float(row["test_return"]) == pytest.approx(float(row["test_payoff"]) * 500)
    assert main(["eval", "gym:CartPole-v1", str(out / "best.plan"), "--sensors", str(spec),
                 "--episodes", "5", "--json"]) == 0
    assert '"domain": "gym:CartPole-v1"' in capsys.readouterr().out
    assert main(["train", "gym:CartPole-v1", "--set", "return_hi=-1", "--out",
                 str(tmp_path / "x"), "--quiet", "--workers", "1"]) == 2


def test_the_class_is_bound_to_one_environment() -> None:
    cls = GymDomain.for_env("CartPole-v1")
    assert cls is GymDomain.for_env("CartPole-v1") and cls.env_id == "CartPole-v1"
    assert cls.OPTIONS["success"].default == 475.0
    opts = cls.resolve({"env.sutton_barto_reward": "true"})
    assert opts["env.sutton_barto_reward"] is True and "sensors" not in opts
    assert cls.resolve(opts) == opts  # a resolved set resolves to itself (checkpoints)


def test_an_unsupported_space_is_said_before_any_missing_option():
    """Blackjack's Tuple observation cannot be mended by options: say that first, not
    'set return_lo' and then 'set max_steps' on the way to it."""
    with pytest.raises(DomainError) as info:
        domains.make("gym:Blackjack-v1")
    msg = str(info.value)
    assert "observation space Tuple" in msg and "return" not in msg


def test_samuels_own_environments_are_found_and_pointed_home():
    with pytest.raises(DomainError) as info:
        domains.make("gym:samuel/AUV-v0")
    msg = str(info.value)
    assert "Dict" in msg and "samuel train auv" in msg


def test_a_run_given_relative_paths_resumes_and_reruns_from_any_folder(tmp_path, capsys,
                                                                       monkeypatch) -> None:
    """The run's config.toml keeps the sensor spec and the seed rules as absolute paths:
    ``--resume DIR`` and ``--config DIR/config.toml`` work from another folder."""
    work = tmp_path / "work"
    work.mkdir()
    (work / "s.toml").write_text('[[sensor]]\nname = "angle"\nindex = 2\n'
                                 'values = [-0.1, 0.0, 0.1]\n')
    (work / "seed.plan").write_text("IF angle is [-0.1 .. 0.0]\nTHEN push is [left]\n")
    monkeypatch.chdir(work)
    flags = ["--population", "4", "--episodes", "2", "--workers", "1", "--quiet"]
    assert main(["train", "gym:CartPole-v1", "--sensors", "s.toml", "--init-rules",
                 "seed.plan", "--generations", "1", "--out", "run", *flags]) == 0
    saved = (work / "run" / "config.toml").read_text()
    assert str(work / "s.toml") in saved and str(work / "seed.plan") in saved
    monkeypatch.chdir(tmp_path)
    assert main(["train", "--resume", str(work / "run"), "--generations", "2",
                 "--quiet"]) == 0
    assert main(["train", "--config", str(work / "run" / "config.toml"), "--out",
                 str(tmp_path / "again"), "--generations", "2", "--quiet"]) == 0
    assert (tmp_path / "again" / "best.plan").read_text() == \
        (work / "run" / "best.plan").read_text()
    capsys.readouterr()


def test_resume_refuses_a_sensor_spec_changed_since_the_run_started(tmp_path, capsys) -> None:
    """A renamed sensor used to read as a damaged checkpoint; a changed grid, silently, as
    other sensor values. The checkpoint keeps the spec's digest."""
    spec = tmp_path / "s.toml"
    spec.write_text('[[sensor]]\nname = "angle"\nindex = 2\nvalues = [-0.1, 0.0, 0.1]\n')
    out = tmp_path / "run"
    flags = ["--population", "4", "--episodes", "2", "--workers", "1", "--quiet"]
    assert main(["train", "gym:CartPole-v1", "--sensors", str(spec), "--generations", "1",
                 "--out", str(out), *flags]) == 0
    state = json.loads((out / "checkpoint.json").read_text())
    assert len(state["source_digest"]) == 64
    capsys.readouterr()
    for text in ('[[sensor]]\nname = "angle"\nindex = 2\nvalues = [-0.2, 0.0, 0.2]\n',
                 '[[sensor]]\nname = "tilt"\nindex = 2\nvalues = [-0.1, 0.0, 0.1]\n'):
        spec.write_text(text)
        assert main(["train", "--resume", str(out), "--generations", "2", "--quiet"]) == 2
        err = capsys.readouterr().err
        assert "has changed since the run started" in err and "damaged" not in err, err
    code = main(["eval", str(out), "--episodes", "2"])  # a run folder's plans, likewise
    err = capsys.readouterr().err
    assert code == 2 and "has changed since the run" in err, err
    assert main(["eval", str(out), "--episodes", "2", "--sensors", str(spec)]) == 0
    capsys.readouterr()
    spec.write_text("[[sensor]\n")  # no longer a spec at all: said as such
    assert main(["train", "--resume", str(out), "--generations", "2", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "sensor spec" in err and "damaged" not in err, err
    spec.write_text('[[sensor]]\nname = "angle"\nindex = 2\nvalues = [-0.1, 0.0, 0.1]\n')
    assert main(["train", "--resume", str(out), "--generations", "2", "--quiet"]) == 0
    del state["source_digest"]  # a checkpoint from before digests still resumes
    (out / "checkpoint.json").write_text(json.dumps(state))
    assert main(["train", "--resume", str(out), "--generations", "2", "--quiet"]) == 0


def test_a_run_whose_spec_file_is_gone_is_said_once(tmp_path, capsys) -> None:
    """Neither config.toml nor the checkpoint can make the domain: one message, without
    the note that the checkpoint's domain will be used instead."""
    spec = tmp_path / "s.toml"
    spec.write_text('[[sensor]]\nname = "angle"\nindex = 2\nbins = 5\n')
    out = tmp_path / "run"
    assert main(["train", "gym:CartPole-v1", "--sensors", str(spec), "--generations", "1",
                 "--out", str(out), "--population", "4", "--episodes", "2", "--workers",
                 "1", "--quiet"]) == 0
    capsys.readouterr()
    spec.unlink()
    assert main(["eval", str(out), "--episodes", "2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "note" not in err, err
    assert err.startswith(f"samuel: error: cannot read sensor spec {spec}"), err


def test_eval_gives_the_environments_own_mean_return(tmp_path, capsys) -> None:
    """The payoff is the return clipped into [return_lo, return_hi]: eval gives both, so
    a return outside the range is still told (MountainCar's -200 below return_lo -150)."""
    plan = tmp_path / "walk.plan"
    plan.write_text("IF\nTHEN push is ANY\n")
    assert main(["eval", "gym:CartPole-v1", str(plan), "--episodes", "30", "--json"]) == 0
    cart = json.loads(capsys.readouterr().out)
    assert 10 < cart["mean_return"] < 100  # a random walk falls within tens of steps
    assert cart["mean_return"] == pytest.approx(cart["mean_payoff"] * 500.0)
    assert cart["mean_return"] == pytest.approx(cart["mean_steps"])  # reward 1 a step
    assert main(["eval", "gym:MountainCar-v0", str(plan), "--episodes", "4", "--json",
                 "--set", "return_lo=-150"]) == 0
    car = json.loads(capsys.readouterr().out)
    assert car["mean_return"] == -200.0 and car["mean_payoff"] == 0.0
    assert main(["eval", "gym:CartPole-v1", str(plan), "--episodes", "30"]) == 0
    assert f"mean return {cart['mean_return']:.6g}  over 30" in capsys.readouterr().out


def test_a_world_model_without_returns_gives_none() -> None:
    d = domains.make("reach")
    seeds = episode_seeds(0, 0, 0, 3)[None]
    trace = evaluate(d, [Plan([general_rule([c.name for c in d.controls])])], seeds, learn=False,
                     record=False)[0]
    assert trace.returns is None and trace.mean_return() is None


def test_a_cyclic_sensor_on_a_discrete_observation_with_lo_hi_bins_reads_its_cells(
        tmp_path):
    """FrozenLake's cell 0 .. 15 round a circle, as the spec format's comment says to
    write it (lo = 0, hi = 16, bins = 16): 15 next to 0, each cell its own value."""
    spec = tmp_path / "lake.toml"
    spec.write_text('[payoff]\nlo = 0\nhi = 1\n\n[[sensor]]\nname = "cell"\nkind = "cyclic"\n'
                    'lo = 0\nhi = 16\nbins = 16\n')
    d = domains.make("gym:FrozenLake-v1", sensors=str(spec))
    assert d.sensors[0].kind == "cyclic" and d.sensors[0].values == tuple(range(16))
    r = d.readings(np.array([[0], [7], [15]]))[:, 0]
    assert [d.sensors[0].values[i] for i in r] == [0, 7, 15]
    plan = parse_plan("IF cell is [15 .. 0] THEN action is ANY\n", d)  # wraps round
    evaluate(d, [plan], _seeds(1, 2), learn=False)
