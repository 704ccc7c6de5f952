"""Dijkstra costs against grids computed by hand."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from uavmrta.costs import grid_graph, site_costs

OPEN = """
.....
.....
.....
.....
.....
"""


def corners(make_tiny, connectivity=4, rows=OPEN, robots=None):
    # depot at the south-west corner, a site at the north-east corner, one at the south-east
    return make_tiny(
        rows,
        [
            "{id: d, cell: [0, 0], depot: true}",
            "{id: ne, cell: [4, 4], measurements: [m1]}",
            "{id: se, cell: [4, 0], measurements: [m2]}",
        ],
        robots or ["{id: r1, sensors: [m1, m2]}"],
        connectivity=connectivity,
    )


def test_open_grid_four_connected_is_manhattan(make_tiny):
    cost = site_costs(corners(make_tiny)).cost[0]
    assert cost[0, 1] == 8 and cost[0, 2] == 4 and cost[1, 2] == 4
    np.testing.assert_array_equal(cost, cost.T)


def test_open_grid_eight_connected_uses_diagonals(make_tiny):
    cost = site_costs(corners(make_tiny, connectivity=8)).cost[0]
    assert cost[0, 1] == pytest.approx(4 * math.sqrt(2))
    assert cost[0, 2] == 4


def test_wall_with_a_gap_forces_the_detour(make_tiny):
    rows = """
    .....
    .....
    .###.
    .....
    .....
    """
    # from (2, 0) to (2, 4): the wall on row 2 (x = 1..3) is passed at x = 0 or x = 4
    mission = make_tiny(
        rows,
        ["{id: d, cell: [2, 0], depot: true}", "{id: n, cell: [2, 4], measurements: [m1]}"],
        ["{id: r1, sensors: [m1]}"],
    )
    costs = site_costs(mission)
    assert costs.cost[0, 0, 1] == 8  # 2 across, 4 up, 2 back
    path = costs.path(0, 0, 1)
    assert path[0] == (2, 0) and path[-1] == (2, 4) and len(path) == 9
    assert all(not mission.grid.blocked[y, x] for x, y in path)


def test_diagonal_never_cuts_an_obstacle_corner(make_tiny):
    rows = """
    ..
    #.
    """
    # cells: (0,0) blocked, (1,0) free, (0,1) free, (1,1) free. From (1,0) to (0,1): the
    # diagonal passes between (0,0) (blocked) and (1,1): forbidden, so cost 2, not sqrt(2).
    mission = make_tiny(
        rows,
        ["{id: d, cell: [1, 0], depot: true}", "{id: a, cell: [0, 1], measurements: [m1]}"],
        ["{id: r1, sensors: [m1]}"],
        connectivity=8,
    )
    assert site_costs(mission).cost[0, 0, 1] == 2


def test_grid_graph_has_diagonals_only_between_free_corners():
    blocked = np.array([[True, False], [False, False]])
    graph = grid_graph(blocked, 8).toarray()
    graph = graph + graph.T
    node = lambda x, y: y * 2 + x  # noqa: E731
    assert graph[node(1, 0), node(0, 1)] == 0  # cuts the blocked corner
    assert graph[node(1, 0), node(1, 1)] == 1
    assert graph[node(0, 0)].sum() == 0  # the blocked cell is isolated


def test_cost_factor_and_no_fly_make_costs_differ_per_robot(make_tiny):
    mission = corners(
        make_tiny,
        robots=[
            "{id: plain, sensors: [m1, m2]}",
            "{id: heavy, sensors: [m1, m2], cost_factor: 1.5}",
            # no-fly over the whole bottom row but the depot: se only via a detour up and back
            "{id: fenced, sensors: [m1, m2], no_fly: [[1, 0], [2, 0], [3, 0]]}",
        ],
    )
    costs = site_costs(mission)
    assert costs.cost[0, 0, 2] == 4
    assert costs.cost[1, 0, 2] == pytest.approx(6.0)
    assert costs.cost[2, 0, 2] == 6  # up one row, across, down
    assert all(cell not in [(1, 0), (2, 0), (3, 0)] for cell in costs.path(2, 0, 2))
    assert costs.path(0, 0, 2) == [(0, 0), (1, 0), (2, 0), (3, 0), (4, 0)]


def test_unreachable_site_costs_infinity_for_that_robot_only(make_tiny):
    mission = corners(
        make_tiny,
        robots=["{id: a, sensors: [m1, m2]}", "{id: b, sensors: [m1], no_fly: [[4, 4]]}"],
    )
    costs = site_costs(mission)
    assert math.isfinite(costs.cost[0, 0, 1])
    assert math.isinf(costs.cost[1, 0, 1])
    assert costs.path(1, 0, 1) == []


def test_laugui_costs_match_the_map(laugui):
    costs = site_costs(laugui)
    # a1 (13, 10) to a10 (12, 9): one step west, one south
    assert costs.cost[0, 0, laugui.site_index("a10")] == 2
    # every robot has the same costs there: factor 1, no no-fly cells
    np.testing.assert_array_equal(costs.cost[0], costs.cost[3])
    for i in range(len(laugui.sites)):
        for j in range(len(laugui.sites)):
            path = costs.path(0, i, j)
            assert len(path) - 1 == costs.cost[0, i, j]


def _random_mission(make_tiny, seed, size, sites, connectivity, density):
    rng = np.random.default_rng(seed)
    blocked = rng.random((size, size)) < density
    cells = rng.choice(size * size, size=sites, replace=False)
    blocked.flat[cells] = False  # sites on free cells, some walled in
    rows = "\n".join("".join("#" if b else "." for b in row) for row in blocked[::-1])
    site_list = [
        f"{{id: s{n}, cell: [{c % size}, {c // size}], "
        + ("depot: true}" if n == 0 else "measurements: [m1]}")
        for n, c in enumerate(cells)
    ]
    mission = make_tiny(
        rows,
        site_list,
        [
            "{id: r1, sensors: [m1]}",
            "{id: r2, sensors: [m1], cost_factor: 1.25}",
            f"{{id: r3, sensors: [m1], no_fly: [[{cells[3] % size}, {cells[3] // size}]]}}",
        ],
        connectivity=connectivity,
    )
    # the rows run north to south: check the map is the one built here
    np.testing.assert_array_equal(mission.grid.blocked, blocked)
    return mission


@pytest.mark.parametrize("connectivity", [4, 8])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_costs_equal_scipy_dijkstra_over_the_whole_grid_on_random_maps(
    make_tiny, seed, connectivity
):
    import scipy.sparse.csgraph

    # 40 % blocked cells: walled-in pockets and unreachable sites; r3's no-fly cell on site 3.
    mission = _random_mission(make_tiny, seed, 30, 25, connectivity, 0.4)
    nodes = [mission.grid.node(s.cell) for s in mission.sites]

    def scipy_costs(blocked):
        graph = grid_graph(blocked, connectivity)
        return scipy.sparse.csgraph.dijkstra(graph, directed=False, indices=nodes)[:, nodes]

    expected = scipy_costs(mission.grid.blocked)
    fenced = mission.grid.blocked.copy()
    x, y = mission.sites[3].cell
    fenced[y, x] = True
    cost = site_costs(mission).cost
    np.testing.assert_array_equal(np.isinf(cost[2]), np.isinf(scipy_costs(fenced)))
    assert np.isinf(cost[2][3]).sum() == len(nodes) - 1
    assert np.isinf(expected).any() and np.isfinite(expected[expected > 0]).any()
    np.testing.assert_array_equal(np.isinf(cost[0]), np.isinf(expected))
    finite = np.isfinite(expected)
    np.testing.assert_allclose(cost[0][finite], expected[finite], rtol=0, atol=1e-9)
    np.testing.assert_allclose(cost[1][finite], 1.25 * expected[finite], rtol=0, atol=1e-9)


@pytest.mark.parametrize("connectivity", [4, 8])
def test_every_leg_is_a_free_path_of_neighbours_costing_its_distance(make_tiny, connectivity):
    mission = _random_mission(make_tiny, 3, 30, 25, connectivity, 0.25)
    costs = site_costs(mission)
    blocked = mission.grid.blocked
    for i in range(len(mission.sites)):
        for j in range(len(mission.sites)):
            path = costs.path(0, i, j)
            if not np.isfinite(costs.cost[0, i, j]):
                assert path == [] and i != j
                continue
            assert path[0] == mission.sites[i].cell and path[-1] == mission.sites[j].cell
            total = 0.0
            for (x0, y0), (x1, y1) in itertools.pairwise(path):
                dx, dy = abs(x1 - x0), abs(y1 - y0)
                assert max(dx, dy) == 1 and not blocked[y1, x1]
                if dx and dy:
                    assert connectivity == 8 and not blocked[y0, x1] and not blocked[y1, x0]
                total += math.sqrt(2) if dx and dy else 1.0
            assert total == pytest.approx(costs.cost[0, i, j], abs=1e-9)
            assert costs.path(1, i, j) == path  # the cost factor changes no path


@pytest.mark.parametrize("connectivity", [4, 8])
def test_move_counts_are_the_moves_of_the_path_both_ways(make_tiny, connectivity):
    mission = _random_mission(make_tiny, 5, 30, 10, connectivity, 0.25)
    costs = site_costs(mission)
    for k in range(len(mission.robots)):
        for i in range(len(mission.sites)):
            for j in range(len(mission.sites)):
                path = np.array(costs.path(k, i, j), dtype=np.int64).reshape(-1, 2)
                steps = np.diff(path, axis=0)
                want = np.bincount((steps[:, 0] + 1) * 3 + (steps[:, 1] + 1), minlength=9)
                assert np.array_equal(costs.move_counts(k, i, j), want), (k, i, j)
