"""Flyable routes: a plan's Dijkstra cell paths turned into smoothed ENU waypoints per UAV.

A leg of a `MissionPlan` is a chain of grid cells; flying from centre to centre would stop and turn
at every cell. The waypoints here are the cell centres (`Grid.centre_m`) thinned by greedy
line-of-sight shortcutting: from each kept waypoint, jump to the farthest later one that a
straight segment reaches with a clearance from every blocked cell (and from the grid's edge).
Consecutive cells of the Dijkstra path are always kept joinable, so the result is never worse
than the raw path.

Before the shortcuts, each cell centre of the path moves inside its own cell to where it is
farthest from the blocked area, up to `PREFERRED_CLEARANCE_M` (`centred_points`), and a
shortcut may not pass closer to the walls than the stretch of path it replaces (up to the same
figure). A Dijkstra path hugs the obstacles it turns around, at half a cell (5 m on a 10 m
grid) from them; a GPS receiver's error reaches that (see `PREFERRED_CLEARANCE_M`), so where
the free space allows, the route keeps more. In a corridor one cell wide it stays central.

Each UAV's route: take-off from its own pad on a circle of radius >= the avoidance safety
distance around the depot (UAVs sharing the depot must not start inside each other's guarded
sphere), the legs, an inspection at each stop, the return leg and a landing on the same pad.
Frames: ENU metres from the grid's south-west corner (the mission's `GeoReference`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavmrta.costs.clearance import distance_to_blocked, segment_clearance_ok
from uavmrta.mission.model import Cell, Grid, Mission
from uavmrta.planning.mission_plan import MissionPlan

FloatArray = NDArray[np.float64]

#: Default clearance of a shortcut from blocked cells, as a fraction of the cell size. A cell
#: centre next to a wall has half a cell; a shortcut keeps at least 0.45 cell (4.5 m on a 10 m
#: grid), about the GPS bias a UAV flies with (2 m per axis, up to ~4.5 m over a flight):
#: with 0.3 cell a UAV of the Laugui MinMax flight strayed into an obstacle cell in calm air.
DEFAULT_CLEARANCE_FRACTION = 0.45

#: Distance from the blocked area a route keeps where the free space allows, m: four standard
#: deviations of the default GPS bias per horizontal axis (2 m, `GpsNoiseParams`), so the true
#: position of a UAV flying its fix along the route stays out of the obstacles. With the cell
#: centres alone (5 m from a wall they pass) the true positions of two UAVs strayed 0.4 s each
#: into obstacle cells over 24 random missions (benchmarks/results/clearance.md).
PREFERRED_CLEARANCE_M = 8.0

# The candidate positions of a path point inside its cell, as fractions of the cell size: a
# lattice of 9 x 9 that stays 0.05 cell from the cell's edges.
_CELL_LATTICE = np.linspace(-0.45, 0.45, 9)


def cell_centres(grid: Grid, cells: Sequence[Sequence[int]]) -> FloatArray:
    """Return the centres of ``cells`` ([x, y] each), ENU metres (east, north), shape (P, 2)."""
    if len(cells) == 0:
        return np.zeros((0, 2))
    return np.array([grid.centre_m((int(c[0]), int(c[1]))) for c in cells], dtype=float)


def centred_points(
    grid: Grid,
    points: FloatArray,
    clearance_m: float,
    preferred_m: float = PREFERRED_CLEARANCE_M,
) -> FloatArray:
    """Return ``points`` (P, 2) with each interior point moved inside its cell away from walls.

    Each interior point (the first and last, a pad or a site centre, stay) goes to the position
    of a lattice over its own cell that is farthest from the blocked area, counted up to
    ``preferred_m``; among equally clear positions the one nearest the original point wins, so
    a point already ``preferred_m`` clear does not move. Points go back to where they were
    until every segment keeps ``clearance_m`` from the blocked area, or, where the original
    segment did not (a diagonal step past a corner), stays out of blocked cells: two moved
    points can pass nearer a third cell's corner than either is.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2).copy()
    if pts.shape[0] <= 2:
        return pts
    cs = grid.cell_size
    inner = pts[1:-1]
    dx, dy = np.meshgrid(_CELL_LATTICE * cs, _CELL_LATTICE * cs)
    lattice = np.stack([dx.ravel(), dy.ravel()], axis=1)  # (L, 2)
    cells = (np.floor(inner / cs) + 0.5) * cs  # the centre of each point's cell
    candidates = cells[:, None, :] + lattice[None, :, :]  # (P-2, L, 2)
    clear = distance_to_blocked(grid, candidates.reshape(-1, 2), preferred_m)
    clear = clear.reshape(len(inner), -1)
    moved = np.linalg.norm(candidates - inner[:, None, :], axis=2)
    # Clearance first (to a centimetre), then the least move.
    score = np.round(clear, 2) * 1e6 - moved
    best = candidates[np.arange(len(inner)), np.argmax(score, axis=1)]
    out = pts.copy()
    out[1:-1] = best
    need = [
        clearance_m if segment_clearance_ok(grid, a, b, clearance_m) else 0.0
        for a, b in itertools.pairwise(pts)
    ]
    moved_back = True
    while moved_back:  # at most P - 2 passes: each one that goes on puts a point back
        moved_back = False
        for n in range(len(out) - 1):
            if not segment_clearance_ok(grid, out[n], out[n + 1], need[n]):
                for m in (n, n + 1):
                    moved_back |= not np.array_equal(out[m], pts[m])
                    out[m] = pts[m]
    return out


