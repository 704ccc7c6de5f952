"""Verify a plan read back from disk: against its mission (or an instance), every constraint and
claimed cost, with the independent checker and the cell-path check.

`MissionPlan.load` runs this once for every command that flies or exports a plan; ``uavmrta
check`` runs it to list what it finds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from uavmrta.costs.site_costs import SiteCosts
from uavmrta.costs.wind import wind_check
from uavmrta.errors import InfeasibleError, PlanError
from uavmrta.mission.model import Mission
from uavmrta.mission.wind import Wind
from uavmrta.planning.checker import TOLERANCE, CheckReport, check_cell_paths, check_plan
from uavmrta.planning.mission_problem import problem_from_mission
from uavmrta.planning.problem import ProblemData

#: The wind a plan that records none was priced in.
CALM = Wind(0.0, 0.0)

if TYPE_CHECKING:
    from uavmrta.planning.mission_plan import MissionPlan, RobotPlan


@dataclass(frozen=True)
class Verification:
    """What verifying a plan found: the problem it was checked against, the checker's report,
    every violation (the checker's, the entries' and the cell paths'), and the robot entries
    the solution implies (empty when it names sites or robots the problem lacks)."""

    problem: ProblemData
    report: CheckReport
    violations: tuple[str, ...]
    expected: tuple[RobotPlan, ...] = ()


def verify_plan(
    plan: MissionPlan,
    *,
    source: str,
    mission: Mission | None = None,
    instance: ProblemData | None = None,
) -> Verification:
    """Return what checking ``plan`` against ``instance``, else ``mission``, else the mission
    it embeds finds; `PlanError` when it embeds none, or names robots or sites the mission does
    not have."""
    path_violations: tuple[str, ...] = ()
    # Against the mission it embeds, a plan's budgets are claims to check; against another
    # mission or an instance they are that one's, derived (`MissionPlan.verified`).
    own_mission = instance is None and mission is None
    if instance is not None:
        problem = instance.with_objective(plan.objective) if plan.objective else instance
    else:
        mission = mission or plan.mission
        if mission is None:
            raise PlanError("embeds no mission: give the mission or an instance", location=source)
        try:  # in the plan's wind (calm when it records none), whatever the mission's
            problem, costs = problem_from_mission(
                mission,
                objective=plan.objective,
                cost_model=plan.cost_model,
                wind=plan.wind or CALM,
            )
        except InfeasibleError as exc:
            raise PlanError(f"cannot be flown in its wind: {exc}", location=source) from None
        fault = _unknown_index(plan, problem.num_robots, problem.num_sites)
        if fault is not None:
            raise PlanError(
                "names a robot or site index the mission does not have", item=fault, location=source
            )
        priced = None if plan.wind is None else _wind_priced(problem, costs)
        path_violations = check_cell_paths(mission, plan, priced)
        path_violations += _wind_violations(mission, costs, plan)
    model_violations: tuple[str, ...] = ()
    if problem.cost_model != plan.cost_model:
        model_violations = (
            f"the plan is priced with {plan.cost_model} costs; the instance has "
            f"{problem.cost_model} costs only",
        )
    report = check_plan(
        problem,
        plan.solution,
        claimed_objective=plan.objective_value,
        claimed_route_costs=tuple(r.route_cost for r in plan.robots),
    )
    # A hand-written solution (routes and assignment only) claims no entries to compare; a
    # solution naming sites or robots the problem lacks has no entries to derive.
    solution = plan.solution
    derivable = (
        bool(report.route_costs)
        and all(0 < i < problem.num_sites for route in solution.routes for i in route)
        and all(0 <= k < problem.num_robots for k in solution.assignment)
    )
    if not derivable:
        return Verification(problem, report, model_violations + report.violations + path_violations)
    from uavmrta.planning.mission_plan import robot_plans

    expected = robot_plans(problem, solution, report.route_costs)
    claims = (
        plan.robots
        or plan.sites
        or plan.tasks
        or plan.total_cost is not None
        or plan.max_cost is not None
    )
    entries = _entry_violations(plan, problem, expected, report, own_mission) if claims else ()
    return Verification(
        problem, report, model_violations + report.violations + entries + path_violations, expected
    )


def _wind_priced(problem: ProblemData, costs: SiteCosts) -> NDArray[np.float64]:
    """Return what the wind multiplies each leg's calm-air cost by, in ``problem``."""
    calm = costs.cost
    usable = np.isfinite(calm) & (calm > 0.0)
    return np.divide(problem.transit, calm, out=np.ones_like(calm), where=usable)


def _wind_violations(mission: Mission, costs: SiteCosts, plan: MissionPlan) -> tuple[str, ...]:
    """Return the legs and contours the plan flies that its wind makes unflyable: priced at a
    finite penalty (`uavmrta.costs.wind.unflyable_penalty`), they pass the cost check."""
    if plan.wind is None:
        return ()
    routes = plan.solution.routes
    if any(not 0 < i < len(mission.sites) for route in routes for i in route):
        return ()  # the checker names those
    problems = wind_check(mission, costs, plan.wind, routes[: len(mission.robots)])
    return tuple(f"{p} in its wind" for p in problems if p.severity == "refuse")


def _entry_violations(
    plan: MissionPlan,
    problem: ProblemData,
    expected: tuple[RobotPlan, ...],
    report: CheckReport,
    budgets: bool,
) -> tuple[str, ...]:
    """Return how the per-robot entries and totals differ from ``expected``, what the routes
    and the assignment imply: the stops are what the simulator, the fleet and the exports fly."""
    v: list[str] = []
    if len(plan.robots) != len(expected):
        v.append(f"the plan has {len(plan.robots)} robot entries for {len(expected)} robots")
    for k, (claimed, want) in enumerate(zip(plan.robots, expected, strict=False)):
        if (claimed.id, claimed.index) != (want.id, want.index):
            v.append(f"robots[{k}] is {claimed.id} (index {claimed.index}), not {want.id}")
            continue
        name = f"robot {want.id}"
        if claimed.stops != want.stops:
            v.append(f"{name}'s stops do not match its route and the tasks assigned to it")
        if claimed.sites != want.sites:
            v.append(f"{name}'s site ids {list(claimed.sites)} are not its route's")
        legs = [(leg.origin, leg.target) for leg in claimed.legs]
        if legs != [(leg.origin, leg.target) for leg in want.legs]:
            v.append(f"{name}'s legs do not follow its route")
        elif not all(_close(a.cost, b.cost) for a, b in zip(claimed.legs, want.legs, strict=True)):
            v.append(f"{name}'s leg costs are not c(i, i', k) of the problem")
        if not _close(claimed.service_cost, want.service_cost):
            v.append(
                f"{name} claims service cost {claimed.service_cost:g}; its take-off, landing "
                f"and stops cost {want.service_cost:g} under {problem.cost_model} costs"
            )
        if budgets:
            for field, have, right in (
                ("budget", claimed.budget, want.budget),
                ("budget_used", claimed.budget_used, want.budget_used),
            ):
                if not _same(have, right):
                    v.append(
                        f"{name} claims {field} {_shown(have)}; the mission gives {_shown(right)}"
                    )
    if plan.sites and tuple(plan.sites) != tuple(problem.site_ids):
        v.append("the plan's site ids are not the mission's, in its order")
    tasks = tuple(
        (int(problem.task_site[t]), problem.measurement_ids[problem.task_measurement[t]])
        for t in range(problem.num_tasks)
    )
    if plan.tasks and tuple((t.site, t.measurement) for t in plan.tasks) != tasks:
        v.append("the plan's tasks are not the mission's, site by site")
    total, longest = sum(report.route_costs), max(report.route_costs, default=0.0)
    if plan.total_cost is not None and not _close(plan.total_cost, total):
        v.append(f"the plan claims total cost {plan.total_cost:g}; recomputed {total:g}")
    if plan.max_cost is not None and not _close(plan.max_cost, longest):
        v.append(f"the plan claims longest route {plan.max_cost:g}; recomputed {longest:g}")
    return tuple(v)


def _same(a: float | None, b: float | None) -> bool:
    return (a is None and b is None) or (a is not None and b is not None and _close(a, b))


def _shown(x: float | None) -> str:
    return "none" if x is None else f"{x:g}"


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= TOLERANCE * max(1.0, abs(a), abs(b))


def _unknown_index(plan: MissionPlan, num_robots: int, num_sites: int) -> str | None:
    """Return the first per-robot entry (``robots[k]``) naming a robot or site not in the
    problem, or None."""
    for k, robot in enumerate(plan.robots):
        if robot.index >= num_robots or any(
            max(leg.origin, leg.target) >= num_sites for leg in robot.legs
        ):
            return f"robots[{k}]"
    return None
