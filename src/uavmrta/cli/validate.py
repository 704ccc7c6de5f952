"""``uavmrta validate``: validate a hand-written mission and show who can do which task."""

from __future__ import annotations

import math

import click
from rich.table import Table

from uavmrta.cli.common import mission_path, out


@click.command()
@click.argument("mission", required=False, type=click.Path(dir_okay=False))
def validate(mission: str | None) -> None:
    """Validate MISSION and summarise it: map, sites, tasks, who can do what."""
    from uavmrta.mission import load_mission
    from uavmrta.planning.mission_problem import problem_from_mission

    loaded = load_mission(mission_path(mission))
    problem, _ = problem_from_mission(loaded)
    grid = loaded.grid
    out.print(
        f"[bold]{loaded.name}[/bold]: {grid.nx} x {grid.ny} cells of {grid.cell_size:g} m, "
        f"{grid.connectivity}-connected, {int(grid.blocked.sum())} obstacle cells; "
        f"{len(loaded.sites) - 1} sites + depot {loaded.sites[0].id}; {problem.num_tasks} tasks; "
        f"{problem.num_robots} robots; objective {loaded.objective}"
    )
    table = Table(title="tasks and the robots that may take them", title_justify="left")
    table.add_column("task")
    table.add_column("capable robots")
    for t in range(problem.num_tasks):
        capable = [problem.robot_ids[k] for k in range(problem.num_robots) if problem.capable[k, t]]
        table.add_row(problem.task_name(t), ", ".join(capable))
    out.print(table)
    for k, robot in enumerate(loaded.robots):
        reach = problem.cost[k, 0]
        far = max(
            (reach[i] for i in range(1, problem.num_sites) if math.isfinite(reach[i])), default=0
        )
        budget = "none" if robot.budget is None else f"{robot.budget:g}"
        if robot.energy_budget_wh is not None:
            budget = f"{robot.energy_budget_wh:.4g} Wh"
        out.print(
            f"  {robot.id}: sensors {', '.join(robot.sensors)}; budget {budget}; farthest site {far:g}"
        )
    out.print("valid")
