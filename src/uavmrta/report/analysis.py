"""Does the planner's cost predict the flight? Cumulative series, correlations and linear fits.

For each robot the points are the stops of its sequence: the depot at take-off, each site when
its inspection starts, the depot after landing. At each point: the cumulative planned cost
c(i, i', k) of the legs flown so far, and the cumulative energy and flight time measured (legs
and the inspections before it). The paper's Figures 4 and 5 plot these; the Pearson r and a
least-squares line say how well cost predicts energy (MinSum) and time (MinMax).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.sim.flight_logs import FlightLogs


@dataclass(frozen=True)
class Sequence:
    """A robot's stops with the cumulative cost, energy (Wh) and time (s) at each."""

    robot: str
    sites: tuple[str, ...]
    cost: NDArray[np.float64]
    energy_wh: NDArray[np.float64]
    time_s: NDArray[np.float64]


@dataclass(frozen=True)
class LinearFit:
    """``y ≈ slope * x + intercept`` over ``points`` points, with Pearson's ``r``."""

    r: float
    slope: float
    intercept: float
    points: int

    def as_dict(self) -> dict[str, float | int]:
        """Return the fit for JSON."""
        return asdict(self)


def sequences(logs: FlightLogs, *, overheads: bool = False) -> dict[str, Sequence]:
    """Return each robot's cumulative series from its legs (and inspections) in the logs.

    Without ``overheads`` the series count transit between sites only, the paper's comparison
    ("between each two sites"): c(i, i', k) models moving from site to site, not climbing to the
    flight level, circling a site's contour or landing. With ``overheads`` they also count
    take-off, each inspection and landing: what the battery sees.
    """
    inspection: dict[tuple[str, str], tuple[float, float]] = {}
    for row in logs.inspections:  # several tasks at one stop share one inspection
        inspection[(row["robot"], row["site"])] = (row["duration_s"], row["energy_wh"])
    result: dict[str, Sequence] = {}
    for robot in logs.robots:
        legs = [row for row in logs.legs if row["robot"] == robot]
        transit = [row for row in legs if row.get("kind", "transit") == "transit"]
        if not transit:
            continue
        sites, cost, energy, time = [transit[0]["origin"]], [0.0], [0.0], [0.0]
        pending_t = pending_e = 0.0  # overheads flown since the last point
        for leg in legs:
            if leg.get("kind", "transit") != "transit":
                pending_t += leg["flight_time_s"] if overheads else 0.0
                pending_e += leg["energy_wh"] if overheads else 0.0
                continue
            if overheads and len(sites) > 1:  # the inspection at the site being left
                t, e = inspection.get((robot, leg["origin"]), (0.0, 0.0))
                pending_t, pending_e = pending_t + t, pending_e + e
            sites.append(leg["target"])
            cost.append(cost[-1] + leg["planned_cost"])
            energy.append(energy[-1] + pending_e + leg["energy_wh"])
            time.append(time[-1] + pending_t + leg["flight_time_s"])
            pending_t = pending_e = 0.0
        energy[-1] += pending_e  # the landing after the last transit
        time[-1] += pending_t
        result[robot] = Sequence(
            robot, tuple(sites), np.array(cost), np.array(energy), np.array(time)
        )
    return result


def linear_fit(x: NDArray[np.float64], y: NDArray[np.float64]) -> LinearFit:
    """Return the least-squares line of y on x and Pearson's r (nan when undefined)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.size < 2 or np.ptp(x) == 0:
        return LinearFit(math.nan, math.nan, math.nan, int(x.size))
    slope, intercept = np.polyfit(x, y, 1)
    r = float(np.corrcoef(x, y)[0, 1]) if np.ptp(y) > 0 else math.nan
    return LinearFit(r, float(slope), float(intercept), int(x.size))


def correlations(
    series: dict[str, Sequence], quantity: str
) -> tuple[dict[str, LinearFit], LinearFit]:
    """Return the fit of ``quantity`` ('energy_wh' or 'time_s') on cost per robot, and pooled."""
    per_robot = {robot: linear_fit(s.cost, getattr(s, quantity)) for robot, s in series.items()}
    if not series:
        return per_robot, LinearFit(math.nan, math.nan, math.nan, 0)
    pooled = linear_fit(
        np.concatenate([s.cost for s in series.values()]),
        np.concatenate([getattr(s, quantity) for s in series.values()]),
    )
    return per_robot, pooled


def experiment_numbers(plan: MissionPlan, logs: FlightLogs) -> dict[str, Any]:
    """Return the numbers of one experiment: fits, planned against flown objective, tasks.

    The fits are of transit (the paper's comparison); ``with_overheads`` repeats them counting
    take-off, inspections and landing too. Energy and time totals are whole flights.
    """
    transit = sequences(logs)
    full = sequences(logs, overheads=True)
    fits = {name: correlations(transit, name) for name in ("energy_wh", "time_s")}
    full_fits = {name: correlations(full, name) for name in ("energy_wh", "time_s")}
    robots = logs.summary["robots"]
    return {
        "objective": plan.objective,
        "planned_objective": plan.objective_value,
        "planned_total_cost": plan.total_cost,
        "planned_max_cost": plan.max_cost,
        "flown_energy_wh": sum(r["energy_wh"] for r in robots.values()),
        "flown_completion_time_s": max((r["flight_time_s"] for r in robots.values()), default=0.0),
        "tasks_planned": logs.summary["tasks_planned"],
        "tasks_performed": logs.summary["tasks_performed"],
        "min_separation_m": logs.summary["min_separation_m"],
        "robots": {
            robot: {
                "sites": list(transit[robot].sites),
                "planned_cost": float(transit[robot].cost[-1]),
                "energy_wh": float(robots[robot]["energy_wh"]),
                "flight_time_s": float(robots[robot]["flight_time_s"]),
                "transit_energy_wh": float(transit[robot].energy_wh[-1]),
                "transit_time_s": float(transit[robot].time_s[-1]),
                "energy_vs_cost": fits["energy_wh"][0][robot].as_dict(),
                "time_vs_cost": fits["time_s"][0][robot].as_dict(),
                "with_overheads": {
                    "energy_vs_cost": full_fits["energy_wh"][0][robot].as_dict(),
                    "time_vs_cost": full_fits["time_s"][0][robot].as_dict(),
                },
                "status": robots[robot]["status"],
            }
            for robot in transit
        },
        "energy_vs_cost": fits["energy_wh"][1].as_dict(),
        "time_vs_cost": fits["time_s"][1].as_dict(),
        "with_overheads": {
            "energy_vs_cost": full_fits["energy_wh"][1].as_dict(),
            "time_vs_cost": full_fits["time_s"][1].as_dict(),
        },
    }
