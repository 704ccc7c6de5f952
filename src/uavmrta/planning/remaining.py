"""The remaining problem of a mission in flight, and its one central re-plan (``--replan central``).

Mid-flight, the UAVs still flying are where they are, with what is left of their budgets and
batteries, and the tasks still to do are those not yet done (a lost UAV's, an operator's new
ones, the survivors' own). That is a `ProblemData` of its own, built honestly rather than by
pretending the UAVs are at the depot:

- node 0 is, for each robot, a virtual start: its own current cell. Its costs are per robot
  (``cost[k]`` already is): out of node 0 the Dijkstra distance from the robot's cell, into node
  0 the distance to the real depot, so every tour is "from here, the stops, home". The matrix is
  asymmetric at node 0, which 2-opt, or-opt and the recreate step price in each direction
  (`uavmrta.planning.solvers.two_opt`).
- nodes 1.. are the sites with a pending task; Dijkstra runs on each robot's map (the grid, its
  own no-fly cells and the cells an event blocked since), from the depot, those sites and the
  robots' cells, in one `map_paths` per distinct map.
- the service is priced as ``--costs flight`` prices it, whatever the plan's model, so that the
  battery bound is the real one: each stop's contour turn, and the take-off and landing (the
  take-off is already flown, so that is conservative by one climb).
- the budget is the least of what is left of the robot's cost budget and what its usable battery
  energy (above the landing reserve) buys at `cost_per_wh`, its least cost per Wh.

A task no survivor can take (sensor, reach, budget) is left out of the solve and reported with
`ProblemData.why_no_robot`, never dropped in silence. ga-lns then solves the rest; the checker
passes its plan as it passes every plan (`uavmrta.planning.planner.solve`). With ``method="cbba"``
(``--replan decentralised``) the survivors share the rest out in a consensus auction
(`uavmrta.planning.cbba`) instead, and the checker passes that plan too.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from uavmrta.costs.dijkstra import MapPaths, map_paths
from uavmrta.costs.flight import FlightCosts, flight_costs
from uavmrta.errors import InfeasibleError
from uavmrta.mission.model import Cell, Mission
from uavmrta.planning.cbba import NOBODY, auction
from uavmrta.planning.checker import check_plan
from uavmrta.planning.mission_problem import cost_per_wh
from uavmrta.planning.plan import Plan
from uavmrta.planning.planner import solve
from uavmrta.planning.problem import Objective, ProblemData
from uavmrta.planning.task_exchange import exchange

#: ga-lns settings of an in-flight re-plan: bounded by work, not by a clock, so that the same
#: seed gives the same re-plan however loaded the machine is; small, as the UAVs fly on.
REPLAN_OPTIONS: Mapping[str, Any] = {"population": 40, "generations": 40, "iterations": 2_000}

#: The least budget `ProblemData` takes: a robot with nothing left gets it, so that it stays in
#: the problem (no task is then capable for it, and `why_no_robot` names it).
_NO_BUDGET = 1e-9


@dataclass(frozen=True)
class Survivor:
    """A UAV that can still take tasks.

    Attributes:
        robot: its robot index in the mission.
        cell: the grid cell its new route starts from (where it is, or the site it is
            finishing an inspection at).
        budget: what is left of its cost budget, in its cost units (inf: none).
        energy_wh: the battery energy it may still use above the landing reserve, Wh.
    """

    robot: int
    cell: Cell
    budget: float
    energy_wh: float


@dataclass(frozen=True)
class PendingTask:
    """A task still to do: ``key`` is the caller's id of it (a mission task index, or a new
    one for a task an event added)."""

    key: int
    site: int
    measurement: str


@dataclass(frozen=True)
class NewRoute:
    """A survivor's new route from its start cell to the depot.

    Attributes:
        robot: its robot index.
        stops: per stop (site index, task keys, measurement ids).
        legs: per leg (target site index, cost, cells from its start to its target, both ends
            included); the first starts at the survivor's cell, the last ends at the depot (0).
    """

    robot: int
    stops: tuple[tuple[int, tuple[int, ...], tuple[str, ...]], ...]
    legs: tuple[tuple[int, float, tuple[Cell, ...]], ...]


@dataclass(frozen=True)
class Replan:
    """A re-plan's outcome: each survivor's new route, the tasks none can do (key -> reason),
    the seconds the re-plan took (costs, solve and check) and, for an auction, its rounds,
    messages and whether every UAV agreed (None: a central re-plan)."""

    routes: Mapping[int, NewRoute]
    undone: Mapping[int, str]
    seconds: float
    consensus: Mapping[str, Any] | None = None


def replan_remaining(
    mission: Mission,
    survivors: Sequence[Survivor],
    pending: Sequence[PendingTask],
    *,
    objective: Objective,
    blocked: Iterable[Cell] = (),
    seed: int = 0,
    time_limit: float | None = None,
    options: Mapping[str, Any] | None = None,
    method: Literal["ga-lns", "cbba"] = "ga-lns",
    loss: float = 0.0,
) -> Replan:
    """Return one re-plan of the remaining problem (see the module docstring) with ga-lns
    (``options``: its settings, default `REPLAN_OPTIONS`; ``time_limit``: s, None for none) or,
    with ``method="cbba"``, a consensus auction over a mesh losing each message with
    probability ``loss``; ``blocked``: no-fly cells added since the plan, for every robot."""
    started = time.perf_counter()
    if not survivors:
        undone = {task.key: "no UAV is left to do it" for task in pending}
        return Replan({}, undone, time.perf_counter() - started)
    sites = sorted({task.site for task in pending})
    maps = _robot_maps(mission, survivors, blocked, sites)
    problem = _remaining_problem(mission, survivors, pending, sites, maps, objective)
    impossible = set(problem.impossible_tasks())
    undone = {pending[t].key: problem.why_no_robot(t) for t in sorted(impossible)}
    kept = [t for t in range(len(pending)) if t not in impossible]
    assignment: dict[int, int] = {}
    routes_local: list[tuple[int, ...]] = [() for _ in survivors]
    consensus: dict[str, Any] | None = None
    if kept and method == "cbba":
        solvable = problem.replaced(
            task_site=problem.task_site[kept], task_measurement=problem.task_measurement[kept]
        )
        outcome = auction(solvable, loss=loss, seed=seed)
        allocation = outcome.plan
        improved = None
        if outcome.agreed:  # the transfers start from an allocation every UAV holds
            improved = exchange(solvable, outcome.plan, loss=loss, seed=seed)
            allocation = improved.plan
        won = [n for n, k in enumerate(allocation.assignment) if k != NOBODY]
        report = check_plan(
            solvable.replaced(
                task_site=solvable.task_site[won], task_measurement=solvable.task_measurement[won]
            ),
            Plan.of(allocation.routes, [allocation.assignment[n] for n in won]),
        )
        if report.violations:  # a bug of the auction, never a plan to fly
            raise AssertionError(f"the auction's plan breaks {report.violations}")
        consensus = {
            "agreed": outcome.agreed and (improved is None or improved.agreed),
            "rounds": outcome.rounds + (0 if improved is None else improved.rounds),
            "auction_rounds": outcome.rounds,
            "exchange_rounds": None if improved is None else improved.rounds,
            "transfers": None if improved is None else improved.transfers,
            "messages": outcome.messages + (0 if improved is None else improved.messages),
            "dropped": outcome.dropped + (0 if improved is None else improved.dropped),
        }  # fmt: skip
        routes_local = list(allocation.routes)
        for n, k in enumerate(allocation.assignment):
            if k == NOBODY:
                undone[pending[kept[n]].key] = "no survivor could bid for it within its budget"
            else:
                assignment[kept[n]] = k
    elif kept:
        solvable = problem.replaced(
            task_site=problem.task_site[kept], task_measurement=problem.task_measurement[kept]
        )
        try:
            result, _ = solve(
                solvable,
                solver="ga-lns",
                seed=seed,
                time_limit=time_limit,
                options=dict(REPLAN_OPTIONS if options is None else options),
            )
        except InfeasibleError as exc:
            reason = f"no re-plan within the survivors' budgets was found ({exc})"
            undone.update({pending[t].key: reason for t in kept})
        else:
            routes_local = list(result.plan.routes)
            assignment = {kept[n]: k for n, k in enumerate(result.plan.assignment)}
    routes = {
        s.robot: _new_route(
            s, k, routes_local[k], assignment, pending, sites, maps[k], problem, mission
        )
        for k, s in enumerate(survivors)
    }
    return Replan(routes, undone, time.perf_counter() - started, consensus)


@dataclass(frozen=True)
class _RobotMap:
    # One survivor's shortest paths: nodes [depot, *sites, start] of ``paths``.
    paths: MapPaths
    nodes: NDArray[np.int64]
    start_cell: Cell


def _robot_maps(
    mission: Mission, survivors: Sequence[Survivor], blocked: Iterable[Cell], sites: list[int]
) -> list[_RobotMap]:
    """Return each survivor's shortest paths between the depot, the pending sites and its cell,
    searched once per distinct map (the robot's no-fly cells and ``blocked``)."""
    grid = mission.grid
    extra = tuple(blocked)
    site_nodes = [grid.node(mission.sites[i].cell) for i in [0, *sites]]
    by_map: dict[tuple[Cell, ...], list[int]] = {}
    for n, s in enumerate(survivors):
        by_map.setdefault(tuple(sorted(set(mission.robots[s.robot].no_fly))), []).append(n)
    out: list[_RobotMap | None] = [None] * len(survivors)
    for no_fly, members in by_map.items():
        mask = grid.blocked.copy()
        for x, y in (*no_fly, *extra):
            mask[y, x] = True
        starts = [nearest_free_cell(mask, survivors[n].cell) for n in members]
        nodes = np.array([*site_nodes, *(grid.node(c) for c in starts)], dtype=np.int64)
        paths = map_paths(mask, grid.connectivity == 8, nodes)
        for j, n in enumerate(members):
            own = np.array([*site_nodes, nodes[len(site_nodes) + j]], dtype=np.int64)
            index = np.array([*range(len(site_nodes)), len(site_nodes) + j])
            out[n] = _RobotMap(_sub_paths(paths, index), own, starts[j])
    return [m for m in out if m is not None]


def _sub_paths(paths: MapPaths, index: NDArray[np.int64]) -> MapPaths:
    # The paths between the nodes ``index`` of ``paths`` only, renumbered 0.. in that order.
    sub = np.ix_(index, index)
    return MapPaths(paths.distance[sub], paths.moves, paths.start[sub], paths.end[sub])


def nearest_free_cell(mask: NDArray[np.bool_], cell: Cell) -> Cell:
    """Return ``cell``, or the nearest free cell when it is blocked (a UAV over a cell an event
    just blocked, or pushed over an obstacle cell): a re-plan, or a return to launch, starts
    from where it can fly."""
    x, y = cell
    if not mask[y, x]:
        return cell
    free = np.argwhere(~mask)
    if free.size == 0:
        return cell
    nearest = free[np.argmin((free[:, 1] - x) ** 2 + (free[:, 0] - y) ** 2)]
    return (int(nearest[1]), int(nearest[0]))


def _remaining_problem(
    mission: Mission,
    survivors: Sequence[Survivor],
    pending: Sequence[PendingTask],
    sites: list[int],
    maps: list[_RobotMap],
    objective: Objective,
) -> ProblemData:
    """Return the remaining problem: node 0 each robot's own start (out) and the depot (in)."""
    num_sites = len(sites) + 1
    start = num_sites  # the start's row in each `_RobotMap`
    cost = np.empty((len(survivors), num_sites, num_sites))
    for k, (s, m) in enumerate(zip(survivors, maps, strict=True)):
        distance = m.paths.distance
        cost[k] = distance[:num_sites, :num_sites]
        cost[k, 0, :] = distance[start, :num_sites]
        cost[k, 0, 0] = 0.0
        cost[k] *= mission.robots[s.robot].cost_factor
    flight = _flight_costs(mission, survivors, sites)
    measurement_ids = tuple(m.id for m in mission.measurements)
    budget = np.array(
        [
            max(
                _NO_BUDGET, min(s.budget, max(0.0, s.energy_wh) * cost_per_wh(flight, objective, k))
            )
            for k, s in enumerate(survivors)
        ]
    )
    return ProblemData.build(
        name=f"{mission.name} (remaining)",
        objective=objective,
        cost=cost,
        carries=np.array(
            [[q in mission.robots[s.robot].sensors for q in measurement_ids] for s in survivors],
            dtype=bool,
        ),
        task_site=np.array([sites.index(t.site) + 1 for t in pending], dtype=np.int64),
        task_measurement=np.array(
            [measurement_ids.index(t.measurement) for t in pending], dtype=np.int64
        ),
        budget=budget,
        site_ids=("start", *(mission.sites[i].id for i in sites)),
        robot_ids=tuple(mission.robots[s.robot].id for s in survivors),
        measurement_ids=measurement_ids,
        flight=flight,
    )


def _flight_costs(mission: Mission, survivors: Sequence[Survivor], sites: list[int]) -> FlightCosts:
    # The mission's flight costs, restricted to the survivors and [depot, *sites].
    full = flight_costs(mission)
    rows = np.array([s.robot for s in survivors])
    columns = np.array([0, *sites])
    return FlightCosts(
        np.ascontiguousarray(full.stop_time_s[np.ix_(rows, columns)]),
        np.ascontiguousarray(full.stop_energy_wh[np.ix_(rows, columns)]),
        np.ascontiguousarray(full.transit_time_s_per_unit[rows]),
        np.ascontiguousarray(full.transit_energy_wh_per_unit[rows]),
    )


def _new_route(
    survivor: Survivor,
    k: int,
    route: tuple[int, ...],
    assignment: Mapping[int, int],
    pending: Sequence[PendingTask],
    sites: list[int],
    robot_map: _RobotMap,
    problem: ProblemData,
    mission: Mission,
) -> NewRoute:
    """Return survivor k's route of the solved problem in mission terms, cell paths included."""
    grid = mission.grid
    stops = []
    for local in route:
        tasks = [
            t for t, owner in assignment.items() if owner == k and problem.task_site[t] == local
        ]
        tasks.sort()
        stops.append(
            (
                sites[local - 1],
                tuple(pending[t].key for t in tasks),
                tuple(pending[t].measurement for t in tasks),
            )
        )
    start = len(sites) + 1
    visits = [start, *route, 0]
    legs = []
    for a, b in itertools.pairwise(visits):
        nodes = robot_map.paths.leg(a, b, grid.nx, robot_map.nodes)
        cells = tuple(grid.cell(int(n)) for n in nodes)
        cost = float(robot_map.paths.distance[a, b]) * mission.robots[survivor.robot].cost_factor
        legs.append((0 if b == 0 else sites[b - 1], cost, cells))
    return NewRoute(survivor.robot, tuple(stops), tuple(legs))
