"""``uavmrta run``: the paper's two experiments end to end (plan, fly, report)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click
from rich import box
from rich.markup import escape
from rich.table import Table

from uavmrta.cli.common import (
    costs_option,
    err,
    mission_path,
    out,
    out_folder_option,
    output_folder,
)
from uavmrta.cli.wind import gusts, turbulence_option, wind_option

if TYPE_CHECKING:
    from uavmrta.mission.wind import Wind


@click.command()
@click.argument("mission", required=False, type=click.Path(dir_okay=False))
@out_folder_option("uavmrta-run", "plans, flight logs, figures and report")
@click.option(
    "--seed", type=int, default=0, show_default=True, help="Seed of the planner and the flights."
)
@costs_option()
@wind_option("both plans are priced in it and fly it with its Dryden turbulence (--turbulence).")
@turbulence_option()
def run(
    mission: str | None,
    out_dir: str,
    overwrite: bool,
    seed: int,
    wind: Wind | None,
    turbulence: str | None,
    cost_model: str,
) -> None:
    """Plan MISSION (default: the bundled example) with MinSum and MinMax, fly both plans, and
    report whether planned cost predicts energy (MinSum) and flight time (MinMax)."""
    from uavmrta.mission import load_mission
    from uavmrta.report.experiment import RUN_OUTPUT, run_experiments
    from uavmrta.report.html import bottleneck_sentence, metres

    loaded = load_mission(mission_path(mission))
    if wind is not None:  # planned in it too, as the mission's wind block would be
        loaded = replace(loaded, wind=wind)
    output_folder(out_dir, RUN_OUTPUT, overwrite)
    with err.status("starting...") as status:
        summary = run_experiments(
            loaded,
            out_dir,
            seed=seed,
            stage=lambda name: status.update(f"{name}..."),
            cost_model=cost_model,  # type: ignore[arg-type]
            wind=gusts(loaded, None, turbulence),
        )
    out.print(
        "mission: the whole mission, take-off to landing; transit: the legs between sites, all "
        "that the planned cost prices; r: planned cost against the flown quantity along each "
        "sequence"
    )
    for objective, name, quantity in (
        ("minsum", "MinSum: energy", "energy"),
        ("minmax", "MinMax: time", "time"),
    ):
        numbers = summary["experiments"][objective]
        title = f"{loaded.name} {name} against planned cost (objective {numbers['planned_objective']:g})"
        out.print(_experiment_table(title, numbers, quantity))
    out.print(
        "energy against cost (MinSum) r = "
        f"[bold]{summary['transit_energy_cost_r']:.4f}[/bold] transit, "
        f"{summary['whole_mission_energy_cost_r']:.4f} whole mission; "
        "time against cost (MinMax) r = "
        f"[bold]{summary['transit_time_cost_r']:.4f}[/bold] transit, "
        f"{summary['whole_mission_time_cost_r']:.4f} whole mission; "
        f"minimum separation {metres(summary['min_separation_m'])}"
    )
    out.print(escape(bottleneck_sentence(summary["experiments"]["minmax"]["bottleneck"])))
    for line in cost_model_lines(summary):
        out.print(escape(line))
    for text, ok in summary["checks"].items():
        out.print(f"  {'[green]ok[/green]' if ok else '[red]no[/red]'}  {escape(text)}")
    out.print(f"report: [bold]{escape(str(Path(out_dir) / 'report.html'))}[/bold]")


def _experiment_table(title: str, numbers: dict[str, Any], quantity: str) -> Table:
    """Return one experiment's robots (their sequences in the caption): planned cost, whole-mission and transit energy and time
    (each labelled), and r of ``quantity`` ('energy' or 'time') against cost, both ways."""
    routes = "; ".join(f"{robot} {' '.join(e['sites'])}" for robot, e in numbers["robots"].items())
    table = Table(
        title=title,
        title_justify="left",
        caption=f"sequences: {routes}",
        caption_justify="left",
        box=box.SIMPLE_HEAD,
    )
    columns = (
        "robot",
        "cost",
        "mission\nWh",
        "mission\ns",
        "transit\nWh",
        "transit\ns",
        f"r {quantity}\ntransit",
        f"r {quantity}\nmission",
    )
    for column in columns:
        table.add_column(column, justify="left" if column == "robot" else "right")
    key = f"{quantity}_vs_cost"
    for robot, entry in numbers["robots"].items():
        table.add_row(
            robot,
            f"{entry['planned_cost']:g}",
            f"{entry['whole_mission_energy_wh']:.2f}",
            f"{entry['whole_mission_time_s']:.1f}",
            f"{entry['transit_energy_wh']:.2f}",
            f"{entry['transit_time_s']:.1f}",
            f"{entry['fits']['transit'][key]['r']:.4f}",
            f"{entry['fits']['whole_mission'][key]['r']:.4f}",
        )
    return table


def cost_model_lines(summary: dict[str, Any]) -> list[str]:
    """Return what each cost model decides for both objectives, flown one first: the robots
    and the objective, and what the other changes."""
    models = summary["cost_models"]
    flown = summary["cost_model"]
    lines = []
    for model in (flown, *(m for m in models if m != flown)):
        parts = []
        for objective, name in (("minsum", "MinSum"), ("minmax", "MinMax")):
            outline = models[model][objective]
            parts.append(
                f"{name} on {'+'.join(outline['robots'])} "
                f"(objective {outline['objective_value']:.4g}, longest "
                f"{'+'.join(outline['longest_robots'])})"
            )
        label = "flown" if model == flown else "planned only"
        lines.append(f"{model} costs ({label}): " + "; ".join(parts))
    return lines
