"""``uavmrta fleet``: fly a plan with one process per UAV over the multicast mesh."""

from __future__ import annotations

import logging
import sys
import time
from typing import TYPE_CHECKING, Any

import click
from rich.table import Table

from uavmrta.cli.common import (
    ExitCode,
    FiniteFloat,
    check_mavlink_endpoint,
    err,
    fleet_id_option,
    group_option,
    iface_option,
    key_file_option,
    load_key_file,
    out,
    out_folder_option,
    output_folder,
    page_options,
    plan_argument,
)
from uavmrta.cli.export import MAX_GEOID_SEPARATION_M, MAX_LAYER_SPACING_M
from uavmrta.errors import InputError
from uavmrta.fleet.auth import PacketKey
from uavmrta.fleet.transport import DEFAULT_PORT, DEFAULT_TTL
from uavmrta.supervise.server import DEFAULT_PORT as DEFAULT_PAGE_PORT

if TYPE_CHECKING:
    from uavmrta.fleet.mavlink_mission import WireMission

    # The command, not the fleet library, starts the page: the CLI sits above both.
    from uavmrta.planning.mission_plan import MissionPlan
    from uavmrta.supervise.live import LiveSupervisor


@click.command()
@plan_argument()
@click.option(
    "--speed",
    type=FiniteFloat(0.0, 1000.0, low_open=True),
    default=1.0,
    show_default=True,
    help="Simulated s per wall-clock s.",
)
@group_option()
@click.option(
    "--port",
    type=click.IntRange(1, 65535),
    default=DEFAULT_PORT,
    show_default=True,
    help="UDP port.",
)
@click.option(
    "--ttl",
    type=click.IntRange(0, 255),
    default=DEFAULT_TTL,
    show_default=True,
    help="Multicast TTL.",
)
@iface_option()
@click.option(
    "--loss",
    type=FiniteFloat(0.0, 1.0, high_open=True),
    default=0.0,
    show_default=True,
    help="Injected receive loss, [0, 1).",
)
@click.option("--no-supervise", is_flag=True, help="Do not start the supervision page.")
@page_options("--supervise-host", "--supervise-port", DEFAULT_PAGE_PORT)
@out_folder_option("fleet-out", "fleet's logs")
@click.option(
    "--mavlink",
    metavar="ENDPOINT",
    callback=check_mavlink_endpoint,
    help="Also be a MAVLink 2 vehicle per UAV (telemetry, mission, parameters, commands), "
    "e.g. udpout:127.0.0.1:14550.",
)
@click.option(
    "--geoid-separation",
    "geoid_separation_m",
    type=FiniteFloat(-MAX_GEOID_SEPARATION_M, MAX_GEOID_SEPARATION_M),
    default=0.0,
    show_default=True,
    metavar="METRES",
    help="Geoid height above the ellipsoid (N) for MAVLink's AMSL altitudes, as in export.",
)
@click.option(
    "--separation",
    type=click.Choice(["layers", "none"]),
    default="layers",
    show_default=True,
    help="layers: each flying UAV its own flight level, as `export` writes them (the MAVLink "
    "mission too); none: every UAV at its mission level.",
)
@click.option(
    "--layer-spacing",
    "layer_spacing_m",
    type=FiniteFloat(0.0, MAX_LAYER_SPACING_M, low_open=True),
    default=5.0,
    show_default=True,
    metavar="METRES",
    help="Vertical distance between two UAVs' flight levels with --separation layers.",
)
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the GPS noise.")
@click.option(
    "--rate",
    type=FiniteFloat(0.0, 100.0, low_open=True),
    default=5.0,
    show_default=True,
    help="Packets per simulated second.",
)
@click.option(
    "--robots",
    metavar="ID,ID",
    help="Fly only these robots here (several hosts: each its share, same --fleet-id and --start-at).",
)
@fleet_id_option("The run's id in every packet (default: the plan's name + random).")
@key_file_option(
    "Tag the packets with the key in FILE, for a fleet on several hosts (default: a new "
    "random key for this run)."
)
@click.option(
    "--start-at",
    type=FiniteFloat(0.0, 1e11),
    metavar="UNIX_TIME",
    help="Wall-clock start of the mission, e.g. $(( $(date +%s) + 30 )) (default: when ready).",
)
def fleet(
    plan_path: str,
    speed: float,
    group: str,
    port: int,
    ttl: int,
    iface: str,
    loss: float,
    no_supervise: bool,
    supervise_host: str,
    supervise_port: int,
    out_dir: str,
    overwrite: bool,
    mavlink: str | None,
    geoid_separation_m: float,
    separation: str,
    layer_spacing_m: float,
    seed: int,
    rate: float,
    robots: str | None,
    fleet_id: str | None,
    key_file: str | None,
    start_at: float | None,
) -> None:
    """Fly PLAN with one process per UAV, sharing positions over UDP multicast.

    Each UAV runs the batch simulator's flight code and avoids the others from the packets it
    receives. Logs and summary.json go to --out. Ctrl-C stops every UAV. Unless
    --no-supervise, the live supervision page follows the flight (its URL is printed).
    """
    from uavmrta.fleet.runner import FLEET_OUTPUT, FleetConfig, new_group_id, run_fleet
    from uavmrta.fleet.transport import multicast_problem
    from uavmrta.planning.mission_plan import MissionPlan
    from uavmrta.sim.mission_state import ExitStatus

    if start_at is not None and not -3600.0 <= start_at - time.time() <= 86400.0:
        raise click.BadParameter(
            "must be a Unix time within an hour before and a day after now", param_hint="--start-at"
        )
    plan, _ = MissionPlan.load_flyable(plan_path, "flown")
    key = load_key_file(key_file) if key_file is not None else PacketKey.generate()
    problem = multicast_problem(group, port, ttl=ttl, iface=iface)
    if problem is not None:
        raise InputError(f"multicast does not work: {problem}", item="--iface")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    group_id = fleet_id or new_group_id(plan)
    chosen = tuple(r.strip() for r in robots.split(",") if r.strip()) if robots else None
    if chosen is not None:
        flying = [r.id for r in plan.flying_robots]
        unknown = [r for r in chosen if r not in flying]
        if unknown or not chosen:
            raise click.BadParameter(
                f"{', '.join(unknown) or 'none given'}: the plan flies {', '.join(flying)}",
                param_hint="--robots",
            )
    output_folder(out_dir, FLEET_OUTPUT, overwrite)
    page = None
    if not no_supervise:
        page = _start_page(plan, group, port, iface, group_id, key, supervise_host, supervise_port)
    config = FleetConfig(
        speed=speed,
        group=group,
        port=port,
        ttl=ttl,
        iface=iface,
        loss=loss,
        out_dir=out_dir,
        mavlink=mavlink,
        mavlink_missions=(
            mavlink_missions(plan_path, geoid_separation_m, separation, layer_spacing_m)
            if mavlink is not None
            else {}
        ),
        separation=separation,
        layer_spacing_m=layer_spacing_m,
        seed=seed,
        rate_hz=rate,
        group_id=group_id,
        robots=chosen,
        start_at=start_at,
        key=key,
    )
    try:
        summary = run_fleet(plan, config)
    finally:
        if page is not None:
            page.stop()
    table = Table(title=f"fleet flight of {plan_path} at {speed:g}x", title_justify="left")
    for column in ("robot", "status", "tasks", "flight time s", "energy Wh", "packets in", "exit"):
        table.add_column(column, justify="left" if column in ("robot", "status") else "right")
    for robot, entry in summary["robots"].items():
        table.add_row(
            robot,
            entry.get("status", ExitStatus.LOST.value),
            str(entry.get("tasks_performed", "-")),
            f"{entry['flight_time_s']:.1f}" if "flight_time_s" in entry else "-",
            f"{entry['energy_wh']:.2f}" if "energy_wh" in entry else "-",
            str(entry.get("packets", {}).get("accepted", "-")),
            str(entry.get("exit_code")),
        )
    out.print(table)
    sep = summary["min_separation_m"]
    out.print(
        f"tasks performed {summary['tasks_performed']}/{summary['tasks_planned']}; minimum "
        f"separation {'-' if sep is None else f'{sep:.1f} m'}; lost: "
        f"{', '.join(summary['lost']) or 'none'}; {summary['status']}; logs in {out_dir}"
    )
    out.print(packets_line(summary["packets"]))
    if summary["abandoned"]:
        # Reported, not re-allocated: the fleet has no in-flight re-allocation (docs/fleet.md).
        names = ", ".join(f"{a['name']} ({a['robot']})" for a in summary["abandoned"])
        out.print(f"abandoned by a commanded return to launch, not re-allocated: {names}")
    if summary["status"] == "interrupted":
        sys.exit(ExitCode.INTERRUPTED)
    incomplete = summary["tasks_performed"] < summary["tasks_planned"]
    if summary["lost"] or incomplete or summary["status"] != "complete":
        sys.exit(ExitCode.FAILURE)


