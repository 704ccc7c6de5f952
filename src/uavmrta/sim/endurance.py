"""On-board endurance check: does a UAV's remaining route plus return fit its battery?

Each UAV predicts, from what it knows on board (its position, its route, its battery reading),
the energy of the rest of its flight with the energy model the flight predictions use
(`uavmrta.sim.predict`, over `uavmrta.costs.power`):

- transit: the path still to fly (from where it is along its current leg's waypoints, then
  every later leg's) at its cruise speed, at the pack power of steady level flight
  (`uavmrta.costs.flight.level_power_w` plus the battery's I^2 R, `drawn_power_w`);
- inspections: one turn of each stop's flown contour still ahead (`inspection_energy_wh`),
  the stop it is at counted whole;
- landing: the descent's time (`landing_time_s`) at hover power; a UAV still climbing pays the
  rest of its climb, W h / eta plus hover for the climb's time.

The prediction leaves out the speed changes, the GPS wander, avoidance and wind, so it is
raised by `ENDURANCE_MARGIN`. **Give-up rule**: when the raised prediction exceeds the energy
above the landing reserve, the UAV gives up its stops ahead, the one that saves the most
energy per task first (its inspection plus the detour to it, straight lines), until the rest
fits; the stop it is inspecting is never given up. The tasks given up go to the re-allocation
(`uavmrta.sim.reallocation`), in which the UAV takes part with the budget it has left.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavmrta.costs.contour import FourierContour
from uavmrta.costs.flight import level_power_w
from uavmrta.costs.power import drawn_power_w
from uavmrta.mission.airframe import DEFAULT_CLIMB_SPEED_M_S, Airframe
from uavmrta.mission.model import Robot
from uavmrta.sim.params import SimulationParams
from uavmrta.sim.predict import inspection_energy_wh, landing_time_s

#: The share the prediction is raised by before it is compared with the battery: the
#: prediction's own errors (speed changes and GPS wander, a few %; `benchmarks/results/
#: predictions.md`: within 4 % on whole flights) plus avoidance and wind, which it leaves out.
ENDURANCE_MARGIN = 0.10

_J_PER_WH = 3600.0


@dataclass(frozen=True)
class StopAhead:
    """A stop still ahead of a UAV: its site index, the tasks there, its centre (ENU m, east,
    north) and the path flown to it (waypoints, m, from the previous stop or where it is)."""

    site: int
    tasks: tuple[int, ...]
    centre: NDArray[np.float64]
    path: NDArray[np.float64]
    committed: bool  # the stop it is at: never given up


@dataclass(frozen=True)
class Endurance:
    """A UAV's endurance check: the energy it predicts it needs (raised by the margin), what
    it has above its reserve, Wh, and the stops it gives up (empty: it fits)."""

    needed_wh: float
    available_wh: float
    given_up: tuple[StopAhead, ...]

    @property
    def fits(self) -> bool:
        return not self.given_up and self.needed_wh <= self.available_wh


def _pack_w(airframe: Airframe, load_w: float) -> float:
    # What the pack gives up for a load at its terminals, W (the load plus I^2 R).
    return float(
        drawn_power_w(
            load_w, airframe.battery_nominal_voltage_v, airframe.battery_internal_resistance_ohm
        )
    )


def _length_m(path: NDArray[np.float64]) -> float:
    return float(np.hypot(*np.diff(path, axis=0).T).sum()) if path.shape[0] > 1 else 0.0


def route_energy_wh(
    robot: Robot,
    stops: Sequence[StopAhead],
    home_path: NDArray[np.float64],
    contours: dict[int, FourierContour],
    params: SimulationParams,
    altitude_m: float,
    climb_left_m: float = 0.0,
) -> float:
    """Return the predicted energy of flying ``stops`` (their paths, their inspections), then
    ``home_path`` and the landing, Wh, before the margin (see the module docstring)."""
    af = robot.airframe
    cruise_w = _pack_w(af, level_power_w(af, robot.speed))
    hover_w = _pack_w(af, level_power_w(af, 0.0))
    metres = sum(_length_m(s.path) for s in stops) + _length_m(home_path)
    joules = cruise_w * metres / robot.speed
    joules += sum(
        inspection_energy_wh(contours[s.site], robot.inspection_speed, af) * _J_PER_WH
        for s in stops
    )
    joules += hover_w * landing_time_s(params.gains, af, altitude_m, params.descent_speed_m_s)
    if climb_left_m > 0.0:
        joules += af.weight_n * climb_left_m / af.drivetrain_efficiency
        joules += hover_w * climb_left_m / DEFAULT_CLIMB_SPEED_M_S
    return joules / _J_PER_WH


def check_endurance(
    robot: Robot,
    stops: Sequence[StopAhead],
    home_path: NDArray[np.float64],
    start: NDArray[np.float64],
    contours: dict[int, FourierContour],
    params: SimulationParams,
    altitude_m: float,
    available_wh: float,
    climb_left_m: float = 0.0,
) -> Endurance:
    """Return the endurance check of a UAV at ``start`` (ENU m) with ``stops`` ahead, then
    ``home_path`` (the return leg's path to the pad, ENU m): the stops it gives up by the
    module's rule so that the rest fits ``available_wh``. Once a stop is given up, the rest is
    priced along straight lines between the stops kept."""
    raise_by = 1.0 + ENDURANCE_MARGIN
    home = home_path[-1]

    def needed(kept: Sequence[StopAhead], straight: bool) -> float:
        if not straight:
            return raise_by * route_energy_wh(robot, kept, home_path, contours, params,
                                              altitude_m, climb_left_m)  # fmt: skip
        points = [start, *(s.centre for s in kept), home]
        legs = [
            StopAhead(s.site, s.tasks, s.centre, np.vstack([a, s.centre]), s.committed)
            for a, s in zip(points[:-2], kept, strict=True)
        ]
        back = np.vstack([points[-2], home])
        return raise_by * route_energy_wh(robot, legs, back, contours, params, altitude_m,
                                          climb_left_m)  # fmt: skip

    full = needed(stops, straight=False)
    if full <= available_wh:
        return Endurance(full, available_wh, ())
    kept = list(stops)
    given: list[StopAhead] = []
    current = needed(kept, straight=True)
    while current > available_wh:
        best: tuple[float, int, float] | None = None
        for n, s in enumerate(kept):
            if s.committed:
                continue
            rest = needed(kept[:n] + kept[n + 1 :], straight=True)
            saving = (current - rest) / max(1, len(s.tasks))
            if best is None or saving > best[0]:
                best = (saving, n, rest)
        if best is None:
            break  # only the stop it is at is left: it flies that home
        _, n, current = best
        given.append(kept.pop(n))
    return Endurance(full if not given else current, available_wh, tuple(given))


def remaining_path(
    waypoints: NDArray[np.float64], position: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Return the rest of a leg's path from ``position`` (ENU m, east, north): from there to the
    first waypoint ahead, then on (the waypoint ahead: the one after the leg's point nearest
    the UAV)."""
    if waypoints.shape[0] < 2:
        return np.vstack([position, waypoints])
    a, b = waypoints[:-1], waypoints[1:]
    ab = b - a
    length2 = np.maximum((ab * ab).sum(axis=1), 1e-12)
    u = np.clip(((position - a) * ab).sum(axis=1) / length2, 0.0, 1.0)
    nearest = a + u[:, None] * ab
    segment = int(np.argmin(np.hypot(*(nearest - position).T)))
    return np.vstack([position, waypoints[segment + 1 :]])


def climb_left(altitude_m: float, height_m: float) -> float:
    """Return the climb still to do, m (0 at or above the flight level)."""
    return max(0.0, altitude_m - height_m) if math.isfinite(height_m) else altitude_m
