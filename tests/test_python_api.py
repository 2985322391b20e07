"""The library as a researcher uses it from Python: plans built or parsed without a domain,
populations of their own, run folders written by ``train``. Each case was a crash, a
silent wrong answer or a file samuel could not read again (a walkthrough, 2026-12-25)."""

from __future__ import annotations

import numpy as np
import pytest

from samuel.cli import main
from samuel.cps.evaluate import evaluate
from samuel.cps.explain import EVAL_STREAM
from samuel.cps.replay import replay
from samuel.cps.rng import episode_seeds
from samuel.domains import make
from samuel.errors import RuleSyntaxError, SamuelError
from samuel.lang.format import format_plan, save_plan
from samuel.lang.parse import load_plan, parse_plan
from samuel.lang.rule import ANY, ControlStats, Members, Plan, Range, Rule
from samuel.learn.loop import Learner, initial_population
from samuel.learn.settings import LearnSettings
from samuel.run.checkpoint import load_checkpoint, save_checkpoint
from samuel.run.train import SEED_PLAN, train

GENERAL = "\n\nIF\nTHEN move is ANY\n"


@pytest.fixture(scope="module")
def reach():
    return make("reach")


def small(dom, **kw) -> LearnSettings:
    values = {"population": 6, "episodes": 4, "generations": 3, "test_interval": 1,
              "test_episodes": 6, "seed": 5, **kw}
    return LearnSettings.for_domain(dom, **values)


@pytest.mark.parametrize("text, words", [
    ("IF distnce is [0 .. 3]\nTHEN move is [north]", "unknown sensor 'distnce' (did you "
                                                      "mean 'distance'?)"),
    ("IF distance is [0 .. 3]\nTHEN mvoe is [north]", "unknown control 'mvoe'"),
    ("IF distance is [0 .. 99]\nTHEN move is [north]", "99"),
    ("IF distance is [0 .. 3]\nTHEN move is [up]", "up"),
])
def test_a_plan_parsed_without_its_domain_is_checked_where_it_runs(reach, text, words):
    """evaluate, replay and a Learner refuse a rule that names what the domain lacks (it
    would match as if the condition were not there) with one message, not a KeyError or
    an internal exception blamed on an episode."""
    plan = parse_plan(text + GENERAL)  # no domain: not checked yet
    seeds = episode_seeds(0, 0, 0, 2, stream=EVAL_STREAM)[None]
    for run in (lambda: evaluate(reach, [plan.copy()], seeds, learn=False),
                lambda: replay(reach, plan),
                lambda: Learner(reach, small(reach),
                                initial_population(reach, small(reach), plan)).run()):
        with pytest.raises(RuleSyntaxError) as err:
            run()
        assert "does not fit domain reach" in str(err.value) and words in str(err.value)


def test_a_plan_that_does_not_fit_is_said_once_from_a_worker_process(reach):
    """The error crosses from a pool worker whole: not re-prefixed (``<plan>: plan:``)."""
    import pickle

    err = RuleSyntaxError("rule 1 does not fit domain reach: unknown sensor", filename="plan")
    assert str(pickle.loads(pickle.dumps(err))) == str(err)
    err = RuleSyntaxError("bad", filename="x.plan", line=2, column=3, source="a\nbcd\n")
    again = pickle.loads(pickle.dumps(err))
    assert str(again) == str(err) and (again.line, again.column) == (2, 3)


def test_seeds_of_the_wrong_shape_are_named(reach):
    plan = parse_plan(GENERAL, reach)
    with pytest.raises(ValueError, match=r"shape \(1, episodes\), not \(3,\)"):
        evaluate(reach, [plan], np.arange(3, dtype=np.uint64))


def built_in_python() -> Plan:
    """Rules made with ``Rule(...)``: every id is 0."""
    return Plan([Rule({"distance": Range(0, 3)}, {"move": Members(("north",))}),
                 Rule({"distance": Range(4, 8)}, {"move": Members(("east",))}),
                 Rule({}, {"move": ANY})])


def test_rules_built_in_python_get_ids_and_the_run_writes_files_it_reads(reach, tmp_path):
    seed = built_in_python()
    s = small(reach)
    population = initial_population(reach, s, seed)
    ids = [[r.id for r in p.rules] for p in population]
    assert ids[0] == [1, 2, 3] and all(i == ids[0] for i in ids)  # copies stay alike
    assert [r.id for r in seed.rules] == [0, 0, 0]  # the caller's plan is not renumbered
    learner = Learner(reach, s, population)
    learner.run()
    save_checkpoint(learner, tmp_path / "ck.json")
    again = load_checkpoint(tmp_path / "ck.json")
    assert again.generation == learner.generation
    save_plan(learner.best_plan, tmp_path / "best.plan", reach)
    load_plan(tmp_path / "best.plan", reach)
    # a population built by hand with clashing ids is numbered too, a rule alike in
    # every plan with one id
    own = Learner(reach, s, [built_in_python() for _ in range(4)])
    for plan in own.population:
        assert len({r.id for r in plan.rules}) == 3 and min(r.id for r in plan.rules) > 0
        assert [r.id for r in plan.rules] == [r.id for r in own.population[0].rules]
    # one rule object twice in a plan: two rules, two ids
    r = Rule({"distance": Range(0, 3)}, {"move": Members(("north",))})
    twice = Learner(reach, s, [Plan([r, r, Rule({}, {"move": ANY})]) for _ in range(6)])
    for plan in twice.population:
        assert len({x.id for x in plan.rules}) == 3 and len({id(x) for x in plan.rules}) == 3
    twice.run()
    save_checkpoint(twice, tmp_path / "twice.json")
    load_checkpoint(tmp_path / "twice.json")


