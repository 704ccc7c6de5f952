"""Routes: line-of-sight shortcutting never crosses an obstacle cell; pads; inspection contours."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.sparse.csgraph

from uavmrta.costs.clearance import inspection_contour, segment_clearance_ok
from uavmrta.costs.grid_graph import grid_graph
from uavmrta.mission import Mission
from uavmrta.mission.model import Grid
from uavmrta.sim.route import (
    cell_centres,
    depot_pads,
    shortcut_path,
)

CELL = 10.0


def _grid(blocked: np.ndarray, connectivity: int = 4) -> Grid:
    b = np.asarray(blocked, dtype=bool)
    return Grid(b.shape[1], b.shape[0], CELL, connectivity, b.copy(), b.copy())  # type: ignore[arg-type]


def _linf_clearance(grid: Grid, a: np.ndarray, b: np.ndarray) -> float:
    """Least L-infinity distance from densely sampled segment points to blocked cells or the edge."""
    t = np.linspace(0.0, 1.0, 400)
    pts = a[None, :] + t[:, None] * (b - a)[None, :]
    ys, xs = np.nonzero(grid.blocked)
    lo = np.stack([xs, ys], axis=1) * grid.cell_size
    hi = lo + grid.cell_size
    gap = np.maximum(np.maximum(lo[None] - pts[:, None], pts[:, None] - hi[None]), 0.0)
    to_cells = gap.max(axis=2).min(axis=1) if len(xs) else np.full(len(pts), np.inf)
    size = np.array([grid.nx, grid.ny]) * grid.cell_size
    to_edge = np.minimum(pts, size - pts).min(axis=1)
    return float(np.minimum(to_cells, to_edge).min())


def _enters_blocked(grid: Grid, a: np.ndarray, b: np.ndarray) -> bool:
    t = np.linspace(0.0, 1.0, 2000)
    pts = a[None, :] + t[:, None] * (b - a)[None, :]
    cell = pts / grid.cell_size
    interior = np.all(np.abs(cell - np.round(cell)) > 1e-6, axis=1)  # not on a cell edge
    idx = np.floor(cell[interior]).astype(int)
    return bool(grid.blocked[idx[:, 1], idx[:, 0]].any())


def test_segment_check_is_exact_at_a_corner() -> None:
    blocked = np.zeros((3, 3), dtype=bool)
    blocked[1, 1] = True
    grid = _grid(blocked)
    # Centre of (0, 0) to centre of (2, 2) passes through the blocked centre cell.
    assert not segment_clearance_ok(grid, (5.0, 5.0), (25.0, 25.0))
    # Along the free bottom row: 5 m from the blocked cell, 5 m from the edge.
    assert segment_clearance_ok(grid, (5.0, 5.0), (25.0, 5.0), 5.0 - CELL / 32)
    assert not segment_clearance_ok(grid, (5.0, 5.0), (25.0, 5.0), 5.1)
    # A segment that grazes the blocked cell's corner within 0.5 m fails a 1 m clearance.
    assert not segment_clearance_ok(grid, (5.0, 19.5), (19.5, 5.0), 1.0)
    # Off the grid counts as blocked.
    assert not segment_clearance_ok(grid, (5.0, 5.0), (-1.0, 5.0))


@pytest.mark.parametrize("connectivity", [4, 8])
def test_shortcuts_never_cross_an_obstacle_cell_on_random_grids(connectivity: int) -> None:
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(40):
        blocked = rng.random((12, 14)) < 0.28
        grid = _grid(blocked, connectivity)
        free = np.flatnonzero(~blocked.reshape(-1))
        a, b = rng.choice(free, size=2, replace=False)
        graph = grid_graph(blocked, connectivity)  # type: ignore[arg-type]
        dist, pred = scipy.sparse.csgraph.dijkstra(
            graph, directed=False, indices=int(a), return_predecessors=True
        )
        if not np.isfinite(dist[b]):
            continue
        nodes = [int(b)]
        while nodes[-1] != a:
            nodes.append(int(pred[nodes[-1]]))
        cells = [grid.cell(v) for v in reversed(nodes)]
        raw = cell_centres(grid, cells)
        clearance = 0.3 * CELL
        smooth = shortcut_path(grid, raw, clearance)
        assert np.allclose(smooth[0], raw[0]) and np.allclose(smooth[-1], raw[-1])
        # The smoothed points are a subsequence of the raw ones.
        rows = [int(np.flatnonzero(np.all(np.isclose(raw, q), axis=1))[0]) for q in smooth]
        assert rows == sorted(rows)
        for (i, p), (j, q) in itertools.pairwise(zip(rows, smooth, strict=True)):
            assert not _enters_blocked(grid, p, q)
            if j > i + 1:  # a real shortcut keeps the clearance it was checked for
                assert _linf_clearance(grid, p, q) >= clearance - 1e-6
        checked += 1
    assert checked >= 25


def test_pads_are_spaced_free_and_see_the_depot(laugui: Mission) -> None:
    grid = laugui.grid
    depot = np.array(grid.centre_m(laugui.sites[0].cell))
    pads = depot_pads(grid, depot, 4, 10.0, 10.0)
    assert pads.shape == (4, 2)
    assert np.all(np.linalg.norm(pads - depot, axis=1) >= 10.0 - 1e-9)
    gaps = np.linalg.norm(pads[:, None] - pads[None, :], axis=2) + np.eye(4) * 1e9
    assert gaps.min() >= 10.0
    for pad in pads:
        assert segment_clearance_ok(grid, pad, pad, CELL / 4)
        assert segment_clearance_ok(grid, pad, depot)
    assert np.allclose(depot_pads(grid, depot, 1, 10.0, 10.0), depot[None])


def test_inspection_contour_is_shrunk_only_next_to_a_wall(laugui: Mission) -> None:
    grid = laugui.grid
    scales = {s.id: inspection_contour(grid, s, 2.0)[1] for s in laugui.sites[1:]}
    assert scales["a6"] < 1.0  # a6's 5 m circle touches the blocked cell east of it
    assert scales["a9"] == 1.0
    site = laugui.sites[laugui.site_index("a6")]
    contour, _ = inspection_contour(grid, site, 2.0)
    centre = np.array(grid.centre_m(site.cell))
    points = contour.point_at(np.linspace(0, 2 * np.pi, 90), centre)
    assert all(segment_clearance_ok(grid, q, q, 2.0) for q in points)
