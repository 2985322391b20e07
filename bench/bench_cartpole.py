"""CartPole-v1 solved by SAMUEL, NEAT and CMA-ES under one stop rule: steps and time.

Stop rule (all methods): after every generation the method's current best policy is
tested on 100 fresh episodes whose seeds are never used in training; the run is *solved*
at the first generation whose test mean return is at least 475. Each run stops there or
after ``--generations`` (50). Reported per run: generations to solve, the solving test's
mean return, a second, independent test of the solving policy (100 more fresh episodes,
so the figure has no selection bias), environment steps taken (training and tests) and
wall time.

- ``samuel``: ``samuel.learn.loop.Learner`` on ``gym:CartPole-v1`` (the domain's default
  sensors, ``samuel.domains.gym_domain.TABLE``), adaptive initialization from the general
  rule, the default learning settings (population 100, 20 episodes per evaluation),
  ``test_interval=1``; the tested policy is the generation's champion, strengths frozen.
- ``cma``: CMA-ES (package ``cma``) over a linear policy, push right when
  ``w . obs + b > 0`` (5 parameters), x0 = 0, sigma0 = 0.5, its default population;
  fitness = mean return over 20 episodes; the tested policy is the distribution mean.
- ``neat``: neat-python, feed-forward networks 4 inputs -> 1 output (push right when > 0.5),
  population 100, fitness = mean return over 20 episodes; the tested policy is the
  generation's best genome.

Episodes run on Gymnasium's vectorized ``CartPoleVectorEnv``, each started from the state
``CartPole-v1`` reaches with ``reset(seed=s)`` for its own seed s.

Usage: ``python bench/bench_cartpole.py [--methods samuel,cma,neat] [--seeds 0-9]
[--generations 50] [--set KEY=VALUE] [--json FILE]`` (cma and neat need
``pip install -e .[bench]``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SOLVED = 475.0
TEST_EPISODES = 100
TRAIN_EPISODES = 20
MAX_STEPS = 500


def _seed_words(*key: int, n: int) -> np.ndarray:
    return np.random.SeedSequence(list(key)).generate_state(n, dtype=np.uint64)


class Rollouts:
    """Run linear or callable policies on CartPole episodes given by seed words."""

    def __init__(self) -> None:
        import gymnasium

        self.gym = gymnasium
        self.single = gymnasium.make("CartPole-v1").unwrapped
        self._vecs: dict[int, object] = {}
        self.steps = 0

    def _vec(self, n: int):
        if n not in self._vecs:
            v = self.gym.make_vec("CartPole-v1", num_envs=n,
                                  vectorization_mode="vector_entry_point",
                                  max_episode_steps=MAX_STEPS + 1)
            v.reset(seed=0)
            self._vecs[n] = v
        return self._vecs[n]

    def returns(self, policy, seeds: np.ndarray) -> np.ndarray:
        """``policy(obs (n, 4)) -> actions (n,)``; returns float (n,)."""
        n = len(seeds)
        vec = self._vec(n)
        u = vec.unwrapped
        for i, s in enumerate(seeds):
            self.single.reset(seed=int(s))
            u.state[:, i] = self.single.state
        u.steps[:] = 0
        u.prev_done[:] = False
        obs = u.state.T.astype(np.float32)
        alive = np.ones(n, dtype=bool)
        ret = np.zeros(n)
        for _ in range(MAX_STEPS):
            a = np.asarray(policy(obs), dtype=np.int64)
            obs, r, term, trunc, _ = vec.step(a)
            ret[alive] += 1.0
            self.steps += int(alive.sum())
            alive &= ~(term | trunc)
            if not alive.any():
                break
        return ret


def _row(method, seed, gens, test, check, steps, wall, solved):
    return {"method": method, "seed": seed, "solved": solved,
            "generations": gens if solved else None, "test_return": test,
            "check_return": check, "env_steps": steps, "wall_s": round(wall, 2)}


# -- samuel -------------------------------------------------------------------------------------


SAMUEL_OPTIONS: dict[str, str] = {}
"""Options of the gym:CartPole-v1 domain for the samuel runs (``--set KEY=VALUE``)."""


def run_samuel(seed: int, generations: int, verbose: bool = False) -> dict:
    from samuel import domains
    from samuel.learn.loop import Learner, initial_population
    from samuel.learn.settings import LearnSettings

    domain = domains.make("gym:CartPole-v1", **SAMUEL_OPTIONS)
    s = LearnSettings(generations=generations, test_interval=1, test_episodes=TEST_EPISODES,
                      seed=seed)
    t0 = time.perf_counter()
    learner = Learner(domain, s, initial_population(domain, s))
    tested = {}
    test_plan = learner.test_plan

    def capture(plan, episodes, *args, **kw):  # the generation's champion, as tested
        tested["plan"] = plan
        return test_plan(plan, episodes, *args, **kw)

    learner.test_plan = capture
    steps = 0
    scale = domain.return_hi - domain.return_lo
    while learner.generation <= generations:
        rec = learner.step()
        steps += int(round(rec["mean_payoff"] * scale * s.population * s.episodes))
        test = rec["test_payoff"] * scale
        steps += int(round(test * TEST_EPISODES))
        if verbose:
            print(f"  samuel s{seed} gen {rec['generation']:>2} train mean "
                  f"{rec['mean_payoff'] * scale:6.1f} test {test:6.1f} rules "
                  f"{rec['mean_rules']:.1f}", file=sys.stderr, flush=True)
        if test >= SOLVED:
            champion = tested["plan"]
            wall = time.perf_counter() - t0
            check = learner.test_plan(champion, TEST_EPISODES, stream=5).fitness() * scale
            row = _row("samuel", seed, rec["generation"], test, check, steps, wall, True)
            row["rules"] = len(champion.rules)
            return row
    wall = time.perf_counter() - t0
    return _row("samuel", seed, None, test, None, steps, wall, False)


# -- CMA-ES ------------------------------------------------------------------------------------


def _linear(w: np.ndarray):
    return lambda obs: (obs @ w[:4] + w[4] > 0).astype(np.int64)


def run_cma(seed: int, generations: int, verbose: bool = False) -> dict:
    import cma

    roll = Rollouts()
    t0 = time.perf_counter()
    es = cma.CMAEvolutionStrategy(np.zeros(5), 0.5, {"seed": seed + 1, "verbose": -9})
    test = 0.0
    for g in range(generations + 1):
        xs = es.ask()
        seeds = _seed_words(seed, 0, g, n=TRAIN_EPISODES)
        fit = [roll.returns(_linear(np.asarray(x)), seeds).mean() for x in xs]
        es.tell(xs, [-f for f in fit])
        mean = np.asarray(es.mean)
        test = roll.returns(_linear(mean), _seed_words(seed, 1, g, n=TEST_EPISODES)).mean()
        if verbose:
            print(f"  cma s{seed} gen {g:>2} best {max(fit):6.1f} test {test:6.1f}",
                  file=sys.stderr, flush=True)
        if test >= SOLVED:
            wall = time.perf_counter() - t0
            check = roll.returns(_linear(mean), _seed_words(seed, 5, g, n=TEST_EPISODES)
                                 ).mean()
            return _row("cma", seed, g, float(test), float(check), roll.steps, wall, True)
    return _row("cma", seed, None, float(test), None, roll.steps, time.perf_counter() - t0,
                False)


# -- NEAT ---------------------------------------------------------------------------------------

_NEAT_CONFIG = """
[NEAT]
fitness_criterion     = max
fitness_threshold     = 1e9
no_fitness_termination = true
pop_size              = 100
reset_on_extinction   = false

