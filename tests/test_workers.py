"""seepp.core.workers: a map over forked processes keeps the order and the results."""

import os

from seepp.core.workers import map_forked


def test_a_forked_map_returns_each_result_in_order_from_other_processes():
    here = os.getpid()
    ticks = []
    results = map_forked(lambda i: (i * i, os.getpid()), 7, workers=2, advance=lambda n=1: ticks.append(n))
    assert [square for square, _ in results] == [i * i for i in range(7)]
    assert here not in {pid for _, pid in results}  # a closure, run where it was forked to
    assert len(ticks) == 7


def test_one_worker_runs_here():
    assert map_forked(lambda i: os.getpid(), 3, workers=1) == [os.getpid()] * 3
