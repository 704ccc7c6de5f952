"""Calm-air flight predictions against the controller's closed forms and the simulator."""

from __future__ import annotations

import dataclasses
import math

import pytest

from uavmrta.mission.airframe import F450_CLASS
from uavmrta.mission.load import build_mission
from uavmrta.mission.schema import MissionSpec
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.planning.planner import plan_mission
from uavmrta.sim.control import ControllerGains
from uavmrta.sim.predict import (
    PHASE_KINDS,
    landing_time_s,
    predict_flight,
    takeoff_time_s,
)
from uavmrta.sim.simulator import simulate


def _plan(radius: float = 5.0, site_cell: tuple[int, int] = (14, 12)) -> MissionPlan:
    spec = MissionSpec.model_validate(
        {
            "name": "one-site",
            "map": {
                "size": [20, 20],
                "cell_size": 10.0,
                "georef": {"latitude": 49.49, "longitude": 0.11},
            },
            "measurements": [{"id": "m1"}],
            "sites": [
                {"id": "depot", "cell": [4, 5], "depot": True},
                {"id": "s1", "cell": list(site_cell), "measurements": ["m1"], "radius": radius},
            ],
            "robots": [{"id": "r1", "sensors": ["m1"]}],
        }
    )
    return plan_mission(build_mission(spec), objective="minmax", seed=0)


def _with_robot(plan: MissionPlan, **changes: object) -> MissionPlan:
    mission = plan.mission
    assert mission is not None
    robots = (dataclasses.replace(mission.robots[0], **changes),)
    return dataclasses.replace(plan, mission=dataclasses.replace(mission, robots=robots))


@pytest.fixture(scope="module")
def one_site() -> MissionPlan:
    return _plan()


def test_one_robot_one_site_prediction_matches_the_flight(one_site: MissionPlan) -> None:
    flown = simulate(one_site, seed=0).summary["robots"]["r1"]
    predicted = predict_flight(one_site).robot("r1")
    assert flown["status"] == "mission complete"
    assert predicted.time_s == pytest.approx(flown["flight_time_s"], rel=0.03)
    assert predicted.energy_wh == pytest.approx(flown["energy_wh"], rel=0.03)


def test_prediction_has_every_phase_in_order(one_site: MissionPlan) -> None:
    phases = predict_flight(one_site).robot("r1").phases
    assert [p.kind for p in phases] == ["takeoff", "transit", "inspect", "transit", "landing"]
    assert set(predict_flight(one_site).robot("r1").phase_totals()) == set(PHASE_KINDS)


def test_a_larger_contour_predicts_a_longer_inspection(one_site: MissionPlan) -> None:
    small = predict_flight(one_site).robot("r1").phase_totals()["inspect"][0]
    large = predict_flight(_plan(radius=12.0)).robot("r1").phase_totals()["inspect"][0]
    assert small == pytest.approx(2 * math.pi * 5.0 / 2.0, rel=1e-3)
    assert large == pytest.approx(2 * math.pi * 12.0 / 2.0, rel=1e-3)


def test_a_slower_inspection_speed_predicts_more_time(one_site: MissionPlan) -> None:
    base = predict_flight(one_site).robot("r1")
    slow = predict_flight(_with_robot(one_site, inspection_speed=1.0)).robot("r1")
    assert slow.phase_totals()["inspect"][0] == pytest.approx(
        2.0 * base.phase_totals()["inspect"][0]
    )
    assert slow.time_s > base.time_s


def test_a_heavier_airframe_predicts_more_energy(one_site: MissionPlan) -> None:
    heavy_frame = dataclasses.replace(F450_CLASS, mass_kg=2.0)
    base = predict_flight(one_site).robot("r1")
    heavy = predict_flight(_with_robot(one_site, airframe=heavy_frame)).robot("r1")
    # Hover power grows as the weight to the 3/2: (2 / 1.5)^1.5 = 1.54.
    assert heavy.energy_wh / base.energy_wh == pytest.approx(1.54, rel=0.05)