def test_a_plan_given_twice_is_learned_as_two_plans(reach):
    """[plan] * n is n plans, as initial_population's copies are: the same run."""
    s = small(reach)
    text = "IF distance is [0 .. 3]\nTHEN move is [north]" + GENERAL
    a = Learner(reach, s, [parse_plan(text, reach)] * s.population)
    assert len({id(p) for p in a.population}) == s.population
    a.run()
    b = Learner(reach, s, initial_population(reach, s, parse_plan(text, reach)))
    b.run()
    assert a.history == b.history
    assert format_plan(a.best_plan, reach) == format_plan(b.best_plan, reach)


@pytest.mark.parametrize("given", [3, 10])
def test_a_population_of_any_size_breeds_the_settings_size(reach, given):
    """Generation 0 evaluates every plan given; from generation 1 the population has
    settings.population plans (Learner's docstring)."""
    s = small(reach)
    learner = Learner(reach, s, [Plan([]) for _ in range(given)] +
                      initial_population(reach, s)[:1])
    learner.step()
    assert learner.history[0]["mean_rules"] == pytest.approx(1 / (given + 1))  # every plan
    assert len(learner.population) == s.population != given + 1
    learner.step()
    assert len(learner.population) == s.population


def test_without_tests_the_kept_plan_is_the_latest_generations_best(reach):
    """test_episodes 0: the plan kept is the last generation's best by training payoff,
    not generation 0's (which was kept until now: the general rule alone)."""
    s = small(reach, test_episodes=0, generations=12, population=12, episodes=8)
    learner = Learner(reach, s, initial_population(reach, s))
    kept = []
    for _ in range(s.generations + 1):
        learner.step()
        kept.append(learner.best_plan)
    assert all(a is not b for a, b in zip(kept, kept[1:], strict=False))  # new each time
    assert len(kept[-1].rules) > 1  # SPECIALIZE has added rules since generation 0
    assert max(r.born for r in kept[-1].rules) > 0


def test_save_plan_refuses_a_plan_it_could_not_load_again(reach, tmp_path):
    path = tmp_path / "p.plan"
    path.write_text("old\n")
    twins = Plan([Rule({}, {"move": ANY}, id=3), Rule({}, {"move": ANY}, id=3)])
    with pytest.raises(SamuelError, match=r"not writing plan file .*p\.plan: it would not "
                                          r"load again \(line 6: rule id 3"):
        save_plan(twins, path, reach)
    above = Plan([Rule({}, {"move": ANY}, {"move": ControlStats(strength=0.9)}, id=1)])
    with pytest.raises(SamuelError, match="would not load again"):
        save_plan(above, path, reach)
    assert path.read_text() == "old\n"  # the old file stays


def test_plan_functions_take_a_domains_name(tmp_path):
    path = make("auv").initial_plan_path()
    plan = load_plan(path, "auv")
    assert format_plan(plan, "auv") == format_plan(plan, make("auv"))
    with pytest.raises(RuleSyntaxError, match="unknown sensor"):
        parse_plan("IF distance is [0 .. 3]\nTHEN turn is [0]\n", "auv")


def test_a_run_folder_from_python_has_a_config_that_makes_the_same_run(reach, tmp_path,
                                                                      capsys):
    """``train(..., out=DIR)`` writes config.toml (and the seed plan beside it), so
    ``samuel eval DIR`` tests it and ``samuel train --config`` makes the same run."""
    out = tmp_path / "run"
    train(reach, small(reach), built_in_python(), out)
    assert (out / SEED_PLAN).is_file() and (out / "config.toml").is_file()
    assert main(["eval", str(out), "--episodes", "3"]) == 0
    again = tmp_path / "again"
    assert main(["train", "--config", str(out / "config.toml"), "--out", str(again),
                 "--workers", "1", "--quiet"]) == 0
    assert (again / "best.plan").read_text() == (out / "best.plan").read_text()
    adaptive = tmp_path / "adaptive"
    train(reach, small(reach), None, adaptive)
    assert main(["train", "--config", str(adaptive / "config.toml"), "--out",
                 str(tmp_path / "adaptive2"), "--workers", "1", "--quiet"]) == 0
    assert (tmp_path / "adaptive2" / "best.plan").read_text() == \
        (adaptive / "best.plan").read_text()
    capsys.readouterr()


def test_a_run_of_a_domain_class_no_name_makes_writes_no_config(reach, tmp_path):
    """A domain class used from Python directly (not installed, or another class than
    its name makes): no config.toml could make the run again, so none is written."""
    from samuel.domains.reach import ReachDomain

    class Mine(ReachDomain):
        pass

    out = tmp_path / "mine"
    train(Mine(), small(reach), None, out)
    assert (out / "best.plan").is_file() and not (out / "config.toml").exists()


def test_a_gym_domain_without_a_return_range_reads_plans_and_decides_by_name():
    """Reading a plan and deciding with it need no return range (payoffs are 0 .. 1
    whatever it is): by name, such a domain gets a stand-in, as samuel show does."""
    import samuel

    plan = parse_plan("IF x0 is [0 .. 3]\nTHEN action is [2]\n",
                      "gym:FrozenLake-v1")
    policy = samuel.Policy(plan, "gym:FrozenLake-v1")
    assert policy(np.array(1)) == 2
