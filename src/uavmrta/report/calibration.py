"""Calibrate cost units against flight: Wh and seconds per cost unit, per robot, from flight logs.

A budget B_k is in cost units; operators think in battery percent. From one or more simulation
outputs this fits, per robot, each transit leg's energy and time as ``slope * cost + per_leg``
(least squares), averages the fixed overheads (take-off, landing, one site inspection), and turns
a battery share into the cost budget that leaves it: B_k = (p * capacity - take-off - landing)
/ (Wh per cost unit), before inspections, each of which costs the equivalent shown.

From the same folders or from real flight logs (`uavmrta.report.flight_log_readers`) it also
fits the airframe's power model (`fit_power`): the figure of merit from the hover power and the
flat-plate drag area from the power of steady level flight at speed, for the mission file's
``airframe:`` block (`airframe_block`).
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from uavmrta.costs.power import RotaryWingPower, ideal_induced_power_w
from uavmrta.errors import InputError
from uavmrta.mission.airframe import F450_CLASS, Airframe
from uavmrta.report.analysis import linear_fit
from uavmrta.report.flight_log_readers import PowerSeries
from uavmrta.sim.flight_logs import FlightLogs

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class RobotCalibration:
    """What one cost unit means for one robot, fitted over ``legs`` transit legs."""

    robot: str
    legs: int
    wh_per_cost: float
    wh_per_leg: float
    s_per_cost: float
    s_per_leg: float
    energy_r: float
    time_r: float
    takeoff_landing_wh: float
    inspection_wh: float
    capacity_wh: float

    def budget_for(self, percent: float) -> float:
        """Return the cost budget B_k that spends ``percent`` of the battery on transit."""
        usable = percent / 100.0 * self.capacity_wh - self.takeoff_landing_wh
        if not math.isfinite(self.wh_per_cost) or self.wh_per_cost <= 0:
            return math.nan
        return max(0.0, usable) / self.wh_per_cost


def calibrate(all_logs: list[FlightLogs]) -> list[RobotCalibration]:
    """Return the calibration of every robot that flew in any of the logs."""
    legs: dict[str, list[dict]] = defaultdict(list)
    overheads: dict[str, list[float]] = defaultdict(list)
    inspections: dict[str, list[float]] = defaultdict(list)
    capacity: dict[str, float] = {}
    for logs in all_logs:
        for robot, entry in logs.summary["robots"].items():
            used = 100.0 - float(entry.get("battery_percent", 100.0))
            if used > 0:
                capacity[robot] = float(entry["energy_wh"]) * 100.0 / used
        per_robot: dict[str, float] = defaultdict(float)
        for row in logs.legs:
            if row.get("kind", "transit") == "transit":
                legs[row["robot"]].append(row)
            else:
                per_robot[row["robot"]] += row["energy_wh"]
        for robot, wh in per_robot.items():
            overheads[robot].append(wh)
        seen = set()
        for row in logs.inspections:
            if (row["robot"], row["site"]) not in seen:
                seen.add((row["robot"], row["site"]))
                inspections[row["robot"]].append(row["energy_wh"])
    result = []
    for robot in sorted(legs):
        cost = np.array([row["planned_cost"] for row in legs[robot]])
        energy = np.array([row["energy_wh"] for row in legs[robot]])
        time = np.array([row["flight_time_s"] for row in legs[robot]])
        energy_fit, time_fit = linear_fit(cost, energy), linear_fit(cost, time)
        wh_cost, wh_leg, energy_r = energy_fit.slope, energy_fit.intercept, energy_fit.r
        s_cost, s_leg, time_r = time_fit.slope, time_fit.intercept, time_fit.r
        result.append(
            RobotCalibration(
                robot=robot,
                legs=int(cost.size),
                wh_per_cost=wh_cost,
                wh_per_leg=wh_leg,
                s_per_cost=s_cost,
                s_per_leg=s_leg,
                energy_r=energy_r,
                time_r=time_r,
                takeoff_landing_wh=float(np.mean(overheads[robot])) if overheads[robot] else 0.0,
                inspection_wh=float(np.mean(inspections[robot])) if inspections[robot] else 0.0,
                capacity_wh=capacity.get(robot, math.nan),
            )
        )
    return result


# --- the airframe's power model, fitted to flown power ------------------------------------

#: A hover sample: airborne, horizontal speed under this, m/s ...
HOVER_MAX_SPEED_M_S = 0.5
#: ... and climb or sink rate under this, m/s (also the bound of level flight).
LEVEL_MAX_CLIMB_M_S = 0.3
#: Steady: horizontal acceleration under this, m/s^2, measured over +-`STEADY_WINDOW_S`.
STEADY_MAX_ACCEL_M_S2 = 0.5
STEADY_WINDOW_S = 1.0
#: Seconds dropped at each end of every airborne stretch: the take-off and landing transients,
#: and ground idle that an armed-only flight state counts as flight.
AIRBORNE_EDGE_S = 3.0
#: Width of the horizontal-speed bins of level flight, m/s; the first starts at the hover bound.
SPEED_BIN_M_S = 1.0
#: Fewest hover samples, and fewest samples in a speed bin, that are fitted.
MIN_HOVER_SAMPLES = 20
MIN_BIN_SAMPLES = 10
#: Fewest speed bins, and the least speed the fastest must reach, m/s: below a few m/s the
#: drag area changes the power by too little to be told from noise.
MIN_SPEED_BINS = 3
MIN_TOP_SPEED_M_S = 4.0


class CalibrationError(InputError):
    """The logs hold too little steady flight to fit the power model, or an impossible one."""


@dataclass(frozen=True)
class SpeedBin:
    """Steady level flight around one speed: ``samples`` samples, median power measured and
    the fitted model's power at their mean speed, W."""

    speed_m_s: float
    samples: int
    measured_w: float
    model_w: float

    @property
    def residual_w(self) -> float:
        """Return measured minus model, W."""
        return self.measured_w - self.model_w


