"""The parallel map's job order: the longest first (Graham's LPT rule), by hand."""

from __future__ import annotations

from mrisim.parallel import longest_first, parallel_map


def _square(x: int) -> int:
    return x * x


def test_longest_first_orders_by_cost_and_keeps_ties_in_order():
    jobs = [("a", (1,)), ("b", (2,)), ("c", (3,)), ("d", (4,))]
    cost = {"a": 1.0, "b": 5.0, "c": 1.0, "d": 3.0}
    assert [k for k, _ in longest_first(jobs, cost.__getitem__)] == ["b", "d", "a", "c"]


def test_lpt_order_ends_two_workers_sooner_than_the_given_order():
    """Jobs 1, 1, 2 (in that order) on two workers: greedy start ends at 3, LPT at 2."""

    def makespan(order: list[float]) -> float:
        free = [0.0, 0.0]
        for c in order:
            i = free.index(min(free))
            free[i] += c
        return max(free)

    jobs = [(i, (c,)) for i, c in enumerate([1.0, 1.0, 2.0])]
    ordered = longest_first(jobs, lambda key: jobs[key][1][0])
    assert makespan([c for _, (c,) in jobs]) == 3.0
    assert makespan([c for _, (c,) in ordered]) == 2.0


def test_parallel_map_in_process_returns_every_key():
    out = dict(parallel_map(_square, [(k, (k,)) for k in range(5)], workers=1))
    assert out == {k: k * k for k in range(5)}
