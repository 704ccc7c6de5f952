"""Collision avoidance: the paper's repulsive velocity field (eqs. 15 and 16).

Each UAV r_j guards a sphere of radius D-bar_j around itself. When another UAV r_i comes inside
it, r_i receives a repulsive velocity directed away from r_j, of magnitude
V-bar_j cos(pi D_ij / (2 D-bar_j)) (eq. 16): V-bar_j at contact, falling smoothly to zero at the
edge of the sphere. D_ij = sqrt(d_ij^2 + (Z_j - Z_i)^2) (eq. 15), d_ij being the haversine
distance of the two GPS fixes, exactly as the real vehicles compute it from the positions they
share over the mesh radio; the direction of the push comes from the ENU positions. The
contributions of all neighbours add up, and the same field pushes a UAV away from the edge of
static circular obstacles (vertical cylinders, as the supervision tool draws them).

Given each UAV's goal (the point its controller flies to), an obstacle's push on it is lowered by
what its field at that goal exceeds `GOAL_PUSH_M_S`: V(d_i) - max(V(d_goal) - 2 m/s, 0). The
plain field has a goal within (2 D-bar / pi) acos(V-bar_cruise /
V-bar_rep) of an obstacle edge (6.7 m by default) pushed harder than the position loop can pull,
so the UAV stops short of it for ever (a pad 5 m from an obstacle circle held a UAV 1.5 m off
it, never landing); relative to the goal, the push at the goal is at most 2 m/s, which the
position loop's integrator holds with no position error (the goal-non-reachable problem of
potential fields, Ge and Cui 2000). Those 2 m/s are kept, not zeroed: they keep a UAV tracking
a contour near an obstacle a little off it, margin for the GPS error (zeroed, the random
missions of benchmarks/clearance.py spent 373 steps in obstacle cells with GPS noise, not 55).
Goals are clear of the obstacles (routes, contours and pads are), and a UAV nearer an obstacle
than its goal is pushed away harder. UAVs push each other by the plain field.

Given each UAV's route segment as well (``segments_enu``: the straight line it flies, verified
to keep the route clearance c from every blocked cell), an obstacle's push on a UAV within c of
that segment loses its component along the segment; the component across it, which keeps the
UAV on the segment, stays. Inside that tube no point is in a blocked cell, so moving along the
segment cannot take the UAV into one: the route was planned clear, and the obstacle field's job
there is to correct deviations, which are across the segment, not to oppose progress along it.
The plain field cannot pass a narrow passage (Koren and Borenstein 1991, "Potential field
methods and their inherent limitations for mobile robot navigation"): at the mouth of a one-cell
corridor between two obstacle circles their pushes across it cancel and those along it add up
to the position loop's pull (clearance-2 of benchmarks/clearance.py, MinSum with flight costs:
5.0 m/s against 5 m/s, 6.6 m from each edge, until the battery ran out). Measured along the
route, the field keeps the UAV on the corridor's axis and lets it through. Off the tube (blown
or pushed more than c off the segment, or no clear segment: take-off, approach, inspection,
landing, a wait), the obstacle push is the goal-relative one above.

The result is added to the controller's velocity set-point (`CascadedController.update`'s
``velocity_offset``). The functions take positions, not shared state, so a fleet process can
feed them the fixes it received. Like every potential field, two UAVs meeting exactly head-on
stop facing each other at the distance where repulsion and attraction balance,
D = (2 D-bar / pi) acos(V-bar_cruise / V-bar_rep); any lateral offset lets them slide past.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from uavmrta.mission.geo import (
    GeoOrigin,
    enu_to_geodetic,
    enu_to_geodetic_kernel,
    geodetic_to_enu,
    haversine_kernel,
    haversine_m,
    separation_m,
)

FloatArray = NDArray[np.float64]

#: Default D-bar, m: the radius of the guarded sphere. About twice the GPS error of two
#: uncorrected receivers (2 x 2.5 m CEP) plus the ~5 m a 5 m/s UAV needs to stop and turn.
DEFAULT_SAFETY_DISTANCE_M = 10.0

#: The most an obstacle pushes a UAV at its goal, m/s (`repulsive_velocity`'s ``goals_enu``):
#: below the 2.5 m/s the position loop's integrator holds at zero error (its clamp, half the
#: 5 m saturation distance at kp 1/s: `ControllerGains`), so the goal is reached.
GOAL_PUSH_M_S = 2.0

#: How much farther than its reach a pair's (or an obstacle's) ENU distance must be for the
#: field to skip it without the haversine: the ENU and haversine distances of a mission differ
#: by < 0.5 %, so beyond 1.1 times D-bar (plus an obstacle's radius) the push is exactly zero.
PLANAR_GATE = 1.1

#: Default V-bar of the repulsion, m/s: twice the 5 m/s cruise speed, so that two UAVs meeting
#: head-on stop at (2 D-bar / pi) acos(1/2) = 2/3 D-bar rather than at contact.
DEFAULT_REPULSIVE_SPEED_M_S = 10.0


class CircleLike(Protocol):
    """A circular obstacle in ENU metres (e.g. `uavmrta.mission.model.CircleArea`)."""

    @property
    def east(self) -> float: ...

    @property
    def north(self) -> float: ...

    @property
    def radius(self) -> float: ...


Obstacles = Sequence[CircleLike] | ArrayLike


def repulsion_magnitude(
    distance_m: ArrayLike, safety_distance_m: ArrayLike, max_speed_m_s: ArrayLike
) -> FloatArray:
    """Return ||V_ij|| of eq. 16, m/s: V-bar cos(pi D / (2 D-bar)) inside D-bar, 0 beyond.

    Arguments broadcast together; distances are >= 0 m.
    """
    d = np.asarray(distance_m, dtype=float)
    d_bar = np.asarray(safety_distance_m, dtype=float)
    v_bar = np.asarray(max_speed_m_s, dtype=float)
    inside = d < d_bar
    ratio = np.where(inside, d / np.where(d_bar > 0.0, d_bar, 1.0), 1.0)
    return np.asarray(np.where(inside, v_bar * np.cos(0.5 * np.pi * ratio), 0.0), dtype=float)


def repulsive_velocity(
    positions_enu: ArrayLike,
    origin: GeoOrigin,
    safety_distance_m: ArrayLike = DEFAULT_SAFETY_DISTANCE_M,
    max_speed_m_s: ArrayLike = DEFAULT_REPULSIVE_SPEED_M_S,
    obstacles: Obstacles = (),
    active: ArrayLike | None = None,
    goals_enu: ArrayLike | None = None,
    segments_enu: ArrayLike | None = None,
    segment_clearance_m: float = 0.0,
) -> FloatArray:
    """Return the summed repulsive velocity of each UAV, ENU m/s, shape (N, 3).

    Args:
        positions_enu: the UAVs' (measured) positions, ENU m from ``origin``, shape (N, 3).
        origin: the ENU frame's geodetic origin; positions are turned into GPS fixes with it
            so that D_ij is the paper's haversine distance.
        safety_distance_m: D-bar_j, m, scalar or (N,): the pair (i, j) uses r_j's value, an
            obstacle uses r_i's.
        max_speed_m_s: V-bar_j, m/s, scalar or (N,), used like ``safety_distance_m``.
        obstacles: circular obstacles (objects with ``east``, ``north``, ``radius`` in m, or an
            array of shape (M, 3) of those columns); the distance is to the circle's edge.
        active: (N,) mask of UAVs that take part (None: all); an inactive UAV (landed, or its
            position stale) neither pushes nor is pushed.
        goals_enu: each UAV's goal, ENU m, shape (N, 3): an obstacle's push is then lowered
            by its excess over `GOAL_PUSH_M_S` at the goal (see the module docstring); None:
            the plain field.
        segments_enu: each UAV's route segment, (N, 4) of east, north of its start and its
            end, ENU m, verified to keep ``segment_clearance_m`` from every blocked cell; a row
            of NaN: none. Within ``segment_clearance_m`` of it, a UAV's obstacle push loses its
            component along it (see the module docstring); None: no segments.
        segment_clearance_m: the clearance the segments were verified with, m.
    """
    p = np.asarray(positions_enu, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"positions_enu must have shape (N, 3), got {p.shape}")
    n = p.shape[0]
    d_bar = np.broadcast_to(np.asarray(safety_distance_m, dtype=float), (n,))
    v_bar = np.broadcast_to(np.asarray(max_speed_m_s, dtype=float), (n,))
    act = np.ones(n, dtype=bool) if active is None else np.asarray(active, dtype=bool)
    out = np.zeros((n, 3))
    goals = np.zeros((0, 3)) if goals_enu is None else np.asarray(goals_enu, dtype=float)
    if goals_enu is not None and goals.shape != (n, 3):
        raise ValueError(f"goals_enu must have shape ({n}, 3), got {goals.shape}")
    segments = np.full((n, 4), np.nan)
    if segments_enu is not None:
        segments = np.asarray(segments_enu, dtype=float)
        if segments.shape != (n, 4):
            raise ValueError(f"segments_enu must have shape ({n}, 4), got {segments.shape}")
    act = np.ascontiguousarray(act.reshape(n))
    start, near = near_candidates(p, act, np.ascontiguousarray(PLANAR_GATE * d_bar))
    _repulsion_kernel(
        p, _obstacle_array(obstacles), origin.lat_deg, origin.lon_deg, origin.alt_m,
        d_bar, v_bar, act, goals, GOAL_PUSH_M_S,
        _segment_axes(p, segments, segment_clearance_m), start, near, out,
    )  # fmt: skip
    return out


def _segment_axes(p: FloatArray, segments: FloatArray, clearance_m: float) -> FloatArray:
    # The unit vector (east, north) of each UAV's segment when its position is within
    # ``clearance_m`` of it (the verified-free tube), else (0, 0): no projection.
    out = np.zeros((p.shape[0], 2))
    _segment_axes_kernel(np.ascontiguousarray(p), np.ascontiguousarray(segments), clearance_m, out)
    return out


@njit(cache=True)
def _segment_axes_kernel(
    p: FloatArray, segments: FloatArray, clearance_m: float, out: FloatArray
) -> None:  # pragma: no cover - compiled
    for i in range(p.shape[0]):
        ax, ay, bx, by = segments[i, 0], segments[i, 1], segments[i, 2], segments[i, 3]
        if math.isnan(ax) or math.isnan(ay) or math.isnan(bx) or math.isnan(by):
            continue
        ux, uy = bx - ax, by - ay
        length = math.hypot(ux, uy)
        if length < 1e-6:
            continue
        ux, uy = ux / length, uy / length
        along = min(max((p[i, 0] - ax) * ux + (p[i, 1] - ay) * uy, 0.0), length)
        off = math.hypot(p[i, 0] - (ax + along * ux), p[i, 1] - (ay + along * uy))
        if off <= clearance_m:
            out[i, 0], out[i, 1] = ux, uy


def inside_another_sphere(
    positions_enu: ArrayLike,
    safety_distance_m: ArrayLike = DEFAULT_SAFETY_DISTANCE_M,
    active: ArrayLike | None = None,
) -> NDArray[np.bool_]:
    """Return which UAVs are inside another active UAV's guarded sphere, (N,): those its
    field pushes (`repulsive_velocity`, UAV pairs only).

    Args:
        positions_enu: the UAVs' (measured) positions, ENU m, shape (N, 3).
        safety_distance_m: D-bar_j, m, scalar or (N,): UAV i is inside r_j's sphere when
            their 3-D distance is below r_j's value.
        active: (N,) mask of UAVs that take part (None: all); an inactive UAV is inside none
            and guards none.
    """
    p = np.ascontiguousarray(positions_enu, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"positions_enu must have shape (N, 3), got {p.shape}")
    n = p.shape[0]
    d_bar = np.ascontiguousarray(np.broadcast_to(np.asarray(safety_distance_m, dtype=float), (n,)))
    act = np.ones(n, dtype=bool) if active is None else np.asarray(active, dtype=bool)
    out = np.zeros(n, dtype=bool)
    start, near = near_candidates(p, np.ascontiguousarray(act.reshape(n)), d_bar)
    _inside_kernel(p, d_bar, start, near, out)
    return out


@njit(cache=True)
def _inside_kernel(
    p: FloatArray,
    d_bar: FloatArray,
    start: NDArray[np.int64],
    near: NDArray[np.int64],
    out: NDArray[np.bool_],
) -> None:  # pragma: no cover - compiled
    # ``out[i]``: UAV i is inside the sphere of one of its candidates (`near_candidates` for
    # reaches of at least ``d_bar``).
    for i in range(p.shape[0]):
        for c in range(start[i], start[i + 1]):
            j = near[c]
            dx, dy, dz = p[i, 0] - p[j, 0], p[i, 1] - p[j, 1], p[i, 2] - p[j, 2]
            if dx * dx + dy * dy + dz * dz < d_bar[j] * d_bar[j]:
                out[i] = True
                break


@njit(cache=True)
def near_candidates(
    p: FloatArray, act: NDArray[np.bool_], reach_m: FloatArray
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:  # pragma: no cover - compiled
    """Return, for each UAV i, the active UAVs j != i closer than ``reach_m[j]`` (3-D, ENU
    m) in increasing order, as (start (N + 1,), near): ``near[start[i]:start[i + 1]]``.

    A sweep along east over the active UAVs sorted by it, each looking only as far as the
    longest reach: O(N log N) for UAVs spread over a mission, instead of the N^2 pairs. The
    increasing order keeps the field's sums in the order of a loop over every j.
    """
    n = p.shape[0]
    active = np.flatnonzero(act)
    order = active[np.argsort(p[active, 0], kind="mergesort")]
    width = 0.0
    for k in active:
        width = max(width, reach_m[k])
    start = np.zeros(n + 1, dtype=np.int64)
    for fill in range(2):  # count, then fill
        near = np.empty(start[n], dtype=np.int64)
        cursor = start[:n].copy()
        for a in range(order.size):
            i = order[a]
            for b in range(a + 1, order.size):
                j = order[b]
                if p[j, 0] - p[i, 0] >= width:
                    break
                dx, dy, dz = p[i, 0] - p[j, 0], p[i, 1] - p[j, 1], p[i, 2] - p[j, 2]
                d2 = dx * dx + dy * dy + dz * dz
                if d2 < reach_m[j] * reach_m[j]:
                    if fill:
                        near[cursor[i]] = j
                    cursor[i] += 1
                if d2 < reach_m[i] * reach_m[i]:
                    if fill:
                        near[cursor[j]] = i
                    cursor[j] += 1
        if not fill:
            counts = cursor.copy()
            for u in range(n):
                start[u + 1] = start[u] + counts[u]
    for u in range(n):
        near[start[u] : start[u + 1]] = np.sort(near[start[u] : start[u + 1]])
    return start, near


def repulsive_velocity_geodetic(
    lat_deg: ArrayLike,
    lon_deg: ArrayLike,
    alt_m: ArrayLike,
    origin: GeoOrigin,
    safety_distance_m: ArrayLike = DEFAULT_SAFETY_DISTANCE_M,
    max_speed_m_s: ArrayLike = DEFAULT_REPULSIVE_SPEED_M_S,
    obstacles: Obstacles = (),
    active: ArrayLike | None = None,
) -> FloatArray:
    """Return the summed repulsive velocity of each UAV from GPS fixes, ENU m/s, shape (N, 3).

    The same field as `repulsive_velocity` for positions received as (lat, lon, alt), each of
    shape (N,), degrees and metres above the ellipsoid; ``origin`` gives the ENU frame of the
    result and of the obstacles.
    """
    lat = np.asarray(lat_deg, dtype=float).reshape(-1)
    lon = np.asarray(lon_deg, dtype=float).reshape(-1)
    alt = np.asarray(alt_m, dtype=float).reshape(-1)
    e, n, u = geodetic_to_enu(lat, lon, alt, origin)
    p = np.stack([e, n, u], axis=1)
    return _repulsion(p, lat, lon, alt, origin, safety_distance_m, max_speed_m_s, obstacles, active)


def _repulsion(
    p: FloatArray,
    lat: FloatArray,
    lon: FloatArray,
    alt: FloatArray,
    origin: GeoOrigin,
    safety_distance_m: ArrayLike,
    max_speed_m_s: ArrayLike,
    obstacles: Obstacles,
    active: ArrayLike | None,
) -> FloatArray:
    n = p.shape[0]
    d_bar = np.broadcast_to(np.asarray(safety_distance_m, dtype=float), (n,))
    v_bar = np.broadcast_to(np.asarray(max_speed_m_s, dtype=float), (n,))
    act = np.ones(n, dtype=bool) if active is None else np.asarray(active, dtype=bool)
    out = np.zeros((n, 3))

    if n > 1:
        # D[i, j] by eq. 15 from the fixes; the push on i from j points from j to i.
        dist = separation_m(
            lat[:, None], lon[:, None], alt[:, None], lat[None, :], lon[None, :], alt[None, :]
        )
        mag = repulsion_magnitude(dist, d_bar[None, :], v_bar[None, :])
        mag[~act, :] = 0.0
        mag[:, ~act] = 0.0
        np.fill_diagonal(mag, 0.0)
        diff = p[:, None, :] - p[None, :, :]
        norm = np.linalg.norm(diff, axis=2, keepdims=True)
        unit = np.divide(diff, norm, out=np.zeros_like(diff), where=norm > 1e-9)
        # Coincident UAVs have no direction; part them along east by index so the result is
        # deterministic (the lower index goes west).
        same = (norm[..., 0] <= 1e-9) & ~np.eye(n, dtype=bool)
        if same.any():
            idx = np.arange(n)
            unit[same, 0] = np.sign(idx[:, None] - idx[None, :]).astype(float)[same]
        out += np.einsum("ij,ijk->ik", mag, unit)

    obs = _obstacle_array(obstacles)
    if obs.shape[0] > 0:
        o_lat, o_lon, _ = enu_to_geodetic(obs[:, 0], obs[:, 1], 0.0, origin)
        centre_dist = haversine_m(lat[:, None], lon[:, None], o_lat[None, :], o_lon[None, :])
        edge_dist = np.maximum(centre_dist - obs[None, :, 2], 0.0)
        mag = repulsion_magnitude(edge_dist, d_bar[:, None], v_bar[:, None])
        mag[~act, :] = 0.0
        diff = p[:, None, :2] - obs[None, :, :2]
        norm = np.linalg.norm(diff, axis=2, keepdims=True)
        unit = np.divide(diff, norm, out=np.zeros_like(diff), where=norm > 1e-9)
        out[:, :2] += np.einsum("im,imk->ik", mag, unit)
    return out


@njit(cache=True)
def _magnitude(d: float, d_bar: float, v_bar: float) -> float:  # pragma: no cover - compiled
    return v_bar * math.cos(0.5 * math.pi * d / d_bar) if d < d_bar else 0.0


@njit(cache=True)
def _repulsion_kernel(
    p: FloatArray,
    obs: FloatArray,
    lat0_deg: float,
    lon0_deg: float,
    alt0_m: float,
    d_bar: FloatArray,
    v_bar: FloatArray,
    act: NDArray[np.bool_],
    goals: FloatArray,
    goal_push: float,
    axes: FloatArray,
    start: NDArray[np.int64],
    near: NDArray[np.int64],
    out: FloatArray,
) -> None:  # pragma: no cover - compiled
    # ``near[start[i]:start[i + 1]]``: the UAVs that may push UAV i, `near_candidates`.
    # `_repulsion` for ENU positions, fix by fix: the same GPS fixes, eq. 15 and 16; with
    # ``goals`` (N, 3) rather than (0, 3), an obstacle's push less its excess over
    # ``goal_push`` at the goal; an obstacle's push on UAV i without its component along
    # ``axes[i]`` (a unit vector, or zero: none).
    # Each pair and each (UAV, obstacle) is first gated on its ENU distance: beyond
    # `PLANAR_GATE` times its reach the haversine of eq. 15 cannot bring it inside (the two
    # differ by < 0.5 % over a mission), so the push there is zero and the geodetic fixes,
    # converted only when needed, cost nothing for UAVs far from everything.
    n = p.shape[0]
    relative = goals.shape[0] > 0
    lat, lon, alt = np.empty(n), np.empty(n), np.empty(n)
    g_lat, g_lon = np.empty(n), np.empty(n)
    fixed = np.zeros(n, dtype=np.bool_)
    goal_fixed = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        if not act[i]:
            continue
        for c in range(start[i], start[i + 1]):
            j = near[c]
            dx, dy, dz = p[i, 0] - p[j, 0], p[i, 1] - p[j, 1], p[i, 2] - p[j, 2]
            reach = PLANAR_GATE * d_bar[j]
            if dx * dx + dy * dy + dz * dz >= reach * reach:
                continue
            for k in (i, j):
                if not fixed[k]:
                    lat[k], lon[k], alt[k] = enu_to_geodetic_kernel(
                        p[k, 0], p[k, 1], p[k, 2], lat0_deg, lon0_deg, alt0_m
                    )
                    fixed[k] = True
            d = math.hypot(haversine_kernel(lat[i], lon[i], lat[j], lon[j]), alt[j] - alt[i])
            mag = _magnitude(d, d_bar[j], v_bar[j])
            if mag == 0.0:
                continue
            norm = math.sqrt(dx * dx + dy * dy + dz * dz)
            if norm > 1e-9:
                out[i, 0] += mag * dx / norm
                out[i, 1] += mag * dy / norm
                out[i, 2] += mag * dz / norm
            else:  # coincident: the lower index goes west, as in `_repulsion`
                out[i, 0] += mag * (1.0 if i > j else -1.0)
    for m in range(obs.shape[0]):
        o_lat, o_lon, _ = enu_to_geodetic_kernel(
            obs[m, 0], obs[m, 1], 0.0, lat0_deg, lon0_deg, alt0_m
        )
        for i in range(n):
            if not act[i]:
                continue
            dx, dy = p[i, 0] - obs[m, 0], p[i, 1] - obs[m, 1]
            reach = PLANAR_GATE * (obs[m, 2] + d_bar[i])
            if dx * dx + dy * dy >= reach * reach:
                continue
            if not fixed[i]:
                lat[i], lon[i], alt[i] = enu_to_geodetic_kernel(
                    p[i, 0], p[i, 1], p[i, 2], lat0_deg, lon0_deg, alt0_m
                )
                fixed[i] = True
            edge = max(haversine_kernel(lat[i], lon[i], o_lat, o_lon) - obs[m, 2], 0.0)
            mag = _magnitude(edge, d_bar[i], v_bar[i])
            if mag > 0.0 and relative:
                if not goal_fixed[i]:
                    g_lat[i], g_lon[i], _ = enu_to_geodetic_kernel(
                        goals[i, 0], goals[i, 1], goals[i, 2], lat0_deg, lon0_deg, alt0_m
                    )
                    goal_fixed[i] = True
                goal_edge = max(haversine_kernel(g_lat[i], g_lon[i], o_lat, o_lon) - obs[m, 2], 0.0)
                mag -= max(_magnitude(goal_edge, d_bar[i], v_bar[i]) - goal_push, 0.0)
            if mag <= 0.0:
                continue
            norm = math.hypot(dx, dy)
            if norm > 1e-9:
                vx, vy = mag * dx / norm, mag * dy / norm
                along = vx * axes[i, 0] + vy * axes[i, 1]
                out[i, 0] += vx - along * axes[i, 0]
                out[i, 1] += vy - along * axes[i, 1]


def _obstacle_array(obstacles: Obstacles) -> FloatArray:
    if isinstance(obstacles, np.ndarray):
        arr = np.asarray(obstacles, dtype=float)
    else:
        items: list[Any] = list(obstacles)  # type: ignore[arg-type]
        if not items:
            return np.zeros((0, 3))
        if hasattr(items[0], "radius"):
            arr = np.array([[o.east, o.north, o.radius] for o in items], dtype=float)
        else:
            arr = np.asarray(items, dtype=float)
    arr = arr.reshape(-1, 3) if arr.size else np.zeros((0, 3))
    if np.any(arr[:, 2] < 0.0):
        raise ValueError("obstacle radii must be >= 0 m")
    return arr


def clip_push_to_free(
    position: FloatArray,
    push: FloatArray,
    blocked: NDArray[np.bool_],
    cell_size: float,
    reach_m: float,
) -> None:
    """Zero, in place, each horizontal component of a push that points into a wall within reach.

    The field pushes away from UAVs and obstacle circles only; it knows nothing of the grid,
    so beside an obstacle cell or the grid's edge it can push a UAV into it (a route along the
    top row next to an obstacle circle was pushed off the map). For each UAV i and each axis
    (east, north), the component of ``push[i]`` is dropped when the point ``reach_m`` metres
    from ``position[i]`` in its direction lies in a blocked cell or off the grid: the push then
    slides the UAV along the wall instead of into it.

    Args:
        position: positions the push acts on (the GPS fixes), ENU m, (N, 3).
        push: repulsive velocities, m/s, (N, 3), changed in place.
        blocked: the grid's blocked cells, ``[y, x]``.
        cell_size: grid cell size, m.
        reach_m: look-ahead distance, m.
    """
    _clip_push_kernel(position, push, blocked, cell_size, reach_m)


@njit(cache=True)
def _clip_push_kernel(
    position: FloatArray,
    push: FloatArray,
    blocked: NDArray[np.bool_],
    cell_size: float,
    reach_m: float,
) -> None:  # pragma: no cover - compiled
    ny, nx = blocked.shape
    for i in range(position.shape[0]):
        for axis in range(2):
            v = push[i, axis]
            if v == 0.0:
                continue
            x, y = position[i, 0], position[i, 1]
            if axis == 0:
                x += reach_m if v > 0.0 else -reach_m
            else:
                y += reach_m if v > 0.0 else -reach_m
            cx = math.floor(x / cell_size)
            cy = math.floor(y / cell_size)
            if cx < 0 or cx >= nx or cy < 0 or cy >= ny or blocked[int(cy), int(cx)]:
                push[i, axis] = 0.0
