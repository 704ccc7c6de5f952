"""The UAV's two-way MAVLink vehicle, driven from a pymavlink ground station on 127.0.0.1.

The vehicle is ticked by hand with a fake wall clock (no process, no pacing), so that nothing
depends on how fast this host runs; the ground station reads what the ticks sent.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from fleet_support import KEY, free_udp_port
from fleet_support import minmax_plan as solved_minmax_plan

from uavmrta.cli.fleet import mavlink_missions
from uavmrta.export.qgc import qgc_plan
from uavmrta.export.source import load_export_source
from uavmrta.fleet.mavlink import PARAMETERS, POSITION_HZ
from uavmrta.fleet.transport import LocalBus
from uavmrta.fleet.vehicle import Vehicle, VehicleConfig

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil

mavlink = mavutil.mavlink
GEOID_M = 47.5  # a geoid separation, to tell AMSL from ellipsoidal heights


@pytest.fixture(scope="module")
def plan_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("mavlink-plan") / "minmax.json"
    solved_minmax_plan().save(path)
    return path


class Station:
    """A ground station on 127.0.0.1 and the r1 vehicle it talks to, ticked by hand."""

    def __init__(self, plan_path: Path, out: Path, speed: float = 1.0) -> None:
        port = free_udp_port()
        self.gcs = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=255, source_component=190
        )
        config = VehicleConfig(
            plan=solved_minmax_plan(),
            robot_id="r1",
            group_id="g",
            key=KEY,
            speed=speed,
            out_dir=str(out),
            mavlink=f"udpout:127.0.0.1:{port}",
            mavlink_mission=mavlink_missions(str(plan_path), GEOID_M)["r1"],
        )
        self.vehicle = Vehicle(config, LocalBus().endpoint(), clock=lambda: 1e9)
        self.wall = 1000.0  # the fake monotonic wall clock, s
        self.received: list[Any] = []
        self.tick()  # the vehicle speaks first: the station learns its address

    def tick(self, n: int = 1) -> list[Any]:
        """Tick the vehicle n steps (dt / speed of wall time each); return what arrived."""
        cfg = self.vehicle.config
        got = []
        for _ in range(n):
            self.vehicle.tick(self.wall)
            self.wall += cfg.dt / cfg.speed
            got += self.drain()
        return got

    def drain(self) -> list[Any]:
        got = []
        while (msg := self.gcs.recv_match(blocking=False)) is not None:
            if msg.get_type() != "BAD_DATA":
                got.append(msg)
        self.received += got
        return got

    def ask(self, send: Callable[[], None], want: Callable[[Any], bool], most: int = 50) -> Any:
        """Send, then tick until a message ``want`` accepts arrives (at most ``most`` ticks)."""
        send()
        for _ in range(most):
            for msg in self.tick():
                if want(msg):
                    return msg
            time.sleep(0.001)  # loopback UDP is there at once; this only spares a busy host
        raise AssertionError("no answer")

    def close(self) -> None:
        self.vehicle.finish()
        self.gcs.close()


@pytest.fixture
def station(plan_path: Path, tmp_path: Path) -> Iterator[Station]:
    s = Station(plan_path, tmp_path)
    yield s
    s.close()


def _of(kind: str) -> Callable[[Any], bool]:
    return lambda msg: msg.get_type() == kind


def test_the_station_downloads_exactly_the_plan_items(station: Station, plan_path: Path) -> None:
    source = load_export_source(plan_path, separation="none", geoid_separation_m=GEOID_M)
    route = next(r for r in source.routes if r.robot_id == "r1")
    plan_items = qgc_plan(source, route)["mission"]["items"]
    mav = station.gcs.mav
    count = station.ask(lambda: mav.mission_request_list_send(1, 1), _of("MISSION_COUNT"))
    assert count.count == len(plan_items)  # no home item: seq 0 is the take-off
    for seq, expected in enumerate(plan_items):
        item = station.ask(
            lambda seq=seq: mav.mission_request_int_send(1, 1, seq),
            lambda m, seq=seq: m.get_type() == "MISSION_ITEM_INT" and m.seq == seq,
        )
        *params, lat, lon, alt = expected["params"]
        assert (item.command, item.frame) == (expected["command"], expected["frame"])
        assert item.x == round(lat * 1e7) and item.y == round(lon * 1e7)
        assert item.z == pytest.approx(alt, abs=1e-4)
        got = (item.param1, item.param2, item.param3, item.param4)
        for a, b in zip(got, params, strict=True):
            assert math.isnan(a) if b is None else a == pytest.approx(b, abs=1e-5)
    # The old MISSION_REQUEST gets the same item; past the end, an error; the ack is taken.
    item = station.ask(lambda: mav.mission_request_send(1, 1, 1), _of("MISSION_ITEM_INT"))
    assert item.command == plan_items[1]["command"] == mavlink.MAV_CMD_DO_CHANGE_SPEED
    bad = station.ask(
        lambda: mav.mission_request_int_send(1, 1, len(plan_items)), _of("MISSION_ACK")
    )
    assert bad.type == mavlink.MAV_MISSION_INVALID_SEQUENCE
    mav.mission_ack_send(1, 1, mavlink.MAV_MISSION_ACCEPTED)
    refused = station.ask(lambda: mav.mission_count_send(1, 1, 3), _of("MISSION_ACK"))
    assert refused.type == mavlink.MAV_MISSION_DENIED  # the vehicle flies its plan


def test_the_station_gets_the_parameters(station: Station) -> None:
    mav = station.gcs.mav
    station.ask(lambda: mav.param_request_list_send(1, 1), _of("PARAM_VALUE"))
    station.tick(5)
    values = {m.param_id: m for m in station.received if m.get_type() == "PARAM_VALUE"}
    assert sorted(values) == sorted(p[0] for p in PARAMETERS)
    assert {m.param_count for m in values.values()} == {len(PARAMETERS)}
    assert sorted(m.param_index for m in values.values()) == list(range(len(PARAMETERS)))
    assert values["SYSID_THISMAV"].param_value == 1.0  # r1: robot index 0
    assert values["UAV_GEOID_SEP"].param_value == pytest.approx(GEOID_M)
    one = station.ask(
        lambda: mav.param_request_read_send(1, 1, b"UAV_CRUISE_SPD", -1), _of("PARAM_VALUE")
    )
    assert (one.param_id, one.param_index) == ("UAV_CRUISE_SPD", 1)
    by_index = station.ask(lambda: mav.param_request_read_send(1, 1, b"", 0), _of("PARAM_VALUE"))
    assert by_index.param_id == "SYSID_THISMAV"


def test_commands_are_acknowledged(station: Station) -> None:
    mav = station.gcs.mav
    for command in (mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, mavlink.MAV_CMD_DO_PAUSE_CONTINUE):
        ack = station.ask(
            lambda command=command: mav.command_long_send(1, 1, command, 0, 0, 0, 0, 0, 0, 0, 0),
            _of("COMMAND_ACK"),
        )
        # No hook in the flight core to send a UAV home or hold it yet (docs/fleet.md).
        assert (ack.command, ack.result) == (command, mavlink.MAV_RESULT_UNSUPPORTED)
    ack = station.ask(
        lambda: mav.command_long_send(
            1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 242, 0, 0, 0, 0, 0, 0
        ),
        _of("COMMAND_ACK"),
    )
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED


def test_telemetry_while_flying(station: Station, plan_path: Path) -> None:
    station.tick(round(20.0 / station.vehicle.config.dt))  # 20 s into the flight
    kinds = {m.get_type(): m for m in station.received}
    for kind in ("ATTITUDE", "GPS_RAW_INT", "HOME_POSITION", "VFR_HUD", "EXTENDED_SYS_STATE"):
        assert kind in kinds, kind
    plan = json.loads(json.dumps(qgc_plan(*_source_route(plan_path))))
    lat, lon, amsl = plan["mission"]["plannedHomePosition"]
    home = kinds["HOME_POSITION"]
    assert (home.latitude, home.longitude) == (round(lat * 1e7), round(lon * 1e7))
    assert home.altitude == round(amsl * 1000.0)  # AMSL, as the .plan's
    pos, gps = kinds["GLOBAL_POSITION_INT"], kinds["GPS_RAW_INT"]
    assert pos.relative_alt == pytest.approx(pos.alt - home.altitude, abs=1)
    assert gps.alt_ellipsoid - gps.alt == pytest.approx(GEOID_M * 1000.0, abs=1)
    assert kinds["EXTENDED_SYS_STATE"].landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
    assert 15_000 < pos.relative_alt < 45_000  # at its flight level
    current = kinds["MISSION_CURRENT"]
    assert current.total == len(plan["mission"]["items"])
    assert current.seq >= 2  # past the take-off and the speed item, on its first leg


def _source_route(plan_path: Path) -> tuple[Any, Any]:
    source = load_export_source(plan_path, separation="none", geoid_separation_m=GEOID_M)
    return source, next(r for r in source.routes if r.robot_id == "r1")


def test_rates_and_time_boot_run_on_the_wall_clock(plan_path: Path, tmp_path: Path) -> None:
    station = Station(plan_path, tmp_path, speed=10.0)
    try:
        start = station.wall
        station.tick(round(10.0 / station.vehicle.config.dt))  # 10 s simulated, 1 s of wall
        wall = station.wall - start
        boots = [m.time_boot_ms for m in station.received if m.get_type() == "ATTITUDE"]
        step_ms = 1000.0 * station.vehicle.config.dt / station.vehicle.config.speed
        # One set every 1 / POSITION_HZ s of wall time, stamped with the wall time since boot
        # (at 10x the mission clock ran 10 s meanwhile).
        assert boots[0] == 0 and boots[-1] <= wall * 1000.0
        for a, b in itertools.pairwise(boots):
            assert 1000.0 / POSITION_HZ <= b - a <= 1000.0 / POSITION_HZ + step_ms + 1
        assert len(boots) >= wall * POSITION_HZ
        beats = [m for m in station.received if m.get_type() == "HEARTBEAT"]
        assert len(beats) <= 2  # 1 Hz of wall time, not 10
    finally:
        station.close()


def test_hostile_messages_are_counted_never_raised(station: Station) -> None:
    sock = station.gcs.port
    address = station.gcs.clients and next(iter(station.gcs.clients))
    assert address
    for junk in (b"\xfd\xff" + os.urandom(300), b"\xfe\x09garbage", b"", os.urandom(1000)):
        sock.sendto(junk, address)
    station.gcs.mav.mission_request_list_send(7, 1)  # another system's: ignored
    station.gcs.mav.system_time_send(0, 0)  # not answered: ignored
    station.tick(5)
    counts = station.vehicle.mav.counts  # type: ignore[union-attr]
    assert counts["malformed"] >= 1 and counts["ignored"] >= 2
    assert not any(m.get_type() == "MISSION_COUNT" for m in station.received)
    count = station.ask(
        lambda: station.gcs.mav.mission_request_list_send(1, 1), _of("MISSION_COUNT")
    )
    assert count.count > 0  # still answering
