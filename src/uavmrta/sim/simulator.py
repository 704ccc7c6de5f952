"""Batch simulation of a whole plan: every UAV flown together at a fixed step.

The plan file (with its embedded mission) gives each robot's route (`uavmrta.sim.route`). All
UAVs are stepped as numpy arrays through the existing components: the cascaded controller
(`sim.control`), the multirotor dynamics with wind and GPS (`sim.dynamics`), the repulsive field
(`sim.avoidance`, fed the GPS-measured positions, as on the real vehicles), the propulsion power
(`sim.power`) and the battery (`sim.battery`). A small state machine per UAV chooses the target
point: take-off above its pad, transit along the smoothed waypoints, inspection of each stop
(reach the site's Fourier contour, follow it one full turn facing the centre, record its tasks),
return, landing. A run ends for each UAV with a status in words.

Everything random comes from one ``numpy.random.Generator`` seeded by ``seed``: same plan, same
seed, same result.
"""

from __future__ import annotations

import enum
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from uavmrta.mission.geo import GeoOrigin, enu_to_geodetic
from uavmrta.mission.load import mission_from_document
from uavmrta.mission.model import Mission
from uavmrta.sim.airframe import STANDARD_GRAVITY_M_S2
from uavmrta.sim.avoidance import (
    repulsive_velocity,
)
from uavmrta.sim.battery import Battery, VoltageMonitor
from uavmrta.sim.control import CascadedController, ControllerGains
from uavmrta.sim.dynamics import AttitudeCommand, GustParams, MultirotorDynamics
from uavmrta.sim.flight_logs import (
    InspectionEvent,
    LegRecord,
    Sample,
    SimulationResult,
    round_time,
    timeseries_from_samples,
)
from uavmrta.sim.params import SimulationParams
from uavmrta.sim.power import ZENG2019_TABLE1, RotaryWingPower
from uavmrta.sim.route import (
    DEFAULT_CLEARANCE_FRACTION,
    RobotRoute,
    inspection_contour,
    robot_routes,
    segment_clearance_ok,
)
from uavmrta.sim.shapes import FourierContour, signature_kernel

FloatArray = NDArray[np.float64]

logger = logging.getLogger(__name__)


class ExitStatus(enum.Enum):
    """How a UAV's run ended; the value is the word the logs and summaries carry (``.value``).

    The batch simulator ends each UAV with one of the first three; a fleet adds the last two
    (`uavmrta.fleet`), for a UAV process stopped from outside or one that died.
    """

    MISSION_COMPLETE = "mission complete"  # landed on its pad after its last stop
    BATTERY_DEPLETED = "battery depleted"  # the pack's energy ran out: motors off where it was
    TIMEOUT = "timeout"  # still flying at the time limit
    INTERRUPTED = "interrupted"  # its fleet process was told to stop (Ctrl-C, parent gone)
    LOST = "lost"  # its fleet process died without writing its logs


class Phase(enum.IntEnum):
    """Where a UAV is in its mission."""

    TAKEOFF = 0
    TRANSIT = 1
    APPROACH = 2
    INSPECT = 3
    LAND = 4
    DONE = 5


@dataclass
class _World:
    """What the state machine reads and appends to, shared by all UAVs of a run."""

    mission: Mission
    params: SimulationParams
    origin: GeoOrigin
    clearance_m: float
    contours: dict[int, FourierContour]
    legs: list[LegRecord]
    events: list[InspectionEvent]
    uavs: list[_Uav] = field(default_factory=list)
    #: Sites that UAVs flown elsewhere approach or inspect: site index -> (phase, robot index).
    remote_sites: dict[int, tuple[int, int]] = field(default_factory=dict)


@dataclass
class _Uav:
    """Mutable mission state of one UAV (the per-UAV part of the state machine)."""

    route: RobotRoute
    phase: Phase = Phase.TAKEOFF
    leg: int = 0
    waypoint: int = 1
    beta: float = 0.0
    turned: float = 0.0
    contour: FourierContour | None = None
    centre: FloatArray = field(default_factory=lambda: np.zeros(3))
    mark_t: float = 0.0
    mark_wh: float = 0.0
    status: ExitStatus | None = None
    end_t: float = 0.0
    holding: bool = False
    hold: FloatArray = field(default_factory=lambda: np.zeros(3))
    hold_t: float = 0.0
    hold_wh: float = 0.0


