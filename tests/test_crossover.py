"""CROSSOVER (paper 2.3.2.4) and the worker's hand-over of modified plans."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from samuel import domains
from samuel.cps.rng import episode_seeds
from samuel.lang.rule import ControlStats, Members, Plan, Range, Rule
from samuel.learn.crossover import clusters, crossover
from samuel.learn.loop import initial_population
from samuel.learn.settings import LearnSettings
from samuel.learn.worker import generation_task


def rule(rid: int, mean: float = 0.5) -> Rule:
    return Rule(conditions={"range": Range(0, rid)}, actions={"turn": Members((0,))},
                stats={"turn": ControlStats.fresh(mean, 0.1, 0.0)}, id=rid)


def plan(*ids: int) -> Plan:
    return Plan([rule(i) for i in ids])


def test_cluster_is_the_rules_of_one_success_still_in_the_plan():
    p = plan(1, 2, 3, 4, 5)
    # rule 9 fired in that success but has been deleted since: ignored
    units = clusters(p, [(2, 4, 9)], np.random.default_rng(0))
    assert [[r.id for r in u] for u in units] == [[2, 4], [1], [3], [5]]


def test_no_success_or_no_clustering_gives_singletons():
    p = plan(1, 2, 3)
    for units in (clusters(p, [], np.random.default_rng(0)),
                  clusters(p, [(1, 2)], np.random.default_rng(0), clustering=False)):
        assert [[r.id for r in u] for u in units] == [[1], [2], [3]]


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 12), st.integers(1, 12), st.integers(0, 2**32 - 1))
def test_children_share_the_units_and_neither_is_empty(na, nb, seed):
    a, b = plan(*range(1, na + 1)), plan(*range(100, 100 + nb))
    rng = np.random.default_rng(seed)
    wins_a = [tuple(range(1, min(na, 3) + 1))]
    share = bool(seed % 2)
    c1, c2 = crossover(a, wins_a, b, [], rng, share=share)
    ids1, ids2 = [r.id for r in c1.rules], [r.id for r in c2.rules]
    assert ids1 and ids2
    assert sorted(ids1 + ids2) == sorted([r.id for r in a.rules + b.rules])  # disjoint ids
    cluster = set(wins_a[0])
    assert cluster <= set(ids1) or cluster <= set(ids2)  # the cluster travels whole
    assert all(x is not y for x in c1.rules + c2.rules for y in a.rules + b.rules)


def test_a_rule_both_parents_carry_goes_to_both_children_the_stronger_copy():
    a = Plan([rule(1, 0.9), rule(2), rule(4)])
    b = Plan([rule(1, 0.2), rule(3), rule(5)])
    for seed in range(20):
        c1, c2 = crossover(a, [(1, 2)], b, [], np.random.default_rng(seed))
        for c in (c1, c2):
            ones = [r for r in c.rules if r.id == 1]
            assert [r.stats["turn"].mean for r in ones] == [0.9]
        assert sorted(r.id for r in c1.rules + c2.rules if r.id != 1) == [2, 3, 4, 5]


def test_identical_parents_give_identical_children():
    a = plan(1, 2, 3, 4)
    c1, c2 = crossover(a, [(1, 2)], a.copy(), [(3, 4)], np.random.default_rng(0))
    assert [r.id for r in c1.rules] == [r.id for r in c2.rules] == [1, 2, 3, 4]


def test_without_sharing_a_child_given_both_copies_keeps_the_stronger():
    a = Plan([rule(1, 0.9), rule(2)])
    b = Plan([rule(1, 0.2), rule(3)])
    both = 0
    for seed in range(40):
        c1, c2 = crossover(a, [], b, [], np.random.default_rng(seed), share=False)
        for c in (c1, c2):
            assert len({r.id for r in c.rules}) == len(c.rules)
        if sum(r.id == 1 for r in c1.rules + c2.rules) == 1:  # both copies met in a child
            both += 1
            assert [r.stats["turn"].mean for r in c1.rules + c2.rules if r.id == 1] == [0.9]
    assert both > 0


def test_worker_results_do_not_depend_on_the_split():
    d = domains.make("reach")
    s = LearnSettings(population=6, episodes=8, seed=3)
    pop = initial_population(d, s)

    def run(groups):
        out = []
        for a, b in groups:
            part = [p.copy() for p in pop[a:b]]
            seeds = np.stack([episode_seeds(s.seed, 0, a + k, s.episodes)
                              for k in range(b - a)])
            sent = [p.copy() for p in part]  # what a worker process would get
            results = generation_task((d, sent, seeds, s, 0, a))
            for plan, there, e in zip(part, sent, results, strict=True):
                e.adopt(plan, d.controls)
                assert repr(plan) == repr(there)  # the statistics came back
                out.append(e)
        counter = iter(range(1000, 10**6))
        return [(e.payoff, e.successes, repr(e.modified(lambda: next(counter))))
                for e in out]

    assert run([(0, 6)]) == run([(0, 1), (1, 4), (4, 6)])


def _fired_reference(plan: Plan, trace) -> list[tuple[int, ...]]:
    """fired_in_successes as first written: episode by episode."""
    n = len(plan.rules)
    out = []
    for e in trace.successes:
        won = np.unique(np.asarray(trace.winners[e, : trace.steps[e]]).ravel())
        out.append(tuple(sorted({plan.rules[int(r)].id for r in won if 0 <= r < n})))
    return out


@given(st.integers(0, 2**32 - 1), st.integers(1, 30), st.booleans())
@settings(max_examples=120, deadline=None)
def test_fired_in_successes_lists_each_successes_winners(seed, n_rules, repeat_ids):
    from samuel.cps.trace import SUCCESS, Trace
    from samuel.learn.worker import fired_in_successes

    g = np.random.default_rng(seed)
    n_e, n_t, n_c = int(g.integers(1, 8)), int(g.integers(1, 12)), int(g.integers(1, 3))
    ids = g.permutation(1000)[:n_rules] if not repeat_ids else g.integers(0, 5, n_rules)
    plan = Plan([Rule({}, {"turn": Members((0,))}, id=int(i)) for i in ids])
    status = np.where(g.random(n_e) < 0.6, SUCCESS, 2)
    steps = g.integers(0, n_t + 1, n_e)
    winners = g.integers(-1, n_rules + 2, (n_e, n_t, n_c)).astype(np.int16)
    trace = Trace(np.zeros(n_e), status, steps, winners=winners)
    assert fired_in_successes(plan, trace) == _fired_reference(plan, trace)


def test_the_evaluations_statistics_table_is_the_rules_own() -> None:
    """stats_table from the evaluation's arrays equals reading every rule, NaN and all,
    including a rule holding statistics for a control it does not name."""
    from samuel.cps.evaluate import evaluate
    from samuel.learn.worker import stats_table

    dom = domains.make("auv")
    s = LearnSettings.for_domain(dom, population=6, seed=3)
    plans = initial_population(dom, s, None)
    odd = Rule({"range": Range(0, 500)}, {"turn": Members((0,))},
               {"turn": ControlStats(), "speed": ControlStats(0.3, 0.1, 0.2, 4, 2, 1)})
    plans[0].rules.append(odd)
    plans[0].rules.append(Rule({"bearing": Range(1, 3)}, {"turn": Members((5,))}))
    seeds = np.stack([episode_seeds(3, 0, k, 5) for k in range(len(plans))])
    traces = evaluate(dom, plans, seeds)
    for plan, trace in zip(plans, traces, strict=True):
        assert trace.stats is not None
        np.testing.assert_array_equal(stats_table(plan, dom.controls, trace),
                                      stats_table(plan, dom.controls))
    table = stats_table(plans[0], dom.controls, traces[0])
    assert np.isnan(table[-1, 1]).all() and not np.isnan(table[-1, 0]).any()
    assert not np.isnan(table[-2]).any()  # statistics for "speed", which it does not name
