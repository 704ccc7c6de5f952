"""Clearance from blocked cells: the one test of whether a segment keeps away from the walls.

The route's shortcuts (`uavmrta.sim.route`), the take-off pads, a UAV's re-planned leg and the
inspection contour flown at each site all use `segment_clearance_ok`; the planner's service
costs (`uavmrta.costs.flight`) price the same contour the simulator flies, so it lives here,
below both.

The clearance check is sound, not a sampling heuristic that might miss a corner: the segment is
sampled at a step s <= cell_size / 16 and the axis-aligned square of half-width c + s / 2 around
each sample must not overlap a blocked cell, so every point of the segment lies at an L-infinity
(hence also Euclidean) distance of at least c from the blocked area. It is conservative by at
most s / 2 (0.3 m on a 10 m grid).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from uavmrta.costs.contour import FourierContour
from uavmrta.mission.model import Grid, Site


def segment_clearance_ok(
    grid: Grid, start: ArrayLike, end: ArrayLike, clearance_m: float = 0.0
) -> bool:
    """Return whether the segment keeps ``clearance_m`` metres from every blocked cell.

    ``start`` and ``end`` are (east, north) in metres from the grid origin. Outside the grid
    counts as blocked. With ``clearance_m = 0`` the segment may touch a blocked cell's boundary
    but never enter its interior. Sound, and conservative by at most cell_size / 32.
    """
    a = np.asarray(start, dtype=float)
    b = np.asarray(end, dtype=float)
    blocked = np.ascontiguousarray(grid.blocked)
    return bool(_segment_clear_kernel(a[0], a[1], b[0], b[1], clearance_m, grid.cell_size, blocked))


@njit(cache=True)
def _segment_clear_kernel(
    ax: float,
    ay: float,
    bx: float,
    by: float,
    clearance_m: float,
    cs: float,
    blocked: NDArray[np.bool_],
) -> bool:  # pragma: no cover - compiled
    # `segment_clearance_ok`, compiled (it runs at every transition of a simulated UAV and for
    # every candidate contour): samples at t = i / k (numpy's linspace), and for each the
    # cells its square [p - half, p + half]^2 overlaps in their interior; the tiny shrink lets
    # a square that only touches a cell's edge pass (touching is not entering).
    ny, nx = blocked.shape
    length = math.hypot(bx - ax, by - ay)
    step_count = max(1, math.ceil(length / (cs / 16.0)))
    step = length / step_count
    half = clearance_m + step / 2.0
    eps = 1e-9 * cs
    inc = 1.0 / step_count
    for i in range(step_count + 1):
        t = 1.0 if i == step_count else i * inc
        px, py = ax + t * (bx - ax), ay + t * (by - ay)
        lo_x, lo_y = math.floor((px - half + eps) / cs), math.floor((py - half + eps) / cs)
        hi_x, hi_y = math.floor((px + half - eps) / cs), math.floor((py + half - eps) / cs)
        if lo_x < 0 or lo_y < 0 or hi_x >= nx or hi_y >= ny:
            return False
        for x in range(lo_x, hi_x + 1):
            for y in range(lo_y, hi_y + 1):
                if blocked[y, x]:
                    return False
    return True


def distance_to_blocked(
    grid: Grid, points: ArrayLike, cap_m: float, *, chebyshev: bool = False
) -> np.ndarray:
    """Return each point's Euclidean distance to the blocked area, capped at ``cap_m``, m, (P,).

    ``points`` (P, 2) are (east, north) in metres from the grid origin; the blocked area is the
    blocked cells and everything outside the grid, so a point outside it is at 0. Exact (box
    distances to every blocked cell within ``cap_m``), not sampled: the route's centring
    (`uavmrta.sim.route`) compares clearances a few decimetres apart. ``chebyshev``: the
    L-infinity distance instead, the one `segment_clearance_ok` tests (a blocked cell's corner
    at 5 m east and 5 m north is 7.07 m away, but 5 m in that metric).
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    cs = grid.cell_size
    width, height = grid.nx * cs, grid.ny * cs
    edge = np.minimum.reduce([pts[:, 0], width - pts[:, 0], pts[:, 1], height - pts[:, 1]])
    best = np.clip(edge, 0.0, cap_m)
    reach = math.ceil(cap_m / cs) + 1
    offsets = np.arange(-reach, reach + 1)
    cx = np.floor(pts[:, 0] / cs).astype(np.int64)
    cy = np.floor(pts[:, 1] / cs).astype(np.int64)
    blocked = grid.blocked
    for dx in offsets:
        x = cx + dx
        for dy in offsets:
            y = cy + dy
            inside = (x >= 0) & (x < grid.nx) & (y >= 0) & (y < grid.ny)
            hit = np.zeros(len(pts), dtype=bool)
            hit[inside] = blocked[y[inside], x[inside]]
            if not hit.any():
                continue
            gap_x = np.maximum(np.maximum(x * cs - pts[:, 0], pts[:, 0] - (x + 1) * cs), 0.0)
            gap_y = np.maximum(np.maximum(y * cs - pts[:, 1], pts[:, 1] - (y + 1) * cs), 0.0)
            gap = np.maximum(gap_x, gap_y) if chebyshev else np.hypot(gap_x, gap_y)
            best = np.where(hit, np.minimum(best, gap), best)
    return best


#: Default least distance from an inspection contour to a blocked cell, m: the route's 4.5 m,
#: for the same GPS bias (with 2 m a UAV inspecting the Laugui site a6 strayed into the wall).
DEFAULT_CONTOUR_CLEARANCE_M = 4.5


def inspection_contour(
    grid: Grid, site: Site, clearance_m: float = DEFAULT_CONTOUR_CLEARANCE_M
) -> tuple[FourierContour, float]:
    """Return a site's contour to fly and the scale applied to fit it, (contour, scale <= 1).

    The site's Fourier contour (`FourierContour.circle(site.radius)`, or ``from_polygon`` of its
    ``contour``) around its cell centre; where it passes closer than ``clearance_m`` to a blocked
    cell (a radius of half a cell touches the neighbouring cells), it is shrunk about its
    reference point in steps of 5 % until it fits, down to 20 % of its size.
    """
    if site.contour:
        contour = FourierContour.from_polygon(np.asarray(site.contour, dtype=float))
    else:
        contour = FourierContour.circle(site.radius)
    centre = np.array(grid.centre_m(site.cell))
    beta = np.linspace(0.0, 2.0 * math.pi, 180, endpoint=False)
    ref = contour.reference_point(centre)
    base = contour.point_at(beta, centre) - ref
    for scale in np.arange(1.0, 0.19, -0.05):
        points = ref + scale * base
        if all(segment_clearance_ok(grid, q, q, clearance_m) for q in points):
            break
    scale = float(scale)
    if scale < 1.0:
        contour = FourierContour(contour.coefficients * scale, contour.centroid_offset_xy)
    return contour, scale
