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
