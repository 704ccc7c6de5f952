"""``uavmrta supervise``: serve the supervision page of a live fleet or a replayed simulation."""

from __future__ import annotations

from typing import TYPE_CHECKING

import click

from uavmrta.cli.common import (
    err,
    fleet_id_option,
    group_option,
    iface_option,
    key_file_option,
    load_key_file,
    page_options,
)
from uavmrta.fleet.transport import DEFAULT_PORT as DEFAULT_GROUP_PORT
from uavmrta.supervise.server import DEFAULT_PORT

if TYPE_CHECKING:
    from uavmrta.supervise.live import LiveSupervisor


@click.command()
@click.option(
    "--replay",
    "replay_dir",
    type=click.Path(file_okay=False),
    help="A simulation output folder (written by `simulate`, or a `run` objective's flight/) "
    "to play back; it holds its plan.json.",
)
@click.option(
    "--plan",
    "plan_path",
    type=click.Path(dir_okay=False),
    help="The plan flown: live, the one the fleet flies (required); with --replay, the one "
    "that was flown [the one plan file inside the replay folder].",
)
@page_options("--host", "--port", DEFAULT_PORT, "Address to bind.")
@group_option("Live: the fleet's multicast group.")
@click.option(
    "--group-port", default=DEFAULT_GROUP_PORT, show_default=True,
    type=click.IntRange(1, 65535), help="Live: the UDP port of the fleet's group.",
)  # fmt: skip
@iface_option("Live: IPv4 address of the interface to join the group on.")
@fleet_id_option(
    "Live: follow only this fleet run (the packets' group id) [the first run of the plan "
    "heard, then the next once it has ended]."
)
@key_file_option(
    "Live: the fleet's key file (its --key-file); without it no packet can be authenticated "
    "and the page shows none."
)
def supervise(
    replay_dir: str | None,
    plan_path: str | None,
    host: str,
    port: int,
    group: str,
    group_port: int,
    iface: str,
    fleet_id: str | None,
    key_file: str | None,
) -> None:
    """Serve a page drawing the mission, each UAV's trail, battery and task, and the clock.

    Live (--plan PLAN): the fleet flying PLAN, from its multicast group. Replay (--replay DIR):
    a simulation's output, with play, pause and speed.
    """
    from uavmrta.errors import InputError
    from uavmrta.planning.mission_plan import MissionPlan
    from uavmrta.supervise.replay import find_plan, replay_document, scene_document
    from uavmrta.supervise.server import SupervisionServer

    server: SupervisionServer | LiveSupervisor
    if replay_dir is None:
        if plan_path is None:
            raise click.UsageError("give --plan PLAN (live) or --replay DIR")
        from uavmrta.supervise.live import LiveSupervisor

        plan, _ = MissionPlan.load_flyable(plan_path, "supervised")
        key = load_key_file(key_file) if key_file is not None else None
        if key is None:
            err.print(
                "no --key-file: no packet can be authenticated, so the page will show none "
                "(give the fleet's key file)",
                soft_wrap=True,
            )
        try:
            server = LiveSupervisor(
                plan,
                host=host,
                port=port,
                group=group,
                group_port=group_port,
                iface=iface,
                group_id=fleet_id,
                key=key,
            )
        except OSError as exc:
            raise InputError(
                f"cannot listen on {host}:{port} or join {group}:{group_port} on {iface}: "
                f"{exc.strerror or exc}"
            ) from None
        what = f"live, fleet on {group}:{group_port} via {iface}"
    else:
        if key_file is not None:
            raise click.UsageError("--key-file is for live supervision (--plan), not --replay")
        replay = replay_document(replay_dir)
        plan, _ = MissionPlan.load_flyable(plan_path or find_plan(replay_dir), "supervised")
        documents = {
            "scene": scene_document(plan),
            "replay": replay,
            "session": {"mode": "replay"},
        }
        try:
            server = SupervisionServer(documents, host=host, port=port)
        except OSError as exc:
            raise InputError(f"cannot listen on {host}:{port}: {exc.strerror}") from None
        what = f"replay of {replay_dir}"
    click.echo(f"supervision page: {server.url} ({what}; Ctrl-C to stop)")
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