def shortcut_path(
    grid: Grid,
    points: FloatArray,
    clearance_m: float,
    preferred_m: float | None = None,
) -> FloatArray:
    """Return ``points`` (P, 2) thinned by greedy line-of-sight shortcutting, ENU m.

    The first and last points are kept; from each kept point the next is the farthest one whose
    segment passes `segment_clearance_ok` with ``clearance_m``, or the very next point if none
    does (so the raw path is the fallback). Repeated points are dropped. With ``preferred_m``
    a shortcut must also keep as far from the blocked area as the points it skips, up to
    ``preferred_m`` (less a twentieth of a cell): it never brings the route nearer the walls
    than the path it replaces. Within ``preferred_m`` of an end that is itself nearer the walls
    (a pad or a site beside one) only ``clearance_m`` holds: a segment cannot be clearer than
    where it starts, and the pad is reached straight, not over a via point.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if pts.shape[0] == 0:
        return pts.copy()
    if preferred_m is not None:
        # In the metric `segment_clearance_ok` tests, so that ends and segments compare.
        point_clear = distance_to_blocked(grid, pts, preferred_m, chebyshev=True)
        slack, reach = 0.05 * grid.cell_size, preferred_m
    keep = [0]
    i = 0
    last = pts.shape[0] - 1
    while i < last:
        j = last
        while j > i + 1:
            need = clearance_m
            if preferred_m is not None:
                need = max(clearance_m, float(point_clear[i + 1 : j].min()) - slack)
            if segment_clearance_ok(grid, pts[i], pts[j], clearance_m) and (
                preferred_m is None
                or _clear_between(
                    grid, pts[i], pts[j], need, point_clear[i] < need, point_clear[j] < need, reach
                )
            ):
                break
            j -= 1
        keep.append(j)
        i = j
    out = pts[keep]
    distinct = np.ones(out.shape[0], dtype=bool)
    distinct[1:] = np.any(np.abs(np.diff(out, axis=0)) > 1e-9, axis=1)
    return out[distinct]


def flyable_path(grid: Grid, points: FloatArray, clearance_m: float) -> FloatArray:
    """Return the waypoints a UAV flies for a leg's points (cell centres, pad, site), ENU m:
    centred away from the walls (`centred_points`), then shortcut without coming nearer them
    (`shortcut_path` with `PREFERRED_CLEARANCE_M`)."""
    centred = centred_points(grid, points, clearance_m, PREFERRED_CLEARANCE_M)
    return shortcut_path(grid, centred, clearance_m, PREFERRED_CLEARANCE_M)


def _clear_between(
    grid: Grid,
    a: FloatArray,
    b: FloatArray,
    clearance_m: float,
    trim_a: bool,
    trim_b: bool,
    reach_m: float,
) -> bool:
    # Whether segment a-b keeps ``clearance_m``, leaving out the first and last ``reach_m``
    # metres where ``trim_a`` / ``trim_b`` (that end is nearer the walls than the clearance).
    length = float(np.hypot(*(b - a)))
    cut_a, cut_b = (reach_m if trim_a else 0.0), (reach_m if trim_b else 0.0)
    if length <= cut_a + cut_b:
        return True
    u = (b - a) / length
    return segment_clearance_ok(grid, a + cut_a * u, b - cut_b * u, clearance_m)


def depot_pads(
    grid: Grid,
    depot_xy: ArrayLike,
    count: int,
    min_radius_m: float,
    min_spacing_m: float,
) -> FloatArray:
    """Return ``count`` take-off pads around the depot, ENU m (east, north), shape (count, 2).

    One UAV takes off from the depot centre itself. Several are spread evenly on a circle
    whose radius is at least ``min_radius_m`` and gives a chord of at least ``min_spacing_m``
    between neighbours; the circle is turned (and grown) until every pad lies
    `PREFERRED_CLEARANCE_M` inside free cells (a UAV holding its fix over a pad a quarter cell
    from the map's edge strayed off it on take-off, with a 5.5 m GPS error), else at least a
    quarter cell, and sees the depot centre in a straight line.
    """
    centre = np.asarray(depot_xy, dtype=float)[:2]
    if count <= 1:
        return centre[None, :].copy() if count == 1 else np.zeros((0, 2))
    radius = max(min_radius_m, min_spacing_m / (2.0 * math.sin(math.pi / count)))
    for inside in (PREFERRED_CLEARANCE_M, grid.cell_size / 4.0):
        for grow in range(8):
            r = radius * (1.0 + 0.25 * grow)
            for turn in np.linspace(0.0, 2.0 * math.pi / count, 24, endpoint=False):
                angles = turn + 2.0 * math.pi * np.arange(count) / count
                pads = centre[None, :] + r * np.stack([np.cos(angles), np.sin(angles)], axis=1)
                if all(
                    segment_clearance_ok(grid, p, p, inside)
                    and segment_clearance_ok(grid, p, centre, 0.0)
                    for p in pads
                ):
                    return np.asarray(pads, dtype=float)
    raise ValueError(
        f"no room for {count} take-off pads of spacing {min_spacing_m} m around the depot at "
        f"({centre[0]:.1f}, {centre[1]:.1f}) m"
    )


@dataclass(frozen=True)
class RouteLeg:
    """One leg of a UAV's route, ENU metres.

    Attributes:
        origin, target: site indices of the plan (0 is the depot).
        planned_cost: the plan's c(i, i', k) of the leg, in the plan's cost unit.
        waypoints: smoothed horizontal waypoints (east, north), m, shape (W, 2); the first is
            where the leg starts (the pad or the previous site's centre), the last the target
            site's centre (or the pad for the return leg).
    """

    origin: int
    target: int
    planned_cost: float
    waypoints: FloatArray


@dataclass(frozen=True)
class RobotRoute:
    """Everything a UAV flies: pad, altitude, legs, and the stops between them.

    Attributes:
        robot: robot index k; robot_id its id.
        pad: take-off and landing point (east, north), m.
        altitude_m: flight height above the ground, m (`flight_altitude_m`: the robot's own).
        legs: the legs in order, the last one returning to the pad.
        stops: per stop (site index, task indices, measurement ids); stop n ends leg n.
    """

    robot: int
    robot_id: str
    pad: FloatArray
    altitude_m: float
    legs: tuple[RouteLeg, ...]
    stops: tuple[tuple[int, tuple[int, ...], tuple[str, ...]], ...]


def flight_altitude_m(mission: Mission, robot: int) -> float:
    """Return the height robot k flies at, m: its own altitude, else the mission's level."""
    altitude = mission.robots[robot].altitude
    return mission.georef.flight_altitude if altitude is None else altitude


def robot_routes(
    plan: MissionPlan,
    mission: Mission,
    *,
    safety_distance_m: float,
    clearance_m: float | None = None,
) -> list[RobotRoute]:
    """Return the route of every robot of a plan that has at least one stop.

    Args:
        plan: a mission plan, legs with ``cells``.
        mission: the plan's mission (``plan.mission``).
        safety_distance_m: the avoidance D-bar; pads are at least this far from the depot and
            from each other.
        clearance_m: shortcut clearance from blocked cells, m; default
            `DEFAULT_CLEARANCE_FRACTION` of a cell.
    """
    grid = mission.grid
    clear = DEFAULT_CLEARANCE_FRACTION * grid.cell_size if clearance_m is None else clearance_m
    flying = plan.flying_robots
    depot_xy = np.array(grid.centre_m(mission.sites[0].cell))
    pads = depot_pads(grid, depot_xy, len(flying), safety_distance_m, safety_distance_m)
    routes = []
    for entry, pad in zip(flying, pads, strict=True):
        legs = []
        raw_legs = entry.legs
        for n, leg in enumerate(raw_legs):
            cells = leg.cells
            if not cells:
                raise ValueError(f"robot {entry.id} leg {n} has no cell path")
            pts = cell_centres(grid, cells)
            if n == 0:
                pts = np.vstack([pad[None, :], pts])
            if n == len(raw_legs) - 1:
                pts = np.vstack([pts, pad[None, :]])
            legs.append(RouteLeg(leg.origin, leg.target, leg.cost, flyable_path(grid, pts, clear)))
        stops = tuple((s.site, s.tasks, s.measurements) for s in entry.stops)
        routes.append(
            RobotRoute(
                robot=entry.index,
                robot_id=entry.id,
                pad=np.asarray(pad, dtype=float),
                altitude_m=flight_altitude_m(mission, entry.index),
                legs=tuple(legs),
                stops=stops,
            )
        )
    return routes


def rerouted(
    route: RobotRoute,
    keep: int,
    legs: Sequence[tuple[int, float, Sequence[Cell]]],
    stops: Sequence[tuple[int, tuple[int, ...], tuple[str, ...]]],
    *,
    grid: Grid,
    start_xy: ArrayLike,
    origin: int,
    clearance_m: float,
) -> RobotRoute:
    """Return ``route`` with its legs and stops from index ``keep`` on replaced by a re-plan's.

    The legs before ``keep`` (flown, or the one to the site being inspected) and their stops
    stay, so the records and the leg index of a UAV in flight keep their meaning. ``legs`` gives
    per new leg its target site index, its cost and its Dijkstra cells; the first starts at
    ``start_xy`` (ENU m: where the UAV is, its pad, or the centre of the site it inspects) from
    site ``origin``, the last ends on the route's pad. ``grid`` is the map the cells avoid (with
    any cells blocked since the plan), which the shortcuts keep ``clearance_m`` from.
    """
    new_legs = []
    previous = origin
    for n, (target, cost, cells) in enumerate(legs):
        pts = cell_centres(grid, cells)
        if n == 0:
            pts = np.vstack([np.asarray(start_xy, dtype=float)[None, :2], pts])
        if n == len(legs) - 1:
            pts = np.vstack([pts, route.pad[None, :]])
        new_legs.append(RouteLeg(previous, target, cost, flyable_path(grid, pts, clearance_m)))
        previous = target
    return replace(
        route, legs=route.legs[:keep] + tuple(new_legs), stops=route.stops[:keep] + tuple(stops)
    )
