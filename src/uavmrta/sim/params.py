"""The batch simulator's tunables, `SimulationParams`, in SI units.

The flight core (`sim.simulator`) and the parts of the simulator below it read them, and so do
the fleet and the exports; in a module of their own, any of them can import the tunables
without importing the flight core (and the flight core can import those parts).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from uavmrta.costs.clearance import DEFAULT_CONTOUR_CLEARANCE_M
from uavmrta.mission.airframe import DEFAULT_DESCENT_SPEED_M_S
from uavmrta.sim.avoidance import DEFAULT_REPULSIVE_SPEED_M_S, DEFAULT_SAFETY_DISTANCE_M
from uavmrta.sim.control import ControllerGains
from uavmrta.sim.dynamics import GpsNoiseParams


@dataclass(frozen=True)
class SimulationParams:
    """Tunables of the batch simulator, SI units.

    What belongs to a vehicle is not here but in the mission, its one source: each UAV flies
    its robot's airframe (`Robot.airframe`: mass, rotors, drag, limits, battery), cruise and
    inspection speeds and altitude, the same values the planner's flight costs read.

    Attributes:
        sample_rate_hz: rate of the recorded time series, Hz.
        waypoint_acceptance_m: horizontal distance at which a transit waypoint counts as
            reached and the next one becomes the target, m (about the 5 m/s UAV's braking
            distance with the controller's D-bar of 5 m, so it turns without stopping).
        arrival_tolerance_m: distance to a contour entry point or to the pad (horizontal) at
            which the UAV counts as there, m.
        altitude_tolerance_m: height error at which the take-off is over, m.
        descent_speed_m_s: landing descent rate, m/s (the target stays this far below the
            measured height, so GPS height bias cannot leave the UAV hovering above the pad).
        safety_distance_m: the avoidance D-bar, m; also the least pad spacing at the depot.
        repulsive_speed_m_s: the avoidance V-bar, m/s.
        clearance_m: waypoint shortcut clearance from blocked cells, m (None: route default).
        contour_clearance_m: least distance of a flown inspection contour from blocked cells,
            m; a site contour closer to a wall is shrunk to fit (`inspection_contour`).
        gains: the controller's gains; the cruise speed is replaced per robot by its speed.
        gps: GPS noise (None: u-blox M8-like defaults).
    """

    sample_rate_hz: float = 2.0
    waypoint_acceptance_m: float = 3.0
    arrival_tolerance_m: float = 1.0
    altitude_tolerance_m: float = 1.0
    descent_speed_m_s: float = DEFAULT_DESCENT_SPEED_M_S
    safety_distance_m: float = DEFAULT_SAFETY_DISTANCE_M
    repulsive_speed_m_s: float = DEFAULT_REPULSIVE_SPEED_M_S
    clearance_m: float | None = None
    contour_clearance_m: float = DEFAULT_CONTOUR_CLEARANCE_M
    gains: ControllerGains = field(default_factory=ControllerGains)
    gps: GpsNoiseParams | None = None
