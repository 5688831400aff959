"""How a data set's runs are grouped into lockstep batches (workbench/executors.plan_tasks).

A finished lane still costs its share of every step of its batch, so a batch holds runs of
similar length: the next run joins only if it is at least half as long as the batch's first.
The Step I set (spec examples.md / docs/workbench.md: seven 85 500-s incipient runs, two of
5 100 s, one of 2 400 s, 34 of 1 500 s and the 1 500-s reference) on two workers must then put
the seven long runs in batches of their own, 4 + 3 (dealt longest first to the least loaded
worker), and never carry a 1 500-s run along with them.
"""

from __future__ import annotations

import dataclasses
from collections import Counter

from dablib_fmi.workbench import plans
from dablib_fmi.workbench.executors import plan_tasks

CFG = plans.GenConfig(kind="benchmark", step="1", engine="core")


def _lengths(tasks) -> list[list[float]]:
    return [[s.t_stop for s in t] for t in tasks]


def test_step1_horizons_are_the_documented_ones():
    got = Counter(s.t_stop for s in plans.step1_plan())
    assert got == {85500.0: 7, 5100.0: 2, 2400.0: 1, 1500.0: 35}


def test_step1_on_two_workers_keeps_the_long_runs_together():
    plan = plans.step1_plan()
    tasks = plan_tasks(plan, CFG, 2, 8)
    assert sorted(s.run_id for t in tasks for s in t) == sorted(s.run_id for s in plan)
    lengths = _lengths(tasks)
    assert lengths[:2] == [[85500.0] * 4, [85500.0] * 3]  # longest first, 4 + 3
    for t in lengths:
        assert 1 <= len(t) <= 8
        assert t == sorted(t, reverse=True) and all(2.0 * x >= t[0] for x in t), t


def test_similar_lengths_rule_on_a_hand_made_set():
    """One worker, 4 lanes, derived by hand from the rule (a new batch when the batch is full
    or when a run is below half the batch's first): 100 90 60 50 (full) | 49 30 25 (24 < 24.5)
    | 24 12 (11 < 12) | 11."""
    base = plans.step1_plan(["f1"], ["abrupt-large"], t_stop=1.0)[0]

    lengths = [100.0, 90.0, 60.0, 50.0, 49.0, 30.0, 25.0, 24.0, 12.0, 11.0]
    plan = [dataclasses.replace(base, seed=i, t_stop=t) for i, t in enumerate(lengths)]
    got = sorted(_lengths(plan_tasks(plan, CFG, 1, 4)), key=lambda t: -t[0])
    assert got == [[100.0, 90.0, 60.0, 50.0], [49.0, 30.0, 25.0], [24.0, 12.0], [11.0]]
