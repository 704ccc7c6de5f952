"""Batch simulation of a whole plan: every UAV flown together at a fixed step, by the flight core.

A `MissionPlan` (its mission embedded) gives each robot's route (`uavmrta.sim.route`).
`FlightCore` steps all UAVs as numpy arrays through the existing components: the cascaded
controller (`sim.control`), the multirotor dynamics with wind and GPS (`sim.dynamics`), the
repulsive field (`sim.avoidance`, fed the GPS-measured positions, as on the real vehicles), the
propulsion power (`costs.power`) and the battery (`sim.battery`). A small state machine per UAV
(`sim.mission_state`) chooses the target point: take-off above its pad, transit along the
smoothed waypoints, inspection of each stop (reach the site's Fourier contour, follow it one
full turn facing the centre, record its tasks), return, landing; the site holds
(`sim.site_holds`) keep one UAV at a site at a time. A run ends for each UAV with an
`ExitStatus`, its value a status in words. `simulate` flies a whole plan in one core and
returns its records (`sim.flight_logs`, which writes them); a fleet process flies one UAV in a
core of its own (`uavmrta.fleet`).

Everything random comes from one ``numpy.random.Generator`` seeded by ``seed``: same plan, same
seed, same result.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavmrta.costs.clearance import inspection_contour
from uavmrta.costs.contour import FourierContour
from uavmrta.costs.power import RotaryWingPower
from uavmrta.mission.airframe import STANDARD_GRAVITY_M_S2
from uavmrta.mission.events import MissionEvent
from uavmrta.mission.geo import GeoOrigin
from uavmrta.mission.model import Mission
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.sim.avoidance import (
    PLANAR_GATE,
    clip_push_to_free,
    inside_another_sphere,
    repulsive_velocity,
)
from uavmrta.sim.battery import Battery, VoltageMonitor
from uavmrta.sim.control import CascadedController
from uavmrta.sim.dynamics import AttitudeCommand, GustParams, MultirotorDynamics
from uavmrta.sim.flight_logs import (
    FLIGHT_SUMMARY_FORMAT,
    FlightResult,
    Sample,
    round_time,
    timeseries_from_samples,
)
from uavmrta.sim.flight_loop import (
    STOP_DEPLETED,
    STOP_TRANSITION,
    advance_steps,
    any_pair_within,
    count_blocked,
    draws_per_step,
    event_due,
    first_step,
    min_separation,
)
from uavmrta.sim.mission_state import ExitStatus, MissionState, Phase
from uavmrta.sim.params import SimulationParams
from uavmrta.sim.reallocation import MESH_LOSS, EventRunner, Replan
from uavmrta.sim.route import (
    DEFAULT_CLEARANCE_FRACTION,
    RobotRoute,
    robot_routes,
)
from uavmrta.sim.site_holds import update_holds, yield_sites

FloatArray = NDArray[np.float64]
LoopState = tuple[FloatArray, FloatArray, FloatArray, FloatArray]  # `CascadedController.loop_state`

logger = logging.getLogger(__name__)

#: Most standard normals `FlightCore.advance` draws ahead per compiled call (those unused go
#: back): 64 k draws, 512 kB, some 1 300 steps of 4 UAVs or 50 of 100.
_DRAWS_PER_CALL = 1 << 16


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

    `simulate` flies every UAV of a plan in one core; a fleet process flies one UAV in its
    own core and passes the others as `Neighbours` heard over the network. Either way the same
    controller, dynamics, avoidance, power, battery and state machine run.

    Attributes:
        routes: the routes flown here, one per UAV.
        dt: step, s; ``step_count`` steps were taken, so the time is ``step_count * dt`` s.
        dynamics, battery, monitor: the components (state of the N UAVs).
        state: each UAV's mission state (`MissionState`), with the legs and inspection events
            the UAVs recorded.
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
        start = np.array([[*r.pad, 0.0] for r in routes]).reshape(n, 3)
        first_yaw = [_bearing(r.legs[0].waypoints[0], r.legs[0].waypoints[-1]) for r in routes]
        # Each UAV flies its robot's airframe: the mission is the one source of vehicle constants.
        airframes = [mission.robots[r.robot].airframe for r in routes]
        self.dynamics = MultirotorDynamics(
            start,
            rng,
            airframes,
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
            (np.array(idx), CascadedController(len(idx), p.gains.at_cruise_speed(speed)))
            for speed, idx in groups.items()
        ]
        self._power_model = RotaryWingPower(airframes)
        self.battery = Battery(
            n,
            [af.battery_capacity_wh for af in airframes],
            nominal_voltage_v=[af.battery_nominal_voltage_v for af in airframes],
            internal_resistance_ohm=[af.battery_internal_resistance_ohm for af in airframes],
        )
        # Its own stream, so that adding the monitor leaves the flight's random draws unchanged.
        self.monitor = VoltageMonitor(
            n,
            rng.spawn(1)[0],
            cells=[af.battery_cells for af in airframes],
            r0_ohm=[af.battery_internal_resistance_ohm for af in airframes],
        )
        self._obstacles = np.array(
            [[o.east, o.north, o.radius] for o in mission.obstacle_circles]
        ).reshape(-1, 3)
        self._sample_every = max(1, round(1.0 / (p.sample_rate_hz * dt)))
        self.samples: list[Sample] = []
        self.min_separation_m = math.inf
        # Steps inside an obstacle cell (or off the grid): of the true position, and of the
        # GPS fix the controller flies. A fix inside one is the guidance's doing (route,
        # contour, avoidance push, overshoot, wind); a true position inside one with the fix
        # outside is the GPS error, which the UAV cannot see.
        self.incursion_steps = np.zeros(n, dtype=np.int64)
        self.fix_incursion_steps = np.zeros(n, dtype=np.int64)
        clear = (
            p.clearance_m
            if p.clearance_m is not None
            else DEFAULT_CLEARANCE_FRACTION * grid.cell_size
        )
        self.contour_scale: dict[str, float] = {}
        contours = self.new_contours([s[0] for r in routes for s in r.stops], {})
        self._clear = clear
        self.state = MissionState(mission, routes, p, self.origin, contours, clear)
        self._blocked = np.ascontiguousarray(grid.blocked, dtype=bool)
        self._flags = np.zeros(n, dtype=bool)
        self._target, self._yaw_sp, self._ff = np.zeros((n, 3)), np.zeros(n), np.zeros((n, 3))
        self.step_count = 0
        self._last_call_steps = 0
        self._noise_factors: list[tuple[FloatArray, FloatArray]] | None = None
        self._record_sample()

    @property
    def t_s(self) -> float:
        """Return the simulated time, s (from the step count: a running sum of 0.02 s drifts)."""
        return self.step_count * self.dt

    @property
    def phase(self) -> NDArray[np.int64]:
        """Return each UAV's `Phase`, (N,)."""
        return self.state.phase

    @property
    def all_done(self) -> bool:
        """Return whether every UAV has ended its run (landed, depleted or timed out)."""
        return bool(self.state.done.all())

    @property
    def reported_battery_percent(self) -> FloatArray:
        """Return the battery % each UAV's flight controller reported at the last sample, (N,)."""
        return self.samples[-1].reported

    def mission_state(self, i: int) -> tuple[str, int | None]:
        """Return UAV i's mission state in words and the site index it flies to or inspects.

        The words: ``takeoff``, ``transit``, ``wait`` (outside a busy site), ``approach``,
        ``inspect``, ``land``, ``done``; the site is None on the way home and before or after.
        """
        return self.state.describe(i)

    def step(self, neighbours: Neighbours | None = None) -> None:
        """Advance every UAV by one step of ``dt`` s.

        Args:
            neighbours: UAVs flown elsewhere (None: nobody else). They push these UAVs away by
                the same field as the UAVs flown here push each other, and a site one of them
                approaches or inspects is busy (see `sim.site_holds`).
        """
        p, dyn, ms, dt, n = self.params, self.dynamics, self.state, self.dt, self.n
        origin, battery = self.origin, self.battery
        controllers = self._controllers
        target, yaw_sp, feed_forward = self._target, self._yaw_sp, self._ff
        g = STANDARD_GRAVITY_M_S2
        t = self.t_s
        off = ms.done
        mp, mv = dyn.measured_position, dyn.measured_velocity
        yaw = dyn.attitude[:, 2].copy()
        if neighbours is not None and neighbours.sites != ms.remote_sites:
            ms.remote_sites = dict(neighbours.sites)
            yield_sites(ms, mp, t, battery.energy_used_wh)
            update_holds(ms, t, battery.energy_used_wh)
        if self._run_transitions(neighbours):
            off = ms.done
        ms.setpoints(mp, yaw, dt, target, yaw_sp, feed_forward)
        active = ~(dyn.landed | off)
        offset = feed_forward
        obstacles = self._obstacles
        if neighbours is not None and neighbours.active.any():
            # The fixes heard join this core's own in one field. `repulsive_velocity` turns
            # each ENU position back into its fix for eq. 15 (the round trip is < 1 mm), which
            # keeps the compiled kernel: `repulsive_velocity_geodetic` is the same field in numpy.
            both = np.concatenate([mp, neighbours.position_enu])
            both_active = np.concatenate([active, neighbours.active])
            if obstacles.size or any_pair_within(
                both, both_active, PLANAR_GATE * p.safety_distance_m
            ):
                heard = len(neighbours.active)
                push = repulsive_velocity(
                    both, origin, p.safety_distance_m, p.repulsive_speed_m_s, obstacles,
                    both_active, np.concatenate([target, neighbours.position_enu]),
                    np.concatenate([ms.segment, np.full((heard, 4), np.nan)]), self._clear,
                )[:n]  # fmt: skip
                offset = offset + self._clipped(mp, push)
        elif obstacles.size or any_pair_within(mp, active, PLANAR_GATE * p.safety_distance_m):
            # The field is zero unless some pair is inside D-bar; the 10 % margin covers the
            # haversine-vs-ENU difference (< 0.5 %), so skipping the geodetic conversion is exact.
            push = repulsive_velocity(
                mp, origin, p.safety_distance_m, p.repulsive_speed_m_s, obstacles, active, target,
                ms.segment, self._clear,
            )  # fmt: skip
            offset = offset + self._clipped(mp, push)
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
            self.min_separation_m = min(self.min_separation_m, min_separation(pos, state.landed))
        cell_size = self.mission.grid.cell_size
        count_blocked(pos, self._blocked, cell_size, self.incursion_steps)
        count_blocked(dyn.measured_position, self._blocked, cell_size, self.fix_incursion_steps)
        self._end_depleted()
        if self.step_count % self._sample_every == 0:
            self._record_sample()

    def advance(self, max_steps: int) -> int:
        """Advance every UAV by up to ``max_steps`` steps, fewer if all end their runs first;
        return the steps taken.

        The same flight as as many `step` calls, to the last bit, without neighbours: the
        steps between two events of the state machine run in one compiled loop
        (`sim.flight_loop`), and Python only for the step of a transition and a battery
        running out.
        """
        taken = 0
        if self.dynamics.noise_processes() is None:
            while taken < max_steps and not self.all_done:
                self.step()
                taken += 1
            return taken
        transitioned = False  # the step at hand has had its transitions: it must be flown
        while taken < max_steps and (transitioned or not self.all_done):
            steps, why = self._advance_fused(max_steps - taken, transitioned)
            taken += steps
            transitioned = why == STOP_TRANSITION and self._run_transitions(None, due=True)
            if why == STOP_DEPLETED:
                self._end_depleted()
        return taken

    def _run_transitions(self, neighbours: Neighbours | None, *, due: bool = False) -> bool:
        # The state machine's part of a step, before its set-points: move on each UAV whose
        # transition is due (`MissionState.advance`), reset its controller if its phase
        # changed, and update the site holds; return whether some transition was due
        # (``due``: one is known to be, the compiled loop stopped for it).
        dyn, ms, battery, flags, t = self.dynamics, self.state, self.battery, self._flags, self.t_s
        mp = dyn.measured_position
        crowded = self._crowded(mp, ~(dyn.landed | ms.done), neighbours)
        ms.transitions_due(mp, dyn.landed, flags, crowded)
        if not flags.any():
            assert not due, "the compiled loop and the state machine disagree on a transition"
            return False
        energy_wh = battery.energy_used_wh
        for i in np.flatnonzero(flags).tolist():
            landed_i, crowded_i = bool(dyn.landed[i]), bool(crowded[i])
            if ms.advance(i, mp[i], landed_i, t, float(energy_wh[i]), crowded_i):
                for idx, ctrl in self._controllers:
                    ctrl.reset(idx == i)
        update_holds(ms, t, energy_wh)
        return True

    def finish(self, status: ExitStatus = ExitStatus.TIMEOUT) -> None:
        """End the run now: a last sample, and ``status`` (the time limit's "timeout", or
        "interrupted" when stopped from outside) for every UAV still flying."""
        end_t = self.t_s
        if self.samples[-1].t_s != end_t:
            self._record_sample()
        ms = self.state
        for i, route in enumerate(self.routes):
            if ms.phase[i] != Phase.DONE:
                ms.cut_short(i, status, end_t)
                logger.warning("%s: %s at t = %.1f s", route.robot_id, status.value, end_t)

    def result(self, plan: MissionPlan, seed: int | None) -> FlightResult:
        """Return the run as a `FlightResult` (call `finish` first)."""
        routes, ms, battery = self.routes, self.state, self.battery
        events = ms.events
        timeseries = timeseries_from_samples(self.samples, routes, self.origin)
        tasks_planned = sum(len(s[1]) for r in routes for s in r.stops)
        energy = battery.energy_used_wh
        min_sep = self.min_separation_m
        summary: dict[str, Any] = {
            "format": FLIGHT_SUMMARY_FORMAT,
            "plan": plan.name,
            "objective": plan.objective,
            "seed": seed,
            "dt_s": self.dt,
            "simulated_time_s": round_time(self.t_s),
            "tasks_planned": tasks_planned,
            "tasks_performed": len(events),
            "min_separation_m": min_sep if math.isfinite(min_sep) else None,
            "obstacle_incursion_steps": int(self.incursion_steps.sum()),
            "obstacle_incursion_steps_fix": int(self.fix_incursion_steps.sum()),
            "contour_scale": self.contour_scale,
            "robots": {
                route.robot_id: {
                    "status": _in_words(ms.status[i]),
                    "energy_wh": float(energy[i]),
                    "flight_time_s": round_time(ms.end_t[i]),
                    "planned_cost": float(sum(leg.planned_cost for leg in route.legs)),
                    "battery_percent": float(battery.soc_percent[i]),
                    "tasks_performed": sum(e.robot == route.robot_id for e in events),
                }
                for i, route in enumerate(routes)
            },
        }
        return FlightResult(timeseries, ms.legs, events, summary, routes)

    @property
    def clearance_m(self) -> float:
        """Return the clearance of the routes' shortcuts from blocked cells, m."""
        return self._clear

    def new_contours(
        self, sites: Iterable[int], known: Mapping[int, FourierContour]
    ) -> dict[int, FourierContour]:
        """Return the flown contour of each of ``sites`` not in ``known``, by site index (a
        contour shrunk to clear obstacles is logged and kept in ``contour_scale``)."""
        mission, clearance = self.mission, self.params.contour_clearance_m
        contours: dict[int, FourierContour] = {}
        for site_index in dict.fromkeys(sites):
            if site_index in known:
                continue
            site = mission.sites[site_index]
            contours[site_index], scale = inspection_contour(mission.grid, site, clearance)
            if scale < 1.0:
                self.contour_scale[site.id] = scale
                logger.info(
                    "site %s: contour shrunk to %.0f %% to clear obstacles", site.id, 100 * scale
                )
        return contours

    def _crowded(
        self, position: FloatArray, active: NDArray[np.bool_], neighbours: Neighbours | None
    ) -> NDArray[np.bool_]:
        # Which UAVs flown here are inside the guarded sphere of another, flown here or heard:
        # they may pass a via point its push holds them off (`MissionState.advance`).
        d_bar = self.params.safety_distance_m
        if neighbours is None or len(neighbours) == 0:
            return inside_another_sphere(position, d_bar, active)
        both = np.concatenate([position, neighbours.position_enu])
        both_active = np.concatenate([active, neighbours.active])
        return inside_another_sphere(both, d_bar, both_active)[: self.n]

    def _clipped(self, position: FloatArray, push: FloatArray) -> FloatArray:
        # The field's push, without the components that point into an obstacle cell or off the
        # grid within the route's clearance (`clip_push_to_free`).
        out = np.array(push, dtype=float)
        clip_push_to_free(position, out, self._blocked, self.mission.grid.cell_size, self._clear)
        return out

    def _end_depleted(self) -> None:
        # End the run of each UAV whose battery has run out (motors off where it is).
        ms = self.state
        depleted = self.battery.depleted
        if depleted.any():
            for k in np.flatnonzero(depleted).tolist():
                if ms.phase[k] != Phase.DONE:
                    ms.end(k, ExitStatus.BATTERY_DEPLETED, self.t_s)
                    robot = self.routes[k].robot_id
                    logger.warning("%s: battery depleted at t = %.1f s", robot, ms.end_t[k])

    def _advance_fused(self, max_steps: int, transitioned: bool) -> tuple[int, int]:
        # Run `flight_loop.advance_steps` on this core's state for up to ``max_steps`` steps
        # (fewer: a block of random draws of at most `_DRAWS_PER_CALL`); return (steps taken,
        # why it stopped). ``transitioned``: the first step's transitions have run. The arrays
        # Python replaces every step are replaced here once, so that a caller holding one from
        # before keeps its value.
        dyn, battery, ms, p, n = self.dynamics, self.battery, self.state, self.params, self.n
        noise = dyn.noise_processes()
        assert noise is not None
        per_step = draws_per_step(n)
        # Draw ahead for twice the last call's steps (most calls end at a transition, and
        # what is drawn ahead but unused is copied back), within `_DRAWS_PER_CALL`.
        block = min(max_steps, 2 * self._last_call_steps + 64, _DRAWS_PER_CALL // per_step)
        block = max(1, block)
        draws = dyn.draws.take(block * per_step).reshape(block, per_step)
        dyn.measured_position = dyn.measured_position.copy()
        dyn.measured_velocity = dyn.measured_velocity.copy()
        dyn.landed, dyn.specific_thrust = dyn.landed.copy(), dyn.specific_thrust.copy()
        battery.energy_used_j = battery.energy_used_j.copy()
        processes = (noise.gust, noise.shared_bias, noise.own_bias)
        for process in processes:
            process.value = np.array(process.value, dtype=float)
        if self._noise_factors is None:
            self._noise_factors = [process.factors(self.dt) for process in processes]
        factors = self._noise_factors
        gains, loop_state = self._controller_state()
        separation = np.array([self.min_separation_m])
        sample_count = block // self._sample_every + 1
        buffers = (
            np.zeros(sample_count, dtype=np.int64),
            np.empty((sample_count, n, 3)),
            np.empty((sample_count, n, 3)),
            np.empty((sample_count, n, 3)),
            np.empty((sample_count, n)),
        )
        grid = self.mission.grid
        steps, written, why = advance_steps(
            block,
            transitioned,
            self.step_count,
            self._sample_every,
            self.dt,
            (
                dyn.position, dyn.velocity, dyn.attitude, dyn.measured_position,
                dyn.measured_velocity, dyn.landed, dyn.specific_thrust, dyn.airframe_constants,
            ),
            (
                draws, np.ascontiguousarray(noise.mean_wind), noise.gust.value, *factors[0],
                noise.shared_bias.value, *factors[1], noise.own_bias.value, *factors[2],
                np.ascontiguousarray(noise.white_sigma_m, dtype=float),
                float(noise.velocity_sigma_m_s),
            ),
            (gains, *loop_state),
            (
                ms.phase, ms.goal, ms.ref, ms.coefficients, ms.beta, ms.turned, ms.last,
                ms.has_stop, ms.hold_radius, ms.segment, ms.inspection_speed_m_s,
            ),
            np.array(
                [
                    p.altitude_tolerance_m, p.waypoint_acceptance_m, p.safety_distance_m,
                    p.arrival_tolerance_m, p.descent_speed_m_s, p.repulsive_speed_m_s,
                    self._clear,
                ]
            ),
            (
                self._obstacles, self._blocked, float(grid.cell_size), self.origin.lat_deg,
                self.origin.lon_deg, self.origin.alt_m,
            ),
            (
                self._power_model._rows(n), battery.nominal_voltage_v,
                battery.internal_resistance_ohm, float(battery.efficiency),
                battery.energy_used_j, battery.initial_wh,
            ),
            (self.incursion_steps, self.fix_incursion_steps, separation),
            buffers,
        )  # fmt: skip
        dyn.draws.give_back(draws[steps:])
        self._last_call_steps = steps
        self._store_controller_state(loop_state)
        dyn.advance_clock(steps, self.dt)
        self.step_count += steps
        self.min_separation_m = float(separation[0])
        if written:
            self._append_samples(
                [int(k) * self.dt for k in buffers[0][:written]],
                *(buffer[:written] for buffer in buffers[1:]),
            )
        return steps, why

    def _append_samples(
        self,
        t: list[float],
        position: FloatArray,
        velocity: FloatArray,
        attitude: FloatArray,
        energy_j: FloatArray,
    ) -> None:
        # `_record_sample` of the states the compiled loop buffered, (S, N, ...) at times
        # ``t`` (S,) s after the last sample, the voltage monitor updated once per sample.
        samples, battery = self.samples, self.battery
        soc, energy = battery.soc_percent_at(energy_j), energy_j / 3600.0
        speed = np.linalg.norm(velocity, axis=2)
        before_t = [samples[-1].t_s, *t[:-1]]
        before_wh = np.concatenate([samples[-1].energy_wh[None], energy[:-1]])
        intervals = [b - a for a, b in zip(before_t, t, strict=True)]
        mean_power = np.stack(
            [(energy[k] - before_wh[k]) * 3600.0 / dt for k, dt in enumerate(intervals)]
        )
        reported, volts = self.monitor.update_many(mean_power, soc, intervals)
        for k, t_k in enumerate(t):
            samples.append(
                Sample(
                    t_k, position[k], speed[k], attitude[k], soc[k], energy[k], reported[k],
                    volts[k],
                )
            )  # fmt: skip

    def _controller_state(self) -> tuple[FloatArray, LoopState]:
        # Each UAV's packed gains, (N, G), and the controllers' loop state in UAV order: the
        # controllers' own arrays for one controller, gathered copies for several.
        mv = self.dynamics.measured_velocity
        if len(self._controllers) == 1:
            ctrl = self._controllers[0][1]
            packed = ctrl.packed_gains()
            return np.ascontiguousarray(np.broadcast_to(packed, (self.n, packed.size))), (
                ctrl.loop_state(mv)
            )
        gains = np.empty((self.n, self._controllers[0][1].packed_gains().size))
        full = (np.empty((self.n, 3)), np.empty((self.n, 3)), np.empty((self.n, 3)),
                np.empty((self.n, 3)))  # fmt: skip
        for idx, ctrl in self._controllers:
            gains[idx] = ctrl.packed_gains()
            for whole, part in zip(full, ctrl.loop_state(mv[idx]), strict=True):
                whole[idx] = part
        return gains, full

    def _store_controller_state(self, full: LoopState) -> None:
        # Scatter back what `_controller_state` gathered (one controller: updated in place).
        if len(self._controllers) == 1:
            return
        for idx, ctrl in self._controllers:
            for whole, part in zip(full, ctrl.loop_state(full[3][idx]), strict=True):
                part[...] = whole[idx]

    def _record_sample(self) -> None:
        dyn, battery = self.dynamics, self.battery
        self._append_sample(
            self.t_s,
            dyn.position,
            np.linalg.norm(dyn.velocity, axis=1),
            dyn.attitude,
            battery.soc_percent,
            battery.energy_used_wh,
        )

    def _append_sample(
        self,
        t: float,
        position: FloatArray,
        speed: FloatArray,
        attitude: FloatArray,
        soc: FloatArray,
        energy: FloatArray,
    ) -> None:
        # The sample of the state at time ``t`` s (taken now, or by the compiled loop then):
        # positions (m), ground speeds (m/s), attitudes (rad), charge (%), energy used (Wh).
        # The voltage monitor runs at the sample rate on the mean power since the last sample:
        # its time constants (tens of seconds) need no 50 Hz step.
        samples = self.samples
        interval = t - samples[-1].t_s if samples else 0.0
        if interval > 0:
            mean_power = (energy - samples[-1].energy_wh) * 3600.0 / interval
            reported = self.monitor.update(mean_power, soc, interval)
        else:
            reported = soc.copy()
        samples.append(
            Sample(
                t,
                position.copy(),
                speed,
                attitude.copy(),
                soc.copy(),
                energy.copy(),
                reported,
                self.monitor.voltage_v.copy(),
            )
        )


def simulate(
    plan: MissionPlan,
    *,
    seed: int = 0,
    dt: float = 0.02,
    wind: GustParams | tuple[float, float] | None = None,
    max_time_s: float | None = None,
    params: SimulationParams | None = None,
    events: Sequence[MissionEvent] = (),
    replan: Replan = "none",
    mesh_loss: float = MESH_LOSS,
) -> FlightResult:
    """Return the flight of every UAV of a plan, flown together at a fixed step.

    Args:
        plan: a mission plan (its mission embedded, cell paths on legs).
        seed: seed of the one random generator (gusts, GPS noise).
        dt: integration and control step, s.
        wind: steady wind and gusts, or ``(speed m/s, from degrees)`` for that mean wind
            with its Dryden turbulence, `GustParams.for_mission` (None: calm air).
        max_time_s: simulated time after which UAVs still flying end with "timeout", s; None
            for three times the longest route's estimated duration plus two minutes.
        params: the simulator's tunables.
        events: mission events applied at their time (`uavmrta.mission.events`); the summary
            then lists them, the re-allocations and the tasks left undone with their reasons.
        replan: what an event triggers: "none" (fly on open-loop), "central" (one re-plan
            of the remaining problem, `uavmrta.sim.reallocation`) or "decentralised" (the
            survivors' consensus auction of it over a mesh dropping ``mesh_loss`` of messages).
    """
    if dt <= 0.0:
        raise ValueError(f"dt must be > 0 s, got {dt}")
    p = params if params is not None else SimulationParams()
    mission, routes = plan_routes(plan, p)
    if isinstance(wind, tuple):
        wind = GustParams.for_mission(mission, *wind)
    if max_time_s is None:
        max_time_s = default_max_time_s(routes, mission, p)
    core = FlightCore(mission, routes, rng=np.random.default_rng(seed), dt=dt, wind=wind, params=p)
    runner = EventRunner(core, plan, events, replan, seed, mesh_loss) if events else None
    fly(core, max_time_s, runner)
    core.finish()
    result = core.result(plan, seed)
    if runner is not None:
        runner.complete(result.summary)
    return result


def fly(core: FlightCore, max_time_s: float, runner: EventRunner | None = None) -> None:
    """Fly ``core`` until every UAV has ended its run or the time reaches ``max_time_s``,
    applying the mission events of ``runner`` at their time.

    A step is taken while its start time is below ``max_time_s`` (less 1 ns), and an event
    is applied before the first step that starts at or after its time (plus 1 ns); the steps
    between those moments run in `FlightCore.advance`'s compiled loop.
    """
    dt = core.dt
    limit = first_step(dt, lambda t: not t < max_time_s - 1e-9)
    while not core.all_done and core.step_count < limit:
        if runner is not None:
            runner.apply_due()
        stop = limit
        if runner is not None:
            t = core.t_s
            pending = [e.at_s for e in runner.events if e.at_s > t + 1e-9]
            if pending:
                stop = min(stop, first_step(dt, partial(event_due, min(pending))))
        core.advance(stop - core.step_count)


def plan_routes(
    plan: MissionPlan, params: SimulationParams | None = None
) -> tuple[Mission, list[RobotRoute]]:
    """Return a plan's mission and the route of each of its flying robots.

    A plan not yet checked (built with `MissionPlan.from_document`, or loaded with
    ``verify=False``) is verified first: nothing unchecked is flown (`PlanError` otherwise).
    """
    p = params if params is not None else SimulationParams()
    mission = plan.require_mission("flown")
    if not plan.checked:
        plan = plan.verified()
    routes = robot_routes(
        plan, mission, safety_distance_m=p.safety_distance_m, clearance_m=p.clearance_m
    )
    return mission, routes


def default_max_time_s(
    routes: list[RobotRoute], mission: Mission, params: SimulationParams
) -> float:
    """Return the default time limit, s: three times the longest route's estimate plus 2 min."""
    longest = max((_estimated_duration(r, mission, params) for r in routes), default=0.0)
    return 3.0 * longest + 120.0


def _in_words(status: ExitStatus | None) -> str:
    # The summary's word for how a UAV's run ended ("" while it goes on).
    return status.value if status is not None else ""


def _bearing(a: FloatArray, b: FloatArray) -> float:
    d = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
    return math.atan2(d[1], d[0]) if np.hypot(*d) > 1e-9 else 0.0


def _estimated_duration(route: RobotRoute, mission: Mission, p: SimulationParams) -> float:
    robot = mission.robots[route.robot]
    speed = robot.speed
    length = sum(
        float(np.linalg.norm(np.diff(leg.waypoints, axis=0), axis=1).sum()) for leg in route.legs
    )
    turns = sum(2.0 * math.pi * mission.sites[s[0]].radius for s in route.stops)
    climb = 2.0 * route.altitude_m / min(p.gains.max_speed_z_m_s, p.descent_speed_m_s)
    return length / speed + turns / robot.inspection_speed + climb
