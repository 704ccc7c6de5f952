"""The mission state machine of the UAVs one flight core flies: their state, its transitions
and the compiled kernels that read it every step.

A UAV goes through the `Phase` values in order: TAKEOFF (climb above its pad to the route's
altitude), TRANSIT (along the leg's smoothed waypoints at that altitude), APPROACH (to the entry
point on the site's Fourier contour), INSPECT (follow the contour one full turn facing its
reference point, then record the stop's tasks), TRANSIT to the next stop and so on, back above
its pad, LAND, and DONE. Its run ends with an `ExitStatus`. Each transition appends what it
closes to the run's records: a `LegRecord` per take-off, transit, wait and landing, an
`InspectionEvent` per task performed.

`MissionState` holds the state of every UAV of a core in one place, a row per UAV: the discrete
state the transitions change (phase, leg, waypoint, hold, the marks a record starts from) and,
derived from it by the same methods after every change, the set-point inputs the numba kernels
read (goal, the contour's reference point and coefficients, ...). Between transitions only the
kernels run: `MissionState.setpoints` gives each UAV's target point M, yaw set-point and velocity
feed-forward and moves it on along its contour, and `MissionState.transitions_due` tells which
UAVs `MissionState.advance` would move on, by the same tests, so that Python runs only for them.
Whether a UAV may fly in to a site is decided with the other UAVs, in `sim.site_holds`.
"""

from __future__ import annotations

import enum
import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from uavmrta.costs.clearance import segment_clearance_ok
from uavmrta.costs.contour import FourierContour, signature_kernel
from uavmrta.mission.geo import GeoOrigin, enu_to_geodetic
from uavmrta.mission.model import Mission
from uavmrta.sim.flight_logs import InspectionEvent, LegRecord, round_time
from uavmrta.sim.params import SimulationParams
from uavmrta.sim.route import RobotRoute

FloatArray = NDArray[np.float64]


class ExitStatus(enum.Enum):
    """How a UAV's run ended; the value is the word the logs and summaries carry (``.value``).

    The batch simulator ends each UAV with one of the first three, or "lost" on a mission
    ``lose`` event (`uavmrta.sim.reallocation`); a fleet adds the last two (`uavmrta.fleet`),
    for a UAV process stopped from outside or one that died.
    """

    MISSION_COMPLETE = "mission complete"  # landed on its pad after its last stop
    BATTERY_DEPLETED = "battery depleted"  # the pack's energy ran out: motors off where it was
    TIMEOUT = "timeout"  # still flying at the time limit
    INTERRUPTED = "interrupted"  # its fleet process was told to stop (Ctrl-C, parent gone)
    LOST = "lost"  # its fleet process died without writing its logs; a ``lose`` event


class Phase(enum.IntEnum):
    """Where a UAV is in its mission."""

    TAKEOFF = 0
    TRANSIT = 1
    APPROACH = 2
    INSPECT = 3
    LAND = 4
    DONE = 5


# Plain ints for the per-step tests: comparing numpy's int64 with an IntEnum member goes
# through the enum's attribute lookup every time (measured: 7 % of a 20-UAV flight).
_DONE = int(Phase.DONE)
_AT_SITE = (int(Phase.APPROACH), int(Phase.INSPECT))


