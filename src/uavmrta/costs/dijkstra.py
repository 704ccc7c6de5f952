"""Dijkstra between the sites of one map, on the implicit grid graph, stopping once the sites are in.

`scipy.sparse.csgraph.dijkstra` searches every cell from every site and returns a distance row
and a predecessor row per site over the whole grid: 12 bytes per site and cell (9.6 GB for a
2000 x 2000 map with 200 sites) and minutes of search. Planning needs neither: only the
distances between sites and the cells of site-to-site legs. So each site's search here

- walks the grid itself (the edges of `uavmrta.costs.grid_graph`, never built: a move to an
  edge neighbour costs 1, a diagonal sqrt(2) and exists only when both cells beside it are free),
- needs only the sites after it (the graph is undirected, so d(j, i) = d(i, j) is read from
  site j's earlier search) and stops as soon as those are settled,
- keeps, of its predecessor tree, only the legs to those sites, one byte per move,

and reuses one set of per-cell scratch arrays (about 21 bytes per cell) for every search of
the map. What is kept is the site x site distances and the moves of the legs i < j; the leg
j -> i is the reverse of i -> j (a shortest path too, of the same cost).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import scipy.ndimage
from numba import njit
from numpy.typing import NDArray

#: Move code of a step (dx, dy) in {-1, 0, 1}^2: (dy + 1) * 3 + (dx + 1); 4 is no move.
_DX = np.array([1, -1, 0, 0, 1, -1, 1, -1], dtype=np.int64)
_DY = np.array([0, 0, 1, -1, 1, 1, -1, -1], dtype=np.int64)


@dataclass(frozen=True, eq=False)
class MapPaths:
    """The site-to-site results of one map.

    ``distance[i, j]`` is the shortest distance from site i to site j (inf: unreachable);
    ``moves[start[i, j]:end[i, j]]`` are the move codes of the leg i -> j when that direction was
    searched (start -1: not stored; the leg is then j -> i reversed, or unreachable).
    """

    distance: NDArray[np.float64]
    moves: NDArray[np.uint8]
    start: NDArray[np.int64]
    end: NDArray[np.int64]

    def move_counts(self, origin: int, target: int) -> NDArray[np.int64]:
        """Return how many of each of the 9 moves the leg origin -> target makes, indexed
        ``(dx + 1) * 3 + (dy + 1)``, shape (9,) (all zero when unreachable or the same site):
        what a leg's heading mix is, without building its cells."""
        counts = np.zeros(9, dtype=np.int64)
        if origin == target:
            return counts
        forward = self.start[origin, target] >= 0
        a, b = (origin, target) if forward else (target, origin)
        first = int(self.start[a, b])
        if first < 0:
            return counts
        codes = self.moves[first : int(self.end[a, b])].astype(np.int64)
        if not forward:
            codes = 8 - codes  # each move reversed: (dx, dy) -> (-dx, -dy)
        # A code is (dy + 1) * 3 + (dx + 1) (see `leg`); the count's index is x-major.
        return np.bincount((codes % 3) * 3 + codes // 3, minlength=9)

    def leg(
        self, origin: int, target: int, nx: int, site_nodes: NDArray[np.int64]
    ) -> NDArray[np.int64]:
        """Return the nodes of the leg origin -> target, both ends included; empty if unreachable."""
        if origin == target:
            return site_nodes[origin : origin + 1].copy()
        forward = self.start[origin, target] >= 0
        a, b = (origin, target) if forward else (target, origin)
        first = int(self.start[a, b])
        if first < 0:
            return np.empty(0, dtype=np.int64)
        codes = self.moves[first : int(self.end[a, b])].astype(np.int64)
        steps = (codes // 3 - 1) * nx + (codes % 3 - 1)
        nodes = np.empty(len(codes) + 1, dtype=np.int64)
        nodes[0] = site_nodes[a]
        np.cumsum(steps, out=nodes[1:])
        nodes[1:] += site_nodes[a]
        return nodes if forward else nodes[::-1].copy()

    @property
    def nbytes(self) -> int:
        """Bytes held (distances, move codes, leg bounds)."""
        return self.distance.nbytes + self.moves.nbytes + self.start.nbytes + self.end.nbytes


def search_threads() -> int:
    """Return how many searches run at once: one per core this process may use, at most 4."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    return max(1, min(cores, 4))


def map_paths(
    blocked: NDArray[np.bool_], diagonals: bool, site_nodes: NDArray[np.int64]
) -> MapPaths:
    """Return the site-to-site distances and legs of the map ``blocked[y, x]``.

    Node ``y * nx + x`` is cell ``[x, y]``; a blocked site (a no-fly cell under it) is isolated.
    """
    ny, nx = blocked.shape
    n = len(site_nodes)
    # The search runs on the map framed by blocked cells (node (y + 1) * (nx + 2) + x + 1), so
    # that a neighbour is never off the grid: no bounds test in the inner loop.
    framed = np.zeros((ny + 2, nx + 2), dtype=np.uint8)
    framed[1:-1, 1:-1] = ~blocked
    free = framed.ravel()
    cells = free.size
    # Sites far from the map's centre search first: the later ones, whose searches need only
    # the sites after them, are then the central ones, which reach those soonest (15-20 % less
    # search than the mission's order on the benchmark's maps).
    x, y = site_nodes % nx, site_nodes // nx
    order = np.argsort(-np.hypot(x - (nx - 1) / 2, y - (ny - 1) / 2), kind="stable")
    nodes = ((y + 1) * (nx + 2) + x + 1)[order]
    # A diagonal move needs both cells beside it free, so the cells it joins are joined by edge
    # moves too: the components are the 4-connected ones, whatever the connectivity.
    component = scipy.ndimage.label(framed)[0].ravel()
    mask = _move_masks(framed, diagonals).ravel()
    width = nx + 2
    offsets = _DY * width + _DX
    weights = np.where(np.arange(8) >= 4, np.sqrt(2.0), 1.0)
    threads = max(1, min(search_threads(), n - 1))

    def search(
        first: int,
    ) -> list[tuple[NDArray[np.float64], NDArray[np.uint8], NDArray[np.int64]]]:
        # Sources first, first + threads, ...: the early (longest) searches spread over threads.
        k = _Scratch.for_cells(cells)
        scratch = (k.dist, k.pred, k.buckets, k.wanted, k.touched)
        return [
            _from_site(mask, component, offsets, weights, int(nodes[p]), nodes[p + 1 :], *scratch)
            for p in range(first, n - 1, threads)
        ]

    with ThreadPoolExecutor(threads) as pool:  # the kernel releases the GIL
        done = list(pool.map(search, range(threads)))
    results = [done[p % threads][p // threads] for p in range(n - 1)]
    distance = np.full((n, n), np.inf)
    np.fill_diagonal(distance, 0.0)
    start = np.full((n, n), -1, dtype=np.int64)
    end = np.full((n, n), -1, dtype=np.int64)
    chunks: list[NDArray[np.uint8]] = []
    offset = 0
    for p, (row, codes, lengths) in enumerate(results):
        i, later = order[p], order[p + 1 :]
        distance[i, later] = row
        distance[later, i] = row
        reached = lengths >= 0
        bounds = offset + np.concatenate(([0], np.cumsum(np.maximum(lengths, 0))))
        start[i, later] = np.where(reached, bounds[:-1], -1)
        end[i, later] = np.where(reached, bounds[1:], -1)
        offset = int(bounds[-1])
        chunks.append(codes)
    moves = np.concatenate(chunks) if chunks else np.empty(0, dtype=np.uint8)
    return MapPaths(distance, moves, start, end)


def _move_masks(framed: NDArray[np.uint8], diagonals: bool) -> NDArray[np.uint8]:
    """Return, per cell of the framed map, bit d set when move d (`_DX`, `_DY`) is an edge of
    the grid graph: both cells free and, for a diagonal, both cells beside it free."""
    free = framed.astype(bool)
    inner = (slice(1, -1), slice(1, -1))
    mask = np.zeros(framed.shape, dtype=np.uint8)
    for d in range(8 if diagonals else 4):
        dx, dy = int(_DX[d]), int(_DY[d])
        ok = free[inner] & np.roll(free, (-dy, -dx), axis=(0, 1))[inner]
        if dx and dy:
            ok &= np.roll(free, -dx, axis=1)[inner] & np.roll(free, -dy, axis=0)[inner]
        mask[inner] |= ok.astype(np.uint8) << d
    return mask


@dataclass(frozen=True)
class _Scratch:
    """Per-cell arrays one map's searches share; each search resets only what it touched."""

    dist: NDArray[np.float64]
    pred: NDArray[np.int32]
    buckets: NDArray[np.int32]
    wanted: NDArray[np.uint8]
    touched: NDArray[np.int32]

    @classmethod
    def for_cells(cls, cells: int) -> _Scratch:
        return cls(
            dist=np.full(cells, np.inf),
            pred=np.full(cells, -1, dtype=np.int32),
            buckets=np.empty(3 * cells, dtype=np.int32),
            wanted=np.zeros(cells, dtype=np.uint8),
            touched=np.empty(cells, dtype=np.int32),
        )


@njit(cache=True, nogil=True)
def _from_site(
    mask: NDArray[np.uint8],
    component: NDArray[np.int32],
    offsets: NDArray[np.int64],
    weights: NDArray[np.float64],
    source: int,
    targets: NDArray[np.int64],
    dist: NDArray[np.float64],
    pred: NDArray[np.int32],
    buckets: NDArray[np.int32],
    wanted: NDArray[np.uint8],
    touched: NDArray[np.int32],
) -> tuple[NDArray[np.float64], NDArray[np.uint8], NDArray[np.int64]]:
    """Search from ``source`` until every node of ``targets`` is settled (or nothing is left).

    Returns the distances to the targets, the move codes of their legs (concatenated, in target
    order) and each leg's number of moves (-1: unreachable). Leaves the scratch arrays as found.
    """
    remaining = 0
    for t in targets:
        # Only the targets of the source's component can be settled: waiting for the others
        # would search the whole component.
        if wanted[t] == 0 and (t == source or 0 < component[t] == component[source]):
            remaining += 1
            wanted[t] = 1
    touched_count = 1
    touched[0] = source
    dist[source] = 0.0
    # Buckets of width 1, the least move cost: a node of bucket floor(d) can only improve nodes
    # of later buckets, so every node of the current bucket is final, whatever the order they
    # are taken in. Moves cost at most sqrt(2) < 2, so three buckets in a ring suffice.
    fill = np.zeros(3, dtype=np.int64)
    cells = len(mask)
    buckets[0] = source
    fill[0] = 1
    queued = 1
    current = 0
    while queued > 0 and remaining > 0:
        ring = current % 3
        while fill[ring] > 0 and remaining > 0:
            fill[ring] -= 1
            queued -= 1
            node = buckets[ring * cells + fill[ring]]
            if int(dist[node]) != current:
                continue  # moved to an earlier bucket, where it was settled
            if wanted[node] == 1:
                wanted[node] = 2
                remaining -= 1
            moves = mask[node]  # 0 for a blocked source: isolated, as in the grid graph
            here = dist[node]
            for d in range(8):
                if not (moves >> d) & 1:
                    continue
                other = node + offsets[d]
                reach = here + weights[d]
                # A settled node is nearer than any node of this bucket, so never improved.
                was = dist[other]
                if reach < was:
                    if was == np.inf:
                        touched[touched_count] = other
                        touched_count += 1
                    dist[other] = reach
                    pred[other] = node
                    level = int(reach)
                    if was == np.inf or level != int(was):
                        slot = level % 3
                        buckets[slot * cells + fill[slot]] = other
                        fill[slot] += 1
                        queued += 1
        current += 1

    count = len(targets)
    row = np.empty(count)
    lengths = np.empty(count, dtype=np.int64)
    total = 0
    for k in range(count):
        t = targets[k]
        row[k] = dist[t]  # every node reached is settled, or the search stopped early
        if dist[t] == np.inf:
            lengths[k] = -1
            continue
        steps = 0
        node = t
        while node != source:
            node = pred[node]
            steps += 1
        lengths[k] = steps
        total += steps
    codes = np.empty(total, dtype=np.uint8)
    at = 0
    for k in range(count):
        steps = lengths[k]
        if steps <= 0:
            continue
        node = targets[k]
        for back in range(steps - 1, -1, -1):
            before = pred[node]
            step = node - before
            for d in range(8):
                if offsets[d] == step:
                    codes[at + back] = (_DY[d] + 1) * 3 + (_DX[d] + 1)
            node = before
        at += steps

    for k in range(touched_count):
        v = touched[k]
        dist[v] = np.inf
        pred[v] = -1
    for t in targets:
        wanted[t] = 0
    wanted[source] = 0
    return row, codes, lengths
