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
    from pathlib import Path

    from uavmrta.planning.mission_plan import MissionPlan
    from uavmrta.supervise.live import LiveSupervisor


@click.command()
@click.option(
    "--replay",
    "replay_dir",
    type=click.Path(file_okay=False),
    help="A simulation or fleet output folder (written by `simulate`, `fleet --out`, or a "
    "`run` objective's flight/) to play back; it holds its plan.json.",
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
    a simulation's or a fleet's output, with play, pause and speed. A mission with a
    background picture has it drawn under the map, read from the mission file's folder (or
    the plan's).
    """
    from pathlib import Path

    from uavmrta.errors import InputError
    from uavmrta.planning.mission_plan import MissionPlan
    from uavmrta.supervise.replay import (
        background_files,
        find_plan,
        replay_document,
        scene_document,
    )
    from uavmrta.supervise.server import SupervisionServer

    server: SupervisionServer | LiveSupervisor
    if replay_dir is None:
        if plan_path is None:
            raise click.UsageError("give --plan PLAN (live) or --replay DIR")
        from uavmrta.supervise.live import LiveSupervisor

        plan, _ = MissionPlan.load_flyable(plan_path, "supervised")
        background = _background(plan, Path(plan_path).parent)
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
                background=background,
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
        found = Path(plan_path) if plan_path is not None else find_plan(replay_dir)
        plan, _ = MissionPlan.load_flyable(found, "supervised")
        background = _background(plan, found.parent, replay_dir)
        documents = {
            "scene": scene_document(plan, background=background is not None),
            "replay": replay,
            "session": {"mode": "replay"},
        }
        try:
            server = SupervisionServer(
                documents, host=host, port=port, files=background_files(background)
            )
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


def _background(plan: MissionPlan, *folders: str | Path) -> tuple[bytes, str] | None:
    """Return the plan's background picture (`find_background`), saying on the console when
    the mission names one that cannot be served."""
    from uavmrta.supervise.replay import find_background

    mission = plan.mission
    named = mission is not None and isinstance(mission.document.get("background"), dict)
    found = find_background(plan, *folders)
    if named and found is None:
        err.print("the mission's background picture cannot be read: the map is drawn without it")
    return found
