"""The mission file format (version 1): pydantic models of what a user writes by hand.

These models only describe and validate the *file*; `uavmrta.mission.model` holds the immutable
mission built from it, with the map rasterised into numpy arrays. Every model forbids unknown keys,
so that a typo (``budjet:``) is an error that names the key instead of a silently ignored line.

Coordinates: a cell is ``[x, y]``, x the column counted from the west edge and y the row counted
from the south edge, both from 0. Metres are east and north of the south-west corner of the grid.
"""

from __future__ import annotations

import re
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    field_validator,
    model_validator,
)

from uavmrta.mission.wind import MAX_WIND_SPEED_M_S, Turbulence

FORMAT_VERSION = 1

Identifier = Annotated[
    str,
    Field(
        min_length=1,
        max_length=64,
        # Ids name output files (one per UAV) and page elements: no path separator, and no
        # leading dot, so neither "." nor ".." nor a hidden file.
        pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*$",
        description="Letters, digits, '_', '-' and '.' only, not starting with '.'.",
    ),
]
Cell = tuple[Annotated[int, Field(ge=0)], Annotated[int, Field(ge=0)]]
MAX_MAP_CELLS = 4096
"""Cells along each side of a map at most (a 4096 x 4096 grid, one pixel per cell)."""

#: Bounds of what a mission may say, so that no geometry or cost overflows downstream: a map of
#: at most 4096 cells of at most 1 km is under 4.1e6 m across.
MAX_EXTENT_M = 1e7
Metres = Annotated[float, Field(ge=-MAX_EXTENT_M, le=MAX_EXTENT_M)]
Point = tuple[Metres, Metres]
Units = Literal["m", "cells"]

_HEX_COLOUR = re.compile(r"^#[0-9A-Fa-f]{6}$")


class _Strict(BaseModel):
    # Every number of a mission is finite: NaN or infinity anywhere (a radius, an altitude, a
    # cost factor) is refused at load with the item named, not found later in an export.
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class GeoReferenceSpec(_Strict):
    """Where the grid lies on Earth: the south-west corner of cell [0, 0]."""

    latitude: float = Field(ge=-90, le=90, description="WGS-84 latitude of the grid origin, deg.")
    longitude: float = Field(ge=-180, le=180, description="WGS-84 longitude of the origin, deg.")
    altitude: float = Field(
        0.0, ge=-1000, le=10000, description="Ellipsoidal altitude of the origin, m."
    )
    flight_altitude: float = Field(
        30.0,
        gt=0,
        le=10000,
        description="Flight level above the origin altitude, m (the paper's 2D map).",
    )


class ImageMaskSpec(_Strict):
    """A binarised aerial or ROS map_server mask: one pixel per cell, top row first."""

    path: str = Field(description="PNG (or any Pillow image), relative to the mission file.")
    threshold: int = Field(128, ge=0, le=255, description="Grey level splitting free/obstacle.")
    obstacle: Literal["dark", "light"] = Field(
        "dark", description="'dark': pixels below the threshold are obstacles (map_server style)."
    )


class MapSpec(_Strict):
    """The grid map: size, cell size, connectivity, and an optional base occupancy."""

    size: (
        tuple[
            Annotated[int, Field(ge=1, le=MAX_MAP_CELLS)],
            Annotated[int, Field(ge=1, le=MAX_MAP_CELLS)],
        ]
        | None
    ) = Field(None, description="[Nx, Ny] cells. Optional when 'rows' or 'image' gives it.")
    cell_size: float = Field(gt=0, le=1000, description="Side of a square cell, m.")
    connectivity: Literal[4, 8] = Field(
        4, description="4: moves to edge neighbours; 8: diagonals too (never cutting a corner)."
    )
    rows: str | None = Field(
        None, description="Text grid, top (north) row first: '#' obstacle, '.' free."
    )
    image: ImageMaskSpec | None = None
    georef: GeoReferenceSpec

    @model_validator(mode="after")
    def _one_source(self) -> MapSpec:
        if self.rows is not None and self.image is not None:
            raise ValueError("give the base map as 'rows' or as 'image', not both")
        if self.rows is None and self.image is None and self.size is None:
            raise ValueError("give 'size' ([Nx, Ny]) when the map has no 'rows' or 'image'")
        return self


