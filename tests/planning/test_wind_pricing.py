"""Planning in a wind: legs priced with it, unflyable legs avoided or refused, the plan's wind."""

from __future__ import annotations

import json

import numpy as np
import pytest

from helpers import tiny_mission
from uavmrta.costs import site_costs
from uavmrta.costs.flight import flight_costs, level_power_w
from uavmrta.costs.wind import flight_costs_in_wind, wind_leg_factors
from uavmrta.errors import InfeasibleError, PlanError
from uavmrta.mission.wind import Wind
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.planning.mission_problem import problem_from_mission
from uavmrta.planning.planner import plan_mission

OPEN = "\n".join(["....."] * 5)
DEPOT = "{id: d, cell: [0, 0], depot: true}"
EAST = "{id: e, cell: [4, 0], measurements: [m1]}"


def _two_speeds(wind: str = "") -> object:
    # r2 is slower and dearer per cell in calm air (8.4 against 8 for the round trip to e); in
    # a wind along the leg its energy grows less (factor 1.06 against 1.13 for r1).
    return tiny_mission(
        OPEN,
        [DEPOT, EAST],
        [
            "{id: r1, sensors: [m1], speed: 5}",
            "{id: r2, sensors: [m1], speed: 3, cost_factor: 1.05}",
        ],
        extra=wind,
    )


def _assigned(plan: MissionPlan) -> str:
    return plan.robots[plan.solution.assignment[0]].id


def test_minsum_moves_the_task_to_the_robot_the_headwind_costs_less():
    calm = plan_mission(_two_speeds(), objective="minsum", solver="brute-force")
    windy = _two_speeds("wind: {speed_m_s: 6, from_deg: 90}\n")
    assert windy.wind == Wind(6.0, 90.0)
    plan = plan_mission(windy, objective="minsum", solver="brute-force")
    assert _assigned(calm) == "r1" and calm.wind is None
    assert _assigned(plan) == "r2" and plan.wind == Wind(6.0, 90.0)
    energy, _ = wind_leg_factors(windy, site_costs(windy), windy.wind)
    assert plan.objective_value == pytest.approx(8.4 * energy[1, 0, 1])


def test_minmax_time_is_unchanged_by_a_wind_the_airframe_holds():
    windy = _two_speeds("wind: {speed_m_s: 6, from_deg: 90}\n")
    calm_problem, _ = problem_from_mission(windy, objective="minmax", wind=Wind(0.0, 0.0))
    problem, _ = problem_from_mission(windy, objective="minmax")
    np.testing.assert_array_equal(problem.cost, calm_problem.cost)
    minsum, _ = problem_from_mission(windy, objective="minsum")
    assert (minsum.cost[:, 0, 1] > calm_problem.cost[:, 0, 1]).all()


def test_flight_costs_fly_the_stops_in_the_wind():
    mission = _two_speeds()
    calm = flight_costs(mission)
    wind = Wind(8.0, 90.0)
    windy = flight_costs_in_wind(calm, mission, wind)
    af = mission.robots[0].airframe
    extra_wh = (level_power_w(af, 8.0) - level_power_w(af, 0.0)) * calm.stop_time_s[0, 0] / 3600
    assert windy.stop_energy_wh[0, 0] == pytest.approx(calm.stop_energy_wh[0, 0] + extra_wh)
    assert windy.stop_energy_wh[0, 1] != pytest.approx(calm.stop_energy_wh[0, 1])
    np.testing.assert_array_equal(windy.stop_time_s, calm.stop_time_s)
    problem, _ = problem_from_mission(mission, cost_model="flight", wind=wind)
    np.testing.assert_allclose(problem.service, windy.service_cost("minsum"))


def _stiff_and_weak(wind: str = "") -> object:
    # r1's airframe holds 14.0 m/s, r2's (tilting to 45 deg) more; r2 costs twice as much.
    return tiny_mission(
        OPEN,
        [DEPOT, EAST],
        [
            "{id: r1, sensors: [m1]}",
            "{id: r2, sensors: [m1], cost_factor: 2, airframe: {max_tilt_deg: 45}}",
        ],
        extra=wind,
    )


