"""Wind at plan time: what a steady wind does to each leg's energy, and which legs it forbids.

A multirotor's controller holds its cruise ground speed along the leg (the simulator's does),
so in a wind w the air moves past it at a = V d - w (d the leg's heading, V the cruise speed):
the time of a leg does not change, its power does, from P(V) to P(|a|) (the power model of
`uavmrta.costs.power` in steady level flight, `uavmrta.costs.flight.level_power_w`). The
airframe can hold at most the airspeed at which its thrust, tilted to the tilt limit, balances
the drag (`max_airspeed_m_s`); a leg needing more cannot be flown at its cruise speed, and one
needing most of it leaves nothing for gusts.

The legs are the Dijkstra cell paths of `uavmrta.costs.site_costs`: on a 4- or 8-connected grid
a path is made of at most 8 headings, so a leg is summarised by how far it flies along each, and
every robot's factors follow from its airspeed need per heading.

Wind direction follows the meteorological convention: the bearing the wind blows *from*, degrees
clockwise from north (a wind "from 90" blows from the east towards the west).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from uavmrta.costs.flight import level_power_w
from uavmrta.costs.site_costs import SiteCosts
from uavmrta.errors import InfeasibleError
from uavmrta.mission.airframe import Airframe
from uavmrta.mission.model import Mission

FloatArray = NDArray[np.float64]

#: Largest wind speed accepted, m/s: 40 m/s (78 kt) is hurricane force, far beyond any multirotor.
MAX_WIND_SPEED_M_S = 40.0

#: Share of the airframe's largest airspeed above which a leg is flyable but warned about: the
#: remaining 20 % is what the controller has for gusts (Dryden sigma_u is about 15-20 % of the
#: mean wind at 10-30 m, `uavmrta.sim.dynamics.GustParams.dryden_low_altitude`) and for turns.
WARN_MARGIN = 0.8

# The 9 (dx, dy) moves of a cell path, indexed (dx + 1) * 3 + (dy + 1); index 4 (no move) is
# unused. The reverse of move b is move 8 - b.
_MOVES = np.array([(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)], dtype=float)
_MOVE_LENGTH = np.hypot(_MOVES[:, 0], _MOVES[:, 1])
_HEADINGS = _MOVES / np.where(_MOVE_LENGTH > 0.0, _MOVE_LENGTH, 1.0)[:, None]


@dataclass(frozen=True)
class Wind:
    """A steady horizontal wind.

    Attributes:
        speed_m_s: mean wind speed at the flight altitude, m/s, in [0, 40].
        from_deg: the bearing it blows from, degrees clockwise from north (0: a north wind).
    """

    speed_m_s: float
    from_deg: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed_m_s) and 0.0 <= self.speed_m_s <= MAX_WIND_SPEED_M_S):
            raise ValueError(
                f"wind speed must be a number of m/s in [0, {MAX_WIND_SPEED_M_S:g}], "
                f"got {self.speed_m_s}"
            )
        if not math.isfinite(self.from_deg):
            raise ValueError(f"wind direction must be a number of degrees, got {self.from_deg}")

    @property
    def velocity_en_m_s(self) -> FloatArray:
        """Return the velocity the air moves with, (east, north) m/s: towards from_deg + 180."""
        bearing = math.radians(self.from_deg)
        return np.array([-math.sin(bearing), -math.cos(bearing)]) * self.speed_m_s


def max_airspeed_m_s(airframe: Airframe) -> float:
    """Return the largest airspeed of steady level flight, m/s: where the horizontal thrust at the
    tilt limit, W tan(tilt), equals the drag m k_r V + 0.5 rho S_FP V^2 (14.0 m/s for the
    default airframe at 30 deg); infinite for a drag-free airframe."""
    push = airframe.weight_n * math.tan(airframe.max_tilt_rad)
    linear, quadratic = airframe.linear_drag_kg_s, airframe.quadratic_drag_kg_m
    if quadratic > 0.0:
        return (-linear + math.sqrt(linear * linear + 4.0 * quadratic * push)) / (2.0 * quadratic)
    return push / linear if linear > 0.0 else math.inf


def needed_airspeed_m_s(
    ground_speed_m_s: float, heading_en: NDArray[np.float64], wind: Wind
) -> FloatArray:
    """Return the airspeed that holds a ground speed along headings in a wind, m/s.

    ``heading_en`` holds unit (east, north) vectors, shape (..., 2); the result is |V d - w|.
    """
    air = ground_speed_m_s * np.asarray(heading_en, dtype=float) - wind.velocity_en_m_s
    return np.asarray(np.hypot(air[..., 0], air[..., 1]), dtype=float)


def leg_moves(site_costs: SiteCosts, robot: int, origin: int, target: int) -> FloatArray:
    """Return how many cells of each of the 9 moves robot ``robot``'s path ``origin`` ->
    ``target`` makes, shape (9,) (all zero when unreachable or the same cell)."""
    cells = np.array(site_costs.path(robot, origin, target), dtype=np.int64).reshape(-1, 2)
    steps = np.diff(cells, axis=0)
    index = (steps[:, 0] + 1) * 3 + (steps[:, 1] + 1)
    return np.bincount(index, minlength=9).astype(float)


def wind_leg_factors(
    mission: Mission, site_costs: SiteCosts, wind: Wind
) -> tuple[FloatArray, FloatArray]:
    """Return each robot's legs' wind factors, both of shape (R, A, A) and symmetric.

    ``energy_factor[k, i, j]``: the leg's energy in the wind over its energy in calm air, both
    at the robot's cruise ground speed, averaged over the two directions. The planner's solvers
    assume c(i, j) = c(j, i), so the factor is that of the round trip; the exact energy of one
    direction (an into-wind leg costs more than its way back) is the flight predictor's to give.
    ``margin[k, i, j]``: the largest airspeed the leg needs, in either direction, over the
    airframe's largest (`max_airspeed_m_s`); above 1 the leg cannot be flown at cruise speed.
    Calm air gives exactly 1 and 0; a leg of no length or unreachable gives 1 and 0.
    """
    num_robots, num_sites = len(mission.robots), len(mission.sites)
    energy = np.ones((num_robots, num_sites, num_sites))
    margin = np.zeros((num_robots, num_sites, num_sites))
    if wind.speed_m_s == 0.0:
        return energy, margin
    upper = np.triu_indices(num_sites, 1)
    moves_by_map: dict[int, FloatArray] = {}
    for k, robot in enumerate(mission.robots):
        m = int(site_costs.robot_map[k])
        if m not in moves_by_map:  # the paths of a map, once (robots of one map share them)
            moves_by_map[m] = np.array(
                [leg_moves(site_costs, k, int(i), int(j)) for i, j in zip(*upper, strict=True)]
            ).reshape(-1, 9)
        length = moves_by_map[m] * _MOVE_LENGTH  # (legs, 9) in cells
        total = length.sum(axis=1)
        need = needed_airspeed_m_s(robot.speed, _HEADINGS, wind)
        calm_w = level_power_w(robot.airframe, robot.speed)
        ratio = np.array([level_power_w(robot.airframe, float(a)) for a in need]) / calm_w
        both_ways = length @ (ratio + ratio[::-1]) / 2.0
        factor = np.where(total > 0.0, both_ways / np.where(total > 0.0, total, 1.0), 1.0)
        worst = np.where(length > 0.0, np.maximum(need, need[::-1]), 0.0).max(axis=1, initial=0.0)
        for out, values in (
            (energy[k], factor),
            (margin[k], worst / max_airspeed_m_s(robot.airframe)),
        ):
            out[upper] = values
            out.T[upper] = values
    return energy, margin


def priced_transit(cost: FloatArray, energy_factor: FloatArray) -> FloatArray:
    """Return transit costs ``cost[k, i, j]`` priced with the wind, in the same unit.

    For energy-priced objectives and budgets (MinSum): the calm-air cost times the leg's energy
    factor. Time (MinMax) is unchanged by a wind the airframe can hold, since the controller
    keeps its cruise ground speed. Unreachable legs stay infinite.
    """
    if cost.shape != energy_factor.shape:
        raise ValueError(f"cost {cost.shape} and energy factor {energy_factor.shape} differ")
    return np.asarray(cost * energy_factor, dtype=float)


Severity = Literal["refuse", "warn"]


@dataclass(frozen=True)
class WindProblem:
    """A leg (or a site's inspection contour) whose airspeed need nears or exceeds the airframe's.

    Attributes:
        severity: ``refuse`` above the airframe's largest airspeed, ``warn`` above
            `WARN_MARGIN` of it.
        robot: the robot's id.
        origin, target: the leg's site ids (the same site twice for an inspection contour).
        needed_m_s: the largest airspeed the leg needs, m/s.
        available_m_s: the airframe's largest airspeed, m/s.
    """

    severity: Severity
    robot: str
    origin: str
    target: str
    needed_m_s: float
    available_m_s: float

    def __str__(self) -> str:
        where = (
            f"inspection of {self.origin}"
            if self.origin == self.target
            else f"leg {self.origin} - {self.target}"
        )
        return (
            f"robot {self.robot} {where}: needs {self.needed_m_s:.2f} m/s of airspeed, the "
            f"airframe holds {self.available_m_s:.2f} m/s "
            f"({100.0 * self.needed_m_s / self.available_m_s:.0f} %)"
        )


def wind_check(mission: Mission, site_costs: SiteCosts, wind: Wind) -> list[WindProblem]:
    """Return the legs and inspection contours the wind makes unflyable or marginal, worst first.

    Only what a robot may fly is checked: legs between the depot and the sites where it can do
    a task (it carries the sensor and can reach them); at such a site also the contour, which
    it flies on every heading at its inspection speed, so that it needs the wind speed plus that.
    """
    _, margin = wind_leg_factors(mission, site_costs, wind)
    problems: list[WindProblem] = []
    depot = next(i for i, site in enumerate(mission.sites) if site.is_depot)
    for k, robot in enumerate(mission.robots):
        available = max_airspeed_m_s(robot.airframe)
        serves = [
            i
            for i, site in enumerate(mission.sites)
            if site.is_depot
            or (
                set(site.measurements) & set(robot.sensors)
                and np.isfinite(site_costs.cost[k, depot, i])
            )
        ]
        for n, i in enumerate(serves):
            for j in serves[n + 1 :]:
                _add(problems, robot.id, mission, i, j, margin[k, i, j] * available, available)
            if not mission.sites[i].is_depot:
                contour = wind.speed_m_s + robot.inspection_speed
                _add(problems, robot.id, mission, i, i, contour, available)
    # Worst first, and each robot's worst before any robot's second: a capped list still
    # names every robot the wind stops.
    problems.sort(key=lambda p: (p.severity != "refuse", -p.needed_m_s / p.available_m_s))
    rank: dict[tuple[str, str], int] = {}
    ranked = []
    for p in problems:
        n = rank[p.severity, p.robot] = rank.get((p.severity, p.robot), -1) + 1
        ranked.append((p.severity != "refuse", n))
    return [p for _, p in sorted(zip(ranked, problems, strict=True), key=lambda x: x[0])]


def require_flyable(
    mission: Mission, site_costs: SiteCosts, wind: Wind, *, max_lines: int = 20
) -> list[str]:
    """Return the warning lines for legs the wind makes marginal (none: empty); raise if it
    makes any unflyable.

    Raises:
        InfeasibleError: naming, one line each, the robots and legs that need more airspeed
            than their airframe holds (at most ``max_lines`` of them, then how many more).
    """
    problems = wind_check(mission, site_costs, wind)
    refused = [p for p in problems if p.severity == "refuse"]
    shown = refused or problems
    if not shown:
        return []
    what = (
        "more than the airframe can fly against at cruise speed on"
        if refused
        else f"beyond {WARN_MARGIN:.0%} of the airframe's airspeed on"
    )
    lines = [
        f"a wind of {wind.speed_m_s:g} m/s from {wind.from_deg:g} deg is {what} "
        f"{len(shown)} leg(s):"
    ]
    lines += [f"  {p}" for p in shown[:max_lines]]
    if len(shown) > max_lines:
        lines.append(f"  ... and {len(shown) - max_lines} more")
    if refused:
        raise InfeasibleError("\n".join(lines))
    return lines


def _add(
    problems: list[WindProblem],
    robot: str,
    mission: Mission,
    origin: int,
    target: int,
    needed: float,
    available: float,
) -> None:
    if needed > available:
        severity: Severity = "refuse"
    elif needed > WARN_MARGIN * available:
        severity = "warn"
    else:
        return
    sites = mission.sites
    problems.append(
        WindProblem(severity, robot, sites[origin].id, sites[target].id, needed, available)
    )
