"""The mission state machine in flight: via points that other UAVs crowd."""

from __future__ import annotations

import math

import numpy as np

from helpers import tiny_mission
from uavmrta.sim.dynamics import GpsNoiseParams
from uavmrta.sim.mission_state import ExitStatus
from uavmrta.sim.params import SimulationParams
from uavmrta.sim.route import RobotRoute, RouteLeg
from uavmrta.sim.simulator import FlightCore

#: The depot's surroundings in clearance-2 of benchmarks/clearance.py (cells 28-43 x 11-22):
#: a wall west and north-west of the depot cell (8, 5), within the 4.5 m route clearance of
#: its pads, so that no shortcut from a pad passes the depot's centre.
_DEPOT_BY_A_WALL = "\n".join(
    ["######.........."]
    + ["#######........."]
    + ["########........"] * 4
    + [".######........."]
    + ["..###..........."]
    + ["................"] * 4
)


def test_two_uavs_sharing_a_via_point_do_not_orbit_it() -> None:
    # Two UAVs leave pads 10 m from the depot's centre (at 96 and 168 degrees, as robots r2
    # and r3 of clearance-2) and both fly over it, their only waypoint from the pad, then on
    # to different points. Each holding the other off it, they orbited the centre 3.5-4 m
    # out, outside the 3 m acceptance, for 190 s with exact GPS; inside each other's sphere
    # each now moves on as soon as it sees its next waypoint with the route's clearance.
    mission = tiny_mission(
        _DEPOT_BY_A_WALL,
        ["{id: d, cell: [8, 5], depot: true}", "{id: s, cell: [14, 2], measurements: [m1]}"],
        ["{id: ra, sensors: [m1]}", "{id: rb, sensors: [m1]}"],
    )
    centre = np.array(mission.grid.centre_m(mission.sites[0].cell))
    routes = []
    for k, (bearing_deg, onward) in enumerate([(96.0, (12.6, 37.9)), (168.0, (37.1, 14.9))]):
        b = math.radians(bearing_deg)
        pad = centre + 10.0 * np.array([math.cos(b), math.sin(b)])
        waypoints = np.array([pad, centre, centre + np.array(onward), pad])
        legs = (RouteLeg(0, 0, 0.0, waypoints),)
        routes.append(RobotRoute(k, f"r{k}", pad, 30.0, legs, ()))
    params = SimulationParams(gps=GpsNoiseParams.perfect())
    core = FlightCore(mission, routes, rng=np.random.default_rng(0), params=params)
    passed: list[float | None] = [None, None]
    while not core.all_done and core.t_s < 150.0:
        core.step()
        for i in range(2):
            if passed[i] is None and core.state.waypoint[i] >= 2:
                passed[i] = core.t_s
    # The climb ends at 14.9 s, and the centre is 10 m on: passed by 16.4 and 17.5 s.
    assert all(t is not None and t < 25.0 for t in passed), passed
    assert core.all_done and core.t_s < 70.0  # 58.1 s
    assert core.state.status == [ExitStatus.MISSION_COMPLETE] * 2
    assert core.min_separation_m > 5.0


def test_the_transit_segment_is_kept_only_when_it_keeps_the_route_clearance() -> None:
    # A wall of blocked cells in column 4 except a gap at row 5: the segment from the gap's
    # south to its north is clear; from a point beside the wall to it, it is not.
    from uavmrta.mission.load import build_mission
    from uavmrta.mission.schema import MissionSpec
    from uavmrta.planning.planner import plan_mission
    from uavmrta.sim.mission_state import Phase
    from uavmrta.sim.route import robot_routes

    spec = MissionSpec.model_validate(
        {
            "name": "segment-check",
            "map": {
                "size": [10, 10],
                "cell_size": 10.0,
                "connectivity": 4,
                "georef": {"latitude": 49.49, "longitude": 0.11},
            },
            "obstacles": [{"cells": [[x, 5] for x in range(10) if x != 4]}],
            "measurements": [{"id": "m1"}],
            "sites": [
                {"id": "depot", "cell": [4, 1], "depot": True},
                {"id": "s1", "cell": [4, 8], "measurements": ["m1"]},
            ],
            "robots": [{"id": "r1", "sensors": ["m1"]}],
        }
    )
    mission = build_mission(spec)
    plan = plan_mission(mission, objective="minmax", seed=0)
    routes = robot_routes(plan, mission, safety_distance_m=10.0)
    state = FlightCore(mission, routes, rng=np.random.default_rng(0)).state
    assert np.isnan(state.segment[0]).all()  # TAKEOFF: no segment
    state.phase[0] = Phase.TRANSIT
    state.waypoint[0] = 1
    goal = routes[0].legs[0].waypoints[1]
    state.segment_start[0] = (45.0, 15.0)  # below the gap, in line with it
    state._refresh(0)
    assert state.segment[0].tolist() == [45.0, 15.0, *goal.tolist()]
    state.segment_start[0] = (5.0, 45.0)  # beside the wall: the line cuts its cells
    state._refresh(0)
    assert np.isnan(state.segment[0]).all()
