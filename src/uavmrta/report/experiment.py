"""The paper's two experiments end to end (``uavmrta run``): plan MinSum and MinMax, fly both,
and show whether the planner's cost predicts the energy (MinSum) and the time (MinMax) of flight.

Everything is written to one folder: each plan and its flight logs, the figures (PNG and SVG),
CSV tables of the cumulative series and of the fits, a self-contained ``report.html`` and, last,
``summary.json`` (its overall correlations are ``transit_energy_cost_r`` and
``transit_time_cost_r``, with the ``whole_mission_*`` ones beside them): a folder
holding a summary is complete. Every file is replaced atomically.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from uavmrta import __version__
from uavmrta.costs.flight import CostModel
from uavmrta.files import (
    PLAN_COPY,
    OutputFolder,
    make_folder,
    open_text_atomic,
    remove_file,
    write_json_atomic,
)
from uavmrta.mission.model import Mission
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.planning.planner import plan_mission
from uavmrta.planning.problem import Objective
from uavmrta.planning.solvers import DEFAULT_SOLVER
from uavmrta.report import figures as fig
from uavmrta.report.analysis import correlations, experiment_numbers, sequences, stop_services
from uavmrta.report.html import metres, write_report
from uavmrta.sim.dynamics import GustParams
from uavmrta.sim.flight_logs import LOG_FILES, FlightLogs, read_flight_logs
from uavmrta.sim.params import SimulationParams
from uavmrta.sim.predict import predicted_plan
from uavmrta.sim.simulator import simulate

Stage = Callable[[str], None]
"""Called with the name of each stage as it starts, for a progress display."""

OBJECTIVES: tuple[Objective, ...] = ("minsum", "minmax")
MIN_SEPARATION_FRACTION = 0.5
"""The report flags a run where two UAVs came closer than this share of the safety distance."""
RUN_SUMMARY_FORMAT = "uavmrta.run-summary"
"""The ``format`` field of the run's ``summary.json``."""
RUN_OUTPUT = OutputFolder(
    "uavmrta run files",
    (
        "summary.json",
        "report.html",
        "sequences.csv",
        "correlations.csv",
        "figures/",
        "figures/*.png",
        "figures/*.svg",
        *(f"{objective}/" for objective in OBJECTIVES),
        *(f"{objective}/plan.json" for objective in OBJECTIVES),
        *(f"{objective}/flight/" for objective in OBJECTIVES),
        *(
            f"{objective}/flight/{name}"
            for objective in OBJECTIVES
            for name in (*LOG_FILES, PLAN_COPY)
        ),
    ),
    summary="summary.json",
    summary_format=RUN_SUMMARY_FORMAT,
)
"""What `run_experiments` writes into its folder (`uavmrta.files.prepare_output_folder`)."""