@dataclass(frozen=True)
class PowerFit:
    """The fitted airframe and how well its power model matches the logs.

    ``airframe`` is the base airframe with ``figure_of_merit`` (from ``hover_power_w``) and
    ``frontal_area_drag_m2`` (from ``bins``) replaced; everything else is held as given.
    """

    airframe: Airframe
    hover_power_w: float
    hover_samples: int
    bins: tuple[SpeedBin, ...]

    @property
    def rms_residual_w(self) -> float:
        """Return the root-mean-square residual over the speed bins, W."""
        return float(np.sqrt(np.mean([b.residual_w**2 for b in self.bins])))


def level_flight_power_w(airframe: Airframe, speed_m_s: ArrayLike) -> FloatArray:
    """Return the model's electrical power in steady level flight at ground speeds, calm air, W.

    Steady: the thrust carries the weight and balances the drag, T = sqrt(W^2 + D(V)^2).
    """
    speed = np.atleast_1d(np.asarray(speed_m_s, dtype=float))
    drag = np.array([airframe.drag_n(v) for v in speed.tolist()])
    thrust = np.hypot(airframe.weight_n, drag)
    velocity = np.stack([speed, np.zeros_like(speed), np.zeros_like(speed)], axis=1)
    return RotaryWingPower(airframe).update_numpy(velocity, thrust / airframe.mass_kg)


def _steady(series: PowerSeries) -> BoolArray:
    """Return the mask of airborne, steady (unaccelerated) samples away from stretch ends."""
    t, flying = series.t_s, series.airborne
    edges = np.flatnonzero(np.diff(flying.astype(np.int8))) + 1
    keep = flying.copy()
    for stretch in np.split(np.arange(t.size), edges):
        if stretch.size and flying[stretch[0]]:
            start, end = t[stretch[0]], t[stretch[-1]]
            inner = (t[stretch] >= start + AIRBORNE_EDGE_S) & (t[stretch] <= end - AIRBORNE_EDGE_S)
            keep[stretch] = inner
    if t.size < 2:
        return np.zeros(t.size, dtype=bool)
    accel = np.zeros(t.size)
    for v in (series.v_north_m_s, series.v_east_m_s):
        ahead = np.interp(t + STEADY_WINDOW_S, t, v)
        behind = np.interp(t - STEADY_WINDOW_S, t, v)
        accel = np.hypot(accel, (ahead - behind) / (2.0 * STEADY_WINDOW_S))
    level = np.abs(series.v_up_m_s) < LEVEL_MAX_CLIMB_M_S
    return np.asarray(keep & level & (accel < STEADY_MAX_ACCEL_M_S2), dtype=bool)


