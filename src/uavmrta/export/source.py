"""What every export reads: a checked mission plan, its mission, the routes the simulator flies,
and each UAV's mission as a list of MAVLink mission items.

The mission items are the same for the QGroundControl ``.plan`` and the ``QGC WPL 110`` exports:
take-off above the UAV's pad, its cruise speed, the waypoints of each leg, at each site it
inspects the camera pointed at the site, the inspection (a loiter of one turn around a circular
site, the flown contour as waypoints around a site with a ``contour``) and the camera released,
and return to launch. Each UAV flies its own altitude layer (`uavmrta.mission.layers`) unless
separation is ``none`` or ``holds`` (timed loiters outside a shared site, from the calm-air
schedule). Frames: the routes are ENU metres from the grid's south-west corner (the
mission's `GeoReference`); items carry WGS-84 latitude and longitude from
`uavmrta.mission.geo.enu_to_geodetic` and heights relative to home (the pad).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from shapely.geometry import Polygon

from uavmrta.costs.clearance import inspection_contour
from uavmrta.errors import PlanError
from uavmrta.export.fence import exclusion_polygons
from uavmrta.mission.geo import GeoOrigin, enu_to_geodetic
from uavmrta.mission.layers import DEFAULT_LAYER_SPACING_M, layered_altitudes, with_altitudes
from uavmrta.mission.model import Mission
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.sim.params import SimulationParams
from uavmrta.sim.predict import predict_flight
from uavmrta.sim.route import RobotRoute, robot_routes
from uavmrta.sim.site_holds import hold_distance

#: MAVLink commands (common.xml, MAV_CMD) and frames (MAV_FRAME) the exports use.
MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_TURNS = 18
MAV_CMD_NAV_LOITER_TIME = 19
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_CMD_DO_SET_ROI_LOCATION = 195
MAV_CMD_DO_SET_ROI_NONE = 197
MAV_FRAME_GLOBAL = 0
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
#: DO_CHANGE_SPEED's param1: the speed given is a ground speed.
SPEED_TYPE_GROUND = 1.0
#: Waypoints of one turn of a non-circular contour (every 10 degrees of bearing).
CONTOUR_WAYPOINTS = 36

Separation = Literal["layers", "holds", "none"]
"""How the exports separate UAVs: ``layers`` (each its own flight level) or ``none``."""


@dataclass(frozen=True)
class MissionItem:
    """One MAVLink mission item (MISSION_ITEM_INT fields, coordinates in degrees).

    Attributes:
        command: MAV_CMD.
        frame: MAV_FRAME; 3 (relative to home) for every item with a position, 2 (mission)
            for the others.
        params: param1..param4; NaN where the command's parameter is left to the autopilot.
        lat_deg, lon_deg: WGS-84 position, degrees (0 for an item without a position).
        alt_m: height above home, m.
        site: the site index an item of an inspection belongs to (the ROI, the loiter or the
            contour's waypoints, the ROI cancel), else None.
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
    """A plan read for export: the plan, its mission, geodetic origin and the flown routes.

    ``mission`` is the plan's mission with each flying robot's ``altitude`` set to its layer
    (unless ``separation`` is ``none``): the routes fly those levels.
    ``geoid_separation_m`` is N, the geoid's height above the ellipsoid at the origin: a height
    above mean sea level is the ellipsoidal height less N. ``holds`` (``separation="holds"``):
    per robot index, the seconds it holds outside each of its stops before flying in.
    """

    path: str
    plan: MissionPlan
    mission: Mission
    origin: GeoOrigin
    routes: tuple[RobotRoute, ...]
    params: SimulationParams
    separation: Separation = "layers"
    geoid_separation_m: float = 0.0
    holds: Mapping[int, tuple[float, ...]] = field(default_factory=dict)

    def geodetic(
        self, east: Sequence[float] | np.ndarray, north: Sequence[float] | np.ndarray, up: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (lat_deg, lon_deg, alt_m) of ENU points of the mission's frame (alt_m above
        the ellipsoid)."""
        return enu_to_geodetic(east, north, up, self.origin)

    def home(self, route: RobotRoute) -> tuple[float, float, float]:
        """Return a UAV's home (its pad on the ground): lat_deg, lon_deg, alt_m above mean sea
        level (the ellipsoidal height less the geoid separation)."""
        lat, lon, alt = self.geodetic([route.pad[0]], [route.pad[1]], 0.0)
        return float(lat[0]), float(lon[0]), float(alt[0]) - self.geoid_separation_m

    def loiter_radius_m(self, site: int) -> float:
        """Return the radius of the circle the simulator flies around a site, m.

        The site's inspection radius, shrunk as the simulator shrinks it to keep its clearance
        from the walls (`inspection_contour`).
        """
        s = self.mission.sites[site]
        _, scale = inspection_contour(self.mission.grid, s, self.params.contour_clearance_m)
        return float(s.radius * scale)

    def fence_polygons(self, route: RobotRoute) -> list[Polygon]:
        """Return the exclusion polygons of a UAV (ENU m): blocked cells and its no-fly cells,
        never crossing a route the simulator flies (`uavmrta.export.fence`)."""
        flown = [leg.waypoints for r in self.routes for leg in r.legs]
        no_fly = self.mission.robots[route.robot].no_fly
        return exclusion_polygons(self.mission, no_fly, flown)


def load_export_source(
    path: str | Path,
    params: SimulationParams | None = None,
    *,
    separation: Separation = "layers",
    layer_spacing_m: float = DEFAULT_LAYER_SPACING_M,
    geoid_separation_m: float = 0.0,
) -> ExportSource:
    """Return a mission plan ready to export; `PlanError` if it is not a checked mission plan.

    The plan must embed its mission and pass the checker against it, as for ``simulate``.
    With ``separation="layers"`` every flying robot flies its level of `layered_altitudes`
    (``layer_spacing_m`` apart); with ``"none"`` its own (the mission's) level; with
    ``"holds"`` its own level too, and before a site another UAV holds it waits outside, at the
    simulator's hold distance, for the seconds the calm-air schedule gives (`stop_holds`).
    """
    if separation not in ("layers", "holds", "none"):
        raise ValueError(f"separation must be 'layers', 'holds' or 'none', not {separation!r}")
    if not math.isfinite(geoid_separation_m):
        raise ValueError(f"geoid separation must be a finite number, not {geoid_separation_m}")
    source = str(path)
    plan, mission = MissionPlan.load_flyable(path, "exported")
    if separation == "layers":
        flying = [entry.index for entry in plan.flying_robots]
        mission = with_altitudes(mission, layered_altitudes(mission, flying, layer_spacing_m))
    p = params if params is not None else SimulationParams()
    try:
        routes = robot_routes(
            plan, mission, safety_distance_m=p.safety_distance_m, clearance_m=p.clearance_m
        )
    except ValueError as exc:
        raise PlanError(str(exc), location=source) from None
    georef = mission.georef
    origin = GeoOrigin(georef.latitude, georef.longitude, georef.altitude)
    holds = stop_holds(plan, p) if separation == "holds" else {}
    return ExportSource(
        source, plan, mission, origin, tuple(routes), p, separation, geoid_separation_m, holds
    )


def stop_holds(plan: MissionPlan, params: SimulationParams) -> dict[int, tuple[float, ...]]:
    """Return per flying robot index the seconds it waits before each of its stops in the
    calm-air schedule (`uavmrta.sim.predict`: one UAV at a site at a time, first come first
    served), 0 where the site is free when it arrives."""
    prediction = predict_flight(plan, params)
    holds = {}
    for entry in plan.flying_robots:
        phases = prediction.robot(entry.id).phases
        waits, pending = [], 0.0
        for phase in phases:
            if phase.kind == "wait":
                pending += phase.time_s
            elif phase.kind == "inspect":
                waits.append(pending)
                pending = 0.0
        holds[entry.index] = tuple(waits)
    return holds


def mission_items(source: ExportSource, route: RobotRoute) -> list[MissionItem]:
    """Return a UAV's mission: take-off, cruise speed, legs, an inspection per site, return.

    Each leg's first waypoint is where the previous item left the UAV (the pad, or the site just
    inspected) and is not repeated. A leg to a site ends in its inspection: the ROI set on the
    site's reference point (the point the simulator's UAV faces) at the UAV's level, the speed
    changed to the robot's inspection speed, then for a circular site a loiter of one turn at
    the site's centre, at the radius the simulator flies, counter-clockwise as the simulator's
    contour bearing turns (a negative radius in MAVLink's convention), or for a site with a
    ``contour`` the flown contour (`inspection_contour`) as `CONTOUR_WAYPOINTS` waypoints of
    one counter-clockwise turn from the bearing the UAV arrives at, closed; then the ROI
    cancelled and the cruise speed set again. The return leg's last waypoint, the pad, is the
    return to launch.
    """
    h = route.altitude_m
    robot = source.mission.robots[route.robot]
    pad_lat, pad_lon, _ = source.geodetic([route.pad[0]], [route.pad[1]], h)
    items = [
        _positioned(MAV_CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, math.nan), pad_lat[0], pad_lon[0], h),
        _speed(robot.speed),
    ]
    holds = source.holds.get(route.robot, ())
    for n, leg in enumerate(route.legs):
        inner = leg.waypoints[1:-1]
        lat, lon, _ = source.geodetic(inner[:, 0], inner[:, 1], h)
        items += [
            _positioned(MAV_CMD_NAV_WAYPOINT, (0.0, 0.0, 0.0, math.nan), a, b, h)
            for a, b in zip(lat, lon, strict=True)
        ]
        if leg.target != 0:
            arriving_from = leg.waypoints[-2] if len(leg.waypoints) >= 2 else leg.waypoints[-1]
            if n < len(holds) and holds[n] > 0.0:
                items.append(_hold(source, leg.target, arriving_from, h, holds[n]))
            items += _inspection(source, route, leg.target, arriving_from, h)
    items.append(
        MissionItem(
            MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV_FRAME_MISSION, (0.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0
        )
    )
    return items


def _hold(
    source: ExportSource, site: int, arriving_from: NDArray[np.float64], h: float, seconds: float
) -> MissionItem:
    """A timed loiter (NAV_LOITER_TIME) where the simulator's UAV waits for a busy site: on the
    way in, at the site's hold distance from the contour's reference point (`hold_distance`)."""
    mission = source.mission
    spec = mission.sites[site]
    contour, _ = inspection_contour(mission.grid, spec, source.params.contour_clearance_m)
    ref = contour.reference_point(np.array(mission.grid.centre_m(spec.cell)))[:2]
    away = np.asarray(arriving_from, dtype=float)[:2] - ref
    norm = float(np.hypot(*away))
    unit = away / norm if norm > 1e-9 else np.array([1.0, 0.0])
    point = ref + unit * hold_distance(contour, source.params.safety_distance_m)
    lat, lon, _ = source.geodetic([point[0]], [point[1]], h)
    return _positioned(
        MAV_CMD_NAV_LOITER_TIME, (round(seconds, 1), 0.0, 0.0, math.nan), lat[0], lon[0], h, site
    )


def _inspection(
    source: ExportSource,
    route: RobotRoute,
    site: int,
    arriving_from: NDArray[np.float64],
    h: float,
) -> list[MissionItem]:
    mission = source.mission
    robot = mission.robots[route.robot]
    spec = mission.sites[site]
    contour, _ = inspection_contour(mission.grid, spec, source.params.contour_clearance_m)
    centre = np.array(mission.grid.centre_m(spec.cell))
    ref = contour.reference_point(centre)
    rlat, rlon, _ = source.geodetic([ref[0]], [ref[1]], h)
    items = [
        _positioned(MAV_CMD_DO_SET_ROI_LOCATION, (0.0, 0.0, 0.0, 0.0), rlat[0], rlon[0], h, site),
        _speed(robot.inspection_speed),
    ]
    if spec.contour:
        rel = np.asarray(arriving_from, dtype=float)[:2] - ref[:2]
        start = math.atan2(rel[1], rel[0])
        beta = start + 2.0 * math.pi * np.arange(CONTOUR_WAYPOINTS + 1) / CONTOUR_WAYPOINTS
        points = contour.point_at(beta, centre)
        lat, lon, _ = source.geodetic(points[:, 0], points[:, 1], h)
        items += [
            _positioned(MAV_CMD_NAV_WAYPOINT, (0.0, 0.0, 0.0, math.nan), a, b, h, site)
            for a, b in zip(lat, lon, strict=True)
        ]
    else:
        clat, clon, _ = source.geodetic([centre[0]], [centre[1]], h)
        radius = source.loiter_radius_m(site)
        items.append(
            _positioned(
                MAV_CMD_NAV_LOITER_TURNS, (1.0, 0.0, -radius, 0.0), clat[0], clon[0], h, site
            )
        )
    items += [
        MissionItem(
            MAV_CMD_DO_SET_ROI_NONE, MAV_FRAME_MISSION, (0.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, site
        ),
        _speed(robot.speed),
    ]
    return items


def _positioned(
    command: int,
    params: tuple[float, float, float, float],
    lat: float,
    lon: float,
    alt: float,
    site: int | None = None,
) -> MissionItem:
    return MissionItem(
        command, MAV_FRAME_GLOBAL_RELATIVE_ALT, params, float(lat), float(lon), alt, site
    )


def _speed(speed_m_s: float) -> MissionItem:
    """DO_CHANGE_SPEED to a ground speed, throttle unchanged (-1)."""
    return MissionItem(
        MAV_CMD_DO_CHANGE_SPEED,
        MAV_FRAME_MISSION,
        (SPEED_TYPE_GROUND, speed_m_s, -1.0, 0.0),
        0.0,
        0.0,
        0.0,
    )