def run_experiments(
    mission: Mission,
    out_dir: str | Path,
    *,
    seed: int = 0,
    solver: str = DEFAULT_SOLVER,
    stage: Stage | None = None,
    cost_model: CostModel = "flight",
    wind: GustParams | None = None,
) -> dict[str, Any]:
    """Plan, fly (in ``wind``; None: calm air) and analyse both objectives; write every output;
    return the summary.

    Both objectives are also planned (not flown) with the other cost model, so that the summary
    says what pricing take-off, landing and inspections changes (``cost_models``).

    An earlier ``summary.json`` in ``out_dir`` is removed before anything else and the new one
    written last; the caller clears the rest of an earlier output (`RUN_OUTPUT`).
    """
    out = make_folder(out_dir)
    remove_file(out / "summary.json")
    say = stage or (lambda _: None)
    plans: dict[str, MissionPlan] = {}
    logs: dict[str, FlightLogs] = {}
    for objective in OBJECTIVES:
        say(f"planning {objective}")
        plan = predicted_plan(
            plan_mission(
                mission, objective=objective, solver=solver, seed=seed, cost_model=cost_model
            )
        )
        folder = make_folder(out / objective)
        plan.save(folder / "plan.json")
        say(f"flying {objective}")
        flown = simulate(plan, seed=seed, wind=wind)
        make_folder(folder / "flight")
        plan.save(folder / "flight" / PLAN_COPY)  # the flight folder alone replays
        flown.save(folder / "flight")
        plans[objective] = plan
        logs[objective] = read_flight_logs(folder / "flight")

    other: CostModel = "transit" if cost_model == "flight" else "flight"
    say(f"planning with {other} costs, to compare")
    compared = {
        objective: plan_mission(
            mission, objective=objective, solver=solver, seed=seed, cost_model=other
        )
        for objective in OBJECTIVES
    }
    say("analysing")
    numbers: dict[str, dict[str, Any]] = {
        objective: experiment_numbers(plans[objective], logs[objective]) for objective in OBJECTIVES
    }
    summary = _summary(mission, plans, logs, numbers, seed, solver)
    summary["cost_model"] = cost_model
    summary["cost_models"] = {
        model: {objective: _plan_outline(by[objective]) for objective in OBJECTIVES}
        for model, by in ((cost_model, plans), (other, compared))
    }
    summary["wind"] = None if wind is None else dataclasses.asdict(wind)  # None: calm air
    _write_tables(out, logs)
    say("drawing figures")
    figures = {
        name: fig.save(figure, out / "figures", name)[0]
        for name, figure in draw_figures(mission, plans, logs, numbers).items()
    }
    write_report(out / "report.html", summary, figures)
    write_json_atomic(out / "summary.json", summary)
    return summary


def _summary(
    mission: Mission,
    plans: dict[str, MissionPlan],
    logs: dict[str, FlightLogs],
    numbers: dict[str, dict[str, Any]],
    seed: int,
    solver: str,
) -> dict[str, Any]:
    minsum, minmax = numbers["minsum"], numbers["minmax"]
    headline = {
        f"{scope}_{quantity}_cost_r": experiment["fits"][scope][f"{quantity}_vs_cost"]["r"]
        for scope in ("transit", "whole_mission")
        for quantity, experiment in (("energy", minsum), ("time", minmax))
    }
    # None: never two UAVs airborne at once (a one-robot flight), so nothing to keep apart.
    apart = [n["min_separation_m"] for n in (minsum, minmax) if n["min_separation_m"] is not None]
    separation = min(apart) if apart else None
    used = [r.id for r in plans["minsum"].flying_robots]
    half = MIN_SEPARATION_FRACTION * SimulationParams().safety_distance_m
    checks = {
        f"MinSum uses {', '.join(used)}": True,
        f"transit energy against cost, every MinSum robot r >= 0.98 (lowest {_lowest(minsum, 'energy_vs_cost'):.4f})": _lowest(
            minsum, "energy_vs_cost"
        )
        >= 0.98,
        f"transit time against cost, every MinMax robot r >= 0.99 (lowest {_lowest(minmax, 'time_vs_cost'):.4f})": _lowest(
            minmax, "time_vs_cost"
        )
        >= 0.99,
        f"all tasks performed in both flights ({minsum['tasks_performed']} and {minmax['tasks_performed']} of {minsum['tasks_planned']})": minsum[
            "tasks_performed"
        ]
        == minsum["tasks_planned"]
        and minmax["tasks_performed"] == minmax["tasks_planned"],
        f"minimum separation between UAVs {metres(separation)} >= half the avoidance distance ({half:g} m)": separation
        is None
        or separation >= half,
    }
    return {
        "format": RUN_SUMMARY_FORMAT,
        "mission": mission.name,
        "version": __version__,
        "seed": seed,
        "solver": solver,
        "dt_s": logs["minsum"].summary.get("dt_s", 0.02),
        **headline,
        "minsum_robots": used,
        "min_separation_m": separation,
        "checks": checks,
        "experiments": numbers,
    }