[DefaultGenome]
activation_default      = sigmoid
activation_mutate_rate  = 0.0
activation_options      = sigmoid
aggregation_default     = sum
aggregation_mutate_rate = 0.0
aggregation_options     = sum
bias_init_mean          = 0.0
bias_init_stdev         = 1.0
bias_max_value          = 30.0
bias_min_value          = -30.0
bias_mutate_power       = 0.5
bias_mutate_rate        = 0.7
bias_replace_rate       = 0.1
compatibility_disjoint_coefficient = 1.0
compatibility_weight_coefficient   = 0.5
conn_add_prob           = 0.5
conn_delete_prob        = 0.5
enabled_default         = True
enabled_mutate_rate     = 0.01
feed_forward            = True
initial_connection      = full
node_add_prob           = 0.2
node_delete_prob        = 0.2
num_hidden              = 0
num_inputs              = 4
num_outputs             = 1
response_init_mean      = 1.0
response_init_stdev     = 0.0
response_max_value      = 30.0
response_min_value      = -30.0
response_mutate_power   = 0.0
response_mutate_rate    = 0.0
response_replace_rate   = 0.0
weight_init_mean        = 0.0
weight_init_stdev       = 1.0
weight_max_value        = 30
weight_min_value        = -30
weight_mutate_power     = 0.5
weight_mutate_rate      = 0.8
weight_replace_rate     = 0.1

[DefaultSpeciesSet]
compatibility_threshold = 3.0

[DefaultStagnation]
species_fitness_func = max
max_stagnation       = 20
species_elitism      = 2