@dataclass
class _Guidance:
    """The state machine's per-UAV set-point inputs as arrays, for the compiled per-step kernels.

    `_sync` writes row i from UAV i's `_Uav` after each of its transitions; between them the
    kernels read these and advance ``beta`` and ``turned`` along the contour.

    Attributes:
        phase: `Phase` of each UAV, (N,).
        goal: the point flown to in TAKEOFF and TRANSIT (pad or waypoint, at the route's
            altitude) and the pad in LAND, ENU m, (N, 3).
        ref: the contour's reference point (APPROACH, INSPECT; in TRANSIT that of the next
            stop, if any), ENU m, (N, 3).
        coefficients: that contour's Fourier coefficients, zero-padded to a common K, (N, K+1).
        beta: bearing on the contour, rad, (N,).
        turned: angle turned since the inspection started, rad, (N,).
        last: whether the TRANSIT goal is the leg's last waypoint, (N,).
        has_stop: whether that last waypoint is a site to inspect (else the depot), (N,).
        hold_radius: in TRANSIT towards a site another UAV is inspecting, the distance from
            its reference point at which to stop and wait, m; 0 when the site is free, -1
            while already waiting, (N,).
    """

    phase: NDArray[np.int64]
    goal: FloatArray
    ref: FloatArray
    coefficients: NDArray[np.complex128]
    beta: FloatArray
    turned: FloatArray
    last: NDArray[np.bool_]
    has_stop: NDArray[np.bool_]
    hold_radius: FloatArray


@dataclass(frozen=True)
class Neighbours:
    """Other UAVs as heard over a mesh, for a `FlightCore` that does not fly them; arrays (M,).

    Attributes:
        lat_deg, lon_deg, alt_m: their last GPS fixes, degrees and m above the ellipsoid.
        position_enu: the same fixes in the core's ENU frame, m, (M, 3).
        active: which of them take part in avoidance (airborne, heard recently).
        sites: site index -> (`Phase`, robot index) of a neighbour that holds it: approaching
            or inspecting it, or (`Phase.TRANSIT`) still inside its zone on the way out.
    """

    lat_deg: FloatArray
    lon_deg: FloatArray
    alt_m: FloatArray
    position_enu: FloatArray
    active: NDArray[np.bool_]
    sites: Mapping[int, tuple[int, int]] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.lat_deg.size)

    @classmethod
    def none(cls) -> Neighbours:
        """Return an empty set (nobody heard)."""
        z = np.zeros(0)
        return cls(z, z, z, np.zeros((0, 3)), np.zeros(0, dtype=bool), {})


