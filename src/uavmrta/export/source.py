"""What every export reads: a checked mission plan, its mission, the routes the simulator flies,
and each UAV's mission as a list of MAVLink mission items.

The mission items are the same for the QGroundControl ``.plan`` and the ``QGC WPL 110`` exports:
take-off above the UAV's pad, the waypoints of each leg, a loiter of one turn around each site
it inspects, and return to launch. Frames: the routes are ENU metres from the grid's south-west
corner (the mission's `GeoReference`); items carry WGS-84 latitude and longitude from
`uavmrta.mission.geo.enu_to_geodetic` and heights relative to home (the pad).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uavmrta.costs.clearance import inspection_contour
from uavmrta.errors import PlanError
from uavmrta.mission.geo import GeoOrigin, enu_to_geodetic
from uavmrta.mission.model import Mission
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.sim.params import SimulationParams
from uavmrta.sim.route import RobotRoute, robot_routes

#: MAVLink commands (common.xml, MAV_CMD) and frames (MAV_FRAME) the exports use.
MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_TURNS = 18
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_TAKEOFF = 22
MAV_FRAME_GLOBAL = 0
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3


@dataclass(frozen=True)
class MissionItem:
    """One MAVLink mission item (MISSION_ITEM_INT fields, coordinates in degrees).

    Attributes:
        command: MAV_CMD.
        frame: MAV_FRAME; 3 (relative to home) for every item with a position.
        params: param1..param4; NaN where the command's parameter is left to the autopilot.
        lat_deg, lon_deg: WGS-84 position, degrees (0 for return to launch).
        alt_m: height above home, m.
        site: the site index inspected (loiters only), else None.
    """

    command: int
    frame: int
    params: tuple[float, float, float, float]
    lat_deg: float
    lon_deg: float
    alt_m: float
    site: int | None = None


@dataclass(frozen=True)
class ExportSource:
    """A plan read for export: the plan, its mission, geodetic origin and the flown routes."""

    path: str
    plan: MissionPlan
    mission: Mission
    origin: GeoOrigin
    routes: tuple[RobotRoute, ...]
    params: SimulationParams

    def geodetic(
        self, east: Sequence[float] | np.ndarray, north: Sequence[float] | np.ndarray, up: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (lat_deg, lon_deg, alt_m) of ENU points of the mission's frame."""
        return enu_to_geodetic(east, north, up, self.origin)

    def home(self, route: RobotRoute) -> tuple[float, float, float]:
        """Return a UAV's home (its pad on the ground): lat_deg, lon_deg, alt_m (ellipsoid)."""
        lat, lon, alt = self.geodetic([route.pad[0]], [route.pad[1]], 0.0)
        return float(lat[0]), float(lon[0]), float(alt[0])

    def loiter_radius_m(self, site: int) -> float:
        """Return the radius of the circle the simulator flies around a site, m.

        The site's inspection radius, shrunk as the simulator shrinks it to keep its clearance
        from the walls (`inspection_contour`).
        """
        s = self.mission.sites[site]
        _, scale = inspection_contour(self.mission.grid, s, self.params.contour_clearance_m)
        return float(s.radius * scale)


def load_export_source(path: str | Path, params: SimulationParams | None = None) -> ExportSource:
    """Return a mission plan ready to export; `PlanError` if it is not a checked mission plan.

    The plan must embed its mission and pass the checker against it, as for ``simulate``.
    """
    source = str(path)
    plan, mission = MissionPlan.load_flyable(path, "exported")
    p = params if params is not None else SimulationParams()
    try:
        routes = robot_routes(
            plan, mission, safety_distance_m=p.safety_distance_m, clearance_m=p.clearance_m
        )
    except ValueError as exc:
        raise PlanError(str(exc), location=source) from None
    georef = mission.georef
    origin = GeoOrigin(georef.latitude, georef.longitude, georef.altitude)
    return ExportSource(source, plan, mission, origin, tuple(routes), p)


def mission_items(source: ExportSource, route: RobotRoute) -> list[MissionItem]:
    """Return a UAV's mission: take-off, leg waypoints, a loiter per site, return to launch.

    Each leg's first waypoint is where the previous item left the UAV (the pad, or the site just
    inspected) and is not repeated; a leg to a site ends in the loiter at the site's centre, of
    one turn at the radius the simulator flies, counter-clockwise as the simulator's contour
    bearing turns (a negative radius in MAVLink's convention); the return leg's last waypoint,
    the pad, is the return to launch.
    """
    h = route.altitude_m
    nan = math.nan
    pad_lat, pad_lon, _ = source.geodetic([route.pad[0]], [route.pad[1]], h)
    items = [
        MissionItem(
            MAV_CMD_NAV_TAKEOFF,
            MAV_FRAME_GLOBAL_RELATIVE_ALT,
            (0.0, 0.0, 0.0, nan),
            float(pad_lat[0]),
            float(pad_lon[0]),
            h,
        )
    ]
    for leg in route.legs:
        to_site = leg.target != 0
        inner = leg.waypoints[1:-1]
        lat, lon, _ = source.geodetic(inner[:, 0], inner[:, 1], h)
        items += [
            MissionItem(
                MAV_CMD_NAV_WAYPOINT,
                MAV_FRAME_GLOBAL_RELATIVE_ALT,
                (0.0, 0.0, 0.0, nan),
                float(a),
                float(b),
                h,
            )
            for a, b in zip(lat, lon, strict=True)
        ]
        if to_site:
            centre = source.mission.grid.centre_m(source.mission.sites[leg.target].cell)
            clat, clon, _ = source.geodetic([centre[0]], [centre[1]], h)
            items.append(
                MissionItem(
                    MAV_CMD_NAV_LOITER_TURNS,
                    MAV_FRAME_GLOBAL_RELATIVE_ALT,
                    (1.0, 0.0, -source.loiter_radius_m(leg.target), 0.0),
                    float(clat[0]),
                    float(clon[0]),
                    h,
                    site=leg.target,
                )
            )
    items.append(
        MissionItem(
            MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV_FRAME_MISSION, (0.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0
        )
    )
    return items
