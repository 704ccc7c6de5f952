"""c(i, i', k): per-robot shortest-path costs between sites, and the cell paths of every leg.

Dijkstra (`uavmrta.costs.dijkstra`) runs from the site cells only, once per distinct no-fly
set, and each search stops once the sites it needs are settled: robots that share a map share
its searches, and a robot's cost factor scales its costs without changing its paths. Only the
site-to-site legs are kept (one byte per move), not predecessor trees over the whole grid.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavmrta.costs.dijkstra import MapPaths, map_paths, search_threads
from uavmrta.costs.memory import format_bytes, memory_limit, shortest_path_bytes
from uavmrta.errors import MissionError
from uavmrta.mission.model import Cell, Mission

log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class SiteCosts:
    """``cost[k, i, j]`` = c(i, j, k), robot k's cost from site i to site j (inf: unreachable)."""

    cost: NDArray[np.float64]
    site_nodes: NDArray[np.int64]
    robot_map: NDArray[np.int64]
    paths: tuple[MapPaths, ...]
    nx: int

    def __post_init__(self) -> None:
        self.cost.setflags(write=False)

    def path(self, robot: int, origin: int, target: int) -> list[Cell]:
        """Return the cells of robot ``robot``'s shortest path from site ``origin`` to ``target``,
        both ends included; empty when the target is unreachable."""
        nodes = self.paths[self.robot_map[robot]].leg(origin, target, self.nx, self.site_nodes)
        return list(zip((nodes % self.nx).tolist(), (nodes // self.nx).tolist(), strict=True))

    def move_counts(self, robot: int, origin: int, target: int) -> NDArray[np.int64]:
        """Return how many of each of the 9 moves (index ``(dx + 1) * 3 + (dy + 1)``) robot
        ``robot``'s path ``origin`` -> ``target`` makes (`MapPaths.move_counts`)."""
        return self.paths[self.robot_map[robot]].move_counts(origin, target)


def site_costs(mission: Mission) -> SiteCosts:
    """Return c(i, i', k) for every pair of sites and every robot of a mission."""
    grid = mission.grid
    site_nodes = np.array([grid.node(s.cell) for s in mission.sites], dtype=np.int64)
    maps: dict[tuple[Cell, ...], int] = {}
    robot_map = np.empty(len(mission.robots), dtype=np.int64)
    for k, robot in enumerate(mission.robots):
        robot_map[k] = maps.setdefault(tuple(sorted(set(robot.no_fly))), len(maps))
    require_memory(mission, len(maps))

    paths: list[MapPaths] = []
    for no_fly in maps:
        blocked = grid.blocked.copy()
        for x, y in no_fly:
            blocked[y, x] = True
        # A no-fly cell under a site leaves that site isolated, so unreachable for the robot.
        paths.append(map_paths(blocked, grid.connectivity == 8, site_nodes))
        log.debug("dijkstra from %d sites over %d cells", len(site_nodes), blocked.size)

    factor = np.array([r.cost_factor for r in mission.robots])
    cost = np.stack([paths[m].distance for m in robot_map]) * factor[:, None, None]
    return SiteCosts(cost, site_nodes, robot_map, tuple(paths), grid.nx)


def require_memory(mission: Mission, maps: int) -> None:
    """Refuse, before any search, a mission whose shortest paths would not fit in memory.

    Raises:
        MissionError: naming the estimate, the sizes behind it and the limit it exceeds.
    """
    grid = mission.grid
    cells, sites = grid.nx * grid.ny, len(mission.sites)
    need = shortest_path_bytes(grid.nx, grid.ny, sites, maps, len(mission.robots), search_threads())
    limit = memory_limit()
    if limit is None or need <= limit.available:
        return
    raise MissionError(
        f"the shortest paths need about {format_bytes(need)} ({sites} sites over "
        f"{cells:,} cells, {maps} distinct no-fly map{'s' if maps != 1 else ''}), more than "
        f"the {format_bytes(limit.available)} of the {limit.source}; use a larger cell_size "
        "(fewer cells) or fewer sites",
        item="map",
        location=mission.source,
    )
