"""Altitude layers: each flying UAV its own flight level, so that UAVs sharing a site or a
corridor are vertically separated.

The planner works in 2-D and the simulator keeps two UAVs off one site by waiting (one UAV per
site); an exported mission has no such rule, so the exports separate the UAVs by height
instead. The levels are a pure function of the mission and of which robots fly, so the
simulator can fly the very same ones: `with_altitudes` gives the mission with each robot's
``altitude`` set (the field the simulator flies), and a user writes the same per-robot
``altitude:`` keys into the mission file (docs/export.md).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import replace

from uavmrta.mission.model import Mission

#: Default vertical distance between two UAVs' flight levels, m.
DEFAULT_LAYER_SPACING_M = 5.0


def flight_level_m(mission: Mission, robot: int) -> float:
    """Return the height robot k flies at, m: its own ``altitude``, else the mission's level."""
    altitude = mission.robots[robot].altitude
    return mission.georef.flight_altitude if altitude is None else altitude


def layered_altitudes(
    mission: Mission, robots: Sequence[int], spacing_m: float = DEFAULT_LAYER_SPACING_M
) -> dict[int, float]:
    """Return the flight level of each robot of ``robots`` (indices, in plan order), m.

    If the robots' own levels are already at least ``spacing_m`` apart they are kept (so a
    mission that already holds these layers gets them back unchanged); otherwise the n-th robot
    flies at the lowest of their levels plus n x ``spacing_m``.

    Raises:
        ValueError: ``spacing_m`` not a finite positive number, or a robot index repeated.
    """
    if not (math.isfinite(spacing_m) and spacing_m > 0.0):
        raise ValueError(f"layer spacing must be a positive number of metres, not {spacing_m}")
    if len(set(robots)) != len(robots):
        raise ValueError(f"robot indices repeat: {list(robots)}")
    own = {k: flight_level_m(mission, k) for k in robots}
    levels = sorted(own.values())
    if all(b - a >= spacing_m - 1e-9 for a, b in itertools.pairwise(levels)):
        return own
    base = min(levels, default=mission.georef.flight_altitude)
    return {k: base + n * spacing_m for n, k in enumerate(robots)}


def with_altitudes(mission: Mission, levels: Mapping[int, float]) -> Mission:
    """Return ``mission`` with robot k's ``altitude`` set to ``levels[k]`` (others unchanged).

    The mission's ``document`` (its file form) is left as loaded: write the levels into the
    mission file's robots to plan and simulate with them.
    """
    robots = tuple(
        replace(r, altitude=float(levels[k])) if k in levels else r
        for k, r in enumerate(mission.robots)
    )
    return replace(mission, robots=robots)