class CircleObstacle(_Strict):
    """A disc; a cell is blocked when its centre lies inside. In 'cells' units cell [i, j] has
    its centre at (i, j)."""

    circle: Point = Field(description="Centre [x, y].")
    radius: float = Field(gt=0, le=MAX_EXTENT_M)
    units: Units = "m"


class RectangleObstacle(_Strict):
    """An axis-aligned box from 'min' to 'max' corners; in 'cells' units both are inclusive."""

    rectangle: tuple[Point, Point] = Field(description="[[x_min, y_min], [x_max, y_max]].")
    units: Units = "m"

    @field_validator("rectangle")
    @classmethod
    def _ordered(cls, corners: tuple[Point, Point]) -> tuple[Point, Point]:
        (x0, y0), (x1, y1) = corners
        if x1 < x0 or y1 < y0:
            raise ValueError("the second corner must be north-east of the first")
        return corners


class CellsObstacle(_Strict):
    """An explicit list of blocked cells."""

    cells: list[Cell] = Field(min_length=1)


def _obstacle_kind(value: object) -> str | None:
    """Tell an obstacle's kind from the key that names its shape, so errors name one shape."""
    if isinstance(value, dict):
        keys = value.keys()
    elif isinstance(value, BaseModel):  # an obstacle model given as it is
        keys = type(value).model_fields.keys()
    else:  # a number, a string, a list: no shape at all
        return None
    for kind in ("circle", "rectangle", "cells"):
        if kind in keys:
            return kind
    return None


Obstacle = Annotated[
    Annotated[CircleObstacle, Tag("circle")]
    | Annotated[RectangleObstacle, Tag("rectangle")]
    | Annotated[CellsObstacle, Tag("cells")],
    Discriminator(
        _obstacle_kind,
        custom_error_type="obstacle_kind",
        custom_error_message="an obstacle needs one of the keys 'circle', 'rectangle' or 'cells'",
    ),
]


class MeasurementSpec(_Strict):
    """A measurement type m_q, and the sensor that performs it."""

    id: Identifier
    name: str = Field("", description="Human name, e.g. 'CO2 concentration'.")
    color: str = Field("#1f77b4", description="Display colour, '#rrggbb'.")

    @field_validator("color")
    @classmethod
    def _hex(cls, value: str) -> str:
        if not _HEX_COLOUR.match(value):
            raise ValueError(f"colour {value!r} is not of the form '#rrggbb'")
        return value


class SiteSpec(_Strict):
    """A site a_i: a cell to inspect and the measurement types required there."""

    id: Identifier
    cell: Cell
    depot: bool = Field(False, description="True for the one depot a_1 (no measurement there).")
    radius: float = Field(
        5.0, gt=0, le=1000, description="Inspection radius around the site centre, m."
    )
    measurements: list[Identifier] = Field(default_factory=list)
    contour: list[Point] | None = Field(
        None,
        min_length=3,
        description="Optional polygon to inspect, m relative to the site centre (star-shaped).",
    )


class BatterySpec(_Strict):
    """A robot's pack: its capacity (in Wh, or in mAh at ``voltage_v``) and its losses.

    Each key given overrides the fleet's; ``capacity_wh`` and ``capacity_mah`` are one key in
    two units, so a robot's ``capacity_mah`` replaces the fleet's ``capacity_wh``.
    """

    capacity_wh: float | None = Field(
        None, gt=0, le=100_000, description="Nominal energy, Wh (default 55.5, a 3S 5000 mAh)."
    )
    capacity_mah: float | None = Field(
        None, gt=0, le=10_000_000, description="Rated charge, mAh (times voltage_v: the energy)."
    )
    voltage_v: float | None = Field(
        None, gt=0, le=1000, description="Nominal voltage, V (default 11.1, 3 LiPo cells)."
    )
    internal_resistance_ohm: float | None = Field(
        None, ge=0, le=10, description="Pack resistance, Ohm (default 5 mOhm per 3.7 V cell)."
    )
    reserve_percent: float | None = Field(
        None, ge=0, lt=100, description="Capacity to keep at landing, % (default 20)."
    )

    @model_validator(mode="after")
    def _one_capacity(self) -> BatterySpec:
        if self.capacity_wh is not None and self.capacity_mah is not None:
            raise ValueError("give the capacity as 'capacity_wh' or as 'capacity_mah', not both")
        return self