def mavlink_missions(
    plan_path: str,
    geoid_separation_m: float,
    separation: str = "layers",
    layer_spacing_m: float = 5.0,
) -> dict[str, WireMission]:
    """Return robot id -> the mission its MAVLink vehicle serves: the items of its exported
    QGroundControl ``.plan`` (`uavmrta.export.source.mission_items`) and its AMSL home.

    Exported with the fleet's ``separation`` and ``layer_spacing_m``: the levels the fleet flies
    (`uavmrta.fleet.vehicle.flown_routes`).
    """
    from uavmrta.export.source import load_export_source, mission_items
    from uavmrta.fleet.mavlink_mission import WireMission

    source = load_export_source(
        plan_path,
        separation=separation,  # type: ignore[arg-type]
        layer_spacing_m=layer_spacing_m,
        geoid_separation_m=geoid_separation_m,
    )
    return {
        route.robot_id: WireMission.from_export(
            mission_items(source, route), source.home(route), geoid_separation_m
        )
        for route in source.routes
    }


def packets_line(packets: dict[str, Any]) -> str:
    """Return the one console line of a fleet summary's ``packets`` (accepted, dropped by reason)."""
    dropped = ", ".join(f"{k} {n}" for k, n in packets["dropped"].items())
    return f"packets accepted {packets['accepted']}; dropped: {dropped}"


def _start_page(
    plan: MissionPlan,
    group: str,
    port: int,
    iface: str,
    group_id: str,
    key: PacketKey,
    host: str,
    http_port: int,
) -> LiveSupervisor | None:
    """Start the live supervision page of this run in threads, holding its key in memory;
    return it (None if it fails)."""
    from uavmrta.supervise.live import LiveSupervisor
    from uavmrta.supervise.replay import find_background

    try:
        page = LiveSupervisor(
            plan,
            host=host,
            port=http_port,
            group=group,
            group_port=port,
            iface=iface,
            group_id=group_id,
            key=key,
            background=find_background(plan),
        ).start()
    except OSError as exc:
        err.print(f"supervision page not started ({host}:{http_port}: {exc.strerror or exc})")
        return None
    out.print(f"supervision page: {page.url}")
    return page