class FlightCore:
    """The flight of a set of UAVs, one fixed step at a time: the batch simulator's engine.

    `simulate_plan` flies every UAV of a plan in one core; a fleet process flies one UAV in its
    own core and passes the others as `Neighbours` heard over the network. Either way the same
    controller, dynamics, avoidance, power, battery and state machine run.

    Attributes:
        routes: the routes flown here, one per UAV.
        dt: step, s; ``step_count`` steps were taken, so the time is ``step_count * dt`` s.
        dynamics, battery, monitor: the components (state of the N UAVs).
        uavs: each UAV's mission state; ``legs`` and ``events`` what they recorded.
    """

    def __init__(
        self,
        mission: Mission,
        routes: list[RobotRoute],
        *,
        rng: np.random.Generator,
        dt: float = 0.02,
        wind: GustParams | None = None,
        params: SimulationParams | None = None,
        gps_shared_rng: np.random.Generator | None = None,
    ) -> None:
        """Create the UAVs at rest on their pads.

        Args:
            mission: the plan's mission.
            routes: the routes to fly (`robot_routes` of the plan, or a subset of them).
            rng: the one generator of every random draw (gusts, GPS noise, voltage noise).
            dt: integration and control step, s.
            wind: steady wind and gusts (None: calm air).
            params: the simulator's tunables.
            gps_shared_rng: the generator of the GPS bias common to every UAV of the mission
                (None: ``rng``); cores that fly parts of one fleet share its seed.
        """
        if dt <= 0.0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        p = params if params is not None else SimulationParams()
        self.mission, self.routes, self.params, self.dt = mission, routes, p, dt
        grid = mission.grid
        self.origin = GeoOrigin(
            mission.georef.latitude, mission.georef.longitude, mission.georef.altitude
        )
        n = self.n = len(routes)
        self.uavs = [_Uav(r) for r in routes]
        start = np.array([[*r.pad, 0.0] for r in routes]).reshape(n, 3)
        first_yaw = [_bearing(r.legs[0].waypoints[0], r.legs[0].waypoints[-1]) for r in routes]
        self.dynamics = MultirotorDynamics(
            start,
            rng,
            p.airframe,
            initial_yaw_rad=first_yaw,
            wind=wind,
            gps=p.gps,
            gps_shared_rng=gps_shared_rng,
        )
        # One controller per cruise speed: the gains' V-bar is the robot's speed.
        groups: dict[float, list[int]] = {}
        for i, r in enumerate(routes):
            groups.setdefault(mission.robots[r.robot].speed, []).append(i)
        self._controllers = [
            (np.array(idx), CascadedController(len(idx), _with_speed(p.gains, speed)))
            for speed, idx in groups.items()
        ]
        self._power_model = RotaryWingPower(ZENG2019_TABLE1.scaled_to_mass(p.airframe.mass_kg))
        self.battery = Battery(n, p.airframe.battery_capacity_wh)
        # Its own stream, so that adding the monitor leaves the flight's random draws unchanged.
        self.monitor = VoltageMonitor(n, rng.spawn(1)[0])
        self._obstacles = np.array(
            [[o.east, o.north, o.radius] for o in mission.obstacle_circles]
        ).reshape(-1, 3)
        self._sample_every = max(1, round(1.0 / (p.sample_rate_hz * dt)))
        self.samples: list[Sample] = []
        self.legs: list[LegRecord] = []
        self.events: list[InspectionEvent] = []
        self.min_separation_m = math.inf
        self.incursion_steps = np.zeros(n, dtype=np.int64)
        clear = (
            p.clearance_m
            if p.clearance_m is not None
            else DEFAULT_CLEARANCE_FRACTION * grid.cell_size
        )
        contours: dict[int, FourierContour] = {}
        self.contour_scale: dict[str, float] = {}
        for r in routes:
            for site_index, _, _ in r.stops:
                if site_index not in contours:
                    site = mission.sites[site_index]
                    contours[site_index], scale = inspection_contour(
                        grid, site, p.contour_clearance_m
                    )
                    if scale < 1.0:
                        self.contour_scale[site.id] = scale
                        logger.info(
                            "site %s: contour shrunk to %.0f %% to clear obstacles",
                            site.id,
                            100 * scale,
                        )
        self._world = _World(mission, p, self.origin, clear, contours, self.legs, self.events)
        self._world.uavs = self.uavs
        width = max((c.coefficients.size for c in contours.values()), default=1)
        self._guide = _Guidance(
            phase=np.zeros(n, dtype=np.int64),
            goal=np.zeros((n, 3)),
            ref=np.zeros((n, 3)),
            coefficients=np.zeros((n, width), dtype=complex),
            beta=np.zeros(n),
            turned=np.zeros(n),
            last=np.zeros(n, dtype=bool),
            has_stop=np.zeros(n, dtype=bool),
            hold_radius=np.zeros(n),
        )
        for i, u in enumerate(self.uavs):
            _sync(self._guide, i, u, self._world)
        self._blocked = np.ascontiguousarray(grid.blocked, dtype=bool)
        self._flags = np.zeros(n, dtype=bool)
        self._target, self._yaw_sp, self._ff = np.zeros((n, 3)), np.zeros(n), np.zeros((n, 3))
        self.step_count = 0
        self._record_sample()

    @property
    def t_s(self) -> float:
        """Return the simulated time, s (from the step count: a running sum of 0.02 s drifts)."""
        return self.step_count * self.dt

    @property
    def phase(self) -> NDArray[np.int64]:
        """Return each UAV's `Phase`, (N,)."""
        return self._guide.phase

    @property
    def all_done(self) -> bool:
        """Return whether every UAV has ended its run (landed, depleted or timed out)."""
        return bool((self._guide.phase == Phase.DONE).all())

    @property
    def reported_battery_percent(self) -> FloatArray:
        """Return the battery % each UAV's flight controller reported at the last sample, (N,)."""
        return self.samples[-1].reported

    def mission_state(self, i: int) -> tuple[str, int | None]:
        """Return UAV i's mission state in words and the site index it flies to or inspects.

        The words: ``takeoff``, ``transit``, ``wait`` (outside a busy site), ``approach``,
        ``inspect``, ``land``, ``done``; the site is None on the way home and before or after.
        """
        u = self.uavs[i]
        site = u.route.stops[u.leg][0] if u.leg < len(u.route.stops) else None
        if u.phase == Phase.TAKEOFF:
            return "takeoff", None
        if u.phase == Phase.TRANSIT:
            return ("wait" if u.holding else "transit"), site
        if u.phase in (Phase.APPROACH, Phase.INSPECT):
            return u.phase.name.lower(), site
        return u.phase.name.lower(), None

    def step(self, neighbours: Neighbours | None = None) -> None:
        """Advance every UAV by one step of ``dt`` s.

        Args:
            neighbours: UAVs flown elsewhere (None: nobody else). They push these UAVs away by
                the same field as the UAVs flown here push each other, and a site one of them
                approaches or inspects is busy (see `_update_holds`).
        """
        p, dyn, guide, world, dt, n = (
            self.params, self.dynamics, self._guide, self._world, self.dt, self.n
        )  # fmt: skip
        origin, battery = self.origin, self.battery
        controllers, flags = self._controllers, self._flags
        target, yaw_sp, feed_forward = self._target, self._yaw_sp, self._ff
        g = STANDARD_GRAVITY_M_S2
        t = self.t_s
        off = guide.phase == Phase.DONE
        mp, mv = dyn.measured_position, dyn.measured_velocity
        yaw = dyn.attitude[:, 2].copy()
        if neighbours is not None and neighbours.sites != world.remote_sites:
            world.remote_sites = dict(neighbours.sites)
            _yield_sites(guide, world, mp, t, battery.energy_used_wh)
            _update_holds(guide, world, t, battery.energy_used_wh)
        _transition_due(
            guide.phase, mp, dyn.landed, guide.goal, guide.ref, guide.coefficients, guide.beta,
            guide.turned, guide.last, guide.has_stop, guide.hold_radius, p.altitude_tolerance_m,
            p.waypoint_acceptance_m, p.arrival_tolerance_m, flags,
        )  # fmt: skip
        if flags.any():
            energy_wh = battery.energy_used_wh
            for i in np.flatnonzero(flags).tolist():
                u = self.uavs[i]
                u.beta, u.turned = float(guide.beta[i]), float(guide.turned[i])
                if _advance(u, mp[i], bool(dyn.landed[i]), t, float(energy_wh[i]), world):
                    for idx, ctrl in controllers:
                        ctrl.reset(idx == i)
                _sync(guide, i, u, world)
            _update_holds(guide, world, t, energy_wh)
            off = guide.phase == Phase.DONE
        _setpoints(
            guide.phase, mp, yaw, guide.goal, guide.ref, guide.coefficients, guide.beta,
            guide.turned, p.descent_speed_m_s, p.inspection_speed_m_s, dt, target, yaw_sp,
            feed_forward,
        )  # fmt: skip
        active = ~(dyn.landed | off)
        offset = feed_forward
        obstacles = self._obstacles
        if neighbours is not None and neighbours.active.any():
            # The fixes heard join this core's own in one field. `repulsive_velocity` turns
            # each ENU position back into its fix for eq. 15 (the round trip is < 1 mm), which
            # keeps the compiled kernel: `repulsive_velocity_geodetic` is the same field in numpy.
            both = np.concatenate([mp, neighbours.position_enu])
            both_active = np.concatenate([active, neighbours.active])
            if obstacles.size or _any_pair_within(both, both_active, 1.1 * p.safety_distance_m):
                push = repulsive_velocity(
                    both, origin, p.safety_distance_m, p.repulsive_speed_m_s, obstacles,
                    both_active,
                )  # fmt: skip
                offset = offset + push[:n]
        elif obstacles.size or _any_pair_within(mp, active, 1.1 * p.safety_distance_m):
            # The field is zero unless some pair is inside D-bar; the 10 % margin covers the
            # haversine-vs-ENU difference (< 0.5 %), so skipping the geodetic conversion is exact.
            offset = offset + repulsive_velocity(
                mp, origin, p.safety_distance_m, p.repulsive_speed_m_s, obstacles, active
            )
        if len(controllers) == 1:
            out = controllers[0][1].update(
                mp, mv, yaw, target, dt, yaw_setpoint_rad=yaw_sp, velocity_offset=offset
            )
            roll, pitch = out.command.roll_rad, out.command.pitch_rad
            yaw_cmd, az = out.command.yaw_rad, out.command.vertical_accel_m_s2
        else:
            roll, pitch, yaw_cmd, az = np.zeros(n), np.zeros(n), yaw.copy(), np.full(n, -g)
            for idx, ctrl in controllers:
                out = ctrl.update(
                    mp[idx],
                    mv[idx],
                    yaw[idx],
                    target[idx],
                    dt,
                    yaw_setpoint_rad=yaw_sp[idx],
                    velocity_offset=offset[idx],
                )
                roll[idx] = out.command.roll_rad
                pitch[idx] = out.command.pitch_rad
                yaw_cmd[idx] = out.command.yaw_rad
                az[idx] = out.command.vertical_accel_m_s2
        if off.any():
            roll[off] = 0.0
            pitch[off] = 0.0
            az[off] = -g  # motors off
        state = dyn.update(AttitudeCommand(roll, pitch, yaw_cmd, az), dt)
        motors_off = state.landed | off
        power = self._power_model.update(
            state.velocity - state.wind, state.specific_thrust, motors_off
        )
        battery.update(power, dt)
        self.step_count += 1

        pos = state.position
        if n > 1:
            self.min_separation_m = min(self.min_separation_m, _min_separation(pos, state.landed))
        _count_blocked(pos, self._blocked, self.mission.grid.cell_size, self.incursion_steps)
        depleted = battery.depleted
        if depleted.any():
            for k in np.flatnonzero(depleted).tolist():
                u = self.uavs[k]
                if u.phase != Phase.DONE:
                    u.phase, u.status, u.end_t = Phase.DONE, ExitStatus.BATTERY_DEPLETED, self.t_s
                    guide.phase[k] = Phase.DONE
                    logger.warning("%s: battery depleted at t = %.1f s", u.route.robot_id, u.end_t)
        if self.step_count % self._sample_every == 0:
            self._record_sample()

    def finish(self) -> None:
        """End the run now: a last sample, and "timeout" for every UAV still flying."""
        end_t = self.t_s
        if self.samples[-1].t_s != end_t:
            self._record_sample()
        for u in self.uavs:
            if u.phase != Phase.DONE:
                u.status, u.end_t = ExitStatus.TIMEOUT, end_t
                logger.warning("%s: timeout at t = %.1f s", u.route.robot_id, end_t)

    def result(self, document: Mapping[str, Any], seed: int | None) -> SimulationResult:
        """Return the run as a `SimulationResult` (call `finish` first)."""
        routes, uavs, events, battery = self.routes, self.uavs, self.events, self.battery
        timeseries = timeseries_from_samples(self.samples, routes, self.origin)
        tasks_planned = sum(len(s[1]) for r in routes for s in r.stops)
        energy = battery.energy_used_wh
        min_sep = self.min_separation_m
        summary: dict[str, Any] = {
            "plan": document.get("name"),
            "objective": document.get("objective"),
            "seed": seed,
            "dt_s": self.dt,
            "simulated_time_s": round_time(self.t_s),
            "tasks_planned": tasks_planned,
            "tasks_performed": len(events),
            "min_separation_m": min_sep if math.isfinite(min_sep) else None,
            "obstacle_incursion_steps": int(self.incursion_steps.sum()),
            "contour_scale": self.contour_scale,
            "robots": {
                u.route.robot_id: {
                    "status": u.status.value if u.status is not None else "",
                    "energy_wh": float(energy[i]),
                    "flight_time_s": round_time(u.end_t),
                    "planned_cost": float(sum(leg.planned_cost for leg in u.route.legs)),
                    "battery_percent": float(battery.soc_percent[i]),
                    "tasks_performed": sum(e.robot == u.route.robot_id for e in events),
                }
                for i, u in enumerate(uavs)
            },
        }
        return SimulationResult(timeseries, self.legs, events, summary, routes)

    def _record_sample(self) -> None:
        # The voltage monitor runs at the sample rate on the mean power since the last sample:
        # its time constants (tens of seconds) need no 50 Hz step.
        dyn, battery, samples = self.dynamics, self.battery, self.samples
        energy = battery.energy_used_wh.copy()
        t = self.t_s
        interval = t - samples[-1].t_s if samples else 0.0
        if interval > 0:
            mean_power = (energy - samples[-1].energy_wh) * 3600.0 / interval
            reported = self.monitor.update(mean_power, battery.soc_percent, interval)
        else:
            reported = battery.soc_percent.copy()
        samples.append(
            Sample(
                t,
                dyn.position.copy(),
                np.linalg.norm(dyn.velocity, axis=1),
                dyn.attitude.copy(),
                battery.soc_percent.copy(),
                energy,
                reported,
                self.monitor.voltage_v.copy(),
            )
        )