class AirframeSpec(_Strict):
    """A robot's physical constants (`uavmrta.mission.airframe.Airframe`); every key optional.

    A key left out takes the fleet's value, or else the default F450-class quadrotor's.
    """

    mass_kg: float | None = Field(None, gt=0, le=1000, description="Take-off mass, kg (1.5).")
    rotors: int | None = Field(None, ge=1, le=64, description="Number of rotors (4).")
    rotor_diameter_m: float | None = Field(
        None, gt=0, le=20, description="Propeller diameter, m (0.254, 10-inch props)."
    )
    frontal_area_m2: float | None = Field(
        None, ge=0, le=100, description="Equivalent flat-plate drag area S_FP, m^2 (0.015)."
    )
    rotor_drag_per_s: float | None = Field(
        None, ge=0, le=100, description="Mass-normalised linear rotor drag k_r, 1/s (0.32)."
    )
    figure_of_merit: float | None = Field(
        None, gt=0, le=1, description="Hover figure of merit of a rotor (0.6)."
    )
    induced_power_factor: float | None = Field(
        None, ge=1, le=3, description="kappa, induced power over momentum theory's (1.1)."
    )
    drivetrain_efficiency: float | None = Field(
        None, gt=0, le=1, description="Shaft power over electrical power, motors and ESCs (0.8)."
    )
    max_tilt_deg: float | None = Field(
        None, gt=0, lt=90, description="Largest roll or pitch, deg (30)."
    )
    max_thrust_n: float | None = Field(
        None, gt=0, le=100_000, description="Full thrust of all rotors, N (2 x the weight)."
    )
    battery: BatterySpec | None = None


class EnergyBudgetSpec(_Strict):
    """A budget in energy: Wh drawn from the pack, or a share of its capacity (one key)."""

    energy_wh: float | None = Field(None, gt=0, le=100_000, description="Energy, Wh.")
    battery_percent: float | None = Field(
        None, gt=0, le=100, description="Share of the pack's capacity, %."
    )

    @model_validator(mode="after")
    def _exactly_one(self) -> EnergyBudgetSpec:
        if (self.energy_wh is None) == (self.battery_percent is None):
            raise ValueError("give exactly one of 'energy_wh' and 'battery_percent'")
        return self


def _budget_kind(value: object) -> str:
    """Tell a budget in energy (a mapping) from one in cost units, so errors name one kind."""
    return "energy" if isinstance(value, dict | EnergyBudgetSpec) else "cost"


Budget = Annotated[
    Annotated[Annotated[float, Field(gt=0, le=1e12)], Tag("cost")]
    | Annotated[EnergyBudgetSpec, Tag("energy")],
    Discriminator(_budget_kind),
]

#: Union tags of the schema: steps of an error's path that are no key of the file.
UNION_TAGS = frozenset({"circle", "rectangle", "cells", "cost", "energy"})


class FleetSpec(_Strict):
    """Defaults for every robot; a robot's own key overrides one, key by key."""

    airframe: AirframeSpec | None = None
    speed: float | None = Field(None, gt=0, le=100, description="Cruise ground speed, m/s (5).")
    inspection_speed: float | None = Field(
        None, gt=0, le=100, description="Speed along a site contour, m/s (2)."
    )
    altitude: float | None = Field(
        None,
        gt=0,
        le=10000,
        description="Flight level above the origin, m (default: map.georef.flight_altitude).",
    )


