"""Helpers and fixtures shared by the fleet tests (no conftest.py here: tests import the
root one as ``conftest``)."""

from __future__ import annotations

import functools
import socket

import pytest

from uavmrta.fleet.auth import PacketKey
from uavmrta.fleet.packet import TelemetryPacket
from uavmrta.fleet.transport import DEFAULT_GROUP, multicast_problem
from uavmrta.mission import example_path, load_mission
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.planning.planner import plan_mission

#: The tests' fleet key, and another one (an intruder's, or another fleet's).
KEY = PacketKey(b"uavmrta test key, 32 bytes long!")
OTHER_KEY = PacketKey(b"another key of at least 32 bytes")
#: The Unix time the tests' packets are sent at (2026-01-01), and their fake clocks read.
WALL = 1_767_225_600.0
#: Robot id -> plan index of the robots of the bundled MinMax plan (and of `PACKET`).
ROBOTS = {"r1": 0, "r2": 1, "r3": 2, "r4": 3}

PACKET = TelemetryPacket(
    group="laugui-1234",
    uav="r2",
    index=1,
    seq=42,
    t=12.34,
    wall=WALL,
    lat=48.123456789,
    lon=-1.5,
    alt=71.2,
    vel_enu=(1.0, -2.0, 0.1),
    battery=87.5,
    airborne=True,
    state="inspect",
    site="a7",
    stop=1,
    tasks=(3, 4),
)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@functools.cache
def minmax_plan() -> MissionPlan:
    """Return the bundled mission's MinMax plan (solved once per session)."""
    return plan_mission(load_mission(example_path("laugui")), objective="minmax", seed=0)


@functools.cache
def _multicast_problem() -> str | None:
    return multicast_problem(DEFAULT_GROUP, free_udp_port())


def skip_without_multicast() -> None:
    """Skip the calling test when loopback multicast does not work on this host (say why)."""
    problem = _multicast_problem()
    if problem is not None:
        pytest.skip(f"UDP multicast on 127.0.0.1 unavailable: {problem}")


def layered(plan: MissionPlan) -> MissionPlan:
    """Return ``plan`` with its mission's robots at the fleet's default altitude layers
    (`uavmrta.fleet.vehicle.flown_routes`): the batch simulator then flies what the fleet flies."""
    import dataclasses

    from uavmrta.mission.layers import layered_altitudes, with_altitudes

    mission = plan.require_mission("flown")
    levels = layered_altitudes(mission, [entry.index for entry in plan.flying_robots])
    return dataclasses.replace(plan, mission=with_altitudes(mission, levels))