def test_a_higher_altitude_adds_climb_and_descent(one_site: MissionPlan) -> None:
    base = predict_flight(one_site).robot("r1").phase_totals()
    high = predict_flight(_with_robot(one_site, altitude=50.0)).robot("r1").phase_totals()
    assert high["takeoff"][0] - base["takeoff"][0] == pytest.approx(20.0 / 2.0, rel=0.02)
    assert high["landing"][0] > base["landing"][0] + 20.0 / 2.0 - 1e-9


def test_takeoff_time_is_the_climb_at_the_speed_limit_plus_the_ramp() -> None:
    gains = ControllerGains()
    t = takeoff_time_s(gains, F450_CLASS, 30.0, 1.0)
    climb = (30.0 - 1.0) / gains.max_speed_z_m_s
    assert climb < t < climb + 1.5


def test_landing_speeds_up_with_the_integrator_until_its_clamp() -> None:
    # Defaults: v(t) = 1 + 0.05 t m/s until 2 m/s at t = 20 s, i.e. 30 m in 20 s, then 2 m/s;
    # plus the vertical loop's lag of 0.25 s.
    gains = ControllerGains()
    assert landing_time_s(gains, F450_CLASS, 30.0, 1.0) == pytest.approx(20.25, abs=0.01)
    assert landing_time_s(gains, F450_CLASS, 50.0, 1.0) == pytest.approx(30.25, abs=0.01)
    # 5 m inside the ramp: t + 0.025 t^2 = 5 gives t = 4.495 s.
    assert landing_time_s(gains, F450_CLASS, 5.0, 1.0) == pytest.approx(4.745, abs=0.01)


def test_document_lists_each_robot_and_the_makespan(one_site: MissionPlan) -> None:
    prediction = predict_flight(one_site)
    document = prediction.to_document()
    assert set(document["robots"]) == {"r1"}
    assert document["robots"]["r1"]["time_s"] == prediction.robot("r1").time_s
    assert document["makespan_s"] == prediction.robot("r1").time_s
    with pytest.raises(KeyError):
        prediction.robot("r9")


def test_a_robot_reaching_a_held_site_waits_for_the_inspection_to_end():
    from uavmrta.sim.predict import PhasePrediction, RobotPrediction, site_waits

    def robot(name, transit_s, site):
        return RobotPrediction(
            name,
            (
                PhasePrediction("takeoff", 0, 0, 10.0, 0.5),
                PhasePrediction("transit", 0, site, transit_s, 0.2),
                PhasePrediction("inspect", site, site, 30.0, 1.0),
                PhasePrediction("transit", site, 0, 5.0, 0.2),
                PhasePrediction("landing", 0, 0, 20.0, 0.8),
            ),
        )

    first, second, elsewhere = robot("r1", 5.0, 3), robot("r2", 12.0, 3), robot("r3", 5.0, 4)
    out = site_waits([first, second, elsewhere], [180.0, 180.0, 180.0])
    assert out[0] == first and out[2] == elsewhere  # the first there, and another site: no wait
    wait = [p for p in out[1].phases if p.kind == "wait"]
    # r1 holds site 3 from 15 s to 45 s; r2 arrives at 22 s and waits 23 s, hovering.
    assert len(wait) == 1 and wait[0].time_s == pytest.approx(23.0)
    assert wait[0].energy_wh == pytest.approx(180.0 * 23.0 / 3600.0)
    assert out[1].time_s == pytest.approx(second.time_s + 23.0)
    # A tie goes to the robot listed first.
    tied = site_waits([robot("r1", 5.0, 3), robot("r2", 5.0, 3)], [180.0, 180.0])
    assert [p.kind for p in tied[0].phases].count("wait") == 0
    assert [p.time_s for p in tied[1].phases if p.kind == "wait"] == [pytest.approx(30.0)]
