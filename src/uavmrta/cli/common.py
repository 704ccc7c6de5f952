"""What every command shares: the two consoles, the exit statuses, the default mission, the
solver's progress bar, and the click options that several commands take."""

from __future__ import annotations

import enum
import math
import re
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import click
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from uavmrta.files import OutputFolder, prepare_output_folder
from uavmrta.fleet.auth import PacketKey, read_key_file
from uavmrta.fleet.transport import DEFAULT_GROUP, DEFAULT_IFACE
from uavmrta.supervise.server import DEFAULT_HOST

out = Console(highlight=False, soft_wrap=True)
err = Console(stderr=True, highlight=False)


class ExitCode(enum.IntEnum):
    """The exit status of every command (README, "Exit status")."""

    OK = 0
    FAILURE = 1
    """``check`` found violations; a solver's process died before it had a plan; the fleet
    lost a UAV or left tasks undone."""
    BAD_INPUT = 2
    """A mission, instance, plan file or option is wrong; the message names the item."""
    INFEASIBLE = 3
    """No plan within every budget was found."""
    INTERRUPTED = 130
    """128 + SIGINT, the shell's status for a command ended by Ctrl-C."""


def mission_path(mission: str | None) -> Path:
    """Return the mission file a command reads: MISSION, or the bundled example."""
    from uavmrta.mission import example_path

    return Path(mission) if mission else example_path("laugui")


@contextmanager
def solver_progress(label: str, enabled: bool) -> Iterator[Callable[[float, float], None] | None]:
    """Yield a progress callback drawing a bar on stderr (None when not a terminal, or quiet)."""
    if not enabled:
        yield None
        return
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("best {task.fields[best]}"),
        TimeElapsedColumn(),
        console=err,
        transient=True,
    ) as bar:
        task = bar.add_task(label, total=1.0, best="-")

        def update(fraction: float, best: float) -> None:
            bar.update(task, completed=fraction, best=f"{best:g}")

        yield update


class FiniteFloat(click.ParamType):
    """A finite number in a range (click's FloatRange lets NaN through every bound)."""

    name = "number"

    def __init__(
        self, low: float, high: float, *, low_open: bool = False, high_open: bool = False
    ) -> None:
        self.low, self.high, self.low_open, self.high_open = low, high, low_open, high_open

    def convert(
        self, value: Any, param: click.Parameter | None, ctx: click.Context | None
    ) -> float:
        try:
            x = float(value)
        except (TypeError, ValueError):
            self.fail(f"{value!r} is not a number", param, ctx)
        below = x <= self.low if self.low_open else x < self.low
        above = x >= self.high if self.high_open else x > self.high
        if not math.isfinite(x) or below or above:
            left, right = "(" if self.low_open else "[", ")" if self.high_open else "]"
            self.fail(f"{value!r} is not in {left}{self.low:g}, {self.high:g}{right}", param, ctx)
        return x


MAVLINK_ENDPOINT = re.compile(r"^(udpout|udpin|udp|tcp|tcpin):([A-Za-z0-9.\-]+):(\d{1,5})$")


def check_mavlink_endpoint(
    ctx: click.Context, param: click.Parameter, value: str | None
) -> str | None:
    """Refuse a MAVLink endpoint that is not ``KIND:HOST:PORT`` before any UAV starts."""
    if value is None:
        return None
    match = MAVLINK_ENDPOINT.match(value)
    if match is None or not 1 <= int(match.group(3)) <= 65535:
        raise click.BadParameter(
            f"{value!r} is not KIND:HOST:PORT (KIND udpout, udpin, udp, tcp or tcpin; "
            "PORT 1-65535), e.g. udpout:127.0.0.1:14550",
            ctx,
            param,
        )
    return value


Decorator = Callable[[Callable[..., Any]], Callable[..., Any]]


def plan_argument() -> Decorator:
    """PLAN: a plan file written by ``uavmrta plan``."""
    return click.argument("plan_path", metavar="PLAN", type=click.Path(dir_okay=False))


