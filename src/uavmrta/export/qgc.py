"""QGroundControl ``.plan`` files: one per UAV that flies (fileType ``Plan``, version 1).

The layout is QGroundControl's own (docs: "Plan File Format", QGC developer guide): a
``mission`` (version 2) of ``SimpleItem`` entries with ``command``, ``frame``, seven ``params``
(param1..4, latitude, longitude, altitude; NaN written as null, as QGC does), the
``plannedHomePosition`` [lat, lon, alt above mean sea level] of the UAV's pad, a ``geoFence``
(version 2) whose ``circles`` are the mission's circular obstacles and whose ``polygons`` the
blocked and the UAV's no-fly cells merged (`uavmrta.export.fence`), all exclusion zones, and
empty ``rallyPoints``. Key names and versions follow QGroundControl's own save and load code
(MissionController, SimpleMissionItem, GeoFenceController, QGCFencePolygon, QGCFenceCircle;
docs/export.md cites them).
The firmware is ArduPilot (``firmwareType`` 3), whose multicopter flies MAV_CMD_NAV_LOITER_TURNS
as a circle of the given radius; ``vehicleType`` 2 is a quadrotor.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from uavmrta.export.source import (
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    ExportSource,
    mission_items,
)
from uavmrta.files import OutputFolder, child_path, json_text, make_folder, write_text_atomic
from uavmrta.sim.route import RobotRoute

FIRMWARE_ARDUPILOT = 3
VEHICLE_QUADROTOR = 2
#: QGC's AltitudeMode and globalPlanAltitudeMode (its AltitudeFrame enum): 1 is "relative to
#: launch", every positioned item's frame 3; the home position itself is above mean sea level,
#: as QGC reads ``plannedHomePosition``.
ALTITUDE_RELATIVE = 1
#: Decimal places of latitude and longitude written (1e-8 deg is about 1 mm).
COORD_DECIMALS = 8
QGC_OUTPUT = OutputFolder("QGroundControl plans (.plan)", ("*.plan",))
"""What ``uavmrta export qgc`` writes into its folder (`uavmrta.files.prepare_output_folder`)."""


def qgc_plan(source: ExportSource, route: RobotRoute) -> dict[str, Any]:
    """Return the QGroundControl plan document of one UAV's route."""
    items = []
    for n, item in enumerate(mission_items(source, route), start=1):
        entry: dict[str, Any] = {
            "autoContinue": True,
            "command": item.command,
            "doJumpId": n,
            "frame": item.frame,
            "params": [
                *(_json_number(v) for v in item.params),
                round(item.lat_deg, COORD_DECIMALS),
                round(item.lon_deg, COORD_DECIMALS),
                item.alt_m,
            ],
            "type": "SimpleItem",
        }
        if item.frame == MAV_FRAME_GLOBAL_RELATIVE_ALT:
            entry.update(
                {
                    "AMSLAltAboveTerrain": None,
                    "Altitude": item.alt_m,
                    "AltitudeMode": ALTITUDE_RELATIVE,
                }
            )
        items.append(dict(sorted(entry.items())))
    lat, lon, alt = source.home(route)
    polygons = []
    for polygon in source.fence_polygons(route):
        ring = list(polygon.exterior.coords)[:-1]  # QGC's polygon is its vertices, not closed
        plat, plon, _ = source.geodetic([p[0] for p in ring], [p[1] for p in ring], 0.0)
        polygons.append(
            {
                "inclusion": False,
                "polygon": [
                    [round(float(a), COORD_DECIMALS), round(float(b), COORD_DECIMALS)]
                    for a, b in zip(plat, plon, strict=True)
                ],
                "version": 1,
            }
        )
    circles = []
    for obstacle in source.mission.obstacle_circles:
        clat, clon, _ = source.geodetic([obstacle.east], [obstacle.north], 0.0)
        circles.append(
            {
                "circle": {
                    "center": [
                        round(float(clat[0]), COORD_DECIMALS),
                        round(float(clon[0]), COORD_DECIMALS),
                    ],
                    "radius": obstacle.radius,
                },
                "inclusion": False,
                "version": 1,
            }
        )
    return {
        "fileType": "Plan",
        "geoFence": {"circles": circles, "polygons": polygons, "version": 2},
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": source.mission.robots[route.robot].speed,
            "firmwareType": FIRMWARE_ARDUPILOT,
            "globalPlanAltitudeMode": ALTITUDE_RELATIVE,
            "hoverSpeed": source.mission.robots[route.robot].speed,
            "items": items,
            "plannedHomePosition": [
                round(lat, COORD_DECIMALS),
                round(lon, COORD_DECIMALS),
                round(alt, 3),
            ],
            "vehicleType": VEHICLE_QUADROTOR,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }


def write_qgc_plans(source: ExportSource, out_dir: str | Path) -> list[Path]:
    """Write ``<robot id>.plan`` for every UAV that flies into ``out_dir``; return the paths.

    Each file is replaced atomically, at a path checked to stay inside ``out_dir``.
    """
    out = make_folder(out_dir)
    return [
        write_text_atomic(
            child_path(out, f"{route.robot_id}.plan"),
            json_text(qgc_plan(source, route), indent=2),
        )
        for route in source.routes
    ]


def _json_number(value: float) -> float | None:
    return None if math.isnan(value) else value