class MissionState:
    """The mission state of the N UAVs of one flight core, a row per UAV.

    The transitions are its methods, and each of them, after changing UAV i's discrete state,
    derives row i of the set-point inputs from it again (`_refresh`), so the two always agree.
    From outside, the flight core writes ``remote_sites``, the site holds ``hold_radius`` and a
    fleet a final ``status``; the kernels move ``beta`` and ``turned`` on along the contour.

    Attributes:
        mission, routes, params, origin: what the UAVs fly (``routes[i]`` is UAV i's route),
            with which tunables, from which ENU origin.
        contours: the flown contour of each site of the routes, by site index.
        clearance_m: the clearance from blocked cells of a re-shortcut transit, m.
        inspection_speed_m_s: each UAV's speed along a contour, its robot's
            `Robot.inspection_speed`, m/s, (N,).
        legs, events: what the transitions recorded, in order.
        remote_sites: sites that UAVs flown elsewhere hold: site index -> (`Phase`, robot index)
            (`Neighbours.sites`).
        phase: `Phase` of each UAV, (N,).
        leg: index of the leg flown, which is also the index of the stop at its end (or of the
            one approached or inspected), per UAV.
        waypoint: index of the TRANSIT waypoint flown to, per UAV.
        beta: bearing on the contour, rad, (N,).
        turned: angle turned since the inspection started, rad, (N,).
        holding: whether waiting outside a busy site, per UAV; ``hold`` the point held there
            (ENU m, (N, 3)), ``hold_t`` and ``hold_wh`` the time (s) and energy used (Wh) when
            the wait began.
        mark_t, mark_wh: time (s) and energy used (Wh) when the record under way began.
        status: how the UAV's run ended (None while it goes on); ``end_t`` when, s. A fleet may
            replace a status after `FlightCore.finish` (`ExitStatus.INTERRUPTED`).
        goal: the point flown to in TAKEOFF and TRANSIT (pad, waypoint or hold, at the route's
            altitude) and the pad in LAND, ENU m, (N, 3).
        ref: the contour's reference point (APPROACH, INSPECT; in TRANSIT that of the next
            stop, if any), ENU m, (N, 3).
        coefficients: that contour's Fourier coefficients, zero-padded to a common K, (N, K+1).
        last: whether the TRANSIT goal is the leg's last waypoint, (N,).
        has_stop: whether that last waypoint is a site to inspect (else the depot), (N,).
        hold_radius: in TRANSIT towards a site another UAV is inspecting, the distance from
            its reference point at which to stop and wait, m; 0 when the site is free, -1
            while already waiting, (N,); set by `sim.site_holds.update_holds`.
        segment_start: where the TRANSIT segment to ``goal`` starts (the previous waypoint, or
            the position a re-shortcut or a wait started from), ENU m, (N, 2).
        segment: that segment, east, north of its start and its end, when it keeps
            ``clearance_m`` from every blocked cell (`segment_clearance_ok`), else NaN, ENU m,
            (N, 4): the obstacle push is measured along it (`avoidance.repulsive_velocity`).
    """

    def __init__(
        self,
        mission: Mission,
        routes: list[RobotRoute],
        params: SimulationParams,
        origin: GeoOrigin,
        contours: dict[int, FourierContour],
        clearance_m: float,
    ) -> None:
        """Put every UAV at the start of its mission (TAKEOFF, first leg)."""
        n = self.n = len(routes)
        self.mission, self.routes, self.params, self.origin = mission, routes, params, origin
        self.contours, self.clearance_m = contours, clearance_m
        self.legs: list[LegRecord] = []
        self.events: list[InspectionEvent] = []
        self.remote_sites: dict[int, tuple[int, int]] = {}
        self.phase = np.full(n, int(Phase.TAKEOFF), dtype=np.int64)
        self.leg = [0] * n
        self.waypoint = [1] * n
        self.beta = np.zeros(n)
        self.turned = np.zeros(n)
        self.holding = [False] * n
        self.hold = np.zeros((n, 3))
        self.hold_t = [0.0] * n
        self.hold_wh = [0.0] * n
        self.mark_t = [0.0] * n
        self.mark_wh = [0.0] * n
        self.status: list[ExitStatus | None] = [None] * n
        self.end_t = [0.0] * n
        width = max((c.coefficients.size for c in contours.values()), default=1)
        self.goal = np.zeros((n, 3))
        self.ref = np.zeros((n, 3))
        self.coefficients = np.zeros((n, width), dtype=complex)
        self.last = np.zeros(n, dtype=bool)
        self.has_stop = np.zeros(n, dtype=bool)
        self.hold_radius = np.zeros(n)
        self.segment_start = np.zeros((n, 2))
        self.segment = np.full((n, 4), np.nan)
        self._segment_checked = np.full((n, 4), np.nan)  # the last row `_refresh_segment` tested
        self.inspection_speed_m_s = np.array(
            [mission.robots[r.robot].inspection_speed for r in routes], dtype=float
        )
        for i in range(n):
            self._refresh(i)

    def describe(self, i: int) -> tuple[str, int | None]:
        """Return UAV i's mission state in words and the site index it flies to or inspects.

        The words: ``takeoff``, ``transit``, ``wait`` (outside a busy site), ``approach``,
        ``inspect``, ``land``, ``done``; the site is None on the way home and before or after.
        """
        route, leg, phase = self.routes[i], self.leg[i], Phase(int(self.phase[i]))
        site = route.stops[leg][0] if leg < len(route.stops) else None
        if phase == Phase.TAKEOFF:
            return "takeoff", None
        if phase == Phase.TRANSIT:
            return ("wait" if self.holding[i] else "transit"), site
        if phase in (Phase.APPROACH, Phase.INSPECT):
            return phase.name.lower(), site
        return phase.name.lower(), None

    def site_busy(self, i: int, site_index: int) -> bool:
        """Return whether a UAV other than i approaches or inspects ``site_index`` right now
        (here, or flown elsewhere and heard: `remote_sites`)."""
        if site_index in self.remote_sites:
            return True
        return any(j != i for j in self.site_holders().get(site_index, ()))

    def site_holders(self) -> dict[int, list[int]]:
        """Return the UAVs here that approach or inspect each site: site index -> UAVs."""
        holders: dict[int, list[int]] = {}
        phase, leg, routes = self.phase.tolist(), self.leg, self.routes
        for j in range(self.n):
            if phase[j] in _AT_SITE:
                holders.setdefault(routes[j].stops[leg[j]][0], []).append(j)
        return holders

    @property
    def done(self) -> NDArray[np.bool_]:
        """Return which UAVs have ended their run (`Phase.DONE`), (N,)."""
        return self.phase == _DONE

    def transitions_due(
        self,
        position: FloatArray,
        landed: NDArray[np.bool_],
        due: NDArray[np.bool_],
        crowded: NDArray[np.bool_] | None = None,
    ) -> None:
        """Set ``due`` to which UAVs `advance` would move on at the measured ``position``;
        ``crowded`` (N,) tells which are inside another UAV's guarded sphere (None: none)."""
        p = self.params
        near = np.zeros(self.n, dtype=bool) if crowded is None else crowded
        _transition_due(
            self.phase, position, landed, self.goal, self.ref, self.coefficients, self.beta,
            self.turned, self.last, self.has_stop, self.hold_radius, near,
            p.altitude_tolerance_m, p.waypoint_acceptance_m, p.safety_distance_m,
            p.arrival_tolerance_m, due,
        )  # fmt: skip

    def setpoints(
        self,
        position: FloatArray,
        yaw: FloatArray,
        dt: float,
        target: FloatArray,
        yaw_setpoint: FloatArray,
        feed_forward: FloatArray,
    ) -> None:
        """Write each UAV's target point M (ENU m), yaw set-point (rad) and velocity
        feed-forward (m/s) for this step of ``dt`` s, moving the inspecting ones along their
        contour."""
        p = self.params
        _setpoints(
            self.phase, position, yaw, self.goal, self.ref, self.coefficients, self.beta,
            self.turned, p.descent_speed_m_s, self.inspection_speed_m_s, dt, target, yaw_setpoint,
            feed_forward,
        )  # fmt: skip

    def advance(
        self,
        i: int,
        position: FloatArray,
        landed: bool,
        t: float,
        energy_wh: float,
        crowded: bool = False,
    ) -> bool:
        """Move UAV i's mission on from its measured position; return if its phase changed.

        Args:
            i: the UAV.
            position: its measured (GPS) position, ENU m, (3,).
            landed: whether it is on the ground.
            t: the time, s.
            energy_wh: the energy it has used so far, Wh.
            crowded: whether it is inside another UAV's guarded sphere (D-bar), whose push
                can hold it off a waypoint (see `_pass_crowded_waypoint`).
        """
        changed = self._advance(i, position, landed, t, energy_wh, crowded)
        self._refresh(i)
        return changed

    def withdraw(self, i: int, hold_xy: FloatArray, t: float, energy_wh: float) -> None:
        """Send UAV i back from its approach to wait at ``hold_xy`` (ENU m, (2,)) at the route's
        altitude, from time ``t`` s and energy used ``energy_wh`` Wh on (`site_holds`)."""
        self.phase[i] = Phase.TRANSIT
        self.waypoint[i] = self.routes[i].legs[self.leg[i]].waypoints.shape[0] - 1
        self._start_hold(i, hold_xy, t, energy_wh)
        self._refresh(i)

    def release(self, i: int, t: float, energy_wh: float) -> None:
        """End UAV i's wait at time ``t`` s, energy used ``energy_wh`` Wh: the site is free.

        The wait is its own record, and is taken out of the transit leg it interrupted: the
        planner's cost prices moving, not waiting for a site to become free.
        """
        self.holding[i] = False
        route = self.routes[i]
        site = self.mission.sites[route.stops[self.leg[i]][0]].id
        spent_wh = energy_wh - self.hold_wh[i]
        self.legs.append(
            LegRecord(
                route.robot_id, site, site, 0.0, round_time(t - self.hold_t[i]), spent_wh, "wait"
            )
        )
        self.mark_t[i] += t - self.hold_t[i]
        self.mark_wh[i] += energy_wh - self.hold_wh[i]
        self._refresh(i)

    def end(self, i: int, status: ExitStatus, t: float) -> None:
        """End UAV i's run with ``status`` at time ``t`` s, its motors off (DONE)."""
        self.phase[i] = Phase.DONE
        self.status[i], self.end_t[i] = status, t
        self._refresh(i)

    def cut_short(self, i: int, status: ExitStatus, t: float) -> None:
        """End UAV i's run at ``t`` s with ``status`` (the time limit's "timeout", or
        "interrupted"), in whatever phase it is."""
        self.status[i], self.end_t[i] = status, t

    def resume_leg(self, i: int) -> int | None:
        """Return the index of UAV i's first leg a re-plan may replace, None when it may not
        be re-tasked (landing or done).

        Climbing: from its first leg. In transit: the leg it flies (it turns from where it is).
        Approaching or inspecting: the leg after this stop, whose tasks are not taken away.
        """
        phase = int(self.phase[i])
        if phase == Phase.TAKEOFF:
            return 0
        if phase == Phase.TRANSIT:
            return self.leg[i]
        if phase in _AT_SITE:
            return self.leg[i] + 1
        return None

    def replace_route(
        self, i: int, route: RobotRoute, position: FloatArray, t: float, energy_wh: float
    ) -> None:
        """Fly ``route`` from now on: UAV i's re-planned route (`sim.route.rerouted`), which
        keeps the legs before `resume_leg`. In transit it ends a wait (the record is kept) and
        turns onto the new leg from ``position`` (ENU m) at time ``t`` s, energy used
        ``energy_wh`` Wh; climbing or at a site it flies on as it was until that leg."""
        if self.phase[i] == Phase.TRANSIT and self.holding[i]:
            self.release(i, t, energy_wh)
        self.routes[i] = route
        if self.phase[i] == Phase.TRANSIT:
            self._start_leg(i, position)
        self._refresh(i)

    def add_contours(self, contours: dict[int, FourierContour]) -> None:
        """Add the contours of sites a re-plan sends UAVs to, widening the kernels' rows."""
        self.contours.update(contours)
        width = max(c.coefficients.size for c in self.contours.values())
        if width > self.coefficients.shape[1]:
            wider = np.zeros((self.n, width), dtype=complex)
            wider[:, : self.coefficients.shape[1]] = self.coefficients
            self.coefficients = wider

    def _advance(
        self, i: int, position: FloatArray, landed: bool, t: float, energy_wh: float, crowded: bool
    ) -> bool:
        mission, p = self.mission, self.params
        events = self.events
        route = self.routes[i]
        alt = route.altitude_m
        phase = self.phase[i]
        if phase == Phase.TAKEOFF:
            if abs(position[2] - alt) <= p.altitude_tolerance_m:
                depot = route.legs[0].origin
                self._record_leg(i, depot, depot, 0.0, t, energy_wh, "takeoff")
                self.mark_t[i], self.mark_wh[i] = t, energy_wh
                self._start_leg(i, position)
                return True
            return False
        if phase == Phase.TRANSIT:
            wps = route.legs[self.leg[i]].waypoints
            horizontal = float(np.hypot(*(wps[self.waypoint[i]] - position[:2])))
            last = self.waypoint[i] == wps.shape[0] - 1
            if not last:
                if horizontal <= p.waypoint_acceptance_m:
                    self.segment_start[i] = wps[self.waypoint[i]]
                    self.waypoint[i] += 1
                elif crowded and horizontal <= p.safety_distance_m:
                    self._pass_crowded_waypoint(i, position)
                return False
            if self.leg[i] < len(route.stops):
                site_index = route.stops[self.leg[i]][0]
                if self.site_busy(i, site_index):
                    if not self.holding[i]:  # wait here, out of the inspecting UAV's safety sphere
                        self._start_hold(i, position[:2], t, energy_wh)
                    return False
                contour = self.contours[site_index]
                ref = self.ref[i]  # the contour's reference point, set for this leg (`_refresh`)
                rel = position[:2] - ref[:2]
                beta = math.atan2(rel[1], rel[0])
                reach = float(contour.radius_at(beta)) + p.waypoint_acceptance_m
                if float(np.hypot(*rel)) <= reach or horizontal <= p.arrival_tolerance_m:
                    self.beta[i], self.phase[i] = beta, Phase.APPROACH
                    return True
                return False
            if horizontal <= p.arrival_tolerance_m:
                leg = route.legs[self.leg[i]]
                self._record_leg(i, leg.origin, leg.target, leg.planned_cost, t, energy_wh)
                self.mark_t[i], self.mark_wh[i] = t, energy_wh
                self.phase[i] = Phase.LAND
                return True
            return False
        if phase == Phase.APPROACH:
            contour = self.contours[route.stops[self.leg[i]][0]]
            centre = self.ref[i, :2] - np.asarray(contour.centroid_offset_xy)
            entry = contour.point_at(float(self.beta[i]), centre)
            if float(np.linalg.norm(entry - position[:2])) <= p.arrival_tolerance_m:
                leg = route.legs[self.leg[i]]
                self._record_leg(i, leg.origin, leg.target, leg.planned_cost, t, energy_wh)
                self.phase[i], self.turned[i] = Phase.INSPECT, 0.0
                self.mark_t[i], self.mark_wh[i] = t, energy_wh
                return True
            return False
        if phase == Phase.INSPECT:
            if self.turned[i] >= 2.0 * math.pi:
                site_index, tasks, measurements = route.stops[self.leg[i]]
                lat, lon, h = enu_to_geodetic(position[0], position[1], position[2], self.origin)
                for task, q in zip(tasks, measurements, strict=True):
                    events.append(
                        InspectionEvent(
                            robot=route.robot_id,
                            site=mission.sites[site_index].id,
                            measurement=q,
                            task=task,
                            t_s=round_time(t),
                            lat_deg=float(lat),
                            lon_deg=float(lon),
                            alt_m=float(h),
                            duration_s=round_time(t - self.mark_t[i]),
                            energy_wh=energy_wh - self.mark_wh[i],
                        )
                    )
                self.leg[i] += 1
                self._start_leg(i, position)
                self.mark_t[i], self.mark_wh[i] = t, energy_wh
                return True
            return False
        if phase == Phase.LAND and landed:
            depot = route.legs[self.leg[i]].target
            self._record_leg(i, depot, depot, 0.0, t, energy_wh, "landing")
            self.phase[i] = Phase.DONE
            self.status[i], self.end_t[i] = ExitStatus.MISSION_COMPLETE, t
            return True
        return False

    def _start_leg(self, i: int, position: FloatArray) -> None:
        # Re-shortcut from where the UAV actually is (a contour point, not the site centre the leg
        # was smoothed from): the farthest waypoint it sees with clearance, else back over the
        # leg's first point (the site centre, or the pad), whose segments were checked.
        j = self._farthest_visible(i, position, 1)
        self.waypoint[i] = 0 if j is None else j
        self.segment_start[i] = position[:2]
        self.phase[i] = Phase.TRANSIT

    def _pass_crowded_waypoint(self, i: int, position: FloatArray) -> None:
        # A waypoint before the leg's end is a via point: it only keeps the path clear of the
        # blocked cells. Another UAV's field can hold UAV i off it for minutes: two UAVs flying
        # to one via point at once (leaving pads beside a wall, all routes pass the depot's
        # centre) balance at D = 2 x 3.7 m, orbiting it, each outside the 3 m acceptance
        # (clearance-2, robots r2 and r3: 190 s). Inside a neighbour's sphere, within D-bar of
        # the via point, UAV i moves on as soon as it sees a later waypoint with the route's
        # clearance, the re-shortcut of `_start_leg`; with no neighbour near, the waypoint is
        # switched at the acceptance distance as `sim.predict` prices it.
        j = self._farthest_visible(i, position, self.waypoint[i] + 1)
        if j is not None:
            self.waypoint[i] = j
            self.segment_start[i] = position[:2]

    def _farthest_visible(self, i: int, position: FloatArray, first: int) -> int | None:
        # The last waypoint from ``first`` on of UAV i's leg that a segment from ``position``
        # reaches with the route's clearance from blocked cells (None: none does).
        wps = self.routes[i].legs[self.leg[i]].waypoints
        for j in range(wps.shape[0] - 1, first - 1, -1):
            if segment_clearance_ok(self.mission.grid, position[:2], wps[j], self.clearance_m):
                return j
        return None

    def _start_hold(self, i: int, hold_xy: FloatArray, t: float, energy_wh: float) -> None:
        self.holding[i] = True
        self.hold[i] = (hold_xy[0], hold_xy[1], self.routes[i].altitude_m)
        self.segment_start[i] = hold_xy[:2]  # the way on, once the site is free
        self.hold_t[i], self.hold_wh[i] = t, energy_wh

    def _record_leg(
        self,
        i: int,
        origin: int,
        target: int,
        cost: float,
        t: float,
        energy_wh: float,
        kind: str = "transit",
    ) -> None:
        # A record from the mark (the end of the previous one) to now.
        sites = self.mission.sites
        self.legs.append(
            LegRecord(
                robot=self.routes[i].robot_id,
                origin=sites[origin].id,
                target=sites[target].id,
                planned_cost=cost,
                flight_time_s=round_time(t - self.mark_t[i]),
                energy_wh=float(energy_wh - self.mark_wh[i]),
                kind=kind,
            )
        )

    def _refresh(self, i: int) -> None:
        # Derive UAV i's row of the kernels' set-point inputs from its discrete state.
        route, mission = self.routes[i], self.mission
        alt = route.altitude_m
        phase, leg = self.phase[i], self.leg[i]
        self.goal[i] = (*route.pad, alt)
        self.last[i] = self.has_stop[i] = False
        contour: FourierContour | None = None
        if phase == Phase.TRANSIT:
            wps = route.legs[leg].waypoints
            self.goal[i] = self.hold[i] if self.holding[i] else (*wps[self.waypoint[i]], alt)
            self.last[i] = self.waypoint[i] == wps.shape[0] - 1
            self.has_stop[i] = leg < len(route.stops)
            if self.has_stop[i]:
                site_index = route.stops[leg][0]
                contour = self.contours[site_index]
                centre = mission.grid.centre_m(mission.sites[site_index].cell)
                self.ref[i] = contour.reference_point(np.array([*centre, alt]))
        elif phase in (Phase.APPROACH, Phase.INSPECT):
            # ``ref`` stays the reference point set on the way in.
            contour = self.contours[route.stops[leg][0]]
        self.coefficients[i] = 0.0
        if contour is not None:
            self.coefficients[i, : contour.coefficients.size] = contour.coefficients
        self._refresh_segment(i, phase == Phase.TRANSIT and not self.holding[i])

    def _refresh_segment(self, i: int, transit: bool) -> None:
        # UAV i's verified-clear segment to its goal, or NaN. Checked only when it changes: a
        # crowded UAV is refreshed every step while it looks for a way past a via point.
        if not transit:
            self.segment[i] = self._segment_checked[i] = np.nan
            return
        row = np.array([*self.segment_start[i], *self.goal[i, :2]])
        if np.array_equal(row, self._segment_checked[i]):
            return
        ok = segment_clearance_ok(self.mission.grid, row[:2], row[2:], self.clearance_m)
        self._segment_checked[i] = row
        self.segment[i] = row if ok else np.nan


