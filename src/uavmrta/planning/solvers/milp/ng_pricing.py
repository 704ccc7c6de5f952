"""The pricing of the route-column LP (`route_bound`): the least reduced cost of an ng-route,
a relaxed elementary shortest path, by dynamic programming over the number of stops.

An **ng-route** (Baldacci, Mingozzi and Roberti, 2011) may visit a site again only after leaving
its neighbourhood: each site ``j`` has a neighbourhood N(j) (itself and its ``g - 1`` cheapest
neighbours), and a path remembers the sites of its past that lie in the neighbourhood of every
site it visited since (its *memory*, a subset of N(current site)). Going to ``j`` is forbidden
when ``j`` is in the memory; the new memory is (memory ∩ N(j)) ∪ {j}. Every elementary route is
an ng-route, so the least reduced cost over ng-routes of at most ``n`` stops (an elementary
route has at most ``n``) is a lower bound of the least over elementary routes: what a valid
Lagrangian bound needs. Larger neighbourhoods give fewer non-elementary routes (a tighter LP)
at 2^g states per site.

The state is (stops, site, memory), the value its least reduced cost. A state is not extended
when it cannot end below zero (only negative routes matter to the bound and to the columns):
its value plus the least completion from its site with the stops left, by the same dynamic
programme without memory (a relaxation: any revisit allowed), is not negative. Nor when a state
of the same site and memory with fewer stops was as good: every completion of the one completes
the other.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True)
def ng_transitions(neighbours: NDArray[np.int64]) -> NDArray[np.int16]:
    """Return ``next[i, j, M]``: the memory at j after going i -> j with memory M at i (bits
    over ``neighbours[i]``), or -1 when j is in that memory (the move is forbidden).

    ``neighbours[j]`` lists N(j) of nodes 1..n (row 0, the depot's, unused), ``neighbours[j,
    0] == j``: the memory of a path that starts at j is bit 0.
    """
    nodes, size = neighbours.shape
    position = np.full((nodes, nodes), -1, dtype=np.int64)  # position[j, v]: v's bit in N(j)
    for j in range(1, nodes):
        for p in range(size):
            position[j, neighbours[j, p]] = p
    table = np.full((nodes, nodes, 1 << size), -1, dtype=np.int16)
    for i in range(1, nodes):
        for j in range(1, nodes):
            if i == j:
                continue
            for memory in range(1 << size):
                if memory & 1 == 0:
                    continue  # i itself is always in its memory
                forbidden = False
                new = 1
                for p in range(size):
                    if (memory >> p) & 1:
                        v = neighbours[i, p]
                        if v == j:
                            forbidden = True
                            break
                        q = position[j, v]
                        if q >= 0:
                            new |= 1 << q
                if not forbidden:
                    table[i, j, memory] = new
    return table


@njit(cache=True)
def ng_price(
    arc: NDArray[np.float64],
    prize: NDArray[np.float64],
    table: NDArray[np.int16],
    keep: int,
) -> tuple[float, NDArray[np.int64], NDArray[np.float64]]:
    """Return the least reduced cost of an ng-route (0 when none is negative), and the
    ``keep`` most negative routes (rows of node indices padded with -1) with their reduced costs.

    ``arc[a, b]`` is the arc's (scaled) cost over nodes 0 (the depot) .. n, ``prize[b]`` what a
    stop at b earns (the duals of its tasks): a route's reduced cost is its arcs' cost less the
    prizes of its stops, counted once per stop.
    """
    nodes = arc.shape[0]
    n = nodes - 1
    masks = table.shape[2]
    # back[r, i]: the least reduced cost from i (its prize counted) to the depot in at most
    # r more stops, any revisits allowed: a lower bound of every completion of a state at i
    back = np.empty((n + 1, nodes))
    for i in range(nodes):
        back[0, i] = arc[i, 0]
    for r in range(1, n + 1):
        for i in range(1, nodes):
            least = back[r - 1, i]
            for j in range(1, nodes):
                if j != i:
                    least = min(least, arc[i, j] - prize[j] + back[r - 1, j])
            back[r, i] = least
    value = np.full((n, nodes, masks), np.inf)
    from_node = np.full((n, nodes, masks), -1, dtype=np.int64)
    from_mask = np.full((n, nodes, masks), -1, dtype=np.int64)
    best = np.full((nodes, masks), np.inf)  # the least value of (site, memory) at any stops
    for j in range(1, nodes):
        value[0, j, 1] = arc[0, j] - prize[j]
        best[j, 1] = value[0, j, 1]
    for s in range(1, n):
        alive = False
        for i in range(1, nodes):
            for memory in range(masks):
                v = value[s - 1, i, memory]
                if v + back[n - s, i] >= 0.0:  # also inf: no path, or none ending below zero
                    continue
                for j in range(1, nodes):
                    new = table[i, j, memory]
                    if new < 0 or j == i:
                        continue
                    w = v + arc[i, j] - prize[j]
                    # a state no better than one with fewer stops is dominated: every
                    # completion of it completes that one, with as many stops to spare
                    if w < best[j, new] - 1e-12:
                        best[j, new] = w
                        value[s, j, new] = w
                        from_node[s, j, new] = i
                        from_mask[s, j, new] = memory
                        alive = True
        if not alive:
            break
    ends = value.copy()
    for j in range(1, nodes):
        ends[:, j, :] += arc[j, 0]
    flat = ends.ravel()
    negative = np.flatnonzero(flat < -1e-9)
    order = negative[np.argsort(flat[negative])]
    least = flat[order[0]] if len(order) else 0.0
    count = min(keep, len(order))
    routes = np.full((count, n), -1, dtype=np.int64)
    costs = np.empty(count)
    for r in range(count):
        index = order[r]
        s = index // (nodes * masks)
        j = (index // masks) % nodes
        memory = index % masks
        costs[r] = flat[index]
        while s >= 0:
            routes[r, s] = j
            i, previous = from_node[s, j, memory], from_mask[s, j, memory]
            j, memory = i, previous
            s -= 1
    return least, routes, costs


def ng_neighbours(cost: NDArray[np.float64], size: int) -> NDArray[np.int64]:
    """Return N(j) for nodes 1..n of a node-indexed cost matrix (depot 0): j first, then its
    ``size - 1`` cheapest neighbours by the symmetrised cost (row 0 unused)."""
    nodes = cost.shape[0]
    size = max(1, min(size, nodes - 1))
    between = (cost + cost.T)[1:, 1:].astype(np.float64)
    np.fill_diagonal(between, -np.inf)  # j itself first
    order = np.argsort(between, axis=1, kind="stable")[:, :size] + 1
    return np.vstack([np.zeros((1, size), dtype=np.int64), order.astype(np.int64)])


def compile_ng_kernels() -> None:
    """Compile the pricing's kernels, or load them from numba's cache, on a three-site graph:
    called before the MILP's clock starts (`uavmrta.planning.planner.solve`), so that a cold
    compile (tens of seconds) is not taken from the time limit."""
    arc = np.array(
        [[0.0, 1.0, 2.0, 1.0], [1.0, 0.0, 1.0, 2.0], [2.0, 1.0, 0.0, 1.0], [1.0, 2.0, 1.0, 0.0]]
    )
    ng_price(arc, np.array([0.0, 2.0, 2.0, 2.0]), ng_transitions(ng_neighbours(arc, 2)), 2)