def fit_power(all_series: list[PowerSeries], base: Airframe = F450_CLASS) -> PowerFit:
    """Fit the figure of merit and the flat-plate drag area of ``base`` to flown power.

    The figure of merit comes from the median hover power: P_hover = P_ideal(0, W) / (FoM eta)
    (`uavmrta.costs.power`), with the drivetrain efficiency held at ``base``'s (hover power
    fixes only their product). The drag area is then the least-squares fit of the model's
    level-flight power to the median power of each speed bin, everything else held. Raises
    `CalibrationError` saying what is short.
    """
    sources = [s.source for s in all_series]
    where = ", ".join(sources) if len(sources) <= 3 else f"{len(sources)} flights"
    speed = np.concatenate([s.horizontal_speed_m_s for s in all_series])
    power = np.concatenate([s.power_w for s in all_series])
    steady = np.concatenate([_steady(s) for s in all_series])
    hover = steady & (speed < HOVER_MAX_SPEED_M_S)
    if hover.sum() < MIN_HOVER_SAMPLES:
        raise CalibrationError(
            f"too few steady hover samples: {int(hover.sum())}, need {MIN_HOVER_SAMPLES} "
            f"(airborne, |v| < {HOVER_MAX_SPEED_M_S} m/s, |vz| < {LEVEL_MAX_CLIMB_M_S} m/s, "
            f"unaccelerated, {AIRBORNE_EDGE_S:g} s from take-off and landing)",
            location=where,
        )
    hover_w = float(np.median(power[hover]))
    ideal = float(ideal_induced_power_w(0.0, base.weight_n, base.disc_area_m2))
    merit = ideal / (base.drivetrain_efficiency * hover_w)
    if not merit * base.induced_power_factor <= 1.0:
        raise CalibrationError(
            f"a hover power of {hover_w:.1f} W is below what momentum theory allows for "
            f"{base.mass_kg:g} kg on {base.rotor_count} x {base.rotor_diameter_m:g} m rotors "
            f"({ideal * base.induced_power_factor / base.drivetrain_efficiency:.1f} W at a "
            f"drivetrain efficiency of {base.drivetrain_efficiency:g}): check --mass-kg, "
            "--rotors and --rotor-diameter-m",
            location=where,
        )
    hovering = replace(base, figure_of_merit=merit)
    edges = np.arange(HOVER_MAX_SPEED_M_S, float(np.max(speed)) + SPEED_BIN_M_S, SPEED_BIN_M_S)
    level = steady & (speed >= HOVER_MAX_SPEED_M_S)
    which = np.digitize(speed, edges)
    groups = [
        (float(np.mean(speed[m])), int(m.sum()), float(np.median(power[m])))
        for m in (level & (which == k) for k in range(1, edges.size + 1))
        if m.sum() >= MIN_BIN_SAMPLES
    ]
    if len(groups) < MIN_SPEED_BINS or groups[-1][0] < MIN_TOP_SPEED_M_S:
        raise CalibrationError(
            f"too little steady level flight: {len(groups)} speed bin(s) of "
            f"{MIN_BIN_SAMPLES}+ samples up to "
            f"{groups[-1][0] if groups else 0.0:.1f} m/s, need {MIN_SPEED_BINS} up to "
            f"{MIN_TOP_SPEED_M_S:g} m/s or more (|vz| < {LEVEL_MAX_CLIMB_M_S} m/s, "
            f"|a| < {STEADY_MAX_ACCEL_M_S2} m/s^2)",
            location=where,
        )
    speeds = np.array([g[0] for g in groups])
    measured = np.array([g[2] for g in groups])

    def with_area(area: float) -> Airframe:
        return replace(hovering, frontal_area_drag_m2=area)

    solution = least_squares(
        lambda x: level_flight_power_w(with_area(float(x[0])), speeds) - measured,
        x0=[base.frontal_area_drag_m2],
        bounds=([0.0], [np.inf]),
    )
    fitted = with_area(float(solution.x[0]))
    model = level_flight_power_w(fitted, speeds)
    bins = tuple(
        SpeedBin(speed_m_s=g[0], samples=g[1], measured_w=g[2], model_w=float(w))
        for g, w in zip(groups, model, strict=True)
    )
    return PowerFit(fitted, hover_w, int(hover.sum()), bins)


def airframe_block(airframe: Airframe) -> str:
    """Return the mission file's ``airframe:`` block for ``airframe``, YAML, to paste."""
    values = (
        ("mass_kg", airframe.mass_kg),
        ("rotors", airframe.rotor_count),
        ("rotor_diameter_m", airframe.rotor_diameter_m),
        ("frontal_area_m2", airframe.frontal_area_drag_m2),
        ("figure_of_merit", airframe.figure_of_merit),
        ("drivetrain_efficiency", airframe.drivetrain_efficiency),
    )
    lines = ["airframe:"]
    for key, value in values:
        text = str(value) if isinstance(value, int) else f"{value:.4g}"
        lines.append(f"  {key}: {text}")
    return "\n".join(lines) + "\n"
