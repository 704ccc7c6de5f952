"""``uavmrta check``: recompute and check every constraint of a plan file."""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING

import click
from rich.markup import escape

from uavmrta.cli.common import ExitCode, err, out

if TYPE_CHECKING:
    from uavmrta.planning.mission_plan import MissionPlan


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
    if instance is None:  # an instance has no map to predict a flight on
        checked = plan if given is None else plan.verified(source=plan_path, mission=given)
        for line in prediction_notes(checked):
            err.print(f"note: {escape(line)}", soft_wrap=True)
    out.print(
        f"{plan_path}: valid; objective {verdict.problem.objective} = {report.objective_value:g}, "
        f"route costs {', '.join(f'{c:g}' for c in report.route_costs)}"
    )


#: Relative difference above which a plan's claimed prediction is reported as not this version's.
PREDICTION_TOLERANCE = 0.005


def prediction_notes(plan: MissionPlan) -> list[str]:
    """Return how a valid mission plan's ``predicted`` block differs from the prediction this
    version computes (empty when it agrees, or claims none). A note, not a violation: the
    prediction informs, it constrains nothing, and another version's model may differ."""
    if plan.predicted is None or plan.mission is None or plan.instance is not None:
        return []
    from uavmrta.sim.predict import predict_flight

    fresh = predict_flight(plan).to_document()
    claimed = plan.predicted
    if set(claimed["robots"]) != set(fresh["robots"]):
        return [
            f"the plan predicts robots {sorted(claimed['robots'])}; its flying robots are "
            f"{sorted(fresh['robots'])}"
        ]
    notes = []
    for robot, numbers in fresh["robots"].items():
        for key, unit in (("time_s", "s"), ("energy_wh", "Wh")):
            have, want = claimed["robots"][robot][key], numbers[key]
            if abs(have - want) > PREDICTION_TOLERANCE * max(abs(want), 1e-9):
                notes.append(
                    f"{robot}'s predicted {key} is {have:.4g} {unit}; this version predicts "
                    f"{want:.4g} {unit}"
                )
    return notes
