"""Each UAV flies its own robot's airframe, inspection speed and altitude from the mission.

Two robots fly mirror-image routes (depot in the middle, one site each side, one sensor each) so
that whatever differs between their flights is what their robots' blocks say.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import tiny_mission
from uavmrta.costs.power import hover_power_w
from uavmrta.mission.airframe import F450_CLASS
from uavmrta.planning.planner import plan_mission
from uavmrta.sim.dynamics import GpsNoiseParams
from uavmrta.sim.flight_logs import FlightResult
from uavmrta.sim.params import SimulationParams
from uavmrta.sim.simulator import FlightCore, plan_routes, simulate

ROWS = "\n".join(["." * 11] * 5)
SITE_RADIUS_M = 5.0


def _fly(r1: str = "", r2: str = "") -> FlightResult:
    """Fly r1 (east site, m1) and r2 (west site, m2), each robot with its extra keys.

    r1's pad is east of the depot and r2's west (`depot_pads`): the routes never cross.
    """
    mission = tiny_mission(
        ROWS,
        [
            "{id: d, cell: [5, 2], depot: true}",
            f"{{id: e, cell: [9, 2], measurements: [m1], radius: {SITE_RADIUS_M}}}",
            f"{{id: w, cell: [1, 2], measurements: [m2], radius: {SITE_RADIUS_M}}}",
        ],
        [f"{{id: r1, sensors: [m1]{r1}}}", f"{{id: r2, sensors: [m2]{r2}}}"],
    )
    plan = plan_mission(mission, solver="brute-force", seed=0)
    return simulate(plan, seed=0, params=SimulationParams(gps=GpsNoiseParams.perfect()))


def _leg(result: FlightResult, robot: str, kind: str):
    return next(leg for leg in result.legs if leg.robot == robot and leg.kind == kind)


def _mean_power_w(result: FlightResult, robot: str, kind: str) -> float:
    leg = _leg(result, robot, kind)
    return 3600.0 * leg.energy_wh / leg.flight_time_s


def test_a_heavier_robot_draws_more_power_on_the_same_flight():
    result = _fly(r1=", airframe: {mass_kg: 2.5}")
    heavy = result.summary["robots"]["r1"]["energy_wh"]
    light = result.summary["robots"]["r2"]["energy_wh"]
    # Induced power goes as the weight to the 3/2: (2.5 / 1.5)^1.5 = 2.15 in hover.
    assert heavy > 1.8 * light
    transit = _mean_power_w(result, "r1", "transit") / _mean_power_w(result, "r2", "transit")
    assert transit == pytest.approx((2.5 / 1.5) ** 1.5, rel=0.15)


def test_the_core_flies_each_robots_airframe_and_pack():
    mission = tiny_mission(
        ROWS,
        [
            "{id: d, cell: [5, 2], depot: true}",
            "{id: e, cell: [9, 2], measurements: [m1]}",
            "{id: w, cell: [1, 2], measurements: [m2]}",
        ],
        [
            "{id: r1, sensors: [m1], airframe: {mass_kg: 2.5, battery: {capacity_wh: 99.9, "
            "voltage_v: 22.2}}}",
            "{id: r2, sensors: [m2]}",
        ],
    )
    plan = plan_mission(mission, solver="brute-force", seed=0)
    _, routes = plan_routes(plan)
    core = FlightCore(mission, routes, rng=np.random.default_rng(0))
    assert [af.mass_kg for af in core.dynamics.airframes] == [2.5, 1.5]
    np.testing.assert_allclose(core.battery.capacity_wh, [99.9, F450_CLASS.battery_capacity_wh])
    np.testing.assert_allclose(core.battery.internal_resistance_ohm, [0.03, 0.015])
    np.testing.assert_array_equal(core.monitor.cells, [6, 3])
    hover = core._power_model.update(np.zeros((2, 3)))
    heavy = mission.robots[0].airframe
    np.testing.assert_allclose(hover, [hover_power_w(heavy), hover_power_w(F450_CLASS)])


def test_a_robots_inspection_speed_sets_its_inspection_time():
    base = _fly()
    slow = _fly(r1=", inspection_speed: 1.0")
    turn_m = 2.0 * math.pi * SITE_RADIUS_M

    def gap(result: FlightResult) -> float:
        times = {r: result.summary["robots"][r]["flight_time_s"] for r in ("r1", "r2")}
        return times["r1"] - times["r2"]

    # One turn of the 5 m contour at 1 m/s instead of the default 2 m/s: 15.7 s longer.
    assert abs(gap(base)) < 3.0
    assert gap(slow) - gap(base) == pytest.approx(turn_m / 1.0 - turn_m / 2.0, abs=3.0)


def test_each_robot_flies_at_its_own_altitude():
    result = _fly(r1=", altitude: 18.0", r2=", altitude: 42.0")
    for robot, altitude in (("r1", 18.0), ("r2", 42.0)):
        series = result.timeseries[robot]
        cruise = series.height_m[series.height_m > 0.5 * altitude]
        assert np.median(cruise) == pytest.approx(altitude, abs=1.0)
        assert series.height_m.max() < altitude + 3.0
    # Climbing 42 m instead of 18 m takes longer, at the same climb and descent rates.
    assert _leg(result, "r2", "takeoff").flight_time_s > _leg(result, "r1", "takeoff").flight_time_s
