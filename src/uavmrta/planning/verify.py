"""Verify a plan read back from disk: against its mission (or an instance), every constraint and
claimed cost, with the independent checker and the cell-path check.

`MissionPlan.load` runs this once for every command that flies or exports a plan; ``uavmrta
check`` runs it to list what it finds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from uavmrta.errors import PlanError
from uavmrta.mission.model import Mission
from uavmrta.planning.checker import CheckReport, check_cell_paths, check_plan
from uavmrta.planning.mission_problem import problem_from_mission
from uavmrta.planning.problem import ProblemData

if TYPE_CHECKING:
    from uavmrta.planning.mission_plan import MissionPlan


@dataclass(frozen=True)
class Verification:
    """What verifying a plan found: the problem it was checked against, the checker's report,
    and every violation (the checker's and the cell paths')."""

    problem: ProblemData
    report: CheckReport
    violations: tuple[str, ...]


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
    if instance is not None:
        problem = instance.with_objective(plan.objective)
    else:
        mission = mission or plan.mission
        if mission is None:
            raise PlanError("embeds no mission: give the mission or an instance", location=source)
        problem, _ = problem_from_mission(mission, objective=plan.objective)
        fault = _unknown_index(plan, problem.num_robots, problem.num_sites)
        if fault is not None:
            raise PlanError(
                "names a robot or site index the mission does not have", item=fault, location=source
            )
        path_violations = check_cell_paths(mission, plan)
    report = check_plan(
        problem,
        plan.solution,
        claimed_objective=plan.objective_value,
        claimed_route_costs=tuple(r.route_cost for r in plan.robots),
    )
    return Verification(problem, report, report.violations + path_violations)


def _unknown_index(plan: MissionPlan, num_robots: int, num_sites: int) -> str | None:
    """Return the first per-robot entry (``robots[k]``) naming a robot or site not in the
    problem, or None."""
    for k, robot in enumerate(plan.robots):
        if robot.index >= num_robots or any(
            max(leg.origin, leg.target) >= num_sites for leg in robot.legs
        ):
            return f"robots[{k}]"
    return None