def costs_option() -> Decorator:
    """``--costs flight|transit``: what the planner prices (`uavmrta.costs.flight`)."""
    return click.option(
        "--costs",
        "cost_model",
        type=click.Choice(["flight", "transit"]),
        default="flight",
        show_default=True,
        help="flight: transit plus take-off, landing and one contour turn per stop, in each "
        "robot's cost unit; transit: the paper's model (the legs between sites only).",
    )


def out_folder_option(default: str, what: str) -> Decorator:
    """``--out DIR`` (default ``default``) and ``--overwrite``: where a command writes ``what``.

    The command calls `output_folder` once its input is checked and before its work starts.
    """

    def decorate(command: Callable[..., Any]) -> Callable[..., Any]:
        command = overwrite_option()(command)
        return click.option(
            "--out",
            "out_dir",
            type=click.Path(file_okay=False),
            default=default,
            show_default=True,
            help=f"Folder of the {what}; a non-empty one needs --overwrite, except the default "
            "folder holding this command's earlier output, which is replaced.",
        )(command)

    return decorate


def overwrite_option() -> Decorator:
    """``--overwrite``: replace the earlier output of this command in a non-empty folder."""
    return click.option(
        "--overwrite",
        is_flag=True,
        help="Replace this command's earlier output in the folder (files it did not write "
        "stay; a folder that is not its output is refused).",
    )


def output_folder(out_dir: str, layout: OutputFolder, overwrite: bool) -> Path:
    """Prepare a command's output folder (`uavmrta.files.prepare_output_folder`); return it.

    The default ``--out`` folder counts as ``--overwrite``: it is the command's own scratch
    folder, so running a command again (the README's ``uavmrta run``) replaces its earlier
    output there, saying so; a folder named with ``--out`` is replaced only with
    ``--overwrite``. Either way a folder that is not the command's own output is refused.
    """
    ctx = click.get_current_context(silent=True)
    default = (
        ctx is not None
        and "out_dir" in ctx.params
        and ctx.get_parameter_source("out_dir") is click.core.ParameterSource.DEFAULT
    )
    if prepare_output_folder(out_dir, layout, overwrite=overwrite or default) and not overwrite:
        err.print(
            f"replacing the earlier {layout.what} in {out_dir} (the default folder)",
            soft_wrap=True,
            markup=False,
        )
    return Path(out_dir)


def group_option(help_text: str = "Multicast group.") -> Decorator:
    """``--group``: the fleet's multicast group."""
    return click.option("--group", default=DEFAULT_GROUP, show_default=True, help=help_text)


def iface_option(
    help_text: str = "IPv4 address of the interface to join and send on.",
) -> Decorator:
    """``--iface``: the interface the mesh joins its group on."""
    return click.option("--iface", default=DEFAULT_IFACE, show_default=True, help=help_text)


def fleet_id_option(help_text: str) -> Decorator:
    """``--fleet-id``: the fleet run's id in every packet."""
    return click.option("--fleet-id", help=help_text)


def key_file_option(help_text: str) -> Decorator:
    """``--key-file``: the file holding a fleet's shared packet key (docs/fleet.md)."""
    return click.option("--key-file", metavar="FILE", help=help_text)


def load_key_file(path: str) -> PacketKey:
    """Return the key in ``--key-file`` ``path``; warn in one line if others may read it.

    Raises:
        InputError: the file is missing, unreadable, too large or its key too short.
    """
    key, warning = read_key_file(path)
    if warning is not None:
        err.print(f"[yellow]warning:[/yellow] {escape(warning)}", soft_wrap=True)
    return key


def page_options(
    host: str, port: str, default_port: int, host_help: str = "Address of the page."
) -> Callable[..., Any]:
    """The supervision page's address: ``host`` and ``port`` options (127.0.0.1 by default)."""

    def decorate(command: Callable[..., Any]) -> Callable[..., Any]:
        command = click.option(
            port,
            type=click.IntRange(0, 65535),
            default=default_port,
            show_default=True,
            help="Port of the page (0: any free port).",
        )(command)
        return click.option(host, default=DEFAULT_HOST, show_default=True, help=host_help)(command)

    return decorate
