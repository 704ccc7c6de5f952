"""Calm-air flight predictions: each robot's flight time and energy, worked out, not flown.

`predict_flight` prices the routes the simulator will fly (`uavmrta.sim.route.robot_routes`:
the pads, the smoothed waypoints, the shrunk inspection contours) phase by phase, with the
controller's limits (`uavmrta.sim.control.ControllerGains`) and the power and battery models
the simulator integrates (`uavmrta.costs.power`). No time stepping: each phase is a closed form
of the cascaded controller's response, reduced to one axis.

- take-off: the climb rate V-bar_z, reached with the vertical loop's acceleration limit and
  lag, then the position loop's approach to the altitude, ended 1 m short as the state machine
  ends it (`SimulationParams.altitude_tolerance_m`);
- transit: the path flown (re-shortcut from the contour point an inspection ends at, waypoints
  switched `waypoint_acceptance_m` before them, cut where the UAV reaches the next contour) at
  the cruise speed, plus what each speed change costs: the start from the contour (or from the
  hover after the take-off), the slow-down into each waypoint and the turn after it, the stop
  at the contour entry (or above the pad);
- inspection: one turn of the contour's target point, which moves at ``inspection_speed / d``
  rad/s in bearing (d the contour's distance from its reference point), so that the turn takes
  the integral of d over the bearing over the speed, not the contour's length over it;
- landing: the descent the vertical loop flies towards a target held ``descent_speed`` below
  the UAV, sped up by its integrator until that hits its anti-windup clamp.

Each phase's energy is its electrical power (`RotaryWingPower` at the phase's speed, climb rate
and thrust) plus the battery's I^2 R (`drawn_power_w`), times its time. Waits at a site another
UAV holds are replayed across the robots in arrival order (`site_waits`). Not modelled:
avoidance manoeuvres, the GPS error (its
vertical bias shifts the take-off's end and the landing's height by a few metres), wind.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavmrta.costs.clearance import inspection_contour, segment_clearance_ok
from uavmrta.costs.contour import FourierContour
from uavmrta.costs.flight import turn_distance_m
from uavmrta.costs.power import RotaryWingPower, drawn_power_w
from uavmrta.mission.airframe import STANDARD_GRAVITY_M_S2, Airframe
from uavmrta.mission.model import Mission, Robot
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.sim.control import ControllerGains
from uavmrta.sim.dynamics import GpsNoiseParams
from uavmrta.sim.params import SimulationParams
from uavmrta.sim.route import DEFAULT_CLEARANCE_FRACTION, RobotRoute, robot_routes

FloatArray = NDArray[np.float64]

_J_PER_WH = 3600.0

#: The phases a prediction is split into, in flight order (a transit and an inspection per stop).
PHASE_KINDS = ("takeoff", "transit", "wait", "inspect", "landing")


@dataclass(frozen=True)
class PhasePrediction:
    """One predicted phase of a robot's flight.

    Attributes:
        kind: one of `PHASE_KINDS`.
        origin, target: site indices (the depot is 0; an inspection's are both its site).
        time_s, energy_wh: its predicted duration, s, and the energy drawn from the pack, Wh.
    """

    kind: str
    origin: int
    target: int
    time_s: float
    energy_wh: float


@dataclass(frozen=True)
class RobotPrediction:
    """A robot's predicted flight: its phases in order."""

    robot_id: str
    phases: tuple[PhasePrediction, ...]

    @property
    def time_s(self) -> float:
        """Return the predicted flight time, take-off to touch-down, s."""
        return sum(p.time_s for p in self.phases)

    @property
    def energy_wh(self) -> float:
        """Return the predicted energy drawn from the pack, Wh."""
        return sum(p.energy_wh for p in self.phases)

    def phase_totals(self) -> dict[str, tuple[float, float]]:
        """Return (time s, energy Wh) summed per phase kind, for every kind of `PHASE_KINDS`."""
        totals = {kind: (0.0, 0.0) for kind in PHASE_KINDS}
        for p in self.phases:
            t, e = totals[p.kind]
            totals[p.kind] = (t + p.time_s, e + p.energy_wh)
        return totals


@dataclass(frozen=True)
class FlightPrediction:
    """The calm-air prediction of a whole plan: one `RobotPrediction` per flying robot."""

    robots: tuple[RobotPrediction, ...]

    @property
    def makespan_s(self) -> float:
        """Return the fleet's predicted makespan, the longest robot's flight time, s."""
        return max((r.time_s for r in self.robots), default=0.0)

    def robot(self, robot_id: str) -> RobotPrediction:
        """Return the prediction of one robot (`KeyError` if it does not fly)."""
        for r in self.robots:
            if r.robot_id == robot_id:
                return r
        raise KeyError(robot_id)

    def to_document(self) -> dict[str, Any]:
        """Return the JSON-ready form the plan file carries."""
        return {
            "robots": {
                r.robot_id: {"time_s": r.time_s, "energy_wh": r.energy_wh} for r in self.robots
            },
            "makespan_s": self.makespan_s,
        }


def predict_flight(
    plan: MissionPlan, params: SimulationParams | None = None, *, dt: float = 0.02
) -> FlightPrediction:
    """Return the calm-air prediction of a plan's flight: per robot time and energy.

    The robots' speed, inspection speed, altitude and airframe are those of the plan's mission
    (`Robot`); ``params`` gives the rest of what the simulator flies (controller gains,
    tolerances, descent speed, clearances, GPS noise); ``dt`` is the simulator's step, s.
    """
    p = params if params is not None else SimulationParams()
    mission = plan.require_mission("predicted")
    routes = robot_routes(
        plan, mission, safety_distance_m=p.safety_distance_m, clearance_m=p.clearance_m
    )
    clearance = (
        p.clearance_m
        if p.clearance_m is not None
        else DEFAULT_CLEARANCE_FRACTION * mission.grid.cell_size
    )
    contours: dict[int, FourierContour] = {}
    for route in routes:
        for site_index, _, _ in route.stops:
            if site_index not in contours:
                site = mission.sites[site_index]
                contours[site_index] = inspection_contour(
                    mission.grid, site, p.contour_clearance_m
                )[0]
    alone = [_predict_robot(mission, route, contours, p, clearance, dt) for route in routes]
    hover_w = [
        _power_w(mission.robots[route.robot].airframe, 0.0, 0.0)
        + gps_wander_power_w(
            p.gps or GpsNoiseParams(), p.gains, mission.robots[route.robot].airframe, dt
        )
        for route in routes
    ]
    return FlightPrediction(site_waits(alone, hover_w))


def site_waits(
    robots: Sequence[RobotPrediction], hover_w: Sequence[float]
) -> tuple[RobotPrediction, ...]:
    """Return the robots' predictions with the waits the site rule imposes (`sim.site_holds`).

    One UAV at a site at a time: a UAV reaching a site another approaches or inspects waits
    outside until the site is free. The flights are replayed in the order of their arrivals at
    their stops, each robot's own phases at their predicted durations: a robot arriving while
    the site is held by an earlier one waits (hovering, ``hover_w`` W, robot by robot) until that
    one's inspection ends; the first to arrive keeps the site, a tie goes to the robot listed
    first (the lower index, as `yield_sites` decides). A first-order model: the wait's start and
    the flight in from the hold point are taken as the arrival the robot would have had.
    """
    queue = [list(r.phases) for r in robots]
    cursor = [0] * len(robots)  # the next phase of each robot to replay
    clock = [0.0] * len(robots)
    done: list[list[PhasePrediction]] = [[] for _ in robots]
    free_at: dict[int, float] = {}

    def advance_to_stop(k: int) -> None:  # replay robot k's phases up to its next inspection
        while cursor[k] < len(queue[k]) and queue[k][cursor[k]].kind != "inspect":
            phase = queue[k][cursor[k]]
            done[k].append(phase)
            clock[k] += phase.time_s
            cursor[k] += 1

    for k in range(len(robots)):
        advance_to_stop(k)
    while True:
        waiting = [k for k in range(len(robots)) if cursor[k] < len(queue[k])]
        if not waiting:
            break
        k = min(waiting, key=lambda n: (clock[n], n))
        stop = queue[k][cursor[k]]
        held = free_at.get(stop.target, -math.inf) - clock[k]
        if held > 0.0:
            done[k].append(
                PhasePrediction(
                    "wait", stop.target, stop.target, held, hover_w[k] * held / _J_PER_WH
                )
            )
            clock[k] += held
        done[k].append(stop)
        clock[k] += stop.time_s
        free_at[stop.target] = clock[k]
        cursor[k] += 1
        advance_to_stop(k)
    return tuple(
        RobotPrediction(r.robot_id, tuple(phases)) for r, phases in zip(robots, done, strict=True)
    )


def predicted_plan(plan: MissionPlan, params: SimulationParams | None = None) -> MissionPlan:
    """Return a mission plan carrying its calm-air prediction (``predicted``, as the plan file
    writes it); an instance plan, which has no map to fly, as it is."""
    if plan.mission is None:
        return plan
    return replace(plan, predicted=predict_flight(plan, params).to_document())


@dataclass(frozen=True)
class Response:
    """The cascaded controller reduced to one axis: a position loop of gain k (1/s) saturated at
    the speed V, an inner velocity loop of gain K (1/s) whose acceleration saturates at a_max.

    Attributes:
        speed_m_s: V, the speed the position loop commands beyond ``speed / k`` of its target.
        outer_gain_per_s: k = kp V / D-bar.
        inner_gain_per_s: K, the velocity loop's acceleration per m/s of velocity error.
        max_accel_m_s2: a_max, g tan(tilt limit) horizontally, A_z-bar vertically.
        lag_s: the attitude's first-order lag before an acceleration takes effect, s.
    """

    speed_m_s: float
    outer_gain_per_s: float
    inner_gain_per_s: float
    max_accel_m_s2: float
    lag_s: float = 0.0

    def ramp_deficit_m(self, speed_change_m_s: float) -> float:
        """Return the distance lost to a speed change, m: what a step change would have flown
        more, with the acceleration saturated at a_max, then the inner loop's exponential tail.
        """
        dv, a, k = abs(speed_change_m_s), self.max_accel_m_s2, self.inner_gain_per_s
        linear_part = max(dv - a / k, 0.0)
        t1 = linear_part / a
        tail = min(dv, a / k)
        return dv * self.lag_s + linear_part * t1 - 0.5 * a * t1 * t1 + tail * t1 + tail / k

    def stop_time_s(self, distance_m: float, speed_m_s: float, tolerance_m: float) -> float:
        """Return the time to come from ``distance_m`` (m) short of a fixed point, moving toward
        it at ``speed_m_s``, to within ``tolerance_m`` of it, s.

        Cruise at V until the position loop's saturation distance V / k, then the linear
        second-order response e'' + K e' + K k e = 0 (evaluated in closed form).
        """
        v_bar, k = self.speed_m_s, self.outer_gain_per_s
        if distance_m <= tolerance_m:
            return 0.0
        cruise = 0.0
        e0, v0 = distance_m, speed_m_s
        if e0 > v_bar / k:
            cruise = (e0 - v_bar / k) / max(speed_m_s, 1e-9)
            e0, v0 = v_bar / k, speed_m_s
        return cruise + self._linear_time_to(e0, v0, tolerance_m)

    def speed_after_approach(self, distance_m: float, tolerance_m: float) -> float:
        """Return the speed, m/s, when a UAV cruising toward a point is ``tolerance_m`` from it."""
        e0 = min(distance_m, self.speed_m_s / self.outer_gain_per_s)
        t = self._linear_time_to(e0, self.speed_m_s, tolerance_m)
        return -self._linear_state(e0, self.speed_m_s, np.array([t]))[1][0]

    def _linear_state(self, e0: float, v0: float, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        # e(t) and e'(t) of e'' + K e' + K k e = 0, e(0) = e0, e'(0) = -v0.
        big_k, k = self.inner_gain_per_s, self.outer_gain_per_s
        roots = np.roots([1.0, big_k, big_k * k]).astype(complex)
        s1, s2 = roots[0], roots[1]
        if abs(s1 - s2) < 1e-9:
            a = e0
            b = -v0 - s1 * e0
            e = (a + b * t) * np.exp(s1 * t)
            de = (b + s1 * (a + b * t)) * np.exp(s1 * t)
        else:
            b = (-v0 - s1 * e0) / (s2 - s1)
            a = e0 - b
            e = a * np.exp(s1 * t) + b * np.exp(s2 * t)
            de = a * s1 * np.exp(s1 * t) + b * s2 * np.exp(s2 * t)
        return np.real(e), np.real(de)

    def _linear_time_to(self, e0: float, v0: float, tolerance_m: float) -> float:
        if e0 <= tolerance_m:
            return 0.0
        t = np.linspace(0.0, 60.0 / self.outer_gain_per_s, 6001)
        e, _ = self._linear_state(e0, v0, t)
        below = np.flatnonzero(e <= tolerance_m)
        if below.size == 0:
            return float(t[-1])
        j = int(below[0])
        # Linear interpolation inside the sample that crosses the tolerance.
        frac = (e[j - 1] - tolerance_m) / max(e[j - 1] - e[j], 1e-12)
        return float(t[j - 1] + frac * (t[j] - t[j - 1]))


def horizontal_response(gains: ControllerGains, airframe: Airframe, speed: float) -> Response:
    """Return the horizontal axis of the controller flying ``airframe`` at cruise ``speed``."""
    g = STANDARD_GRAVITY_M_S2
    tilt = min(gains.max_pitch_rad, airframe.max_tilt_rad)
    return Response(
        speed_m_s=speed,
        outer_gain_per_s=gains.position_xy.kp * speed / gains.saturation_distance_xy_m,
        inner_gain_per_s=gains.velocity_xy.kp
        * gains.max_pitch_rad
        / gains.velocity_error_xy_m_s
        * g,
        max_accel_m_s2=g * math.tan(tilt) - airframe.drag_n(0.5 * speed) / airframe.mass_kg,
        lag_s=airframe.attitude_time_constant_s,
    )


def drag_integrator_deficit_m(gains: ControllerGains, airframe: Airframe, speed: float) -> float:
    """Return the distance lost while the velocity loop's integrator builds up the tilt that
    holds the cruise against drag, m: until then a proportional error flies slower.

    At cruise the pitch must be atan(D / W); the integrator supplies it, ki times the integral of
    the velocity error, so that integral, the distance lost, is that pitch's share of the
    loop's output over ki. It is rebuilt after each reset (every phase change).
    """
    ki = gains.velocity_xy.ki
    if ki <= 0.0:
        return 0.0
    pitch = math.atan2(airframe.drag_n(speed), airframe.weight_n)
    return pitch / gains.max_pitch_rad * gains.velocity_error_xy_m_s / ki


def vertical_response(gains: ControllerGains, airframe: Airframe) -> Response:
    """Return the vertical axis of the controller flying ``airframe``."""
    accel = min(gains.max_vertical_accel_m_s2, airframe.max_vertical_accel_m_s2)
    return Response(
        speed_m_s=gains.max_speed_z_m_s,
        outer_gain_per_s=gains.position_z.kp
        * gains.max_speed_z_m_s
        / gains.saturation_distance_z_m,
        inner_gain_per_s=gains.velocity_z.kp * accel / gains.velocity_error_z_m_s,
        max_accel_m_s2=accel,
    )


def takeoff_time_s(
    gains: ControllerGains, airframe: Airframe, altitude_m: float, tolerance_m: float
) -> float:
    """Return the take-off's time, s: from the pad to ``tolerance_m`` below ``altitude_m``."""
    up = vertical_response(gains, airframe)
    lost = up.ramp_deficit_m(up.speed_m_s) / up.speed_m_s
    return lost + up.stop_time_s(altitude_m, up.speed_m_s, tolerance_m)


def landing_time_s(
    gains: ControllerGains, airframe: Airframe, height_m: float, descent_speed_m_s: float
) -> float:
    """Return the landing's time from ``height_m`` above the pad to touch-down, s.

    The target stays ``descent_speed`` below the UAV, so the position loop's error is constant:
    its proportional term asks kp d, its integrator adds ki d per second until the anti-windup
    clamp (``integral_limit_fraction`` of D-bar_z), and the velocity set-point is that times
    V-bar_z / D-bar_z, capped at V-bar_z. The vertical loop follows it with its lag 1 / K.
    """
    pz, vmax, dsat = gains.position_z, gains.max_speed_z_m_s, gains.saturation_distance_z_m
    scale = vmax / dsat
    d = descent_speed_m_s
    cap = min(dsat, pz.kp * d + gains.integral_limit_fraction * dsat) if pz.ki > 0 else pz.kp * d
    cap = min(cap, dsat)
    base, rate = pz.kp * d, pz.ki * d  # u(t) = base + rate t, until cap
    t_ramp = (cap - base) / rate if rate > 0 and cap > base else 0.0
    ramp_m = scale * (base * t_ramp + 0.5 * rate * t_ramp * t_ramp)
    if height_m <= ramp_m:
        # scale (base t + rate t^2 / 2) = h
        a, b = 0.5 * rate * scale, base * scale
        t = (-b + math.sqrt(b * b + 4.0 * a * height_m)) / (2.0 * a) if a > 0 else height_m / b
    else:
        t = t_ramp + (height_m - ramp_m) / (scale * cap)
    return t + 1.0 / vertical_response(gains, airframe).inner_gain_per_s


def _power_w(
    airframe: Airframe, horizontal_m_s: float, vertical_m_s: float, accel_m_s2: float = 0.0
) -> float:
    """Return the electrical power drawn from the pack in steady flight, W: the power model at
    that velocity with the thrust that balances weight, drag and an acceleration, plus the
    battery's losses."""
    g = STANDARD_GRAVITY_M_S2
    m = airframe.mass_kg
    speed = math.hypot(horizontal_m_s, vertical_m_s)
    drag = airframe.drag_n(speed)
    dh = drag * horizontal_m_s / speed if speed > 0 else 0.0
    dv = drag * vertical_m_s / speed if speed > 0 else 0.0
    thrust = math.hypot(m * accel_m_s2 + dh, m * g + dv) / m
    load = RotaryWingPower(airframe).update(
        np.array([[horizontal_m_s, 0.0, vertical_m_s]]), np.array([thrust])
    )
    return float(
        drawn_power_w(
            load, airframe.battery_nominal_voltage_v, airframe.battery_internal_resistance_ohm
        )[0]
    )


def gps_wander_power_w(
    gps: GpsNoiseParams, gains: ControllerGains, airframe: Airframe, dt: float
) -> float:
    """Return the mean extra power of holding a GPS altitude, W: the UAV follows its fix's
    vertical error up and down, and pays W V_z climbing while descents give nothing back.

    The vertical loop is a second-order low-pass H(s) = K k / (s^2 + K s + K k) of the fix; its
    true vertical speed then has the variance sigma_b^2 k / tau from the bias (a Gauss-Markov
    process of deviation sigma_b and time constant tau, nearly a random walk at the loop's
    bandwidth) plus sigma_w^2 dt K k^2 / 2 from the white noise of each fix; the mean of its
    positive part is sigma_v / sqrt(2 pi). About 1.7 % of the hover power with the defaults.
    """
    up = vertical_response(gains, airframe)
    k, big_k = up.outer_gain_per_s, up.inner_gain_per_s
    variance = gps.bias_sigma_m[2] ** 2 * k / gps.bias_time_constant_s
    variance += gps.white_sigma_m[2] ** 2 * dt * big_k * k * k / 2.0
    mean_climb = math.sqrt(variance / (2.0 * math.pi))
    return airframe.weight_n * mean_climb / airframe.drivetrain_efficiency


def inspection_time_s(contour: FourierContour, inspection_speed_m_s: float) -> float:
    """Return the time of one turn of a contour, s (`turn_distance_m` over the speed)."""
    return turn_distance_m(contour) / inspection_speed_m_s


def inspection_energy_wh(
    contour: FourierContour, inspection_speed_m_s: float, airframe: Airframe, samples: int = 720
) -> float:
    """Return the energy of one turn of a contour, Wh: the power at the speed the UAV moves
    along the curve (faster than v where the contour's distance changes with the bearing)."""
    beta = np.linspace(0.0, 2.0 * math.pi, samples, endpoint=False)
    d = contour.radius_at(beta)
    slope = np.gradient(np.concatenate([d[-1:], d, d[:1]]), beta[1] - beta[0])[1:-1]
    radius = np.maximum(d, 0.5)
    dt = radius * (2.0 * math.pi / samples) / inspection_speed_m_s
    speed = inspection_speed_m_s * np.hypot(d, slope) / radius
    power = np.array([_power_w(airframe, float(s), 0.0) for s in _rounded(speed)])
    return float(np.sum(power[_index(speed)] * dt) / _J_PER_WH)


def _rounded(speed: FloatArray) -> FloatArray:
    # The power model per distinct speed (to 1 cm/s): a contour has few of them.
    return np.unique(np.round(speed, 2))


def _index(speed: FloatArray) -> NDArray[np.int64]:
    return np.searchsorted(_rounded(speed), np.round(speed, 2))


def _predict_robot(
    mission: Mission,
    route: RobotRoute,
    contours: dict[int, FourierContour],
    params: SimulationParams,
    clearance_m: float,
    dt: float,
) -> RobotPrediction:
    robot = mission.robots[route.robot]
    af, gains = robot.airframe, params.gains
    wander_w = gps_wander_power_w(params.gps or GpsNoiseParams(), gains, af, dt)
    altitude = robot.altitude if robot.altitude is not None else mission.georef.flight_altitude
    depot = route.legs[0].origin
    phases = [_takeoff(robot, gains, params, altitude, depot)]
    start = np.asarray(route.pad, dtype=float)
    moving = False  # leaving a contour (True) or the hover after the take-off
    grid = mission.grid
    for n, leg in enumerate(route.legs):
        wps = leg.waypoints
        first = 0
        for j in range(wps.shape[0] - 1, 0, -1):
            if segment_clearance_ok(grid, start, wps[j], clearance_m):
                first = j
                break
        path = np.vstack([start[None, :], wps[first:]])
        entry = None
        if n < len(route.stops):
            site_index = route.stops[n][0]
            contour = contours[site_index]
            centre = np.array(grid.centre_m(mission.sites[site_index].cell))
            ref = contour.reference_point(centre)
            path, entry = _cut_at_contour(path, contour, ref, params.waypoint_acceptance_m)
        time_s, energy_wh = _transit(robot, gains, params, path, entry, moving)
        energy_wh += wander_w * time_s / _J_PER_WH
        phases.append(PhasePrediction("transit", leg.origin, leg.target, time_s, energy_wh))
        if entry is not None:
            site_index = route.stops[n][0]
            contour = contours[site_index]
            turn_s = inspection_time_s(contour, robot.inspection_speed)
            turn_wh = inspection_energy_wh(contour, robot.inspection_speed, af)
            turn_wh += wander_w * turn_s / _J_PER_WH
            phases.append(PhasePrediction("inspect", site_index, site_index, turn_s, turn_wh))
            start, moving = entry, True
    phases.append(_landing(robot, gains, params, altitude, depot))
    return RobotPrediction(route.robot_id, tuple(phases))


def _takeoff(
    robot: Robot, gains: ControllerGains, params: SimulationParams, altitude: float, depot: int
) -> PhasePrediction:
    af = robot.airframe
    t = takeoff_time_s(gains, af, altitude, params.altitude_tolerance_m)
    up = vertical_response(gains, af)
    climbed = altitude - params.altitude_tolerance_m
    hover = _power_w(af, 0.0, 0.0)
    climb_extra = _power_w(af, 0.0, up.speed_m_s) - hover
    accel_extra = _power_w(af, 0.0, 0.0, up.max_accel_m_s2) - hover
    joules = hover * t + climb_extra * climbed / up.speed_m_s
    joules += accel_extra * up.speed_m_s / up.max_accel_m_s2
    return PhasePrediction("takeoff", depot, depot, t, joules / _J_PER_WH)


def _landing(
    robot: Robot, gains: ControllerGains, params: SimulationParams, altitude: float, depot: int
) -> PhasePrediction:
    af = robot.airframe
    t = landing_time_s(gains, af, altitude, params.descent_speed_m_s)
    joules = _power_w(af, 0.0, -altitude / t) * t
    return PhasePrediction("landing", depot, depot, t, joules / _J_PER_WH)


def _cut_at_contour(
    path: FloatArray, contour: FourierContour, ref: FloatArray, acceptance_m: float
) -> tuple[FloatArray, FloatArray]:
    """Return the path up to where the UAV is within the contour plus ``acceptance_m`` of its
    reference point (the switch to the approach), and the contour entry point there."""
    a, b = path[-2], path[-1]
    s = np.linspace(0.0, 1.0, 401)
    pts = a[None, :] + s[:, None] * (b - a)[None, :]
    rel = pts - ref[None, :2]
    beta = np.arctan2(rel[:, 1], rel[:, 0])
    inside = np.hypot(rel[:, 0], rel[:, 1]) <= contour.radius_at(beta) + acceptance_m
    j = int(np.argmax(inside)) if inside.any() else s.size - 1
    reach = pts[j]
    entry = ref[:2] + contour.radius_at(beta[j]) * np.array([math.cos(beta[j]), math.sin(beta[j])])
    return np.vstack([path[:-1], reach[None, :]]), entry


def _transit(
    robot: Robot,
    gains: ControllerGains,
    params: SimulationParams,
    path: FloatArray,
    entry: FloatArray | None,
    moving: bool,
) -> tuple[float, float]:
    """Return the time (s) and energy (Wh) of a transit along ``path`` (then to the contour
    ``entry``, or, None, to a stop above the last point, the pad)."""
    af, v = robot.airframe, robot.speed
    h = horizontal_response(gains, af, v)
    acceptance = params.waypoint_acceptance_m
    cruise = _power_w(af, v, 0.0)
    accel_extra = _power_w(af, v, 0.0, h.max_accel_m_s2) - cruise
    start_change = v
    lost_m = h.ramp_deficit_m(start_change) + drag_integrator_deficit_m(gains, af, v)
    ramps = start_change
    length = 0.0
    here = path[0]
    for i in range(1, path.shape[0] - 1):
        corner, after = path[i], path[i + 1]
        seg = float(np.hypot(*(corner - here)))
        if seg <= acceptance:
            continue
        u_in = (corner - here) / seg
        switch = corner - acceptance * u_in
        out = after - switch
        u_out = out / max(float(np.hypot(*out)), 1e-9)
        length += seg - acceptance
        v_switch = h.speed_after_approach(seg, acceptance)
        slow_in = h.stop_time_s(min(seg, v / h.outer_gain_per_s), v, acceptance)
        lost_m += v * slow_in - (min(seg, v / h.outer_gain_per_s) - acceptance)
        change = float(np.hypot(*(v * u_out - v_switch * u_in)))
        along = v - v_switch * float(u_in @ u_out)
        lost_m += h.ramp_deficit_m(change) * along / max(change, 1e-9)
        ramps += change
        here = switch
    last = float(np.hypot(*(path[-1] - here)))
    if entry is None:
        end_s = h.stop_time_s(last, v, params.arrival_tolerance_m)
    else:
        length += last
        end_s = h.stop_time_s(float(np.hypot(*(entry - path[-1]))), v, params.arrival_tolerance_m)
    time_s = (length + lost_m) / v + end_s
    joules = cruise * time_s + accel_extra * ramps / h.max_accel_m_s2
    return time_s, joules / _J_PER_WH