class RobotSpec(_Strict):
    """A robot r_k: its sensors M_k, budget B_k and what makes its elementary cost its own."""

    id: Identifier
    sensors: list[Identifier] = Field(min_length=1)
    budget: Budget | None = Field(
        None,
        description="B_k in cost units, or {energy_wh: Wh} or {battery_percent: %}; null: no "
        "limit.",
    )
    speed: float = Field(
        5.0, gt=0, le=100, description="Cruise ground speed, m/s (default: the fleet's, or 5)."
    )
    inspection_speed: float | None = Field(
        None, gt=0, le=100, description="Speed along a site contour, m/s (the fleet's, or 2)."
    )
    altitude: float | None = Field(
        None, gt=0, le=10000, description="Flight level above the origin, m (the fleet's)."
    )
    airframe: AirframeSpec | None = Field(
        None, description="Merged key by key over the fleet's airframe (battery too)."
    )
    cost_factor: float = Field(
        1.0,
        gt=0,
        le=1e6,
        description="Multiplies the elementary cost c~(j, j', k) of every move.",
    )
    no_fly: list[Cell] = Field(default_factory=list, description="Cells this robot may not enter.")


class WindSpec(_Strict):
    """The mean wind at the flight altitude the mission is planned and flown in (``--wind``
    overrides it); its legs are priced with it (docs/planning.md, "Wind")."""

    speed_m_s: float = Field(ge=0, le=MAX_WIND_SPEED_M_S, description="Mean wind speed, m/s.")
    from_deg: float = Field(
        ge=0, le=360, description="Bearing it blows from, deg clockwise from north (90: east)."
    )
    turbulence: Turbulence = Field(
        "wind",
        description="Dryden turbulence flown on it: 'wind' (intensity from the speed), 'none', "
        "'light', 'moderate' or 'severe'.",
    )


#: Largest background image a mission may name, bytes (an orthophoto of a site, not a city).
MAX_BACKGROUND_BYTES = 16 * 1024 * 1024
Latitude = Annotated[float, Field(ge=-90, le=90)]
Longitude = Annotated[float, Field(ge=-180, le=180)]


class BackgroundSpec(_Strict):
    """A georeferenced picture (an orthophoto, a site plan) the supervision page draws under
    the map: a local file, served by the page's own server, never fetched from the internet."""

    image: str = Field(
        min_length=1,
        max_length=255,
        description="PNG or JPEG file inside the mission file's folder, relative to it, at most "
        f"{MAX_BACKGROUND_BYTES // (1024 * 1024)} MiB.",
    )
    bounds: tuple[tuple[Latitude, Longitude], tuple[Latitude, Longitude]] = Field(
        description="[[south, west], [north, east]]: WGS-84 degrees of the image's south-west "
        "and north-east corners (north up, no rotation)."
    )

    @field_validator("bounds")
    @classmethod
    def _ordered(
        cls, bounds: tuple[tuple[float, float], tuple[float, float]]
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        (south, west), (north, east) = bounds
        if not (north > south and east > west):
            raise ValueError("the second corner must be north-east of the first")
        return bounds


class MissionSpec(_Strict):
    """A whole mission file."""

    version: Literal[1] = 1
    name: str = Field(min_length=1)
    description: str = ""
    objective: Literal["minsum", "minmax"] = "minsum"
    map: MapSpec
    obstacles: list[Obstacle] = Field(default_factory=list)
    measurements: list[MeasurementSpec] = Field(min_length=1)
    sites: list[SiteSpec] = Field(min_length=2)
    fleet: FleetSpec | None = None
    robots: list[RobotSpec] = Field(min_length=1)
    wind: WindSpec | None = Field(None, description="Mean wind; none: calm air.")
    background: BackgroundSpec | None = Field(
        None, description="Picture under the supervision page's map; none: a plain map."
    )
    meta: dict[str, Any] | None = Field(
        None,
        description="Free-form: what made the file (a generator's arguments, say); kept, ignored.",
    )


def mission_json_schema() -> dict[str, object]:
    """Return the JSON Schema of the mission file, as published in docs/mission-schema.json."""
    schema = MissionSpec.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "uavmrta mission file, version 1"
    return schema
