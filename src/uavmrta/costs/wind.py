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

The wind itself is the mission's (`uavmrta.mission.wind.Wind`, the meteorological convention).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from uavmrta.costs.flight import FlightCosts, level_power_w
from uavmrta.costs.site_costs import SiteCosts
from uavmrta.errors import InfeasibleError
from uavmrta.mission.airframe import Airframe
from uavmrta.mission.model import Mission, Robot
from uavmrta.mission.wind import Wind

FloatArray = NDArray[np.float64]

#: Share of the airframe's largest airspeed above which a leg is flyable but warned about: the
#: remaining 20 % is what the controller has for gusts (Dryden sigma_u is about 15-20 % of the
#: mean wind at 10-30 m, `uavmrta.sim.dynamics.GustParams.dryden_low_altitude`) and for turns.
WARN_MARGIN = 0.8

# The 9 (dx, dy) moves of a cell path, indexed (dx + 1) * 3 + (dy + 1); index 4 (no move) is
# unused. The reverse of move b is move 8 - b.
_MOVES = np.array([(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)], dtype=float)
_MOVE_LENGTH = np.hypot(_MOVES[:, 0], _MOVES[:, 1])
_HEADINGS = _MOVES / np.where(_MOVE_LENGTH > 0.0, _MOVE_LENGTH, 1.0)[:, None]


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
    return site_costs.move_counts(robot, origin, target).astype(float)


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


#: Headings over which an inspection contour's power in the wind is averaged (every 5 deg).
_CONTOUR_HEADINGS = np.stack(
    [
        np.cos(np.linspace(0, 2 * np.pi, 72, endpoint=False)),
        np.sin(np.linspace(0, 2 * np.pi, 72, endpoint=False)),
    ],
    axis=1,
)


def flight_costs_in_wind(flight: FlightCosts, mission: Mission, wind: Wind) -> FlightCosts:
    """Return the flight costs of `uavmrta.costs.flight` with each stop's energy in the wind.

    Two approximations, both of steady flight: an inspection contour is flown at the inspection
    ground speed on every heading alike, so its power is the mean over the headings of the
    power at the airspeed each needs (a contour's headings are not uniform, but a closed
    contour turns through all of them); the take-off and landing hover in the wind, so they
    draw the power of level flight at an airspeed of the wind speed (the climb and descent
    themselves unchanged). Times, and the transit rates (the cost unit), stay as in calm air.
    """
    energy = np.array(flight.stop_energy_wh, dtype=float)
    for k, robot in enumerate(mission.robots):
        af = robot.airframe
        need = needed_airspeed_m_s(robot.inspection_speed, _CONTOUR_HEADINGS, wind)
        contour_w = np.mean([level_power_w(af, float(a)) for a in need])
        energy[k, 1:] *= contour_w / level_power_w(af, robot.inspection_speed)
        hover_extra_w = level_power_w(af, wind.speed_m_s) - level_power_w(af, 0.0)
        energy[k, 0] += hover_extra_w * float(flight.stop_time_s[k, 0]) / 3600.0
    return replace(flight, stop_energy_wh=energy)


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


def leg_need_m_s(
    site_costs: SiteCosts, mission: Mission, k: int, i: int, j: int, wind: Wind
) -> float:
    """Return the largest airspeed robot k needs on its leg i - j, in either direction, m/s (0
    for a leg of no length or unreachable)."""
    moves = leg_moves(site_costs, k, i, j)
    need = needed_airspeed_m_s(mission.robots[k].speed, _HEADINGS, wind)
    return float(np.where(moves > 0.0, np.maximum(need, need[::-1]), 0.0).max(initial=0.0))


def contour_need_m_s(robot: Robot, wind: Wind) -> float:
    """Return the airspeed an inspection contour needs, m/s: it is flown on every heading at the
    inspection speed, so into the wind too."""
    return wind.speed_m_s + robot.inspection_speed


def wind_check(
    mission: Mission,
    site_costs: SiteCosts,
    wind: Wind,
    tours: Sequence[Sequence[int]] | None = None,
) -> list[WindProblem]:
    """Return the legs and inspection contours the wind makes unflyable or marginal, worst first.

    Without ``tours``, what a robot may fly is checked: legs between the depot and the sites
    where it can do a task (it carries the sensor and can reach them), and at such a site the
    contour. With ``tours`` (robot k's route ``tours[k]``, site indices without the depot, as
    a plan's solution holds them), only the legs and contours the tours fly.
    """
    problems: list[WindProblem] = []
    for k, robot in enumerate(mission.robots):
        available = max_airspeed_m_s(robot.airframe)
        if tours is None:
            serves = [0] + [
                i
                for i, site in enumerate(mission.sites)
                if not site.is_depot
                and set(site.measurements) & set(robot.sensors)
                and np.isfinite(site_costs.cost[k, 0, i])
            ]
            legs = [(i, j) for n, i in enumerate(serves) for j in serves[n + 1 :]]
            stops = serves[1:]
        else:
            route = [int(i) for i in tours[k]] if k < len(tours) else []
            stops = list(dict.fromkeys(route))
            path = [0, *route, 0] if route else []
            legs = list(dict.fromkeys(itertools.pairwise(path)))
        for i, j in legs:
            if i != j:
                need = leg_need_m_s(site_costs, mission, k, i, j, wind)
                _add(problems, robot.id, mission, i, j, need, available)
        for i in stops:
            _add(problems, robot.id, mission, i, i, contour_need_m_s(robot, wind), available)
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
    mission: Mission,
    site_costs: SiteCosts,
    wind: Wind,
    *,
    tours: Sequence[Sequence[int]] | None = None,
    max_lines: int = 20,
) -> list[str]:
    """Return the warning lines for legs the wind makes marginal (none: empty); raise if it
    makes any unflyable. ``tours``: only the legs a plan flies (`wind_check`).

    Raises:
        InfeasibleError: naming, one line each, the robots and legs that need more airspeed
            than their airframe holds (at most ``max_lines`` of them, then how many more).
    """
    problems = wind_check(mission, site_costs, wind, tours)
    refused = [p for p in problems if p.severity == "refuse"]
    shown = refused or problems
    if not shown:
        return []
    what = (
        "more than the airframe can fly against at cruise speed on"
        if refused
        else f"beyond {WARN_MARGIN:.0%} of the airframe's airspeed on"
    )
    flown = "" if tours is None else " the plan flies"
    lines = _listed(f"{_wind_name(wind)} is {what} {len(shown)} leg(s){flown}:", shown, max_lines)
    if refused:
        raise InfeasibleError("\n".join(lines))
    return lines


