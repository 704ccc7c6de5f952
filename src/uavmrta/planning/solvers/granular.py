"""Granular 2-opt and or-opt for ``ga-lns``'s polish of long routes, in numba.

Measured at 1000 sites (2000 tasks, 15 robots; ``benchmarks/lns_throughput.py``), the polish
of the routes a move changed took 21.7 ms of a move's 23 ms: the full 2-opt and or-opt try every
pair of positions, O(n^2) per pass, and start the pass again after every improvement. The
granular versions (after Toth and Vigo's granular neighbourhoods, INFORMS J. Computing 15(4),
2003) only try a move when a leg it creates joins a site to one of its ``near`` nearest sites
of the same tour (or to the depot), so a pass is O(n near), and after an improvement the pass
goes on where it was. Both keep the depot at both ends and never lengthen the tour; costs may
be asymmetric (a reversed segment is priced in its new direction, as in `two_opt`).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from uavmrta.planning.solvers.two_opt import prefix_costs, reversal_gain

_TOLERANCE = 1e-9


@njit(cache=True)
def tour_neighbours(
    tour: NDArray[np.int64], neighbours: NDArray[np.int64], near: int, where: NDArray[np.int64]
) -> NDArray[np.int64]:
    """Return ``[site, :]``: the ``near`` other sites of the tour nearest ``site`` (the depot
    never listed), -1 where the tour has fewer, from the problem's lists of all sites by
    proximity (``neighbours``, computed once per problem) and the tour's positions (``where``,
    0 off the tour). A site's list is walked until ``near`` are found on the tour, so the
    lists of a tour cost about ``near`` times the number of sites, whatever its length."""
    n = tour.shape[0]
    out = np.full((neighbours.shape[0], near), -1, dtype=np.int64)
    for i in range(n - 1):  # the depot's row once
        a = tour[i]
        m = 0
        for c in neighbours[a]:
            if m >= near:
                break
            if where[c] > 0 and c != a:
                out[a, m] = c
                m += 1
    return out


@njit(cache=True)
def changed_sites(
    tour: NDArray[np.int64], route: NDArray[np.int64], length: int
) -> NDArray[np.bool_]:
    """Mark the sites of ``tour`` whose predecessor or successor is not what it was in
    ``route[:length]`` (the robot's route before the move; depot left out): where a granular
    polish looks for moves (indexed by site, sized by ``route``)."""
    sites = route.shape[0]
    previous = np.full(sites, -1, dtype=np.int64)
    following = np.full(sites, -1, dtype=np.int64)
    for p in range(length):
        previous[route[p]] = route[p - 1] if p > 0 else 0
        following[route[p]] = route[p + 1] if p < length - 1 else 0
    active = np.zeros(sites, dtype=np.bool_)
    for p in range(1, tour.shape[0] - 1):
        site = tour[p]
        active[site] = previous[site] != tour[p - 1] or following[site] != tour[p + 1]
    return active


@njit(cache=True)
def _positions(tour: NDArray[np.int64], where: NDArray[np.int64]) -> None:
    """``where[site]``: the position of each site of the tour but the depot's."""
    for p in range(1, tour.shape[0] - 1):
        where[tour[p]] = p


@njit(cache=True)
def _margin(tour: NDArray[np.int64], cost_k: NDArray[np.float64]) -> float:
    """Least gain a move must make: a share of the whole tour (as in `two_opt`), so that moves
    equal up to rounding never alternate."""
    total = 0.0
    for q in range(tour.shape[0] - 1):
        total += cost_k[tour[q], tour[q + 1]]
    return _TOLERANCE * max(1.0, total) if np.isfinite(total) else _TOLERANCE


@njit(cache=True)
def _push(site: int, active: NDArray[np.bool_], stack: NDArray[np.int64], top: int) -> int:
    """Mark ``site`` to be looked at again (don't-look bits); return the new stack size."""
    if site != 0 and not active[site]:
        active[site] = True
        stack[top] = site
        top += 1
    return top


@njit(cache=True)
def _stack_of(tour: NDArray[np.int64], active: NDArray[np.bool_]) -> tuple[NDArray[np.int64], int]:
    """The stack of the tour's sites marked in ``active`` (its size: the tour's length)."""
    stack = np.empty(tour.shape[0], dtype=np.int64)
    top = 0
    for p in range(1, tour.shape[0] - 1):
        if active[tour[p]]:
            stack[top] = tour[p]
            top += 1
    return stack, top


@njit(cache=True)
def granular_two_opt(
    tour: NDArray[np.int64],
    cost_k: NDArray[np.float64],
    neighbours: NDArray[np.int64],
    near: int,
    active: NDArray[np.bool_],
) -> None:
    """Improve ``tour`` (depot at both ends) in place by reversals of ``tour[i..j]`` that make
    ``tour[i-1] -> tour[j]`` or ``tour[i] -> tour[j+1]`` a leg to a near site, or end at the
    depot, until none shortens it. Only moves at the sites marked in ``active`` (by site; the
    sites whose legs the move changed) are tried, and the ends of every reversal made are
    marked again: don't-look bits (Bentley 1992), so a polish after a small move costs about
    what the move changed, not the route's length. ``active`` is cleared."""
    n = tour.shape[0]
    if n < 4:
        return
    where = np.zeros(cost_k.shape[0], dtype=np.int64)
    _positions(tour, where)
    lists = tour_neighbours(tour, neighbours, near, where)
    stack, top = _stack_of(tour, active)
    forward = np.zeros(n, dtype=np.float64)
    backward = np.zeros(n, dtype=np.float64)
    prefix_costs(tour, cost_k, forward, backward, 1)
    threshold = _margin(tour, cost_k)
    while top > 0:
        top -= 1
        site = stack[top]
        active[site] = False
        moved = False
        for i in (where[site], where[site] + 1):  # site as tour[i], then as tour[i - 1]
            if i < 1 or i > n - 3 or moved:
                continue
            for m in range(2 * near + 1):
                if m == 2 * near:
                    j = n - 2  # the new leg tour[i] -> depot
                else:
                    c = lists[tour[i - 1], m] if m < near else lists[tour[i], m - near]
                    if c < 0:
                        continue
                    j = where[c] if m < near else where[c] - 1
                if j <= i or j > n - 2:
                    continue
                if reversal_gain(tour, cost_k, forward, backward, i, j) > threshold:
                    tour[i : j + 1] = tour[i : j + 1][::-1].copy()
                    for p in range(i, j + 1):
                        where[tour[p]] = p
                    prefix_costs(tour, cost_k, forward, backward, i)
                    for end in (tour[i - 1], tour[i], tour[j], tour[j + 1], site):
                        top = _push(end, active, stack, top)
                    moved = True
                    break
    active[:] = False


@njit(cache=True)
def granular_or_opt(
    tour: NDArray[np.int64],
    cost_k: NDArray[np.float64],
    neighbours: NDArray[np.int64],
    near: int,
    active: NDArray[np.bool_],
) -> None:
    """Improve ``tour`` (depot at both ends) in place by moving segments of one to three sites,
    kept in their direction, between ``tour[p]`` and ``tour[p+1]`` where ``tour[p]`` is near
    the segment's first site or ``tour[p+1]`` near its last (or either is the depot). Only
    segments that begin or end at a site marked in ``active`` are tried; the sites next to
    every move made are marked again (don't-look bits, as in `granular_two_opt`)."""
    n = tour.shape[0]
    if n < 4:
        return
    where = np.zeros(cost_k.shape[0], dtype=np.int64)
    _positions(tour, where)
    lists = tour_neighbours(tour, neighbours, near, where)
    stack, top = _stack_of(tour, active)
    buffer = np.empty(n, dtype=np.int64)
    margin = _margin(tour, cost_k)
    while top > 0:
        top -= 1
        site = stack[top]
        active[site] = False
        moved = False
        for shape in range(6):  # lengths 1 to 3, the site first then last
            length = shape // 2 + 1
            i = where[site] if shape % 2 == 0 else where[site] - length + 1
            j = i + length - 1  # segment tour[i..j]
            if moved or i < 1 or j > n - 2 or (length == 1 and shape % 2 == 1):
                continue
            a, b = tour[i - 1], tour[j + 1]
            first, last = tour[i], tour[j]
            gain = cost_k[a, first] + cost_k[last, b] - cost_k[a, b]
            for m in range(2 * near + 2):
                if m >= 2 * near:
                    p = 0 if m == 2 * near else n - 2  # next to the depot
                else:
                    c = lists[first, m] if m < near else lists[last, m - near]
                    if c < 0:
                        continue
                    p = where[c] if m < near else where[c] - 1
                if p >= i - 1 and p <= j:
                    continue
                u, v = tour[p], tour[p + 1]
                added = cost_k[u, first] + cost_k[last, v] - cost_k[u, v]
                if added < gain - max(margin, _TOLERANCE * abs(gain)):
                    k = 0
                    for q in range(n):
                        if q < i or q > j:
                            buffer[k] = tour[q]
                            k += 1
                            if q == p:
                                for r in range(length):
                                    buffer[k] = tour[i + r]
                                    k += 1
                    tour[:] = buffer
                    _positions(tour, where)
                    for end in (a, b, u, v, first, last, site):
                        top = _push(end, active, stack, top)
                    moved = True
                    break
    active[:] = False
