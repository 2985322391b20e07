"""The benchmark's figures come out as documented (values are measured, not asserted)."""

from samuel import domains
from samuel.run.bench import decision_rate, paired_speedup


def test_paired_speedup_times_the_same_generation_both_ways():
    r = paired_speedup("reach", rounds=2, population=10, episodes=2, warmup=1)
    assert len(r["runs"]) == len(r["seconds_1"]) == len(r["seconds_2"]) == 2
    assert r["median"] > 0
    assert min(r["seconds_1"] + r["seconds_2"]) >= 0


def test_decision_rate_counts_steps():
    r = decision_rate(domains.make("auv"), 8, plans=2, episodes=2, repeats=1)
    assert r["median"] > 0 and r["mean_episode_steps"] >= 1