def simulate_plan(
    document: Mapping[str, Any],
    *,
    seed: int = 0,
    dt: float = 0.02,
    wind: GustParams | None = None,
    max_time_s: float | None = None,
    params: SimulationParams | None = None,
) -> SimulationResult:
    """Return the simulation of every UAV of a plan, flown together at a fixed step.

    Args:
        document: a plan file document with its ``mission`` embedded and cell paths on legs.
        seed: seed of the one random generator (gusts, GPS noise).
        dt: integration and control step, s.
        wind: steady wind and gusts (None: calm air).
        max_time_s: simulated time after which UAVs still flying end with "timeout", s; None
            for three times the longest route's estimated duration plus two minutes.
        params: the simulator's tunables.
    """
    if dt <= 0.0:
        raise ValueError(f"dt must be > 0 s, got {dt}")
    p = params if params is not None else SimulationParams()
    mission, routes = plan_routes(document, p)
    if max_time_s is None:
        max_time_s = default_max_time_s(routes, mission, p)
    core = FlightCore(mission, routes, rng=np.random.default_rng(seed), dt=dt, wind=wind, params=p)
    while not core.all_done and core.t_s < max_time_s - 1e-9:
        core.step()
    core.finish()
    return core.result(document, seed)


def plan_routes(
    document: Mapping[str, Any], params: SimulationParams | None = None
) -> tuple[Mission, list[RobotRoute]]:
    """Return a plan document's mission and the route of each of its flying robots."""
    p = params if params is not None else SimulationParams()
    if "mission" not in document:
        raise ValueError("the plan does not embed its mission; plan it from a mission file")
    mission = mission_from_document(document["mission"])
    routes = robot_routes(
        document, mission, safety_distance_m=p.safety_distance_m, clearance_m=p.clearance_m
    )
    return mission, routes


