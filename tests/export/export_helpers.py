"""Helpers of the export tests: the golden plan's path, a tiny mission with circular obstacles,
the grid's geodetic box, site positions, JSON comparison. The fixtures are in conftest.py."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from uavmrta.export import ExportSource

GOLDEN = Path(__file__).parent / "golden"
GOLDEN_PLAN = GOLDEN / "laugui-minmax.plan.json"

CIRCLES_MISSION = """
version: 1
name: circles
map:
  cell_size: 10
  size: [12, 10]
  georef: {latitude: -33.9, longitude: 151.2, altitude: 40, flight_altitude: 25}
obstacles:
  - {circle: [60, 50], radius: 15}
  - {circle: [30, 50], radius: 6}
measurements: [{id: m1}, {id: m2}]
sites:
  - {id: d, cell: [1, 1], depot: true}
  - {id: a, cell: [10, 8], measurements: [m1], radius: 4}
  - {id: b, cell: [10, 1], measurements: [m2]}
  - {id: c, cell: [1, 8], measurements: [m1]}
robots:
  - {id: r1, sensors: [m1]}
  - {id: r2, sensors: [m2]}
  - {id: r3, sensors: [m2], speed: 4}
"""


def grid_box(source: ExportSource) -> tuple[float, float, float, float]:
    """Return the grid's (lat_min, lat_max, lon_min, lon_max), degrees."""
    g = source.mission.grid
    lat, lon, _ = source.geodetic([0.0, g.nx * g.cell_size], [0.0, g.ny * g.cell_size], 0.0)
    return float(lat[0]), float(lat[1]), float(lon[0]), float(lon[1])


def site_lat_lon(source: ExportSource, site: int) -> tuple[float, float]:
    """Return a site centre's latitude and longitude, degrees."""
    east, north = source.mission.grid.centre_m(source.mission.sites[site].cell)
    lat, lon, _ = source.geodetic([east], [north], 0.0)
    return float(lat[0]), float(lon[0])


def assert_close(actual: Any, expected: Any, where: str = "$", tol: float = 1e-7) -> None:
    """Assert two JSON values are equal, numbers within ``tol`` (absolute)."""
    if isinstance(expected, dict):
        assert isinstance(actual, dict) and actual.keys() == expected.keys(), where
        for key in expected:
            assert_close(actual[key], expected[key], f"{where}.{key}", tol)
    elif isinstance(expected, list):
        assert isinstance(actual, list) and len(actual) == len(expected), where
        for n, (a, e) in enumerate(zip(actual, expected, strict=True)):
            assert_close(a, e, f"{where}[{n}]", tol)
    elif isinstance(expected, float | int) and not isinstance(expected, bool):
        assert isinstance(actual, float | int) and not isinstance(actual, bool), where
        assert math.isclose(actual, expected, rel_tol=0.0, abs_tol=tol), (where, actual, expected)
    else:
        assert actual == expected, (where, actual, expected)
