"""The immutable mission: map as numpy arrays, sites, robots, measurements, tasks.

Built once by `uavmrta.mission.load` from a validated file, then only read. Sites are held with
the depot first (the paper's a_1 is index 0), the others in file order; tasks (site, measurement)
are listed site by site, measurements in the order the file gives them. Every later layer (costs,
planning, simulation, exports) refers to sites, robots and tasks by these indices.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from uavmrta.mission.airframe import DEFAULT_INSPECTION_SPEED_M_S, F450_CLASS, Airframe
from uavmrta.mission.wind import Wind

Objective = Literal["minsum", "minmax"]
Cell = tuple[int, int]


@dataclass(frozen=True)
class GeoReference:
    """The grid's place on Earth: its south-west corner, and the flight level above it."""

    latitude: float
    longitude: float
    altitude: float
    flight_altitude: float


@dataclass(frozen=True, eq=False)
class Grid:
    """The grid map: ``blocked[y, x]`` is True for an obstacle cell (row 0 is the south edge).

    ``base_blocked`` is the map as given by the text grid or image, before the listed obstacles
    are rasterised onto it; a plan file stores that and the obstacles, so that re-loading a plan's
    mission gives the same ``blocked`` array.
    """

    nx: int
    ny: int
    cell_size: float
    connectivity: Literal[4, 8]
    blocked: NDArray[np.bool_]
    base_blocked: NDArray[np.bool_]

    def __post_init__(self) -> None:
        self.blocked.setflags(write=False)
        self.base_blocked.setflags(write=False)

    def contains(self, cell: Cell) -> bool:
        """Return whether a cell lies on the grid."""
        return 0 <= cell[0] < self.nx and 0 <= cell[1] < self.ny

    def node(self, cell: Cell) -> int:
        """Return the graph node of a cell: ``y * nx + x``."""
        return cell[1] * self.nx + cell[0]

    def cell(self, node: int) -> Cell:
        """Return the cell of a graph node."""
        return (node % self.nx, node // self.nx)

    def centre_m(self, cell: Cell) -> tuple[float, float]:
        """Return the centre of a cell in metres east and north of the grid origin."""
        return ((cell[0] + 0.5) * self.cell_size, (cell[1] + 0.5) * self.cell_size)

    def rows_text(self, blocked: NDArray[np.bool_] | None = None) -> str:
        """Return a map as the text grid of the mission format, top (north) row first."""
        mask = self.base_blocked if blocked is None else blocked
        return "\n".join("".join("#" if b else "." for b in row) for row in mask[::-1]) + "\n"


@dataclass(frozen=True)
class CircleArea:
    """A circular obstacle in metres, as the simulator's avoidance field and the maps use it."""

    east: float
    north: float
    radius: float


@dataclass(frozen=True)
class Measurement:
    """A measurement type m_q."""

    id: str
    name: str
    color: str


@dataclass(frozen=True)
class Site:
    """A site a_i. ``contour`` is an optional polygon in metres relative to the centre."""

    id: str
    cell: Cell
    radius: float
    measurements: tuple[str, ...]
    is_depot: bool = False
    contour: tuple[tuple[float, float], ...] | None = None


@dataclass(frozen=True)
class Robot:
    """A robot r_k: sensors M_k, budget B_k (None: unlimited), and its elementary-cost factor.

    Attributes:
        speed: cruise ground speed, m/s; inspection_speed: speed along a site's contour, m/s.
        airframe: the vehicle's physical constants (mass, rotors, battery), which the planner's
            flight costs and the simulator's dynamics and power share.
        altitude: its flight level above the origin, m (None: the mission's flight_altitude).
        energy_budget_wh: a budget given in energy (``energy_wh``, or ``battery_percent`` of the
            pack's capacity, as a flight controller's battery percentage counts), Wh, never
            above `Airframe.usable_energy_wh`; None when the budget is in cost units or there
            is none (``budget`` is None when this is set).
    """

    id: str
    sensors: tuple[str, ...]
    budget: float | None
    speed: float
    cost_factor: float
    no_fly: tuple[Cell, ...] = ()
    airframe: Airframe = F450_CLASS
    inspection_speed: float = DEFAULT_INSPECTION_SPEED_M_S
    altitude: float | None = None
    energy_budget_wh: float | None = None


@dataclass(frozen=True)
class Task:
    """A task j_t = (i, q): measurement ``measurement`` at site index ``site``."""

    site: int
    measurement: str


@dataclass(frozen=True, eq=False)
class Mission:
    """A validated mission. ``document`` is its normalised file form (see `to_document`);
    ``wind`` the file's ``wind:`` block (None: calm air)."""

    name: str
    description: str
    objective: Objective
    grid: Grid
    georef: GeoReference
    measurements: tuple[Measurement, ...]
    sites: tuple[Site, ...]
    robots: tuple[Robot, ...]
    obstacle_circles: tuple[CircleArea, ...]
    document: Mapping[str, Any]
    source: str = "<memory>"
    sha256: str = ""
    locations: Mapping[str, str] = field(default_factory=dict)
    wind: Wind | None = None

    @property
    def tasks(self) -> tuple[Task, ...]:
        """Return every task, site by site (depot first, so never a depot task)."""
        return tuple(Task(i, q) for i, site in enumerate(self.sites) for q in site.measurements)

    def site_index(self, site_id: str) -> int:
        """Return the index of a site by id (KeyError if unknown)."""
        for index, site in enumerate(self.sites):
            if site.id == site_id:
                return index
        raise KeyError(site_id)

    def where(self, item: str) -> str | None:
        """Return ``file:line`` of an item path such as ``sites[3]``, when the loader knew it."""
        return self.locations.get(item)

    def to_document(self) -> dict[str, Any]:
        """Return the mission as a file document that loads back to this same mission.

        The base map is stored as its text grid (an image mask is inlined), so a plan that embeds
        this document needs no other file.
        """
        return copy.deepcopy(dict(self.document))
