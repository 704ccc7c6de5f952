"""Flight costs in the planner: the service folded into the arcs, every solver on it, the plan file."""

from __future__ import annotations

import json
from dataclasses import replace
from itertools import pairwise

import numpy as np
import pytest

from uavmrta.costs.flight import FlightCosts, flight_costs
from uavmrta.errors import MissionError, PlanError
from uavmrta.planning.checker import check_plan
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.planning.mission_problem import problem_from_mission
from uavmrta.planning.plan import tour_cost
from uavmrta.planning.planner import plan_mission, solve
from uavmrta.planning.problem import ProblemData


def _flight(service: np.ndarray) -> FlightCosts:
    """FlightCosts whose MinMax service cost is ``service`` (time per unit 1 s)."""
    robots = service.shape[0]
    return FlightCosts(
        stop_time_s=np.array(service, dtype=float),
        stop_energy_wh=np.array(service, dtype=float),
        transit_time_s_per_unit=np.ones(robots),
        transit_energy_wh_per_unit=np.ones(robots),
    )


def _line_problem(service: np.ndarray, objective: str = "minmax") -> ProblemData:
    xy = np.array([0.0, 1.0, 3.0, 6.0])
    transit = np.abs(xy[:, None] - xy[None, :])
    return ProblemData.build(
        name="line",
        objective=objective,  # type: ignore[arg-type]
        cost=np.stack([transit] * service.shape[0]),
        carries=np.ones((service.shape[0], 2), dtype=bool),
        task_site=np.array([1, 1, 2, 3]),
        task_measurement=np.array([0, 1, 0, 1]),
        budget=np.full(service.shape[0], np.inf),
        site_ids=("d", "a", "b", "c"),
        robot_ids=tuple(f"r{k}" for k in range(service.shape[0])),
        measurement_ids=("m0", "m1"),
        flight=_flight(service),
    )


def test_a_tour_costs_transit_plus_takeoff_plus_one_service_per_stop() -> None:
    service = np.array([[10.0, 1.0, 2.0, 4.0]])
    problem = _line_problem(service)
    # d -> a -> a -> b -> c -> d: tasks 0 and 1 are one stop at a.
    route = [1, 1, 2, 3]
    transit = sum(problem.transit[0, i, j] for i, j in pairwise([0, *route, 0]))
    assert tour_cost(problem.cost[0], route) == pytest.approx(transit + 10 + 1 + 2 + 4)
    # Two separate visits to a are two stops.
    revisit = [1, 2, 1, 3]
    transit = sum(problem.transit[0, i, j] for i, j in pairwise([0, *revisit, 0]))
    assert tour_cost(problem.cost[0], revisit) == pytest.approx(transit + 10 + 2 * 1 + 2 + 4)


def test_the_folded_costs_stay_symmetric_with_a_zero_diagonal() -> None:
    problem = _line_problem(np.array([[10.0, 1.0, 2.0, 4.0], [3.0, 5.0, 0.0, 1.0]]))
    assert np.array_equal(problem.cost, problem.cost.transpose(0, 2, 1))
    assert not np.diagonal(problem.cost, axis1=1, axis2=2).any()
    assert (problem.cost >= problem.transit).all()


def test_capability_counts_the_service_against_the_budget() -> None:
    base = _line_problem(np.array([[10.0, 1.0, 2.0, 4.0]]))
    # The round trip to c is 12 of transit, plus 10 of take-off and landing, plus 4 at c.
    tight = base.replaced(budget=np.array([25.0]))
    assert tight.capable[0].tolist() == [True, True, True, False]
    assert "and its stop" in tight.why_no_robot(3)
    assert base.replaced(budget=np.array([26.0])).capable[0].all()


@pytest.mark.parametrize("objective", ["minsum", "minmax"])
def test_every_solver_finds_the_brute_force_optimum_with_service(objective: str) -> None:
    # The service makes one robot that does everything costlier than its transit says.
    service = np.array([[30.0, 1.0, 1.0, 1.0], [30.0, 6.0, 6.0, 6.0]])
    problem = _line_problem(service, objective)
    best, _ = solve(problem, solver="brute-force")
    for solver in ("ga-paper", "ga-lns", "milp"):
        _, report = solve(problem, solver=solver, seed=0)
        assert report.ok
        assert report.objective_value == pytest.approx(
            check_plan(problem, best.plan).objective_value
        )