def default_max_time_s(
    routes: list[RobotRoute], mission: Mission, params: SimulationParams
) -> float:
    """Return the default time limit, s: three times the longest route's estimate plus 2 min."""
    longest = max((_estimated_duration(r, mission, params) for r in routes), default=0.0)
    return 3.0 * longest + 120.0


def _advance(
    u: _Uav, position: FloatArray, landed: bool, t: float, energy_wh: float, world: _World
) -> bool:
    """Move one UAV's state machine on from its measured position; return if the phase changed."""
    mission, p, clearance_m = world.mission, world.params, world.clearance_m
    legs, events = world.legs, world.events
    route = u.route
    alt = route.altitude_m
    if u.phase == Phase.TAKEOFF:
        if abs(position[2] - alt) <= p.altitude_tolerance_m:
            depot = route.legs[0].origin
            legs.append(_leg_record(u, depot, depot, 0.0, t, energy_wh, mission, "takeoff"))
            u.mark_t, u.mark_wh = t, energy_wh
            _start_leg(u, position, mission.grid, clearance_m)
            return True
        return False
    if u.phase == Phase.TRANSIT:
        wps = route.legs[u.leg].waypoints
        horizontal = float(np.hypot(*(wps[u.waypoint] - position[:2])))
        last = u.waypoint == wps.shape[0] - 1
        if not last:
            if horizontal <= p.waypoint_acceptance_m:
                u.waypoint += 1
            return False
        if u.leg < len(route.stops):
            if _site_busy(world, u, route.stops[u.leg][0]):
                if not u.holding:  # wait here, out of the inspecting UAV's safety sphere
                    u.holding, u.hold = True, np.array([position[0], position[1], alt])
                    u.hold_t, u.hold_wh = t, energy_wh
                return False
            site = mission.sites[route.stops[u.leg][0]]
            contour = world.contours[route.stops[u.leg][0]]
            ref = contour.reference_point(np.array([*mission.grid.centre_m(site.cell), alt]))
            rel = position[:2] - ref[:2]
            beta = math.atan2(rel[1], rel[0])
            reach = float(contour.radius_at(beta)) + p.waypoint_acceptance_m
            if float(np.hypot(*rel)) <= reach or horizontal <= p.arrival_tolerance_m:
                u.contour, u.centre, u.beta, u.phase = contour, ref, beta, Phase.APPROACH
                return True
            return False
        if horizontal <= p.arrival_tolerance_m:
            leg = route.legs[u.leg]
            legs.append(
                _leg_record(u, leg.origin, leg.target, leg.planned_cost, t, energy_wh, mission)
            )
            u.mark_t, u.mark_wh = t, energy_wh
            u.phase = Phase.LAND
            return True
        return False
    if u.phase == Phase.APPROACH:
        assert u.contour is not None
        entry = u.contour.point_at(u.beta, u.centre[:2] - np.asarray(u.contour.centroid_offset_xy))
        if float(np.linalg.norm(entry - position[:2])) <= p.arrival_tolerance_m:
            leg = route.legs[u.leg]
            legs.append(
                _leg_record(u, leg.origin, leg.target, leg.planned_cost, t, energy_wh, mission)
            )
            u.phase, u.turned, u.mark_t, u.mark_wh = Phase.INSPECT, 0.0, t, energy_wh
            return True
        return False
    if u.phase == Phase.INSPECT:
        if u.turned >= 2.0 * math.pi:
            site_index, tasks, measurements = route.stops[u.leg]
            lat, lon, h = enu_to_geodetic(position[0], position[1], position[2], world.origin)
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
                        duration_s=round_time(t - u.mark_t),
                        energy_wh=energy_wh - u.mark_wh,
                    )
                )
            u.leg += 1
            _start_leg(u, position, mission.grid, clearance_m)
            u.mark_t, u.mark_wh = t, energy_wh
            return True
        return False
    if u.phase == Phase.LAND and landed:
        depot = route.legs[u.leg].target
        legs.append(_leg_record(u, depot, depot, 0.0, t, energy_wh, mission, "landing"))
        u.phase, u.status, u.end_t = Phase.DONE, ExitStatus.MISSION_COMPLETE, t
        return True
    return False


