"""The benchmark's figures come out as documented (values are measured, not asserted)."""

import resource
import statistics

from samuel import domains
from samuel.cps.evaluate import evaluate
from samuel.cps.rng import episode_seeds
from samuel.lang.parse import load_plan
from samuel.run.bench import _bound_text, decision_rate, paired_speedup


def test_paired_speedup_times_the_same_generation_both_ways():
    r = paired_speedup("reach", rounds=2, population=20, episodes=5, warmup=1)
    assert len(r["runs"]) == len(r["seconds_1"]) == len(r["seconds_2"]) == 2
    assert r["median"] > 0
    assert min(r["seconds_1"] + r["seconds_2"]) >= 0
    # the serial generation ran here; the pool's did its evaluations in the workers
    assert len(r["cpu_1"]) == len(r["cpu_2_main"]) == len(r["cpu_2_workers"]) == 2
    # the workers' CPU clock ticks every 10 ms: a round may read 0, not both rounds
    assert min(r["cpu_1"]) > 0 and min(r["cpu_2_workers"]) >= 0
    assert sum(r["cpu_2_workers"]) > 0
    cpu = zip(r["cpu_1"], r["cpu_2_main"], r["cpu_2_workers"], strict=True)
    assert r["cpu_bound"] == statistics.median(2 * a / (b + c) for a, b, c in cpu)
    # and on threads, paired with the same serial rounds
    assert len(r["runs_threads"]) == len(r["seconds_threads"]) == len(r["cpu_threads"]) == 2
    assert abs(r["threads_median"] - statistics.median(r["runs_threads"])) <= 1e-3
    assert min(r["cpu_threads"]) > 0
    assert r["cpu_bound_threads"] == statistics.median(
        2 * a / b for a, b in zip(r["cpu_1"], r["cpu_threads"], strict=True))
    # the workers' own peak memory: a spawned process with numba loaded, below this one's
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    assert 30 < r["workers_peak_mb"] < own + 200


def test_a_cpu_bound_above_two_is_said_as_two():
    assert _bound_text(1.87, "the pool") == "two full cores would give 1.87"
    assert _bound_text(2.5, "the pool") == \
        "two full cores would give 2.00 (the pool spent 80% of the serial CPU)"
    assert "nan" not in _bound_text(float("nan"), "the pool")  # a worker died


def test_decision_rate_counts_steps():
    r = decision_rate(domains.make("auv"), 8, plans=2, episodes=2, repeats=1)
    assert r["median"] > 0 and r["mean_episode_steps"] >= 1
    # the compiled loop alone is part of the whole call, so it runs at least as fast
    assert r["kernel_median"] >= r["median"] and 0.0 < r["setup_share"] < 1.0


def test_evaluate_adds_its_phase_timings():
    d = domains.make("auv")
    plan = load_plan(d.initial_plan_path(), d)
    phases = {"kernel": 1.0}
    evaluate(d, [plan], episode_seeds(1, 0, 0, 3)[None], timings=phases)
    assert set(phases) == {"setup", "kernel", "write_back"}
    assert phases["kernel"] > 1.0 and phases["setup"] > 0.0 and phases["write_back"] >= 0.0


def test_machine_gauge_times_the_loop_alone_and_two_at_once():
    from samuel.run.bench import machine_gauge

    g = machine_gauge(20_000)
    assert g["loops"] == 20_000 and g["alone"] > 0 and len(g["two_at_once"]) == 2
    assert g["two_cores"] == 2.0 * g["alone"] / max(g["two_at_once"])


def test_bare_loop_has_the_auvs_tile_and_time_limit():
    """The yardstick's field and fuel are literals (numba's cache would not see a change in
    another module), so they are checked against the AUV's chosen parameters here."""
    from samuel.domains.auv import CHOSEN
    from samuel.run.bareloop import FIELD_W, STEPS
    assert FIELD_W == CHOSEN["field_w"] and STEPS == CHOSEN["steps"]
    assert CHOSEN["speed_scale"] == 1.0  # the bare loop moves speed units per decision


def test_bare_loop_runs_whole_episodes_and_repeats_itself():
    from samuel.run.bareloop import _VALUES, _episodes, bare_rate

    assert len(_VALUES) == 13  # the 13 sensors
    steps = _episodes(50, 64, 3, _VALUES)
    assert steps == _episodes(50, 64, 3, _VALUES)  # seeded: the same plan and fields
    assert 50 <= steps <= 50 * 160  # every episode takes a step and ends by the time limit
    assert steps != _episodes(50, 64, 4, _VALUES)
    r = bare_rate(episodes=20, repeats=2)
    assert r["median"] > 0 and len(r["runs"]) == 2 and r["rules"] == 64
    assert 1 <= r["mean_episode_steps"] <= 160


def test_protocol_speedup_runs_the_main_job_both_ways_with_the_same_results():
    from samuel.run.bench import protocol_speedup

    r = protocol_speedup(rounds=2, runs=2, generations=1, population=6, episodes=2)
    assert len(r["runs"]) == len(r["seconds_1"]) == len(r["seconds_2"]) == 2
    assert min(r["seconds_1"] + r["seconds_2"]) > 0
    assert abs(r["median"] - statistics.median(r["runs"])) <= 1e-3
    assert r["protocol"] == {"runs": 2, "generations": 1, "population": 6, "episodes": 2}
    assert r["same_results"] is True
