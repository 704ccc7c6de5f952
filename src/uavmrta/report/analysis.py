"""Does the planner's cost predict the flight? Cumulative series, correlations and linear fits.

For each robot the points are the stops of its sequence: the depot at take-off, each site when
its inspection starts, the depot after landing. At each point: the cumulative planned cost
c(i, i', k) of the legs flown so far, and the cumulative energy and flight time measured (legs
and the inspections before it). The paper's Figures 4 and 5 plot these; the Pearson r and a
least-squares line say how well cost predicts energy (MinSum) and time (MinMax).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavmrta.costs.flight import flight_costs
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


def sequences(
    logs: FlightLogs,
    *,
    overheads: bool = False,
    service: Mapping[str, Mapping[str, float]] | None = None,
) -> dict[str, Sequence]:
    """Return each robot's cumulative series from its legs (and inspections) in the logs.

    Without ``overheads`` the series count transit between sites only, the paper's comparison
    ("between each two sites"): c(i, i', k) models moving from site to site, not climbing to the
    flight level, circling a site's contour or landing. With ``overheads`` they also count
    take-off, each inspection and landing: what the battery sees; and ``service`` (a flight-cost
    plan's, `stop_services`) adds to the cost what the plan priced for them: each stop's service
    when the UAV leaves the stop, half the take-off and landing at the first point after the
    take-off and half at touch-down.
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
        priced = (service or {}).get(robot, {}) if overheads else {}
        depot_half = 0.5 * priced.get(transit[0]["origin"], 0.0)
        sites, cost, energy, time = [transit[0]["origin"]], [0.0], [0.0], [0.0]
        pending_t = pending_e = 0.0  # overheads flown since the last point
        pending_c = depot_half  # priced service since the last point
        for leg in legs:
            if leg.get("kind", "transit") != "transit":
                pending_t += leg["flight_time_s"] if overheads else 0.0
                pending_e += leg["energy_wh"] if overheads else 0.0
                continue
            if overheads and len(sites) > 1:  # the inspection at the site being left
                t, e = inspection.get((robot, leg["origin"]), (0.0, 0.0))
                pending_t, pending_e = pending_t + t, pending_e + e
                pending_c += priced.get(leg["origin"], 0.0)
            sites.append(leg["target"])
            cost.append(cost[-1] + pending_c + leg["planned_cost"])
            energy.append(energy[-1] + pending_e + leg["energy_wh"])
            time.append(time[-1] + pending_t + leg["flight_time_s"])
            pending_t = pending_e = pending_c = 0.0
        energy[-1] += pending_e  # the landing after the last transit
        time[-1] += pending_t
        cost[-1] += depot_half
        result[robot] = Sequence(
            robot, tuple(sites), np.array(cost), np.array(energy), np.array(time)
        )
    return result


def stop_services(plan: MissionPlan) -> dict[str, dict[str, float]]:
    """Return what a flight-cost plan priced per robot for each stop (by site id; the depot's
    is its take-off and landing), in its cost unit; empty for a transit-cost plan."""
    mission = plan.mission
    if plan.cost_model != "flight" or mission is None or plan.objective is None:
        return {}
    service = flight_costs(mission).service_cost(plan.objective)
    return {
        robot.id: {site.id: float(service[k, i]) for i, site in enumerate(mission.sites)}
        for k, robot in enumerate(mission.robots)
    }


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


SCOPES = ("transit", "whole_mission", "transit_per_leg")
"""The three comparisons of planned cost with flight, the key of each in ``fits``: cumulative
transit along each sequence (the paper's), the same counting take-off, inspections and landing
(what the battery sees), and each transit leg on its own (no accumulation to flatter r)."""


def per_leg(logs: FlightLogs) -> dict[str, tuple[NDArray[np.float64], ...]]:
    """Return each robot's transit legs as (planned cost, energy Wh, time s), one entry a leg."""
    rows: dict[str, list[tuple[float, float, float]]] = {}
    for row in logs.legs:
        if row.get("kind", "transit") == "transit":
            rows.setdefault(row["robot"], []).append(
                (row["planned_cost"], row["energy_wh"], row["flight_time_s"])
            )
    return {
        robot: tuple(np.array(column, dtype=float) for column in zip(*legs, strict=True))
        for robot, legs in rows.items()
    }


def _leg_fits(
    legs: dict[str, tuple[NDArray[np.float64], ...]], column: int
) -> tuple[dict[str, LinearFit], LinearFit]:
    per_robot = {robot: linear_fit(v[0], v[column]) for robot, v in legs.items()}
    if not legs:
        return per_robot, LinearFit(math.nan, math.nan, math.nan, 0)
    pooled = linear_fit(
        np.concatenate([v[0] for v in legs.values()]),
        np.concatenate([v[column] for v in legs.values()]),
    )
    return per_robot, pooled


def _fits(
    logs: FlightLogs, service: Mapping[str, Mapping[str, float]] | None = None
) -> dict[str, dict[str, tuple[dict[str, LinearFit], LinearFit]]]:
    transit, legs = sequences(logs), per_leg(logs)
    full = sequences(logs, overheads=True, service=service)
    return {
        "transit": {f"{q}_vs_cost": correlations(transit, f"{q}_{u}") for q, u in _QUANTITIES},
        "whole_mission": {f"{q}_vs_cost": correlations(full, f"{q}_{u}") for q, u in _QUANTITIES},
        "transit_per_leg": {
            f"{q}_vs_cost": _leg_fits(legs, column)
            for column, (q, _) in enumerate(_QUANTITIES, start=1)
        },
    }


_QUANTITIES = (("energy", "wh"), ("time", "s"))


NEAR_TIE = 0.02
"""Relative gap in the plan under which two robots' flights count as tied for the longest."""


def bottleneck(
    planned: dict[str, float], flown: dict[str, float], basis: str = "cost"
) -> dict[str, Any]:
    """Return which robots the plan says take longest and which flew longest, and whether they agree.

    ``planned`` is per robot its planned cost, or its predicted flight time (``basis``
    "predicted time"). Several robots can share the largest (MinMax ties are common); the plan
    is right when the robot that flew longest is one of them.
    """
    longest_cost = max(planned.values(), default=math.nan)
    predicted = [robot for robot, cost in planned.items() if cost == longest_cost]
    flew = max(flown, key=lambda robot: flown[robot], default=None)
    flew_planned = planned.get(flew, math.nan) if flew is not None else math.nan
    gap = (longest_cost - flew_planned) / longest_cost if longest_cost > 0 else math.nan
    return {
        "flown_robot_planned": flew_planned,
        # The plan's pick and the robot that flew longest were within NEAR_TIE of each other
        # in the plan: closer than a calm-air prediction can tell apart (benchmarks/results/
        # predictions.md), so a miss is a near-tie, not a wrong pick.
        "near_tie": bool(flew not in predicted and gap <= NEAR_TIE),
        "predicted_robots": predicted,
        "predicted_cost": longest_cost,
        "basis": basis,
        "flown_robot": flew,
        "flown_time_s": flown[flew] if flew is not None else math.nan,
        "agree": flew in predicted,
    }


def experiment_numbers(plan: MissionPlan, logs: FlightLogs) -> dict[str, Any]:
    """Return the numbers of one experiment: fits, planned against flown, bottleneck, tasks.

    Per robot, flown energy and time are given twice, each labelled: ``whole_mission_*`` (take-off
    to landing, what the battery sees) and ``transit_*`` (the legs between sites, what the planned
    cost models today). ``predicted_transit_*`` is the robot's planned cost times the experiment's
    fitted rate (the slope of the pooled transit fit): a prediction of transit only.
    """
    transit = sequences(logs)
    fits = _fits(logs, stop_services(plan))
    robots = logs.summary["robots"]
    rate = {q: fits["transit"][f"{q}_vs_cost"][1].slope for q, _ in _QUANTITIES}
    whole_time = {robot: float(robots[robot]["flight_time_s"]) for robot in transit}
    # The plan's whole route cost: its transit, and under flight costs its service too.
    route_cost = {r.id: r.route_cost for r in plan.robots}
    planned = {robot: float(route_cost.get(robot, transit[robot].cost[-1])) for robot in transit}
    # The bottleneck by the plan's predicted flight time when it carries one, else by cost.
    predicted_time = (plan.predicted or {}).get("robots", {})
    by_time = all(robot in predicted_time for robot in transit)
    longest_by = (
        {robot: float(predicted_time[robot]["time_s"]) for robot in transit} if by_time else planned
    )
    return {
        "objective": plan.objective,
        "planned_objective": plan.objective_value,
        "planned_total_cost": plan.total_cost,
        "planned_max_cost": plan.max_cost,
        "wh_per_cost_unit_transit": rate["energy"],
        "s_per_cost_unit_transit": rate["time"],
        "flown_whole_mission_energy_wh": sum(r["energy_wh"] for r in robots.values()),
        "flown_transit_energy_wh": sum(float(s.energy_wh[-1]) for s in transit.values()),
        "flown_completion_time_s": max((r["flight_time_s"] for r in robots.values()), default=0.0),
        "bottleneck": bottleneck(longest_by, whole_time, "predicted time" if by_time else "cost"),
        "tasks_planned": logs.summary["tasks_planned"],
        "tasks_performed": logs.summary["tasks_performed"],
        "min_separation_m": logs.summary["min_separation_m"],
        "robots": {
            robot: {
                "sites": list(transit[robot].sites),
                "planned_cost": planned[robot],
                # The legs' transit cost (the route cost less any priced service) at the rate.
                "predicted_transit_energy_wh": float(transit[robot].cost[-1]) * rate["energy"],
                "predicted_transit_time_s": float(transit[robot].cost[-1]) * rate["time"],
                # The plan's own calm-air prediction of the whole flight (None: it has none).
                **{
                    f"predicted_whole_mission_{key}": (
                        float(predicted_time[robot][key]) if robot in predicted_time else None
                    )
                    for key in ("energy_wh", "time_s")
                },
                "whole_mission_energy_wh": float(robots[robot]["energy_wh"]),
                "whole_mission_time_s": whole_time[robot],
                "transit_energy_wh": float(transit[robot].energy_wh[-1]),
                "transit_time_s": float(transit[robot].time_s[-1]),
                "fits": {
                    scope: {key: pair[0][robot].as_dict() for key, pair in by_key.items()}
                    for scope, by_key in fits.items()
                },
                "status": robots[robot]["status"],
            }
            for robot in transit
        },
        "fits": {
            scope: {key: pair[1].as_dict() for key, pair in by_key.items()}
            for scope, by_key in fits.items()
        },
    }