def test_with_objective_reprices_the_service() -> None:
    costs = FlightCosts(
        stop_time_s=np.array([[20.0, 4.0, 4.0, 4.0]]),
        stop_energy_wh=np.array([[1.0, 0.1, 0.1, 0.1]]),
        transit_time_s_per_unit=np.array([2.0]),
        transit_energy_wh_per_unit=np.array([0.01]),
    )
    problem = replace(_line_problem(np.zeros((1, 4))), flight=None).replaced(flight=costs)
    assert problem.service[0].tolist() == pytest.approx([10.0, 2.0, 2.0, 2.0])  # time / 2 s
    minsum = problem.with_objective("minsum")
    assert minsum.service[0].tolist() == pytest.approx([100.0, 10.0, 10.0, 10.0])  # Wh / 0.01
    assert np.array_equal(minsum.transit, problem.transit)


def test_flight_costs_change_the_plan_and_the_paper_model_stays(laugui) -> None:
    transit = plan_mission(laugui, objective="minsum", seed=0)
    assert transit.objective_value == 68
    assert transit.cost_model == "transit"
    assert all(r.service_cost == 0 for r in transit.robots)
    flight = plan_mission(laugui, objective="minsum", seed=0, cost_model="flight")
    assert flight.cost_model == "flight"
    service = flight_costs(laugui).service_cost("minsum")
    for robot in flight.flying_robots:
        legs = sum(leg.cost for leg in robot.legs)
        stops = service[robot.index, 0] + sum(service[robot.index, s.site] for s in robot.stops)
        assert robot.service_cost == pytest.approx(stops)
        assert robot.route_cost == pytest.approx(legs + stops)
    assert flight.objective_value > transit.objective_value


def test_a_flight_plan_round_trips_and_its_service_is_checked(laugui, tmp_path) -> None:
    plan = plan_mission(laugui, objective="minmax", seed=0, cost_model="flight")
    path = plan.save(tmp_path / "p.json")
    assert MissionPlan.load(path) == plan
    document = json.loads(path.read_text())
    assert document["costs"] == "flight"
    document["robots"][0]["service_cost"] += 5.0
    document["robots"][0]["route_cost"] += 5.0
    path.write_text(json.dumps(document))
    with pytest.raises(PlanError, match="service cost"):
        MissionPlan.load(path)


def test_a_flight_plan_relabelled_transit_fails_its_check(laugui, tmp_path) -> None:
    plan = plan_mission(laugui, objective="minmax", seed=0, cost_model="flight")
    document = plan.to_document()
    del document["costs"]
    path = tmp_path / "p.json"
    path.write_text(json.dumps(document))
    with pytest.raises(PlanError, match="does not match its mission"):
        MissionPlan.load(path)


def test_an_unknown_cost_model_is_named(laugui, tmp_path) -> None:
    document = plan_mission(laugui, objective="minmax", seed=0).to_document()
    document["costs"] = "magic"
    path = tmp_path / "p.json"
    path.write_text(json.dumps(document))
    with pytest.raises(PlanError, match="costs"):
        MissionPlan.load(path)


def test_an_energy_budget_converts_at_the_robots_rate(laugui) -> None:
    robots = list(laugui.robots)
    robots[2] = replace(robots[2], budget=None, energy_budget_wh=4.0)
    mission = replace(laugui, robots=tuple(robots))
    for model in ("transit", "flight"):
        problem, _ = problem_from_mission(mission, objective="minsum", cost_model=model)
        rate = flight_costs(mission).transit_energy_wh_per_unit[2]
        assert problem.budget[2] == pytest.approx(4.0 / rate)
    minmax, _ = problem_from_mission(mission, objective="minmax", cost_model="flight")
    # Under MinMax a stop is priced by time; the budget takes the dearest rate (conservative).
    assert minmax.budget[2] <= 4.0 / rate + 1e-9


def _with_battery(mission, capacity_wh: float):
    robots = tuple(
        replace(r, airframe=replace(r.airframe, battery_capacity_wh=capacity_wh))
        for r in mission.robots
    )
    return replace(mission, robots=robots)


def test_flight_costs_bind_every_robot_to_its_usable_battery(laugui) -> None:
    mission = _with_battery(laugui, 20.0)
    problem, _ = problem_from_mission(mission, objective="minsum", cost_model="flight")
    usable = 20.0 * (1 - mission.robots[0].airframe.battery_reserve_fraction)
    rate = flight_costs(mission).transit_energy_wh_per_unit[0]
    assert problem.budget[0] == pytest.approx(usable / rate)
    # 1.6 Wh does not cover a take-off, a landing and one stop: nothing is possible.
    tiny = _with_battery(laugui, 2.0)
    with pytest.raises(MissionError, match="no robot can perform task"):
        problem_from_mission(tiny, objective="minsum", cost_model="flight")
    # The paper's model prices transit only and assumes no battery.
    assert plan_mission(tiny, objective="minsum").objective_value == 68
