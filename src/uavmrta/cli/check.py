"""``uavmrta check``: recompute and check every constraint of a plan file."""

from __future__ import annotations

import sys

import click
from rich.markup import escape

from uavmrta.cli.common import ExitCode, err, out


@click.command()
@click.argument("files", nargs=-1, required=True, metavar="[MISSION] PLAN")
@click.option("--instance", type=click.Path(dir_okay=False), help="Check against an instance file.")
def check(files: tuple[str, ...], instance: str | None) -> None:
    """Check PLAN against MISSION (or --instance; default: the mission the plan embeds).

    Every constraint and cost is recomputed independently of the solver that wrote the plan.
    """
    from uavmrta.mission import load_mission
    from uavmrta.planning.instance import load_instance
    from uavmrta.planning.mission_plan import MissionPlan
    from uavmrta.planning.verify import verify_plan

    if len(files) > 2:
        raise click.UsageError("give at most MISSION and PLAN")
    mission, plan_path = (files[0], files[1]) if len(files) == 2 else (None, files[0])
    given = load_mission(mission) if mission else None
    plan = MissionPlan.load(plan_path, mission=given, verify=False)
    verdict = verify_plan(
        plan,
        source=plan_path,
        mission=given,
        instance=load_instance(instance) if instance else None,
    )
    if verdict.violations:
        err.print(
            f"[red]{len(verdict.violations)} violation(s)[/red] in {escape(plan_path)}:",
            soft_wrap=True,
        )
        for line in verdict.violations:
            err.print(f"  - {escape(line)}", soft_wrap=True)
        sys.exit(ExitCode.FAILURE)
    report = verdict.report
    out.print(
        f"{plan_path}: valid; objective {verdict.problem.objective} = {report.objective_value:g}, "
        f"route costs {', '.join(f'{c:g}' for c in report.route_costs)}"
    )
