"""Site holds: one UAV at a site at a time, among the UAVs of a flight core and those flown
elsewhere.

The paper's repulsive field cannot keep two UAVs apart on one site: circling a contour a few
metres across together, they would come closer than any safety distance. So a UAV bound for a
site that another UAV approaches or inspects (`MissionState.site_busy`) waits outside the
other's safety sphere, at the site's hold distance (`hold_distance`), and flies in once the site
is free; the wait is its own `LegRecord` (kind ``wait``). A fleet's UAV processes hear each
other's claims a packet period late, so two of them may start one approach: `yield_sites`
sends back the one that gives way. Both functions run after transitions or news of claims,
never on every step.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from numpy.typing import NDArray

from uavmrta.costs.contour import FourierContour
from uavmrta.sim.mission_state import MissionState, Phase

FloatArray = NDArray[np.float64]

logger = logging.getLogger(__name__)

_TRANSIT = int(Phase.TRANSIT)  # a plain int: compared for every UAV at every transition


def hold_distance(contour: FourierContour, safety_distance_m: float) -> float:
    """Return how far from a contour's reference point a UAV waits for its site, m: the
    contour's largest radius, plus the safety distance D-bar, plus 1 m."""
    radius = float(np.max(contour.radius_at(np.linspace(0.0, 2.0 * math.pi, 72))))
    return radius + safety_distance_m + 1.0


def update_holds(state: MissionState, t: float, energy_wh: FloatArray) -> None:
    """Set each UAV's hold radius from which sites are busy, and release the UAVs that wait for
    a site that has become free (called after any transition, so never per step).

    Two UAVs circling one site's contour together would come closer than any safety distance
    (the contour is a few metres across), so the later one waits outside the safety sphere of
    the one inspecting: the paper's field alone cannot keep them apart there.

    Args:
        state: the mission state of the core's UAVs.
        t: the time, s.
        energy_wh: the energy each UAV has used so far, Wh, (N,).
    """
    safety = state.params.safety_distance_m
    # Who holds each site, once: a release changes no holder (a UAV in TRANSIT holds none).
    holders, remote = state.site_holders(), state.remote_sites
    phase = state.phase.tolist()
    for i, route in enumerate(state.routes):
        state.hold_radius[i] = 0.0
        if phase[i] != _TRANSIT or state.leg[i] >= len(route.stops):
            continue
        site_index = route.stops[state.leg[i]][0]
        busy = site_index in remote or any(j != i for j in holders.get(site_index, ()))
        if state.holding[i] and not busy:
            state.release(i, t, float(energy_wh[i]))
        elif busy:
            state.hold_radius[i] = (
                -1.0 if state.holding[i] else hold_distance(state.contours[site_index], safety)
            )


def yield_sites(state: MissionState, position: FloatArray, t: float, energy_wh: FloatArray) -> None:
    """Send back to wait each UAV approaching a site that a UAV flown elsewhere has claimed first.

    Two processes hear of each other's claim a packet period late, so both may start the
    approach; the one inspecting already, or else the lower robot index, keeps the site. The
    other holds on the bearing it came from, outside the keeper's safety sphere (as if it had
    found the site busy on arrival). An approach records nothing, so undoing it loses nothing.

    Args:
        state: the mission state of the core's UAVs, its ``remote_sites`` the claims heard.
        position: each UAV's measured position, ENU m, (N, 3).
        t: the time, s.
        energy_wh: the energy each UAV has used so far, Wh, (N,).
    """
    safety = state.params.safety_distance_m
    for i, route in enumerate(state.routes):
        if state.phase[i] != Phase.APPROACH:
            continue
        site_index = route.stops[state.leg[i]][0]
        claim = state.remote_sites.get(site_index)
        if claim is None:
            continue
        phase, robot = claim
        if phase not in (Phase.APPROACH, Phase.INSPECT):
            continue  # held by one on its way out: the approach already under way goes on
        if phase != Phase.INSPECT and robot > route.robot:
            continue
        centre = state.ref[i, :2]
        rel = position[i, :2] - centre
        norm = float(np.hypot(*rel))
        away = rel / norm if norm > 1e-9 else np.array([1.0, 0.0])
        hold_xy = centre + away * hold_distance(state.contours[site_index], safety)
        state.withdraw(i, hold_xy, t, float(energy_wh[i]))
        logger.info("%s: yields site %d to robot %d", route.robot_id, site_index, robot)