[DefaultReproduction]
elitism            = 2
survival_threshold = 0.2
"""


def _net_policy(net):
    def act(obs):
        return np.array([1 if net.activate(row.tolist())[0] > 0.5 else 0 for row in obs])
    return act


def run_neat(seed: int, generations: int, verbose: bool = False) -> dict:
    import neat

    with tempfile.NamedTemporaryFile("w", suffix=".ini", delete=False) as f:
        f.write(_NEAT_CONFIG)
        path = f.name
    config = neat.Config(neat.DefaultGenome, neat.DefaultReproduction,
                         neat.DefaultSpeciesSet, neat.DefaultStagnation, path)
    Path(path).unlink()
    roll = Rollouts()
    t0 = time.perf_counter()
    pop = neat.Population(config, seed=seed + 1)
    state = {"gen": 0, "test": 0.0, "done": None}

    def fitness(genomes, cfg):
        g = state["gen"]
        seeds = _seed_words(seed, 0, g, n=TRAIN_EPISODES)
        best, best_fit = None, -math.inf
        for _, genome in genomes:
            net = neat.nn.FeedForwardNetwork.create(genome, cfg)
            genome.fitness = float(roll.returns(_net_policy(net), seeds).mean())
            if genome.fitness > best_fit:
                best, best_fit = genome, genome.fitness
        net = neat.nn.FeedForwardNetwork.create(best, cfg)
        test = roll.returns(_net_policy(net), _seed_words(seed, 1, g, n=TEST_EPISODES)).mean()
        state["test"] = float(test)
        if verbose:
            print(f"  neat s{seed} gen {g:>2} best {best_fit:6.1f} test {test:6.1f}",
                  file=sys.stderr, flush=True)
        if test >= SOLVED and state["done"] is None:
            wall = time.perf_counter() - t0
            check = roll.returns(_net_policy(net), _seed_words(seed, 5, g, n=TEST_EPISODES)
                                 ).mean()
            state["done"] = _row("neat", seed, g, float(test), float(check), roll.steps,
                                 wall, True)
            for _, genome in genomes:  # stop the run: reach the fitness threshold
                genome.fitness = max(genome.fitness, 2e9) if genome is best else \
                    genome.fitness
        state["gen"] = g + 1

    config.no_fitness_termination = False
    try:
        pop.run(fitness, generations + 1)
    except neat.CompleteExtinctionException:
        pass
    if state["done"] is not None:
        return state["done"]
    return _row("neat", seed, None, state["test"], None, roll.steps,
                time.perf_counter() - t0, False)


RUNNERS = {"samuel": run_samuel, "cma": run_cma, "neat": run_neat}


def _seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b) + 1)) if b else [int(a)]
    return out


def summary(rows: list[dict]) -> str:
    lines = ["| method | seed | solved at generation | test mean return | check mean return "
             "| env steps | wall time (s) |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        gen = r["generations"] if r["solved"] else "not solved"
        check = f"{r['check_return']:.1f}" if r["check_return"] is not None else "-"
        lines.append(f"| {r['method']} | {r['seed']} | {gen} | {r['test_return']:.1f} | "
                     f"{check} | {r['env_steps']:,} | {r['wall_s']:.1f} |")
    for m in dict.fromkeys(r["method"] for r in rows):
        mine = [r for r in rows if r["method"] == m]
        ok = [r for r in mine if r["solved"]]
        if not ok:
            lines.append(f"\n{m}: solved 0/{len(mine)}")
            continue
        med = {k: float(np.median([r[k] for r in ok]))
               for k in ("generations", "env_steps", "wall_s")}
        lines.append(f"\n{m}: solved {len(ok)}/{len(mine)}; median over solved runs: "
                     f"{med['generations']:.0f} generations, {med['env_steps']:,.0f} env "
                     f"steps, {med['wall_s']:.1f} s")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", default="samuel,cma,neat")
    ap.add_argument("--seeds", default="0-9")
    ap.add_argument("--generations", type=int, default=50)
    ap.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    ap.add_argument("--verbose", action="store_true", help="one line per generation")
    ap.add_argument("--set", dest="options", action="append", default=[], metavar="KEY=VALUE",
                    help="an option of the gym:CartPole-v1 domain for samuel")
    args = ap.parse_args(argv)
    SAMUEL_OPTIONS.update(o.split("=", 1) for o in args.options)
    rows = []
    for method in args.methods.split(","):
        for seed in _seeds(args.seeds):
            row = RUNNERS[method](seed, args.generations, args.verbose)
            print(json.dumps(row), flush=True)
            rows.append(row)
            if args.json:
                Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
    print(summary(rows))


if __name__ == "__main__":
    main()
