"""The ``--wind SPEED DIR`` and ``--turbulence LEVEL`` options of ``plan``, ``simulate`` and
``run``, and what ``plan`` does with the wind: one place, so the three commands agree."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import click
from rich.markup import escape

from uavmrta.cli.common import err
from uavmrta.mission.wind import TURBULENCE_LEVELS

if TYPE_CHECKING:
    from uavmrta.costs.site_costs import SiteCosts
    from uavmrta.mission.model import Mission
    from uavmrta.mission.wind import Wind
    from uavmrta.sim.dynamics import GustParams

Decorator = Callable[[Callable[..., Any]], Callable[..., Any]]

# The mission's turbulence levels, which are the simulator's (a test checks that they agree):
# read from the mission layer so that ``--help`` does not import the simulator.
TURBULENCE_CHOICES = TURBULENCE_LEVELS


def _parse_wind(
    _ctx: click.Context, param: click.Parameter, value: tuple[float, float] | None
) -> Wind | None:
    from uavmrta.mission.wind import Wind

    if value is None:
        return None
    try:
        return Wind(*value)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param=param) from None


def wind_option(what: str) -> Decorator:
    """Return the ``--wind SPEED DIR`` option (parsed to a `Wind`); ``what`` ends its help."""
    return click.option(
        "--wind",
        nargs=2,
        type=float,
        metavar="SPEED DIR",
        callback=_parse_wind,
        help="Mean wind at the flight altitude: speed in m/s (0-40), direction it blows from in "
        f"degrees (0 = from the north, 90 = from the east), instead of the mission's wind "
        f"block; {what}",
    )


def turbulence_option() -> Decorator:
    """Return the ``--turbulence LEVEL`` option of the commands that fly."""
    return click.option(
        "--turbulence",
        type=click.Choice(TURBULENCE_CHOICES),
        default=None,
        help="Dryden low-altitude turbulence (MIL-F-8785C) flown on the wind: 'wind' (the "
        "default, or the mission's wind block's) sets its intensity from the wind speed "
        "(sigma_w = 0.1 x speed), 'none' flies the mean wind alone, light / moderate / severe "
        "are the standard's 15 / 30 / 45 kt levels.",
    )


def gusts(mission: Mission, wind: Wind | None, turbulence: str | None) -> GustParams | None:
    """Return what a flight of ``mission`` flies in (None: calm air without turbulence).

    ``wind``: the ``--wind`` option's, else the mission's wind block; ``turbulence``: the
    ``--turbulence`` option's, else that wind block's level (a ``--wind`` brings none: "wind").
    """
    from uavmrta.sim.dynamics import GustParams

    wind = wind or mission.wind
    level = turbulence or (wind.turbulence if wind is not None else "wind")
    if wind is None and level in ("wind", "none"):
        return None
    speed, from_deg = (0.0, 0.0) if wind is None else (wind.speed_m_s, wind.from_deg)
    return GustParams.for_mission(mission, speed, from_deg, level)  # type: ignore[arg-type]


def check_wind(
    mission: Mission, costs: SiteCosts, wind: Wind | None, routes: Sequence[Sequence[int]]
) -> None:
    """``plan`` in a wind: print a warning per marginal leg or contour the plan's ``routes``
    fly; raise `InfeasibleError` (exit 3) naming every one its airframe cannot fly (the solvers
    avoid those, `uavmrta.costs.wind.unflyable_penalty`, so only when no plan does)."""
    from uavmrta.costs.wind import require_flyable

    if wind is None or wind.calm:
        return
    for n, line in enumerate(require_flyable(mission, costs, wind, tours=routes)):
        err.print(("[yellow]warning:[/yellow] " if n == 0 else "") + escape(line), soft_wrap=True)