def unflyable_legs(mission: Mission, wind: Wind, margin: FloatArray) -> NDArray[np.bool_]:
    """Return which legs ``[k, i, j]`` robot k cannot fly in the wind: those needing more than
    its airframe's airspeed (``margin`` of `wind_leg_factors` above 1) and, for a robot whose
    inspection contour needs more, every leg to or from a site (it could not inspect there)."""
    unflyable = np.asarray(margin > 1.0)
    for k, robot in enumerate(mission.robots):
        if contour_need_m_s(robot, wind) > max_airspeed_m_s(robot.airframe):
            unflyable[k, 1:, :] = unflyable[k, :, 1:] = True
    diagonal = np.arange(len(mission.sites))
    unflyable[:, diagonal, diagonal] = False
    return unflyable


def unflyable_penalty(cost: FloatArray, service: FloatArray, num_arcs: int) -> float:
    """Return what an unflyable leg costs the solvers: more than any plan of ``num_arcs`` legs
    that flies none can cost (each leg at most the dearest finite one, each stop the dearest
    service), so every solver prefers any plan avoiding them. Finite: the checker takes an
    infinite leg between reachable sites for a solver's bug."""
    finite = cost[np.isfinite(cost)]
    dearest = float(finite.max(initial=0.0)) + float(np.max(service, initial=0.0))
    return 10.0 * (num_arcs + 1) * max(dearest, 1.0)


def penalised(cost: FloatArray, unflyable: NDArray[np.bool_], penalty: float) -> FloatArray:
    """Return ``cost`` with every reachable unflyable leg priced at ``penalty``."""
    return np.where(unflyable & np.isfinite(cost), penalty, cost)


def require_reachable(
    mission: Mission,
    site_costs: SiteCosts,
    wind: Wind,
    unflyable: NDArray[np.bool_],
    *,
    max_lines: int = 20,
) -> None:
    """Raise `InfeasibleError` naming the first task no robot carrying its sensor can fly to and
    back from the depot in the wind (`unflyable_legs`), with what each such robot cannot fly
    (its leg from the depot, or its inspection contour).

    The direct round trip is what a robot's budget is checked on (`ProblemData.capable`), so a
    site reached only through others is refused here too: its legs are the Dijkstra paths of
    calm air, and a detour around the wind is not one of them.
    """
    for task in mission.tasks:
        i = task.site
        carriers = [
            k
            for k, robot in enumerate(mission.robots)
            if task.measurement in robot.sensors and np.isfinite(site_costs.cost[k, 0, i])
        ]
        if not carriers or any(not unflyable[k, 0, i] for k in carriers):
            continue  # no carrier at all is `problem_from_mission`'s to report
        shown = [_refused_way(mission, site_costs, wind, k, i) for k in carriers]
        site = mission.sites[i].id
        head = (
            f"{_wind_name(wind)} is more than the airframe can fly against at cruise speed on "
            f"the way to site {site} (task ({site}, {task.measurement})):"
        )
        raise InfeasibleError("\n".join(_listed(head, shown, max_lines)))


def _refused_way(
    mission: Mission, site_costs: SiteCosts, wind: Wind, k: int, i: int
) -> WindProblem:
    """Return what robot k cannot fly on its way to site i: its inspection contour, else its
    leg from the depot."""
    robot = mission.robots[k]
    available = max_airspeed_m_s(robot.airframe)
    contour = contour_need_m_s(robot, wind)
    sites = mission.sites
    if contour > available:
        return WindProblem("refuse", robot.id, sites[i].id, sites[i].id, contour, available)
    need = leg_need_m_s(site_costs, mission, k, 0, i, wind)
    return WindProblem("refuse", robot.id, sites[0].id, sites[i].id, need, available)


def _wind_name(wind: Wind) -> str:
    return f"a wind of {wind.speed_m_s:g} m/s from {wind.from_deg:g} deg"


def _listed(head: str, problems: Sequence[WindProblem], max_lines: int) -> list[str]:
    lines = [head, *(f"  {p}" for p in problems[:max_lines])]
    if len(problems) > max_lines:
        lines.append(f"  ... and {len(problems) - max_lines} more")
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
