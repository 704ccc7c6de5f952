"""``uavmrta calibrate``: fit Wh and seconds per cost unit from simulation outputs, and turn a
battery share into a budget B_k in cost units."""

from __future__ import annotations

from pathlib import Path

import click
from rich.table import Table

from uavmrta.cli.common import out
from uavmrta.errors import PlanError


@click.command()
@click.argument("logs", nargs=-1, required=True, type=click.Path(exists=True))
@click.option(
    "--percent",
    "percents",
    type=click.FloatRange(0, 100, min_open=True),
    multiple=True,
    help="Battery shares to turn into cost budgets [50, 80].",
)
def calibrate(logs: tuple[str, ...], percents: tuple[float, ...]) -> None:
    """Fit Wh and seconds per cost unit from simulation outputs (LOGS: folders written by
    `simulate` or `run`), and say what a budget in battery percent is in cost units."""
    from uavmrta.report.calibration import calibrate as fit
    from uavmrta.sim.flight_logs import read_flight_logs

    folders: list[Path] = []
    for entry in logs:
        found = sorted(
            p.parent for p in Path(entry).rglob("summary.json") if (p.parent / "legs.csv").exists()
        )
        if not found:
            raise PlanError(
                "holds no simulation output (legs.csv and summary.json)", location=entry
            )
        folders += found
    results = fit([read_flight_logs(folder) for folder in folders])
    percents = percents or (50.0, 80.0)
    table = Table(
        title=f"cost units against flight, from {len(folders)} simulation(s)", title_justify="left"
    )
    for column in (
        "robot",
        "legs",
        "Wh / cost",
        "s / cost",
        "r energy",
        "r time",
        "take-off+landing Wh",
        "inspection Wh",
        "battery Wh",
        *(f"B_k for {p:g}%" for p in percents),
    ):
        table.add_column(column, justify="left" if column == "robot" else "right")
    for c in results:
        table.add_row(
            c.robot,
            str(c.legs),
            f"{c.wh_per_cost:.4f}",
            f"{c.s_per_cost:.3f}",
            f"{c.energy_r:.4f}",
            f"{c.time_r:.4f}",
            f"{c.takeoff_landing_wh:.3f}",
            f"{c.inspection_wh:.3f}",
            f"{c.capacity_wh:.1f}",
            *(f"{c.budget_for(p):.0f}" for p in percents),
        )
    out.print(table)
    out.print(
        "B_k: cost units of transit that spend that share of the battery after take-off and "
        "landing; each site inspection takes the 'inspection Wh' on top (divide by Wh / cost "
        "for its cost-unit equivalent)."
    )
