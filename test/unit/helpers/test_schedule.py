"""The suite's order on several workers (test/helpers/schedule.py)."""

from __future__ import annotations

from helpers.schedule import share_sizes, spread


def test_shares_are_the_sizes_worksteal_first_sends():
    assert share_sizes(795, 2) == [397, 398]
    assert share_sizes(10, 3) == [3, 3, 4]
    assert sum(share_sizes(7, 4)) == 7


def test_the_longest_lead_the_shares_and_the_totals_balance():
    items = [f't{i}' for i in range(20)]
    costs: list[float | None] = [None] * 20
    for i, c in {3: 140, 5: 120, 9: 85, 11: 75, 12: 45, 15: 40, 16: 20, 17: 20}.items():
        costs[i] = c
    order = spread(items, costs, 2)
    assert sorted(order) == sorted(items)                  # nothing lost or doubled
    first, second = order[:10], order[10:]
    assert first[0] == 't3' and second[0] == 't5'          # each share starts with a long one
    cost = dict(zip(items, costs, strict=True))
    totals = [sum(cost[t] or 0 for t in share) for share in (first, second)]
    assert abs(totals[0] - totals[1]) <= 20, totals        # LPT: 140+75+45+20 vs 120+85+40+20
    light = [t for t in order if cost[t] is None]
    assert light == [t for t in items if cost[t] is None]  # the rest keep their own order


def test_one_worker_or_none_heavy_keeps_the_order():
    items = list('abcdef')
    assert spread(items, [None, 5, None, 9, None, None], 1) == items
    assert spread(items, [None] * 6, 3) == items


def test_more_heavy_than_a_share_holds_go_to_the_others():
    items = list('abcd')
    order = spread(items, [4, 3, 2, 1], 2)
    assert sorted(order) == items and len(order) == 4
