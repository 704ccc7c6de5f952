"""Flight costs: what a robot's take-off, landing and each inspection stop take, in its cost unit.

The paper prices a tour by its transit alone (the Dijkstra costs of `uavmrta.costs.site_costs`).
A real flight also climbs to its flight level, flies one turn of each site's contour and lands;
on random missions those took about half of each UAV's time and energy. ``--costs flight`` adds
them, each robot in its own unit (the unit its transit costs are in, cells times its cost
factor), so that the planner's numbers keep their scale and the two models compare:

- MinSum (patrol) minimises energy: a stop counts the cost units of transit that use the same
  energy, ``stop_energy_wh / transit_energy_wh_per_unit``.
- MinMax (emergency) minimises the longest flight time: a stop counts the cost units of transit
  that take the same time, ``stop_time_s / transit_time_s_per_unit``.

One stop at a site covers every task the robot does there (the simulator flies the contour once
with all its sensors), so the service belongs to a visit, not to a task; index 0 is the depot,
whose "stop" is the take-off and the landing. The physics is the simulator's own: the same
power model (`uavmrta.costs.power`), the same contour after clearance shrinking
(`uavmrta.costs.clearance.inspection_contour`) and the same speeds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from uavmrta.costs.clearance import DEFAULT_CONTOUR_CLEARANCE_M, inspection_contour
from uavmrta.costs.contour import FourierContour
from uavmrta.costs.power import RotaryWingPower
from uavmrta.mission.airframe import (
    DEFAULT_CLIMB_SPEED_M_S,
    DEFAULT_DESCENT_SPEED_M_S,
    Airframe,
)
from uavmrta.mission.model import Mission

CostModel = Literal["transit", "flight"]

#: The landing's mean descent speed over its set rate: the controller's position integrator
#: speeds the descent from 1 to 2 m/s over the first 20 s (`uavmrta.sim.predict.landing_time_s`
#: works it out; at the default 30 m the landing takes 20 s, 1.5 m/s on average).
LANDING_SPEED_UP = 1.5
COST_MODELS: tuple[CostModel, ...] = ("transit", "flight")

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class FlightCosts:
    """Per robot k and site i, what a stop takes, and the rates of the robot's transit.

    Attributes:
        stop_time_s, stop_energy_wh: (R, A) one stop at site i (one turn of its contour, at
            the rate the simulator turns it, `turn_distance_m`);
            column 0 is the take-off and landing at the depot.
        transit_time_s_per_unit, transit_energy_wh_per_unit: (R,) time and energy of one
            cost unit of transit at the robot's cruise speed.
    """

    stop_time_s: FloatArray
    stop_energy_wh: FloatArray
    transit_time_s_per_unit: FloatArray
    transit_energy_wh_per_unit: FloatArray

    def __post_init__(self) -> None:
        for array in (
            self.stop_time_s,
            self.stop_energy_wh,
            self.transit_time_s_per_unit,
            self.transit_energy_wh_per_unit,
        ):
            array.setflags(write=False)

    def estimate(
        self, robot: int, transit_cost: float, sites: Sequence[int]
    ) -> tuple[float, float]:
        """Return the (time s, energy Wh) the costs give a robot's tour: its transit, in cost
        units, at the robot's rates, plus a stop at each of ``sites`` and the take-off and
        landing. What the planner's numbers mean in seconds and watt-hours."""
        stops = [0, *sites]
        return (
            transit_cost * float(self.transit_time_s_per_unit[robot])
            + float(self.stop_time_s[robot, stops].sum()),
            transit_cost * float(self.transit_energy_wh_per_unit[robot])
            + float(self.stop_energy_wh[robot, stops].sum()),
        )

    def service_cost(self, objective: str) -> FloatArray:
        """Return the (R, A) service cost of a stop in cost units: energy-equivalent transit
        under MinSum, time-equivalent under MinMax."""
        if objective == "minsum":
            return self.stop_energy_wh / self.transit_energy_wh_per_unit[:, None]
        return self.stop_time_s / self.transit_time_s_per_unit[:, None]


def flight_costs(
    mission: Mission, *, clearance_m: float = DEFAULT_CONTOUR_CLEARANCE_M
) -> FlightCosts:
    """Return the take-off, landing and stop costs of every robot of a mission."""
    grid = mission.grid
    num_robots, num_sites = len(mission.robots), len(mission.sites)
    contour_m = np.zeros(num_sites)
    for i, site in enumerate(mission.sites):
        if not site.is_depot:
            contour, _ = inspection_contour(grid, site, clearance_m)
            contour_m[i] = turn_distance_m(contour)
    stop_time = np.zeros((num_robots, num_sites))
    stop_energy = np.zeros((num_robots, num_sites))
    time_per_unit = np.zeros(num_robots)
    energy_per_unit = np.zeros(num_robots)
    for k, robot in enumerate(mission.robots):
        af = robot.airframe
        altitude = robot.altitude if robot.altitude is not None else mission.georef.flight_altitude
        cruise_w = level_power_w(af, robot.speed)
        inspect_w = level_power_w(af, robot.inspection_speed)
        hover_w = level_power_w(af, 0.0)
        climb_s = altitude / DEFAULT_CLIMB_SPEED_M_S
        descent_s = altitude / (LANDING_SPEED_UP * DEFAULT_DESCENT_SPEED_M_S)
        stop_time[k] = contour_m / robot.inspection_speed
        stop_energy[k] = inspect_w * stop_time[k] / 3600.0
        stop_time[k, 0] = climb_s + descent_s
        climb_j = af.weight_n * altitude / af.drivetrain_efficiency
        stop_energy[k, 0] = (hover_w * (climb_s + descent_s) + climb_j) / 3600.0
        time_per_unit[k] = grid.cell_size / (robot.cost_factor * robot.speed)
        energy_per_unit[k] = cruise_w * time_per_unit[k] / 3600.0
    return FlightCosts(stop_time, stop_energy, time_per_unit, energy_per_unit)


def level_power_w(airframe: Airframe, ground_speed_m_s: float) -> float:
    """Return the electrical power of steady level flight at a speed in calm air, W: thrust
    balancing weight and drag."""
    drag = airframe.drag_n(ground_speed_m_s)
    thrust_per_kg = np.hypot(airframe.weight_n, drag) / airframe.mass_kg
    velocity = np.array([[ground_speed_m_s, 0.0, 0.0]])
    return float(RotaryWingPower(airframe).update(velocity, np.array([thrust_per_kg]))[0])


def turn_distance_m(contour: FourierContour, samples: int = 720) -> float:
    """Return the integral of the contour's distance d(beta) over one turn of its bearing, m.

    The simulator moves an inspection's target point on at ``inspection_speed / d`` rad/s in
    bearing (`uavmrta.sim.mission_state`), so one turn takes this over the speed: the contour's
    length for a circle, less for a contour whose distance varies (d is floored at 0.5 m as
    there).
    """
    beta = np.linspace(0.0, 2.0 * np.pi, samples, endpoint=False)
    return float(np.mean(np.maximum(contour.radius_at(beta), 0.5)) * 2.0 * np.pi)


def contour_length_m(contour: FourierContour) -> float:
    """Return the length of one turn of a Fourier contour, m (sampled at 360 points)."""
    beta = np.linspace(0.0, 2.0 * np.pi, 361)
    points = contour.point_at(beta, np.zeros(2))
    return float(np.sum(np.hypot(*np.diff(points, axis=0).T)))
