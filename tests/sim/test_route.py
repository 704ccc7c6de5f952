"""Routes: line-of-sight shortcutting never crosses an obstacle cell; pads; inspection contours."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.sparse.csgraph

from uavmrta.costs.clearance import (
    distance_to_blocked,
    inspection_contour,
    segment_clearance_ok,
)
from uavmrta.costs.grid_graph import grid_graph
from uavmrta.mission import Mission
from uavmrta.mission.model import Grid
from uavmrta.sim.route import (
    PREFERRED_CLEARANCE_M,
    cell_centres,
    centred_points,
    depot_pads,
    flyable_path,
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


def _random_cell_path(
    rng: np.random.Generator, density: float, connectivity: int
) -> tuple[Grid, np.ndarray | None]:
    """A random 12 x 14 map and the cell centres of a Dijkstra path between two free cells
    (None when they are not connected)."""
    blocked = rng.random((12, 14)) < density
    grid = _grid(blocked, connectivity)
    free = np.flatnonzero(~blocked.reshape(-1))
    a, b = rng.choice(free, size=2, replace=False)
    graph = grid_graph(blocked, connectivity)  # type: ignore[arg-type]
    dist, pred = scipy.sparse.csgraph.dijkstra(
        graph, directed=False, indices=int(a), return_predecessors=True
    )
    if not np.isfinite(dist[b]):
        return grid, None
    nodes = [int(b)]
    while nodes[-1] != a:
        nodes.append(int(pred[nodes[-1]]))
    return grid, cell_centres(grid, [grid.cell(v) for v in reversed(nodes)])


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
        grid, raw = _random_cell_path(rng, 0.28, connectivity)
        if raw is None:
            continue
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


def _euclid_clearance(grid: Grid, pts: np.ndarray) -> np.ndarray:
    """Distance from each point to the blocked cells or the edge, by dense sampling of the cells."""
    ys, xs = np.nonzero(grid.blocked)
    lo = np.stack([xs, ys], axis=1) * grid.cell_size
    hi = lo + grid.cell_size
    gap = np.maximum(np.maximum(lo[None] - pts[:, None], pts[:, None] - hi[None]), 0.0)
    to_cells = np.hypot(gap[..., 0], gap[..., 1]).min(axis=1) if len(xs) else np.inf
    size = np.array([grid.nx, grid.ny]) * grid.cell_size
    to_edge = np.clip(np.minimum(pts, size - pts).min(axis=1), 0.0, None)
    return np.minimum(to_cells, to_edge)


def test_distance_to_blocked_is_the_euclidean_distance_capped() -> None:
    rng = np.random.default_rng(3)
    grid = _grid(rng.random((9, 11)) < 0.25)
    pts = rng.uniform(-5.0, 115.0, size=(500, 2))
    want = np.minimum(_euclid_clearance(grid, pts), 12.0)
    assert np.allclose(distance_to_blocked(grid, pts, 12.0), want, atol=1e-9)
    # A corner is a point: diagonal distance, not the L-infinity one.
    one = np.zeros((3, 3), dtype=bool)
    one[1, 1] = True
    assert distance_to_blocked(_grid(one), np.array([[5.0, 5.0]]), 20.0)[0] == pytest.approx(5.0)
    assert distance_to_blocked(_grid(np.zeros((5, 5), bool)), np.array([[3.0, 4.0]]), 20.0)[
        0
    ] == pytest.approx(3.0)


def _wall_grid() -> Grid:
    """A 40 x 12 map with a wall along y = 5 from x = 5 to 34: free space 5 cells deep above."""
    blocked = np.zeros((12, 40), dtype=bool)
    blocked[:5, 5:35] = True
    return _grid(blocked)


def test_a_path_along_a_wall_moves_away_from_it_as_far_as_its_cells_allow() -> None:
    grid = _wall_grid()
    cells = [(x, 5) for x in range(3, 38)]  # the row right above the wall
    raw = cell_centres(grid, cells)
    assert _euclid_clearance(grid, raw[5:30]).min() == pytest.approx(5.0)
    centred = centred_points(grid, raw, 0.45 * CELL)
    # Each interior point stays in its cell, ends fixed; over the wall it moves out to the
    # preferred clearance (the lattice's first position past it), no farther.
    assert np.allclose(centred[[0, -1]], raw[[0, -1]])
    assert np.all(np.abs(centred - raw) <= 0.45 * CELL + 1e-9)
    gained = _euclid_clearance(grid, centred[5:30])
    assert gained.min() >= PREFERRED_CLEARANCE_M
    assert gained.max() < PREFERRED_CLEARANCE_M + 0.1125 * CELL
    path = flyable_path(grid, raw, 0.45 * CELL)
    t = np.linspace(0.0, 1.0, 50)
    samples = np.concatenate([a + t[:, None] * (b - a) for a, b in itertools.pairwise(path)])
    over_wall = (samples[:, 0] > 60.0) & (samples[:, 0] < 290.0)
    assert _euclid_clearance(grid, samples[over_wall]).min() >= PREFERRED_CLEARANCE_M - 0.5
    # The plain shortcut (today's fallback) runs at the cell centres' 5 m.
    plain = shortcut_path(grid, raw, 0.45 * CELL)
    assert len(plain) == 2


def test_a_corridor_one_cell_wide_keeps_its_centre() -> None:
    blocked = np.ones((3, 20), dtype=bool)
    blocked[1, :] = False
    grid = _grid(blocked)
    raw = cell_centres(grid, [(x, 1) for x in range(20)])
    assert np.allclose(centred_points(grid, raw, 0.45 * CELL)[:, 1], 15.0)


@pytest.mark.parametrize("connectivity", [4, 8])
def test_flyable_paths_never_enter_a_blocked_cell_and_are_no_nearer_than_the_centres(
    connectivity: int,
) -> None:
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(40):
        grid, raw = _random_cell_path(rng, 0.22, connectivity)
        if raw is None or len(raw) < 4:
            continue
        path = flyable_path(grid, raw, 0.45 * CELL)
        assert np.allclose(path[[0, -1]], raw[[0, -1]])
        for p, q in itertools.pairwise(path):
            assert not _enters_blocked(grid, p, q)
        # The interior of the flown path keeps at least the 4.5 m shortcut clearance.
        t = np.linspace(0.0, 1.0, 60)[1:-1]
        inner = np.concatenate([p + t[:, None] * (q - p) for p, q in itertools.pairwise(path)])
        far_from_ends = (
            np.minimum(
                np.linalg.norm(inner - raw[0], axis=1), np.linalg.norm(inner - raw[-1], axis=1)
            )
            > CELL
        )
        if far_from_ends.any():
            assert _euclid_clearance(grid, inner[far_from_ends]).min() >= 0.45 * CELL - 0.35
        checked += 1
    assert checked >= 20


def test_pads_keep_the_preferred_clearance_where_the_map_allows() -> None:
    # A depot 15 m from the map's east edge: the first circle tried puts a pad 5 m from the
    # edge, which the quarter-cell rule accepts; the pads turn to keep PREFERRED_CLEARANCE_M
    # from it instead (a UAV holding its fix over a pad 5 m from the edge strayed off the map
    # with a 5.5 m GPS error).
    grid = _grid(np.zeros((10, 10), dtype=bool))
    depot = np.array(grid.centre_m((8, 5)))
    first_east = depot + np.array([10.0, 0.0])
    assert segment_clearance_ok(grid, first_east, first_east, CELL / 4)
    pads = depot_pads(grid, depot, 3, 10.0, 10.0)
    assert distance_to_blocked(grid, pads, 50.0).min() >= PREFERRED_CLEARANCE_M
    assert np.all(np.linalg.norm(pads - depot, axis=1) >= 10.0 - 1e-9)
    # A corridor one cell wide leaves no such room: the quarter-cell rule still places them.
    blocked = np.ones((3, 12), dtype=bool)
    blocked[1, :] = False
    narrow = _grid(blocked)
    pads = depot_pads(narrow, np.array(narrow.centre_m((6, 1))), 2, 10.0, 10.0)
    assert distance_to_blocked(narrow, pads, 50.0).min() >= CELL / 4