def _start_leg(u: _Uav, position: FloatArray, grid: Any, clearance_m: float) -> None:
    # Re-shortcut from where the UAV actually is (a contour point, not the site centre the leg
    # was smoothed from): the farthest waypoint it sees with clearance, else the next one.
    wps = u.route.legs[u.leg].waypoints
    u.waypoint = 1
    for j in range(wps.shape[0] - 1, 1, -1):
        if segment_clearance_ok(grid, position[:2], wps[j], clearance_m):
            u.waypoint = j
            break
    u.phase = Phase.TRANSIT


def _leg_record(
    u: _Uav,
    origin: int,
    target: int,
    cost: float,
    t: float,
    energy_wh: float,
    mission: Mission,
    kind: str = "transit",
) -> LegRecord:
    record = LegRecord(
        robot=u.route.robot_id,
        origin=mission.sites[origin].id,
        target=mission.sites[target].id,
        planned_cost=cost,
        flight_time_s=round_time(t - u.mark_t),
        energy_wh=float(energy_wh - u.mark_wh),
        kind=kind,
    )
    return record


def _bearing(a: FloatArray, b: FloatArray) -> float:
    d = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
    return math.atan2(d[1], d[0]) if np.hypot(*d) > 1e-9 else 0.0


def _with_speed(gains: ControllerGains, speed: float) -> ControllerGains:
    from dataclasses import replace

    return replace(gains, max_speed_xy_m_s=speed)


