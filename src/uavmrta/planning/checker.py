"""The independent plan checker: every plan the tool writes passes it first.

It shares no code with any solver's fitness: it walks each route in plain Python, recomputes
its cost from c(i, i', k) and checks every constraint of the paper's model (equations 3 to 7):
each task done exactly once, by a robot carrying its sensor, that visits its site; tours from and
back to the depot visiting each site at most once; budgets B_k. It also checks the objective a
plan file claims against the recomputed one.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from uavmrta.mission.model import Mission
from uavmrta.planning.plan import Plan, objective_value
from uavmrta.planning.problem import ProblemData

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

    from uavmrta.planning.mission_plan import MissionPlan

TOLERANCE = 1e-6
"""Relative tolerance on recomputed costs and budgets (float sums in another order)."""


@dataclass(frozen=True)
class CheckReport:
    """What the checker found: no violation means the plan is valid."""

    violations: tuple[str, ...]
    route_costs: tuple[float, ...]
    objective_value: float

    @property
    def ok(self) -> bool:
        """Return whether the plan satisfies every constraint."""
        return not self.violations


def route_cost(problem: ProblemData, robot: int, route: tuple[int, ...]) -> float:
    """Return the cost of robot ``robot``'s tour depot -> route -> depot."""
    total = 0.0
    previous = 0
    for site in route:
        total += float(problem.cost[robot, previous, site])
        previous = site
    if route:
        total += float(problem.cost[robot, previous, 0])
    return total


def check_plan(
    problem: ProblemData,
    plan: Plan,
    *,
    claimed_objective: float | None = None,
    claimed_route_costs: tuple[float, ...] | None = None,
) -> CheckReport:
    """Return every constraint the plan breaks, with the recomputed costs and objective."""
    v: list[str] = []
    robots, sites, tasks = problem.num_robots, problem.num_sites, problem.num_tasks
    if len(plan.routes) != robots:
        v.append(f"the plan has {len(plan.routes)} routes for {robots} robots")
    if len(plan.assignment) != tasks:
        v.append(f"the plan assigns {len(plan.assignment)} tasks; the problem has {tasks}")
    if v:
        return CheckReport(tuple(v), (), math.nan)

    costs: list[float] = []
    for k, route in enumerate(plan.routes):
        name = problem.robot_ids[k]
        bad = [i for i in route if not 0 < i < sites]
        if bad:
            v.append(f"robot {name} visits site indices {bad}, outside 1..{sites - 1}")
            costs.append(math.nan)
            continue
        repeated = sorted({problem.site_ids[i] for i in route if route.count(i) > 1})
        if repeated:
            v.append(f"robot {name} visits {', '.join(repeated)} more than once")
        cost = route_cost(problem, k, route)
        costs.append(cost)
        if not math.isfinite(cost):
            v.append(f"robot {name}'s tour uses a leg it cannot fly (infinite cost)")
        elif cost > problem.budget[k] * (1 + TOLERANCE):
            v.append(
                f"robot {name}'s tour costs {cost:g}, over its budget {problem.budget[k]:g} "
                f"by {cost - problem.budget[k]:g}"
            )

    for t, k in enumerate(plan.assignment):
        if not 0 <= k < robots:
            v.append(f"task {problem.task_name(t)} goes to robot index {k}, not a robot")
            continue
        name = problem.robot_ids[k]
        if not problem.carries[k, problem.task_measurement[t]]:
            v.append(f"task {problem.task_name(t)} goes to {name}, which lacks its sensor")
        if problem.task_site[t] not in plan.routes[k]:
            v.append(f"task {problem.task_name(t)} goes to {name}, which never visits the site")

    value = objective_value(problem.objective, costs)
    if claimed_objective is not None and not _close(claimed_objective, value):
        v.append(f"the plan claims objective {claimed_objective:g}; recomputed {value:g}")
    if claimed_route_costs is not None:
        for k, (claimed, real) in enumerate(zip(claimed_route_costs, costs, strict=False)):
            if not _close(claimed, real):
                v.append(
                    f"robot {problem.robot_ids[k]}'s route cost claims {claimed:g}; recomputed {real:g}"
                )
    return CheckReport(tuple(v), tuple(costs), value)


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= TOLERANCE * max(1.0, abs(a), abs(b))


def check_cell_paths(
    mission: Mission, plan: MissionPlan, priced: NDArray[np.float64] | None = None
) -> tuple[str, ...]:
    """Return what is wrong with the cell paths of a mission plan's legs.

    Each leg must run from its origin site's cell to its target's, one move at a time between
    neighbours the mission's connectivity allows (a diagonal never cutting an obstacle corner),
    on cells free for that robot, and cost what its moves cost: the simulator flies these paths.
    ``priced[k, i, j]`` (a wind's, `uavmrta.costs.wind`) multiplies what robot k's moves on leg
    i -> j cost.
    """
    grid = mission.grid
    v: list[str] = []
    routes = plan.solution.routes
    for entry in plan.robots:
        k = entry.index
        robot = mission.robots[k]
        no_fly = set(robot.no_fly)
        route = list(routes[k]) if k < len(routes) else []
        legs = [(leg.origin, leg.target) for leg in entry.legs]
        tour = [0, *route, 0] if route else []
        if legs != list(itertools.pairwise(tour)):
            v.append(f"robot {robot.id}'s legs do not follow its route depot -> {route} -> depot")
        for leg in entry.legs:
            cells = leg.cells
            name = f"robot {robot.id} leg {mission.sites[leg.origin].id}->{mission.sites[leg.target].id}"
            if not cells:
                v.append(f"{name} has no cell path")
                continue
            if (
                cells[0] != mission.sites[leg.origin].cell
                or cells[-1] != mission.sites[leg.target].cell
            ):
                v.append(f"{name} does not run between its sites' cells")
                continue  # its first cell may lie off the grid: the moves are not read
            total = 0.0
            for (x0, y0), (x1, y1) in itertools.pairwise(cells):
                dx, dy = abs(x1 - x0), abs(y1 - y0)
                diagonal = dx == 1 and dy == 1
                if max(dx, dy) != 1 or (diagonal and grid.connectivity == 4):
                    v.append(f"{name} jumps from {[x0, y0]} to {[x1, y1]}")
                    break
                if not grid.contains((x1, y1)) or grid.blocked[y1, x1] or (x1, y1) in no_fly:
                    v.append(f"{name} enters cell {[x1, y1]}, not free for the robot")
                    break
                if diagonal and (grid.blocked[y0, x1] or grid.blocked[y1, x0]):
                    v.append(f"{name} cuts an obstacle corner at {[x0, y0]} -> {[x1, y1]}")
                    break
                total += (math.sqrt(2.0) if diagonal else 1.0) * robot.cost_factor
            else:
                total *= 1.0 if priced is None else float(priced[k, leg.origin, leg.target])
                if abs(total - leg.cost) > TOLERANCE * max(1.0, total):
                    v.append(f"{name} costs {leg.cost:g}; its cells cost {total:g}")
    return tuple(v)
