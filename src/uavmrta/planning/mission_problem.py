"""From a mission to ProblemData: Dijkstra costs, sensors, budgets, and the checks that need them.

A mission can be valid as a file and still impossible: a site walled in by obstacles or no-fly
cells, a measurement no robot carries, a budget too small for the round trip to the one site only
that robot can serve. Those are found here, where the costs are known, and reported as a
`MissionError` naming the site and task, with the file line of the site.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uavmrta.costs import SiteCosts, site_costs
from uavmrta.costs.flight import COST_MODELS, CostModel, FlightCosts, flight_costs
from uavmrta.costs.wind import (
    flight_costs_in_wind,
    penalised,
    priced_transit,
    require_reachable,
    unflyable_legs,
    unflyable_penalty,
    wind_leg_factors,
)
from uavmrta.errors import MissionError
from uavmrta.mission.model import Mission
from uavmrta.mission.wind import Wind
from uavmrta.planning.problem import Objective, ProblemData


def problem_from_mission(
    mission: Mission,
    costs: SiteCosts | None = None,
    objective: Objective | None = None,
    cost_model: CostModel = "transit",
    wind: Wind | None = None,
) -> tuple[ProblemData, SiteCosts]:
    """Return the problem of a mission and its site costs; raise MissionError if impossible.

    ``cost_model`` "flight" prices take-off, landing and each stop's inspection on top of the
    transit (`uavmrta.costs.flight`); "transit" is the paper's model. ``wind`` (None: the
    mission's, `Mission.wind`) prices the legs (`_priced_in_wind`); `InfeasibleError` when it
    leaves a task no robot can reach and leave on legs it can fly.
    """
    if cost_model not in COST_MODELS:
        raise ValueError(f"unknown cost model {cost_model!r}; models: {', '.join(COST_MODELS)}")
    costs = costs if costs is not None else site_costs(mission)
    flight = flight_costs(mission) if cost_model == "flight" else None
    objective = objective or mission.objective
    wind = mission.wind if wind is None else wind
    transit = costs.cost
    if wind is not None and not wind.calm:
        transit, flight = _priced_in_wind(mission, costs, wind, objective, flight)
    measurement_ids = tuple(m.id for m in mission.measurements)
    index = {q: n for n, q in enumerate(measurement_ids)}
    tasks = mission.tasks
    carries = np.array(
        [[q in robot.sensors for q in measurement_ids] for robot in mission.robots], dtype=bool
    )
    budget = np.array(
        [_budget(mission, k, flight, objective) for k in range(len(mission.robots))],
        dtype=np.float64,
    )
    problem = ProblemData.build(
        name=mission.name,
        objective=objective,
        cost=transit,
        carries=carries,
        task_site=np.array([t.site for t in tasks], dtype=np.int64),
        task_measurement=np.array([index[t.measurement] for t in tasks], dtype=np.int64),
        budget=budget,
        site_ids=tuple(s.id for s in mission.sites),
        robot_ids=tuple(r.id for r in mission.robots),
        measurement_ids=measurement_ids,
        flight=flight,
    )
    for t in problem.impossible_tasks():
        site = int(problem.task_site[t])
        raise MissionError(
            f"no robot can perform task {problem.task_name(t)}: {problem.why_no_robot(t)}",
            item=f"site {mission.sites[site].id}",
            location=mission.where(f"sites[{site}]"),
        )
    return problem, costs


def _priced_in_wind(
    mission: Mission,
    costs: SiteCosts,
    wind: Wind,
    objective: Objective,
    flight: FlightCosts | None,
) -> tuple[NDArray[np.float64], FlightCosts | None]:
    """Return the transit costs and flight costs of a mission in a wind (docs/planning.md,
    "Wind"): under MinSum each leg's energy factor (`uavmrta.costs.wind.wind_leg_factors`)
    scales its transit, under MinMax the time stays (the airframe holds its ground speed);
    the stops' energy is flown in the wind (`flight_costs_in_wind`). A leg a robot cannot fly
    costs `unflyable_penalty`; a task no carrier of its sensor can reach is refused here."""
    energy, margin = wind_leg_factors(mission, costs, wind)
    unflyable = unflyable_legs(mission, wind, margin)
    require_reachable(mission, costs, wind, unflyable)
    transit = priced_transit(costs.cost, energy) if objective == "minsum" else costs.cost
    if flight is not None:
        flight = flight_costs_in_wind(flight, mission, wind)
    service = flight.service_cost(objective) if flight is not None else np.zeros(1)
    penalty = unflyable_penalty(transit, service, len(mission.tasks) + len(mission.robots))
    return penalised(transit, unflyable, penalty), flight


def _budget(mission: Mission, k: int, flight: FlightCosts | None, objective: Objective) -> float:
    """Return robot k's budget B_k in cost units (inf: none): the least of its budget in cost
    units, its budget in energy, and under ``--costs flight`` its battery's usable energy
    (capacity less the landing reserve), which every real flight is bound by.

    Energy is converted at the robot's own rate. Under ``--costs flight`` the rate is the least
    cost per Wh of any part of its flight (transit at cruise, a stop, the take-off and landing),
    so a plan within the cost budget is within the energy budget; under MinSum every part has
    the same rate and the conversion is exact. Under ``--costs transit`` only transit is priced,
    so the budget is the transit that uses that energy, and the battery is not assumed.
    """
    robot = mission.robots[k]
    limits = [] if robot.budget is None else [float(robot.budget)]
    energy = [] if robot.energy_budget_wh is None else [float(robot.energy_budget_wh)]
    if flight is not None:
        energy.append(robot.airframe.usable_energy_wh)
    if not energy:
        return min(limits, default=np.inf)
    if flight is None:
        rate = 1.0 / float(flight_costs(mission).transit_energy_wh_per_unit[k])
    else:
        rate = cost_per_wh(flight, objective, k)
    return min([*limits, min(energy) * rate])


def cost_per_wh(flight: FlightCosts, objective: Objective, k: int) -> float:
    """Return the least cost per Wh of any part of robot k's flight (transit at cruise, a
    stop, the take-off and landing): an energy budget times it is a cost budget that keeps
    every plan within it inside the energy (`_budget`; the in-flight re-plan,
    `uavmrta.planning.remaining`)."""
    rate = 1.0 / float(flight.transit_energy_wh_per_unit[k])
    service = flight.service_cost(objective)[k]
    stop_energy = flight.stop_energy_wh[k]
    priced = stop_energy > 0
    if priced.any():
        rate = min(rate, float((service[priced] / stop_energy[priced]).min()))
    return rate