def _plan_outline(plan: MissionPlan) -> dict[str, Any]:
    """Return what a plan decides, for comparing cost models: robots, sequences, costs."""
    return {
        "objective_value": plan.objective_value,
        "robots": {r.id: list(r.sites) for r in plan.flying_robots},
        "longest_robots": [
            r.id
            for r in plan.flying_robots
            if plan.max_cost is not None and r.route_cost == plan.max_cost
        ],
    }


def _lowest(numbers: dict[str, Any], key: str) -> float:
    """Return the lowest per-robot r of the transit fit ``key`` (the paper's comparison)."""
    fits = [r["fits"]["transit"][key]["r"] for r in numbers["robots"].values()]
    values = [r for r in fits if not math.isnan(r)]
    return min(values, default=math.nan)


def _write_tables(out: Path, logs: dict[str, FlightLogs]) -> None:
    with open_text_atomic(out / "sequences.csv") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            [
                "experiment",
                "robot",
                "stop",
                "site",
                "cumulative_cost",
                "cumulative_energy_wh",
                "cumulative_time_s",
            ]
        )
        for objective, log in logs.items():
            for robot, s in sequences(log).items():
                for n, site in enumerate(s.sites):
                    writer.writerow(
                        [objective, robot, n, site, s.cost[n], s.energy_wh[n], s.time_s[n]]
                    )
    with open_text_atomic(out / "correlations.csv") as handle:
        writer = csv.writer(handle)
        writer.writerow(["experiment", "robot", "quantity", "r", "slope", "intercept", "points"])
        for objective, log in logs.items():
            for quantity in ("energy_wh", "time_s"):
                per_robot, pooled = correlations(sequences(log), quantity)
                for robot, f in [*per_robot.items(), ("all", pooled)]:
                    writer.writerow(
                        [objective, robot, quantity, f.r, f.slope, f.intercept, f.points]
                    )


def draw_figures(
    mission: Mission,
    plans: dict[str, MissionPlan],
    logs: dict[str, FlightLogs],
    numbers: dict[str, dict[str, Any]],
) -> dict[str, Any]:
    """Return every figure of the report by name (matplotlib Figures, not yet saved)."""
    _, colours = fig.palette(mission)
    series = {objective: sequences(log) for objective, log in logs.items()}
    whole = {
        objective: sequences(log, overheads=True, service=stop_services(plans[objective]))
        for objective, log in logs.items()
    }
    drawn: dict[str, Any] = {
        "map": fig.mission_map(mission, {"MinSum": plans["minsum"], "MinMax": plans["minmax"]})
    }
    for objective, name, quantity in (("minsum", "MinSum", "energy"), ("minmax", "MinMax", "time")):
        drawn[f"planned_flown_{objective}"] = fig.planned_flown_figure(
            numbers[objective],
            quantity,
            f"{name}: {quantity} per robot, predicted from the plan and flown",
            colours,
        )
        drawn[f"battery_{objective}"] = fig.battery_figure(
            logs[objective],
            list(series[objective]),
            f"{name}: battery state of charge during the mission",
            colours,
        )
    drawn["cumulative_energy_minsum"] = fig.cumulative_figure(
        series["minsum"],
        "energy_wh",
        "MinSum: cumulative energy and planned cost along each sequence",
        colours,
        whole=whole["minsum"],
    )
    drawn["cumulative_time_minmax"] = fig.cumulative_figure(
        series["minmax"],
        "time_s",
        "MinMax: cumulative flight time and planned cost along each sequence",
        colours,
        whole=whole["minmax"],
    )
    per_robot, pooled = correlations(series["minsum"], "energy_wh")
    drawn["correlation_energy_minsum"] = fig.correlation_figure(
        series["minsum"],
        "energy_wh",
        per_robot,
        pooled,
        "MinSum: transit energy against planned cost",
        colours,
    )
    per_robot, pooled = correlations(series["minmax"], "time_s")
    drawn["correlation_time_minmax"] = fig.correlation_figure(
        series["minmax"],
        "time_s",
        per_robot,
        pooled,
        "MinMax: transit flight time against planned cost",
        colours,
    )
    return drawn
