"""The on-board endurance check and give-up rule (`uavmrta.sim.endurance`): a UAV whose rest of
route plus return no longer fits its battery above the reserve gives up stops, never the one
it is at, until the rest fits; a drained UAV then flies home instead of running flat."""

from __future__ import annotations

import numpy as np
import pytest

from uavmrta.costs.clearance import DEFAULT_CONTOUR_CLEARANCE_M, inspection_contour
from uavmrta.mission import Mission
from uavmrta.mission.events import parse_events
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.planning.planner import plan_mission
from uavmrta.sim.endurance import (
    ENDURANCE_MARGIN,
    StopAhead,
    check_endurance,
    remaining_path,
    route_energy_wh,
)
from uavmrta.sim.params import SimulationParams
from uavmrta.sim.simulator import simulate


def _stops(mission: Mission, names: list[str]) -> tuple[list[StopAhead], np.ndarray, dict]:
    grid = mission.grid
    depot = np.array(grid.centre_m(mission.sites[0].cell))
    stops, previous, contours = [], depot, {}
    for n, name in enumerate(names):
        index = next(i for i, s in enumerate(mission.sites) if s.id == name)
        site = mission.sites[index]
        centre = np.array(grid.centre_m(site.cell))
        contours[index] = inspection_contour(grid, site, DEFAULT_CONTOUR_CLEARANCE_M)[0]
        stops.append(StopAhead(index, (n,), centre, np.vstack([previous, centre]), n == 0))
        previous = centre
    return stops, np.vstack([previous, depot]), contours


def test_a_route_that_fits_gives_nothing_up_and_one_that_does_not_gives_up_until_it_fits(
    laugui: Mission,
) -> None:
    stops, home, contours = _stops(laugui, ["a9", "a3", "a2", "a5", "a7"])
    robot, params = laugui.robots[0], SimulationParams()
    start = stops[0].centre
    plenty = check_endurance(robot, stops, home, start, contours, params, 30.0, 1e6)
    assert plenty.fits and plenty.given_up == ()
    need = plenty.needed_wh
    tight = check_endurance(robot, stops, home, start, contours, params, 30.0, 0.6 * need)
    assert tight.given_up, "a route needing more than is left must give something up"
    assert all(not s.committed for s in tight.given_up)  # the stop it is at stays
    assert tight.needed_wh <= 0.6 * need
    kept = [s for s in stops if s not in tight.given_up]
    assert kept[0].committed
    # Nothing left but the stop it is at: it gives up every other stop and flies that home.
    empty = check_endurance(robot, stops, home, start, contours, params, 30.0, 0.0)
    assert len(empty.given_up) == len(stops) - 1


def test_the_margin_raises_the_prediction(laugui: Mission) -> None:
    stops, home, contours = _stops(laugui, ["a9", "a3"])
    robot, params = laugui.robots[0], SimulationParams()
    check = check_endurance(robot, stops, home, stops[0].centre, contours, params, 30.0, 1e6)
    bare = route_energy_wh(robot, stops, home, contours, params, 30.0)
    assert check.needed_wh == pytest.approx((1 + ENDURANCE_MARGIN) * bare)


def test_the_rest_of_a_leg_starts_where_the_uav_is() -> None:
    waypoints = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0]])
    rest = remaining_path(waypoints, np.array([100.0, 40.0]))
    assert rest.tolist() == [[100.0, 40.0], [100.0, 100.0]]
    rest = remaining_path(waypoints, np.array([30.0, 2.0]))
    assert rest.tolist() == [[30.0, 2.0], [100.0, 0.0], [100.0, 100.0]]


@pytest.fixture(scope="module")
def plan(laugui: Mission) -> MissionPlan:
    return plan_mission(laugui, objective="minmax", seed=0, cost_model="flight")


#: 88 % of r3's pack gone at 30 s leaves it below its landing reserve.
DRAIN_R3 = {"events": [{"at": 30, "drain": {"robot": "r3", "percent": 88}}]}


def test_a_drained_uav_gives_up_its_stops_and_flies_home_open_loop(plan: MissionPlan) -> None:
    assert plan.mission is not None
    result = simulate(plan, seed=0, events=parse_events(DRAIN_R3, plan.mission), replan="none")
    summary = result.summary
    (give_up,) = summary["give_ups"]
    assert give_up["robot"] == "r3" and give_up["tasks"]
    assert give_up["available_wh"] < give_up["needed_wh"] or give_up["available_wh"] < 0
    assert summary["robots"]["r3"]["status"] == "mission complete"  # home, not run flat
    undone = {u["task"]: u["reason"] for u in summary["undone"]}
    for task in give_up["tasks"]:
        assert "given up by r3" in undone[task]


def test_the_tasks_a_drained_uav_gives_up_are_re_allocated(plan: MissionPlan) -> None:
    assert plan.mission is not None
    events = parse_events(DRAIN_R3, plan.mission)
    result = simulate(plan, seed=0, events=events, replan="decentralised")
    summary = result.summary
    assert summary["give_ups"] and summary["give_ups"][0]["robot"] == "r3"
    assert summary["tasks_performed"] == summary["tasks_planned"] == 15
    (entry,) = summary["reallocations"]
    assert "r3 gives up" in entry["trigger"] and entry["agreed"]
    assert summary["robots"]["r3"]["status"] == "mission complete"
