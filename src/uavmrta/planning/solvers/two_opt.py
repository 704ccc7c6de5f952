"""2-opt on one robot's tour, the paper's post-processing of the GA's routes.

A move reverses the visiting order of a segment of the tour depot -> route -> depot. Costs may be
asymmetric (instances with precomputed costs), so the reversed segment is priced in its new
direction from prefix sums of the forward and backward leg costs, not assumed unchanged.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit
from numpy.typing import NDArray

_EPSILON = 1e-9
"""Least improvement a move must make, relative to the tour's cost: an absolute epsilon is below
the rounding error of the prefix sums once costs pass about 1e7, and two reversals that each
look better by rounding then alternate for ever (a 1e19-cost instance hung ``plan`` so)."""


@njit(cache=True)
def prefix_costs(
    tour: NDArray[np.int64],
    cost: NDArray[np.float64],
    forward: NDArray[np.float64],
    backward: NDArray[np.float64],
    start: int,
) -> None:
    """Fill ``forward[p]`` and ``backward[p]``, p >= ``start`` (>= 1), with the cost of the tour
    up to position p in its direction and against it: what `reversal_gain` prices from."""
    for p in range(start, tour.shape[0]):
        forward[p] = forward[p - 1] + cost[tour[p - 1], tour[p]]
        backward[p] = backward[p - 1] + cost[tour[p], tour[p - 1]]


@njit(cache=True)
def reversal_gain(
    tour: NDArray[np.int64],
    cost: NDArray[np.float64],
    forward: NDArray[np.float64],
    backward: NDArray[np.float64],
    i: int,
    j: int,
) -> float:
    """Return how much reversing ``tour[i..j]`` shortens the tour, the reversed segment priced
    in its new direction (`prefix_costs`), so asymmetric costs are right."""
    before = cost[tour[i - 1], tour[i]] + cost[tour[j], tour[j + 1]] + forward[j] - forward[i]
    after = cost[tour[i - 1], tour[j]] + cost[tour[i], tour[j + 1]] + backward[j] - backward[i]
    return before - after


@njit(cache=True)
def _two_opt(tour: NDArray[np.int64], cost: NDArray[np.float64]) -> None:
    """Improve ``tour`` (depot at both ends) in place until no reversal shortens it."""
    n = tour.shape[0]
    forward = np.zeros(n, dtype=np.float64)
    backward = np.zeros(n, dtype=np.float64)
    improved = True
    while improved:
        improved = False
        prefix_costs(tour, cost, forward, backward, 1)
        total = max(forward[n - 1], backward[n - 1])
        threshold = _EPSILON * max(1.0, total) if np.isfinite(total) else _EPSILON
        for i in range(1, n - 2):
            for j in range(i + 1, n - 1):
                if reversal_gain(tour, cost, forward, backward, i, j) > threshold:
                    tour[i : j + 1] = tour[i : j + 1][::-1].copy()
                    improved = True
                    break
            if improved:
                break


def two_opt(route: Sequence[int], cost: NDArray[np.float64]) -> list[int]:
    """Return the route (depot left out) after 2-opt under one robot's cost matrix c(i, i', k).

    The result never costs more than the input.
    """
    if len(route) < 2:
        return list(route)
    tour = np.array([0, *route, 0], dtype=np.int64)
    _two_opt(tour, np.ascontiguousarray(cost, dtype=np.float64))
    return [int(i) for i in tour[1:-1]]
