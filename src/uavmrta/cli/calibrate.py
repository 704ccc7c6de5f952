"""``uavmrta calibrate``: fit Wh and seconds per cost unit from simulation outputs, turn a
battery share into a budget B_k in cost units, and fit the airframe's power model (figure of
merit, drag area) to simulated or real flight logs, for the mission file's ``airframe:`` block."""

from __future__ import annotations

from pathlib import Path

import click
from rich.markup import escape
from rich.table import Table

from uavmrta.cli.common import out
from uavmrta.errors import InputError, PlanError
from uavmrta.mission.airframe import F450_CLASS, Airframe


@click.command()
@click.argument("logs", nargs=-1, required=True, type=click.Path(exists=True))
@click.option(
    "--percent",
    "percents",
    type=click.FloatRange(0, 100, min_open=True),
    multiple=True,
    help="Battery shares to turn into cost budgets [50, 80].",
)
@click.option(
    "--mass-kg",
    type=click.FloatRange(0, 1000, min_open=True),
    help="Take-off mass the logs were flown at, kg; required for real logs "
    f"[simulations: {F450_CLASS.mass_kg:g}].",
)
@click.option(
    "--rotors",
    type=click.IntRange(1, 64),
    default=F450_CLASS.rotor_count,
    show_default=True,
    help="Number of rotors.",
)
@click.option(
    "--rotor-diameter-m",
    type=click.FloatRange(0, 10, min_open=True),
    default=F450_CLASS.rotor_diameter_m,
    show_default=True,
    help="Propeller diameter, m.",
)
@click.option(
    "--out",
    "out_file",
    type=click.Path(dir_okay=False),
    help="Write the fitted airframe: block to FILE (YAML) instead of printing it.",
)
def calibrate(
    logs: tuple[str, ...],
    percents: tuple[float, ...],
    mass_kg: float | None,
    rotors: int,
    rotor_diameter_m: float,
    out_file: str | None,
) -> None:
    """Calibrate against flight logs. LOGS: folders written by `simulate` or `run`, and PX4
    (.ulg), ArduPilot (.bin) or MAVLink telemetry (.tlog) logs.

    From simulation folders: Wh and seconds per cost unit, and what a budget in battery percent
    is in cost units. From every log: the airframe's hover power and power against speed, and
    the figure of merit and drag area of its power model, as an airframe: block to paste into
    the mission.
    """
    from dataclasses import replace

    from uavmrta.report.flight_log_readers import is_log_file

    folders: list[Path] = []
    files: list[Path] = []
    for entry in logs:
        path = Path(entry)
        if path.is_file():
            if not is_log_file(path):
                raise InputError(
                    "not a flight log: expected a simulation folder or a .ulg, .bin or .tlog file",
                    location=entry,
                )
            files.append(path)
            continue
        found = sorted(
            p.parent for p in path.rglob("summary.json") if (p.parent / "legs.csv").exists()
        )
        if not found:
            raise PlanError(
                "holds no simulation output (legs.csv and summary.json)", location=entry
            )
        folders += found
    if files and mass_kg is None:
        raise InputError(
            "required with real flight logs: the hover power fixes the figure of merit only "
            "for a known weight",
            item="--mass-kg",
        )
    base = replace(
        F450_CLASS,
        mass_kg=F450_CLASS.mass_kg if mass_kg is None else mass_kg,
        rotor_count=rotors,
        rotor_diameter_m=rotor_diameter_m,
    )
    if folders:
        _cost_table(folders, percents or (50.0, 80.0))
    _power_fit(folders, files, base, out_file, required=bool(files or out_file))


def _cost_table(folders: list[Path], percents: tuple[float, ...]) -> None:
    from uavmrta.report.calibration import calibrate as fit
    from uavmrta.sim.flight_logs import read_flight_logs

    results = fit([read_flight_logs(folder) for folder in folders])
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


def _power_fit(
    folders: list[Path], files: list[Path], base: Airframe, out_file: str | None, required: bool
) -> None:
    """Fit and print the power model; with simulation folders only and nothing to write, a
    fit the logs cannot support is a note, not a failure (their cost table stands)."""
    from uavmrta.files import write_text_atomic
    from uavmrta.report.calibration import (
        CalibrationError,
        airframe_block,
        fit_power,
        level_flight_power_w,
    )
    from uavmrta.report.flight_log_readers import read_power_series

    series = [s for path in [*folders, *files] for s in read_power_series(path, base)]
    try:
        fit = fit_power(series, base)
    except CalibrationError as exc:
        if required:
            raise
        out.print(f"power model: not fitted: {escape(str(exc))}")
        return
    af = fit.airframe
    table = Table(
        title=f"power against speed, steady level flight, from {len(series)} flight(s)",
        title_justify="left",
    )
    for column in ("speed m/s", "samples", "measured W", "model W", "residual W"):
        table.add_column(column, justify="right")
    hover_model = float(level_flight_power_w(af, 0.0)[0])
    table.add_row(
        "hover",
        str(fit.hover_samples),
        f"{fit.hover_power_w:.1f}",
        f"{hover_model:.1f}",
        f"{fit.hover_power_w - hover_model:+.1f}",
    )
    for b in fit.bins:
        table.add_row(
            f"{b.speed_m_s:.1f}",
            str(b.samples),
            f"{b.measured_w:.1f}",
            f"{b.model_w:.1f}",
            f"{b.residual_w:+.1f}",
        )
    out.print(table)
    out.print(
        f"figure of merit {af.figure_of_merit:.3f} from the hover power, drivetrain efficiency "
        f"held at {af.drivetrain_efficiency:g}; flat-plate drag area "
        f"{af.frontal_area_drag_m2:.4f} m^2 by least squares over {len(fit.bins)} speed bins "
        f"(rms residual {fit.rms_residual_w:.2f} W), rotor drag held at "
        f"{af.rotor_drag_per_s:g} 1/s and induced factor at {af.induced_power_factor:g}; "
        f"{af.mass_kg:g} kg, {af.rotor_count} x {af.rotor_diameter_m:g} m rotors."
    )
    block = airframe_block(af)
    if out_file:
        write_text_atomic(out_file, block)
        out.print(f"airframe block written to {escape(out_file)}")
    else:
        out.print(escape(block), end="")