def _sync(guide: _Guidance, i: int, u: _Uav, world: _World) -> None:
    """Write UAV i's row of the guidance arrays from its state machine."""
    route, mission = u.route, world.mission
    alt = route.altitude_m
    guide.phase[i] = int(u.phase)
    guide.goal[i] = (*route.pad, alt)
    guide.beta[i], guide.turned[i] = u.beta, u.turned
    guide.last[i] = guide.has_stop[i] = False
    contour: FourierContour | None = None
    if u.phase == Phase.TRANSIT:
        wps = route.legs[u.leg].waypoints
        guide.goal[i] = u.hold if u.holding else (*wps[u.waypoint], alt)
        guide.last[i] = u.waypoint == wps.shape[0] - 1
        guide.has_stop[i] = u.leg < len(route.stops)
        if guide.has_stop[i]:
            site_index = route.stops[u.leg][0]
            contour = world.contours[site_index]
            centre = mission.grid.centre_m(mission.sites[site_index].cell)
            guide.ref[i] = contour.reference_point(np.array([*centre, alt]))
    elif u.phase in (Phase.APPROACH, Phase.INSPECT):
        contour = u.contour
        guide.ref[i] = u.centre
    guide.coefficients[i] = 0.0
    if contour is not None:
        guide.coefficients[i, : contour.coefficients.size] = contour.coefficients


def _site_busy(world: _World, u: _Uav, site_index: int) -> bool:
    """Return whether another UAV is approaching or inspecting ``site_index`` right now."""
    return site_index in world.remote_sites or any(
        v is not u
        and v.phase in (Phase.APPROACH, Phase.INSPECT)
        and v.route.stops[v.leg][0] == site_index
        for v in world.uavs
    )


def _yield_sites(
    guide: _Guidance, world: _World, position: FloatArray, t: float, energy_wh: FloatArray
) -> None:
    """Send back to wait each UAV approaching a site that a UAV flown elsewhere has claimed first.

    Two processes hear of each other's claim a packet period late, so both may start the
    approach; the one inspecting already, or else the lower robot index, keeps the site. The
    other holds on the bearing it came from, outside the keeper's safety sphere (as if it had
    found the site busy on arrival). An approach records nothing, so undoing it loses nothing.
    """
    safety = world.params.safety_distance_m
    for i, u in enumerate(world.uavs):
        if u.phase != Phase.APPROACH:
            continue
        site_index = u.route.stops[u.leg][0]
        claim = world.remote_sites.get(site_index)
        if claim is None:
            continue
        phase, robot = claim
        if phase not in (Phase.APPROACH, Phase.INSPECT):
            continue  # held by one on its way out: the approach already under way goes on
        if phase != Phase.INSPECT and robot > u.route.robot:
            continue
        assert u.contour is not None
        radius = float(np.max(u.contour.radius_at(np.linspace(0.0, 2.0 * math.pi, 72))))
        rel = position[i, :2] - u.centre[:2]
        norm = float(np.hypot(*rel))
        away = rel / norm if norm > 1e-9 else np.array([1.0, 0.0])
        hold_xy = u.centre[:2] + away * (radius + safety + 1.0)
        u.phase, u.waypoint = Phase.TRANSIT, u.route.legs[u.leg].waypoints.shape[0] - 1
        u.holding, u.hold = True, np.array([hold_xy[0], hold_xy[1], u.route.altitude_m])
        u.hold_t, u.hold_wh = t, float(energy_wh[i])
        _sync(guide, i, u, world)
        logger.info("%s: yields site %d to robot %d", u.route.robot_id, site_index, robot)


