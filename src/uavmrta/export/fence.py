"""Exclusion areas of the grid as polygons: blocked cells (and a robot's no-fly cells) merged.

A ground station's fence holds polygons and circles, not cells. The cells a UAV must not enter
are merged into polygons with shapely (the union of their squares), simplified by
Douglas-Peucker within half a cell, and split until no polygon has a hole (QGroundControl's and
the autopilots' fence polygons have none). The cells a circular obstacle rasterised onto the map
(not already blocked in the base map) are left out: the circle itself is exported as a circle.

A simplified polygon may cut a corner into free space; if one would then cross a route the
simulator flies, that polygon is kept unsimplified (only collinear vertices removed), so the
fence never forbids a flown segment.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import LineString, Polygon, box
from shapely.geometry.polygon import orient

from uavmrta.mission.model import Cell, Mission

#: Simplification tolerance, as a fraction of the cell size.
SIMPLIFY_FRACTION = 0.5


def exclusion_mask(mission: Mission, no_fly: Iterable[Cell] = ()) -> NDArray[np.bool_]:
    """Return the cells to fence, ``[y, x]``: the blocked cells less those a circular obstacle
    alone blocks, plus ``no_fly`` cells ([x, y] each)."""
    grid = mission.grid
    mask = np.array(grid.blocked, dtype=bool)
    if mission.obstacle_circles:
        ys, xs = np.mgrid[0 : grid.ny, 0 : grid.nx]
        cx, cy = (xs + 0.5) * grid.cell_size, (ys + 0.5) * grid.cell_size
        by_circle = np.zeros_like(mask)
        for c in mission.obstacle_circles:
            by_circle |= (cx - c.east) ** 2 + (cy - c.north) ** 2 <= c.radius**2
        mask &= ~(by_circle & ~grid.base_blocked)
    for x, y in no_fly:
        mask[y, x] = True
    return mask


def exclusion_polygons(
    mission: Mission,
    no_fly: Iterable[Cell] = (),
    keep_clear: Sequence[NDArray[np.float64]] = (),
) -> list[Polygon]:
    """Return the fenced cells as hole-free polygons, ENU metres, exteriors counter-clockwise.

    Args:
        mission: the mission whose grid is fenced.
        no_fly: extra cells of one robot, [x, y] each.
        keep_clear: polylines (W, 2) a polygon must not cross once simplified (the routes).
    """
    mask = exclusion_mask(mission, no_fly)
    size = mission.grid.cell_size
    squares = [
        box(x * size, y * size, (x + 1) * size, (y + 1) * size) for y, x in np.argwhere(mask)
    ]
    if not squares:
        return []
    merged = shapely.unary_union(squares)
    lines = [LineString(p) for p in keep_clear if len(p) >= 2]
    out: list[Polygon] = []
    for area in _parts(merged):
        exact = area.simplify(0.0, preserve_topology=True)
        simple = area.simplify(SIMPLIFY_FRACTION * size, preserve_topology=True)
        crosses = any(simple.intersects(line) and not exact.intersects(line) for line in lines)
        chosen = exact if crosses or simple.is_empty else simple
        out += [orient(p, 1.0) for piece in _parts(chosen) for p in _without_holes(piece)]
    return out


def _parts(geometry: shapely.Geometry) -> list[Polygon]:
    if isinstance(geometry, Polygon):
        return [] if geometry.is_empty else [geometry]
    return [g for g in getattr(geometry, "geoms", ()) if isinstance(g, Polygon) and not g.is_empty]


def _without_holes(polygon: Polygon) -> list[Polygon]:
    """Split a polygon by vertical cuts through its holes until no piece has one."""
    if not polygon.interiors:
        return [polygon]
    x = float(Polygon(polygon.interiors[0]).representative_point().x)
    minx, miny, maxx, maxy = polygon.bounds
    pieces = []
    for half in (box(minx - 1, miny - 1, x, maxy + 1), box(x, miny - 1, maxx + 1, maxy + 1)):
        for part in _parts(polygon.intersection(half)):
            pieces += _without_holes(part)
    return pieces