@njit(cache=True)
def _transition_due(
    phase: NDArray[np.int64],
    position: FloatArray,
    landed: NDArray[np.bool_],
    goal: FloatArray,
    ref: FloatArray,
    coefficients: NDArray[np.complex128],
    beta: FloatArray,
    turned: FloatArray,
    last: NDArray[np.bool_],
    has_stop: NDArray[np.bool_],
    hold_radius: FloatArray,
    crowded: NDArray[np.bool_],
    altitude_tolerance_m: float,
    waypoint_acceptance_m: float,
    crowd_reach_m: float,
    arrival_tolerance_m: float,
    due: NDArray[np.bool_],
) -> None:  # pragma: no cover - compiled
    # Which UAVs `MissionState.advance` would move on this step (its tests, on the arrays).
    for i in range(phase.size):
        x, y, z = position[i, 0], position[i, 1], position[i, 2]
        ph = phase[i]
        ok = False
        if ph == 0:  # TAKEOFF
            ok = abs(z - goal[i, 2]) <= altitude_tolerance_m
        elif ph == 1:  # TRANSIT
            horizontal = math.hypot(goal[i, 0] - x, goal[i, 1] - y)
            if not last[i]:  # reached, or maybe passable (`_pass_crowded_waypoint`)
                ok = horizontal <= waypoint_acceptance_m or (
                    crowded[i] and horizontal <= crowd_reach_m
                )
            elif has_stop[i] and hold_radius[i] < 0.0:
                ok = False  # waiting for the site: `site_holds.update_holds` releases it
            elif has_stop[i]:
                rx, ry = x - ref[i, 0], y - ref[i, 1]
                reach = signature_kernel(coefficients[i], math.atan2(ry, rx))
                reach = max(reach + waypoint_acceptance_m, hold_radius[i])
                ok = math.hypot(rx, ry) <= reach or horizontal <= arrival_tolerance_m
            else:
                ok = horizontal <= arrival_tolerance_m
        elif ph == 2:  # APPROACH
            d = signature_kernel(coefficients[i], beta[i])
            ex = ref[i, 0] + d * math.cos(beta[i])
            ey = ref[i, 1] + d * math.sin(beta[i])
            ok = math.hypot(ex - x, ey - y) <= arrival_tolerance_m
        elif ph == 3:  # INSPECT
            ok = turned[i] >= 2.0 * math.pi
        elif ph == 4:  # LAND
            ok = landed[i]
        due[i] = ok


