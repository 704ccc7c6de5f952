"""An RFC 7946 GeoJSON FeatureCollection of a plan: sites, obstacles, and one route per UAV.

Positions are [longitude, latitude] in WGS-84 degrees (RFC 7946 section 3.1.1), from the one
geodesy module. Each feature's ``properties.kind`` says what it is:

- ``site``: a Point at the site's centre, with ``id``, ``radius_m`` (inspection radius),
  ``measurements`` (ids) and ``depot``;
- ``obstacle``: a circular obstacle as a Polygon of `CIRCLE_VERTICES` vertices on the circle
  (exterior ring counter-clockwise and closed, section 3.1.6), with ``radius_m`` and the centre;
- ``blocked``: the grid's blocked cells (less those a circular obstacle alone blocks) merged
  into hole-free Polygons (`uavmrta.export.fence`, as the ``.plan`` fence), with ``index``;
- ``route``: a 3-D LineString of the waypoints the simulator flies, pad to pad, each position
  [lon, lat, height above the WGS-84 ellipsoid] at the UAV's flight level (RFC 7946 section
  3.1.1), with ``robot``, ``sites`` (ids in visit order), ``planned_cost`` and ``altitude_m``
  (the level above the ground).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from uavmrta.export.fence import exclusion_polygons
from uavmrta.export.source import ExportSource
from uavmrta.files import json_text, make_folder, write_text_atomic

#: Vertices of an obstacle circle's polygon; the chord errs by r (1 - cos(pi / 64)) < 0.13 % r.
CIRCLE_VERTICES = 64
#: Decimal places of longitude and latitude written (1e-8 deg is about 1 mm).
COORD_DECIMALS = 8


def plan_feature_collection(source: ExportSource) -> dict[str, Any]:
    """Return the FeatureCollection of a plan's sites, obstacles and routes."""
    mission = source.mission
    features: list[dict[str, Any]] = []
    for site in mission.sites:
        east, north = mission.grid.centre_m(site.cell)
        (lon_lat,) = _positions(source, [east], [north])
        features.append(
            _feature(
                {"type": "Point", "coordinates": lon_lat},
                {
                    "kind": "site",
                    "id": site.id,
                    "radius_m": site.radius,
                    "measurements": list(site.measurements),
                    "depot": site.is_depot,
                },
            )
        )
    # Increasing angles turn counter-clockwise in (east, north), hence in (lon, lat).
    angles = 2.0 * np.pi * np.arange(CIRCLE_VERTICES) / CIRCLE_VERTICES
    for n, circle in enumerate(mission.obstacle_circles):
        ring = _positions(
            source,
            circle.east + circle.radius * np.cos(angles),
            circle.north + circle.radius * np.sin(angles),
        )
        (centre,) = _positions(source, [circle.east], [circle.north])
        features.append(
            _feature(
                {"type": "Polygon", "coordinates": [[*ring, ring[0]]]},
                {"kind": "obstacle", "index": n, "radius_m": circle.radius, "center": centre},
            )
        )
    flown = [leg.waypoints for route in source.routes for leg in route.legs]
    for n, polygon in enumerate(exclusion_polygons(mission, (), flown)):
        xy = np.asarray(polygon.exterior.coords)  # closed, counter-clockwise (`orient`)
        features.append(
            _feature(
                {"type": "Polygon", "coordinates": [_positions(source, xy[:, 0], xy[:, 1])]},
                {"kind": "blocked", "index": n},
            )
        )
    for route in source.routes:
        points = [route.legs[0].waypoints[0]]
        for leg in route.legs:
            points += list(leg.waypoints[1:])
        xy = np.asarray(points)
        entry = next(r for r in source.plan.robots if r.index == route.robot)
        features.append(
            _feature(
                {
                    "type": "LineString",
                    "coordinates": _positions(source, xy[:, 0], xy[:, 1], route.altitude_m),
                },
                {
                    "kind": "route",
                    "robot": route.robot_id,
                    "sites": list(entry.sites),
                    "planned_cost": entry.route_cost,
                    "altitude_m": route.altitude_m,
                },
            )
        )
    return {
        "type": "FeatureCollection",
        "name": source.plan.name,
        "features": features,
    }


def write_geojson(source: ExportSource, path: str | Path) -> Path:
    """Write the plan's FeatureCollection to ``path`` (atomically: a GIS tool reading it sees
    the old file or the new one); return it."""
    out = Path(path)
    make_folder(out.parent)
    return write_text_atomic(out, json_text(plan_feature_collection(source)))


def _positions(
    source: ExportSource, east: Any, north: Any, up: float | None = None
) -> list[list[float]]:
    """Return [lon, lat] positions, or [lon, lat, ellipsoidal height] at ``up`` m above the
    ground when it is given."""
    height = 0.0 if up is None else up
    lat, lon, alt = source.geodetic(np.asarray(east, float), np.asarray(north, float), height)
    if up is None:
        return [
            [round(float(a), COORD_DECIMALS), round(float(b), COORD_DECIMALS)]
            for a, b in zip(lon, lat, strict=True)
        ]
    return [
        [round(float(a), COORD_DECIMALS), round(float(b), COORD_DECIMALS), round(float(h), 3)]
        for a, b, h in zip(lon, lat, alt, strict=True)
    ]


def _feature(geometry: dict[str, Any], properties: dict[str, Any]) -> dict[str, Any]:
    return {"type": "Feature", "geometry": geometry, "properties": properties}
