"""``uavmrta simulate``: fly a mission plan in the batch simulator and write its logs."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, cast

import click
from rich.markup import escape
from rich.table import Table

from uavmrta.cli.common import err, out, out_folder_option, output_folder, plan_argument
from uavmrta.cli.wind import gusts, turbulence_option, wind_option

if TYPE_CHECKING:
    from uavmrta.mission.wind import Wind
    from uavmrta.sim.reallocation import Replan


@click.command()
@plan_argument()
@out_folder_option("sim-out", "flight logs")
@click.option(
    "--seed", type=int, default=0, show_default=True, help="Seed of wind gusts and GPS noise."
)
@wind_option("the UAVs fly it with its Dryden turbulence (--turbulence).")
@turbulence_option()
@click.option(
    "--events",
    "events_path",
    type=click.Path(dir_okay=False),
    default=None,
    help="YAML file of mission events (lose, add, drain, block) at mission times.",
)
@click.option(
    "--replan",
    type=click.Choice(["none", "central", "decentralised"]),
    default="none",
    show_default=True,
    help="On each event: fly on as planned (none), re-plan the remaining tasks (central) or "
    "let the survivors auction them over the mesh (decentralised).",
)
@click.option(
    "--mesh-loss",
    type=click.FloatRange(0.0, 1.0, max_open=True),
    default=0.1,
    show_default=True,
    help="Share of mesh messages dropped in the decentralised auction (seeded by --seed).",
)
def simulate(
    plan_path: str,
    out_dir: str,
    overwrite: bool,
    seed: int,
    wind: Wind | None,
    turbulence: str | None,
    events_path: str | None,
    replan: str,
    mesh_loss: float,
) -> None:
    """Fly PLAN (a mission plan file) in the batch simulator and write its logs to --out."""
    from uavmrta.files import PLAN_COPY
    from uavmrta.mission.events import load_events
    from uavmrta.mission.wind import Wind
    from uavmrta.planning.mission_plan import MissionPlan
    from uavmrta.sim.flight_logs import FLIGHT_LOGS
    from uavmrta.sim.simulator import simulate as fly

    plan, mission = MissionPlan.load_flyable(plan_path, "flown")
    events = load_events(events_path, mission) if events_path is not None else ()
    output_folder(out_dir, FLIGHT_LOGS.including(PLAN_COPY), overwrite)
    # The wind flown: the option's, else the one the plan was priced in, else the mission's.
    flown_wind = wind or plan.wind or mission.wind
    if flown_wind is not None and not flown_wind.calm:
        source = "--wind" if wind else ("the plan's" if plan.wind else "the mission's")
        out.print(
            f"flying in a {flown_wind.speed_m_s:g} m/s wind from {flown_wind.from_deg:g} deg "
            f"({source})"
        )
    flown_gusts = gusts(mission, flown_wind, turbulence)
    with err.status("flying the plan..."):
        result = fly(
            plan,
            seed=seed,
            wind=flown_gusts,
            events=events,
            replan=cast("Replan", replan),
            mesh_loss=mesh_loss,
        )
    # What the UAVs flew in, so the folder alone says it (calm air: a zero wind, no turbulence).
    level = turbulence or (flown_wind.turbulence if flown_wind is not None else "wind")
    result.summary["wind"] = {
        **(flown_wind or Wind(0.0, 0.0)).record(),
        "turbulence": level if flown_gusts is not None else "none",
    }
    # The plan beside its logs, before the summary that completes the folder, so that the
    # folder alone replays (`uavmrta supervise --replay`).
    written = {"plan": plan.save(Path(out_dir) / PLAN_COPY), **result.save(out_dir)}
    table = Table(title=f"simulation of {plan_path}", title_justify="left")
    for column in ("robot", "status", "tasks", "flight time s", "energy Wh", "planned cost"):
        table.add_column(column, justify="left" if column in ("robot", "status") else "right")
    for robot, flown in result.robots.items():
        table.add_row(
            robot,
            flown.status,
            str(flown.tasks_performed),
            f"{flown.flight_time_s:.1f}",
            f"{flown.energy_wh:.2f}",
            f"{flown.planned_cost:g}",
        )
    out.print(table)
    for entry in result.summary.get("reallocations", []):
        moves = ", ".join(
            f"{m['task']} {m['from'] or 'new'} -> {m['to'] or 'none'}" for m in entry["tasks_moved"]
        )
        out.print(
            escape(
                f"t = {entry['t_s']:.1f} s, {entry['trigger']}: re-planned in "
                f"{entry['replan_s']:.2f} s; moved {moves or 'nothing'}"
                + (
                    ""
                    if entry.get("rounds") is None
                    else f"; auction of {entry['rounds']} rounds, agreed: {entry['agreed']}"
                )
            )
        )
    for entry in result.summary.get("undone", []):
        out.print(escape(f"undone {entry['task']}: {entry['reason']}"))
    separation = result.min_separation_m
    out.print(
        f"tasks performed {result.tasks_performed}/{result.tasks_planned}; minimum separation "
        f"{'-' if separation is None else f'{separation:.1f} m'}; logs in "
        f"{escape(str(Path(out_dir)))} ({', '.join(sorted(written))})"
    )