@njit(cache=True)
def _setpoints(
    phase: NDArray[np.int64],
    position: FloatArray,
    yaw: FloatArray,
    goal: FloatArray,
    ref: FloatArray,
    coefficients: NDArray[np.complex128],
    beta: FloatArray,
    turned: FloatArray,
    descent_speed_m_s: float,
    inspection_speed_m_s: FloatArray,
    dt: float,
    target: FloatArray,
    yaw_setpoint: FloatArray,
    feed_forward: FloatArray,
) -> None:  # pragma: no cover - compiled
    # Each UAV's target point M (ENU m), yaw set-point (rad) and velocity feed-forward (m/s).
    for i in range(phase.size):
        ph = phase[i]
        x, y, z = position[i, 0], position[i, 1], position[i, 2]
        yaw_setpoint[i] = yaw[i]
        feed_forward[i, 0] = feed_forward[i, 1] = feed_forward[i, 2] = 0.0
        target[i, 0], target[i, 1], target[i, 2] = goal[i, 0], goal[i, 1], goal[i, 2]
        if ph == 1:  # TRANSIT: face the waypoint unless (nearly) on it
            if math.hypot(goal[i, 0] - x, goal[i, 1] - y) > 1.0:
                yaw_setpoint[i] = math.atan2(goal[i, 1] - y, goal[i, 0] - x)
        elif ph == 4:  # LAND: the target stays below the measured height (see the params)
            target[i, 2] = z - descent_speed_m_s
        elif ph == 2 or ph == 3:  # APPROACH / INSPECT, facing the contour's reference point
            yaw_setpoint[i] = math.atan2(ref[i, 1] - y, ref[i, 0] - x)
            b = beta[i]
            d = signature_kernel(coefficients[i], b)
            hx, hy = ref[i, 0] + d * math.cos(b), ref[i, 1] + d * math.sin(b)
            if ph == 3:
                # The contour point moves on at the inspection speed; its velocity is fed
                # forward so the position loop tracks the curve instead of lagging behind it.
                rate = inspection_speed_m_s[i] / max(d, 0.5)
                b += rate * dt
                beta[i] = b
                turned[i] += rate * dt
                d = signature_kernel(coefficients[i], b)
                ax, ay = ref[i, 0] + d * math.cos(b), ref[i, 1] + d * math.sin(b)
                feed_forward[i, 0], feed_forward[i, 1] = (ax - hx) / dt, (ay - hy) / dt
                hx, hy = ax, ay
            target[i, 0], target[i, 1], target[i, 2] = hx, hy, ref[i, 2]
        elif ph == 5:  # DONE: hold (motors are off)
            target[i, 0], target[i, 1], target[i, 2] = x, y, z
