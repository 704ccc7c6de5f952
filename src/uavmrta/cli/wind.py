"""The ``--wind SPEED DIR`` and ``--turbulence LEVEL`` options of ``plan``, ``simulate`` and
``run``, and what ``plan`` does with the wind: one place, so the three commands agree."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import click
from rich.markup import escape

from uavmrta.cli.common import err

if TYPE_CHECKING:
    from uavmrta.costs.site_costs import SiteCosts
    from uavmrta.costs.wind import Wind
    from uavmrta.mission.model import Mission
    from uavmrta.sim.dynamics import GustParams

Decorator = Callable[[Callable[..., Any]], Callable[..., Any]]

# The choices of `uavmrta.sim.dynamics.TURBULENCE_LEVELS`, spelled here so that ``--help`` does
# not import the simulator (a test checks that the two agree).
TURBULENCE_CHOICES = ("wind", "none", "light", "moderate", "severe")


def _parse_wind(
    _ctx: click.Context, param: click.Parameter, value: tuple[float, float] | None
) -> Wind | None:
    from uavmrta.costs.wind import Wind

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
        f"degrees (0 = from the north, 90 = from the east); {what}",
    )


def turbulence_option() -> Decorator:
    """Return the ``--turbulence LEVEL`` option of the commands that fly."""
    return click.option(
        "--turbulence",
        type=click.Choice(TURBULENCE_CHOICES),
        default="wind",
        show_default=True,
        help="Dryden low-altitude turbulence (MIL-F-8785C) flown with --wind: 'wind' sets its "
        "intensity from the wind speed (sigma_w = 0.1 x speed), 'none' flies the mean wind "
        "alone, light / moderate / severe are the standard's 15 / 30 / 45 kt levels.",
    )


def gusts(mission: Mission, wind: Wind | None, turbulence: str) -> GustParams | None:
    """Return what a flight of ``mission`` flies in (None: calm air without turbulence)."""
    from uavmrta.sim.dynamics import GustParams

    if wind is None and turbulence in ("wind", "none"):
        return None
    speed, from_deg = (0.0, 0.0) if wind is None else (wind.speed_m_s, wind.from_deg)
    return GustParams.for_mission(mission, speed, from_deg, turbulence)  # type: ignore[arg-type]


def check_wind(mission: Mission, costs: SiteCosts, wind: Wind | None) -> None:
    """``plan --wind``: print a warning per marginal leg; raise `InfeasibleError` (exit 3)
    naming every leg the airframe cannot fly (`uavmrta.costs.wind.require_flyable`)."""
    from uavmrta.costs.wind import require_flyable

    if wind is None:
        return
    for n, line in enumerate(require_flyable(mission, costs, wind)):
        err.print(("[yellow]warning:[/yellow] " if n == 0 else "") + escape(line), soft_wrap=True)