def test_a_leg_beyond_the_margin_is_avoided_when_another_robot_can_fly_it():
    assert _assigned(plan_mission(_stiff_and_weak(), solver="brute-force")) == "r1"
    # From the east at 9.5 m/s: r1 needs 14.5 m/s of airspeed on d - e, more than it holds.
    windy = _stiff_and_weak("wind: {speed_m_s: 9.5, from_deg: 90}\n")
    for solver in ("brute-force", "ga-lns", "milp"):
        plan = plan_mission(windy, solver=solver)
        assert _assigned(plan) == "r2", solver
        assert plan.objective_value < 1e3  # no penalised leg in it


def test_a_task_no_capable_robot_can_fly_to_is_refused_before_solving():
    mission = tiny_mission(
        OPEN,
        [DEPOT, EAST],
        ["{id: r1, sensors: [m1]}"],
        extra="wind: {speed_m_s: 9.5, from_deg: 90}\n",
    )
    with pytest.raises(InfeasibleError, match=r"the way to site e \(task \(e, m1\)\)") as info:
        problem_from_mission(mission)
    assert "robot r1 leg d - e: needs 14.50 m/s of airspeed" in str(info.value)


def _cross8() -> object:
    # 8-connected: in 9.5 m/s from the south-east d - e and d - n need 13.5 m/s of airspeed,
    # the diagonal e - n 14.5, more than the airframe's 13.96.
    return tiny_mission(
        OPEN,
        [DEPOT, EAST, "{id: n, cell: [0, 4], measurements: [m2]}"],
        ["{id: r1, sensors: [m1, m2]}"],
        connectivity=8,
    )


def test_the_plan_records_its_wind_and_fails_its_check_once_the_wind_is_edited(tmp_path):
    plan = plan_mission(_two_speeds("wind: {speed_m_s: 6, from_deg: 90}\n"), solver="brute-force")
    path = plan.save(tmp_path / "p.plan.json")
    document = json.loads(path.read_text())
    assert document["wind"] == {"speed_m_s": 6.0, "from_deg": 90.0}
    assert MissionPlan.load(path) == plan
    document["wind"]["speed_m_s"] = 3.0
    path.write_text(json.dumps(document))
    with pytest.raises(PlanError, match="leg costs are not c"):
        MissionPlan.load(path)
    del document["wind"]  # calm air: the mission's block does not price a plan
    path.write_text(json.dumps(document))
    with pytest.raises(PlanError, match="leg costs are not c"):
        MissionPlan.load(path)


@pytest.mark.parametrize(
    ("wind", "message"),
    [
        ({"speed_m_s": 99, "from_deg": 0}, "wind speed must be a number of m/s in [0, 40]"),
        ({"speed_m_s": 3}, "must be an object of speed_m_s and from_deg"),
        ({"speed_m_s": "3", "from_deg": 0}, "must be numbers"),
        ([3, 0], "must be an object"),
    ],
)
def test_the_plan_reader_bounds_the_wind(tmp_path, wind, message):
    plan = plan_mission(_two_speeds(), solver="brute-force")
    document = plan.to_document()
    document["wind"] = wind
    with pytest.raises(PlanError, match="wind") as info:
        MissionPlan.from_document(document)
    assert message in str(info.value)


def test_a_plan_flying_an_unflyable_leg_fails_its_check():
    plan = plan_mission(_cross8(), solver="brute-force")
    edited = MissionPlan.from_document(
        {**plan.to_document(), "wind": {"speed_m_s": 9.5, "from_deg": 135}}
    )
    with pytest.raises(PlanError, match=r"leg (e - n|n - e): needs 14\.50 m/s .* in its wind"):
        edited.verified()


def test_a_site_whose_direct_leg_the_wind_forbids_fails_the_check_of_its_plan():
    plan = plan_mission(_cross8(), solver="brute-force")
    edited = MissionPlan.from_document(
        {**plan.to_document(), "wind": {"speed_m_s": 9.5, "from_deg": 90}}
    )
    with pytest.raises(PlanError, match=r"(?s)cannot be flown in its wind: .* leg d - e"):
        edited.verified()
