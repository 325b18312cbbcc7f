"""The suite's order for several pytest-xdist workers: the longest tests first, spread evenly.

`--dist worksteal` hands worker i the i-th contiguous 1/N of the collected list, then lets an
idle worker steal the back half of the longest queue. In the files' order the longest tests
(whole graphs: the demos, the bench) sat in the middle of worker 0's share and were stolen
late, so the two longest often ran last and together, with the other worker idle before.
`spread` puts the tests marked `heavy(cost)` at the front of the shares, each share getting
the next longest while its total is the smallest (longest processing time first), and fills
every share to the size worksteal gives it with the rest in their own order. The costs are
rough seconds for scheduling only (from `--durations`); nothing is asserted on them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeVar

T = TypeVar('T')

__all__ = ['share_sizes', 'spread']


def share_sizes(n_items: int, workers: int) -> list[int]:
    """How many of n_items worksteal's first distribution gives each of `workers` (in order)."""
    sizes, left = [], n_items
    for i in range(workers):
        sizes.append(left // (workers - i))
        left -= sizes[-1]
    return sizes


def spread(items: Sequence[T], costs: Sequence[float | None], workers: int) -> list[T]:
    """`items` reordered for `workers` (see the module); costs[i] is item i's, None if light.
    The same input gives the same order (every worker must collect the same list)."""
    if workers < 2 or len(items) < workers:
        return list(items)
    heavy = sorted((i for i, c in enumerate(costs) if c is not None),
                   key=lambda i: (-float(costs[i]), i))
    sizes = share_sizes(len(items), workers)
    shares: list[list[T]] = [[] for _ in range(workers)]
    totals = [0.0] * workers
    for i in heavy:
        open_ = [w for w in range(workers) if len(shares[w]) < sizes[w]]
        w = min(open_, key=lambda k: (totals[k], k))
        shares[w].append(items[i])
        totals[w] += float(costs[i])
    light = iter(items[i] for i, c in enumerate(costs) if c is None)
    for w in range(workers):
        while len(shares[w]) < sizes[w]:
            shares[w].append(next(light))
    return [item for share in shares for item in share]