def _update_holds(guide: _Guidance, world: _World, t: float, energy_wh: FloatArray) -> None:
    """Set each UAV's hold radius from which sites are busy, and release the UAVs that wait for
    a site that has become free (called after any transition, so never per step).

    Two UAVs circling one site's contour together would come closer than any safety distance
    (the contour is a few metres across), so the later one waits outside the safety sphere of
    the one inspecting: the paper's field alone cannot keep them apart there.
    """
    safety = world.params.safety_distance_m
    for i, u in enumerate(world.uavs):
        guide.hold_radius[i] = 0.0
        if u.phase != Phase.TRANSIT or u.leg >= len(u.route.stops):
            continue
        site_index = u.route.stops[u.leg][0]
        busy = _site_busy(world, u, site_index)
        if u.holding and not busy:
            # The wait is its own record, and is taken out of the transit leg it interrupted:
            # the planner's cost prices moving, not waiting for a site to become free.
            u.holding = False
            site = world.mission.sites[site_index].id
            spent_wh = float(energy_wh[i]) - u.hold_wh
            world.legs.append(
                LegRecord(
                    u.route.robot_id, site, site, 0.0, round_time(t - u.hold_t), spent_wh, "wait"
                )
            )
            u.mark_t += t - u.hold_t
            u.mark_wh += float(energy_wh[i]) - u.hold_wh
            _sync(guide, i, u, world)
        elif busy:
            contour = world.contours[site_index]
            radius = float(np.max(contour.radius_at(np.linspace(0.0, 2.0 * math.pi, 72))))
            guide.hold_radius[i] = -1.0 if u.holding else radius + safety + 1.0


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
    altitude_tolerance_m: float,
    waypoint_acceptance_m: float,
    arrival_tolerance_m: float,
    due: NDArray[np.bool_],
) -> None:  # pragma: no cover - compiled
    # Which UAVs `_advance` would move on this step (the same tests, on the guidance arrays).
    for i in range(phase.size):
        x, y, z = position[i, 0], position[i, 1], position[i, 2]
        ph = phase[i]
        ok = False
        if ph == 0:  # TAKEOFF
            ok = abs(z - goal[i, 2]) <= altitude_tolerance_m
        elif ph == 1:  # TRANSIT
            horizontal = math.hypot(goal[i, 0] - x, goal[i, 1] - y)
            if not last[i]:
                ok = horizontal <= waypoint_acceptance_m
            elif has_stop[i] and hold_radius[i] < 0.0:
                ok = False  # waiting for the site: `_update_holds` releases it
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
    inspection_speed_m_s: float,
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
                rate = inspection_speed_m_s / max(d, 0.5)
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


@njit(cache=True)
def _any_pair_within(
    position: FloatArray, active: NDArray[np.bool_], distance_m: float
) -> bool:  # pragma: no cover - compiled
    d2_max = distance_m * distance_m
    n = position.shape[0]
    for i in range(n):
        if not active[i]:
            continue
        for j in range(i + 1, n):
            if active[j]:
                dx = position[i, 0] - position[j, 0]
                dy = position[i, 1] - position[j, 1]
                dz = position[i, 2] - position[j, 2]
                if dx * dx + dy * dy + dz * dz < d2_max:
                    return True
    return False


@njit(cache=True)
def _min_separation(position: FloatArray, landed: NDArray[np.bool_]) -> float:  # pragma: no cover
    # Least 3-D distance between two airborne UAVs, m (inf if fewer than two are airborne).
    best = math.inf
    n = position.shape[0]
    for i in range(n):
        if landed[i]:
            continue
        for j in range(i + 1, n):
            if not landed[j]:
                dx = position[i, 0] - position[j, 0]
                dy = position[i, 1] - position[j, 1]
                dz = position[i, 2] - position[j, 2]
                best = min(best, math.sqrt(dx * dx + dy * dy + dz * dz))
    return best


@njit(cache=True)
def _count_blocked(
    position: FloatArray, blocked: NDArray[np.bool_], cell_size: float, count: NDArray[np.int64]
) -> None:  # pragma: no cover - compiled
    # Add 1 for each position inside a blocked cell or off the grid.
    ny, nx = blocked.shape
    for i in range(position.shape[0]):
        cx = math.floor(position[i, 0] / cell_size)
        cy = math.floor(position[i, 1] / cell_size)
        if cx < 0 or cx >= nx or cy < 0 or cy >= ny or blocked[int(cy), int(cx)]:
            count[i] += 1


def _estimated_duration(route: RobotRoute, mission: Mission, p: SimulationParams) -> float:
    speed = mission.robots[route.robot].speed
    length = sum(
        float(np.linalg.norm(np.diff(leg.waypoints, axis=0), axis=1).sum()) for leg in route.legs
    )
    turns = sum(2.0 * math.pi * mission.sites[s[0]].radius for s in route.stops)
    climb = 2.0 * route.altitude_m / min(p.gains.max_speed_z_m_s, p.descent_speed_m_s)
    return length / speed + turns / p.inspection_speed_m_s + climb
