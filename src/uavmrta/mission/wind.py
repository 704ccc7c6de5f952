"""The wind a mission is planned and flown in: a steady mean wind, and the turbulence on it.

It belongs to the mission (a ``wind:`` block of the file, `uavmrta.mission.schema.WindSpec`)
and to the command line (``--wind SPEED DIR``, which wins over the file); the costs price its
legs with it (`uavmrta.costs.wind`), the plan records it, the simulator flies it.

Wind direction follows the meteorological convention: the bearing the wind blows *from*, degrees
clockwise from north (a wind "from 90" blows from the east towards the west).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

#: Largest wind speed accepted, m/s: 40 m/s (78 kt) is hurricane force, far beyond any multirotor.
MAX_WIND_SPEED_M_S = 40.0

Turbulence = Literal["wind", "none", "light", "moderate", "severe"]
#: The Dryden turbulence levels (`uavmrta.sim.dynamics.TURBULENCE_LEVELS`, which a test keeps
#: equal): "wind" sets the intensity from the wind speed, "none" flies the mean wind alone.
TURBULENCE_LEVELS: tuple[Turbulence, ...] = ("wind", "none", "light", "moderate", "severe")


@dataclass(frozen=True)
class Wind:
    """A steady horizontal wind.

    Attributes:
        speed_m_s: mean wind speed at the flight altitude, m/s, in [0, 40].
        from_deg: the bearing it blows from, degrees clockwise from north (0: a north wind).
        turbulence: the Dryden level flown on it (`TURBULENCE_LEVELS`); planning ignores it.
    """

    speed_m_s: float
    from_deg: float
    turbulence: Turbulence = "wind"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed_m_s) and 0.0 <= self.speed_m_s <= MAX_WIND_SPEED_M_S):
            raise ValueError(
                f"wind speed must be a number of m/s in [0, {MAX_WIND_SPEED_M_S:g}], "
                f"got {self.speed_m_s}"
            )
        if not math.isfinite(self.from_deg):
            raise ValueError(f"wind direction must be a number of degrees, got {self.from_deg}")
        if self.turbulence not in TURBULENCE_LEVELS:
            raise ValueError(
                f"turbulence must be one of {', '.join(TURBULENCE_LEVELS)}, got {self.turbulence!r}"
            )

    @property
    def calm(self) -> bool:
        """Whether there is no mean wind (what the planner prices: turbulence aside)."""
        return self.speed_m_s == 0.0

    @property
    def velocity_en_m_s(self) -> NDArray[np.float64]:
        """Return the velocity the air moves with, (east, north) m/s: towards from_deg + 180."""
        bearing = math.radians(self.from_deg)
        return np.array([-math.sin(bearing), -math.cos(bearing)]) * self.speed_m_s

    def record(self) -> dict[str, float]:
        """Return what a plan file records of the wind it was priced in (turbulence aside)."""
        return {"speed_m_s": self.speed_m_s, "from_deg": self.from_deg}

    @staticmethod
    def from_record(value: object) -> Wind | None:
        """Return the wind of a plan's `record` (None: calm air); `ValueError` saying what is
        wrong with one that is not an object of two numbers within bounds."""
        if not isinstance(value, dict) or set(value) != {"speed_m_s", "from_deg"}:
            raise ValueError("must be an object of speed_m_s and from_deg")
        numbers = [value["speed_m_s"], value["from_deg"]]
        if not all(isinstance(x, int | float) and not isinstance(x, bool) for x in numbers):
            raise ValueError("speed_m_s and from_deg must be numbers")
        wind = Wind(float(numbers[0]), float(numbers[1]))
        return None if wind.calm else wind
