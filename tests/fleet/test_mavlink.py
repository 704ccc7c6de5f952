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
from uavmrta.fleet.mavlink import CUSTOM_MODES, PARAMETERS, POSITION_HZ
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
    source = load_export_source(plan_path, separation="layers", geoid_separation_m=GEOID_M)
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


def _mode_beat(mode: str) -> Callable[[Any], bool]:
    return lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == CUSTOM_MODES[mode]


def _ack_of(command: int) -> Callable[[Any], bool]:
    return lambda m: m.get_type() == "COMMAND_ACK" and m.command == command


def _command(station: Station, command: int, param1: float = 0.0) -> Any:
    mav = station.gcs.mav
    return station.ask(
        lambda: mav.command_long_send(1, 1, command, 0, param1, 0, 0, 0, 0, 0, 0),
        _ack_of(command),
    )


def _fix(msg: Any) -> tuple[float, float]:
    # GLOBAL_POSITION_INT's fix as local metres (a flat Earth over a few metres is exact enough).
    return msg.lat * 1e-7 * 111_195.0, msg.lon * 1e-7 * 111_195.0 * math.cos(math.radians(48.0))


def _positions(station: Station, seconds: float) -> list[tuple[float, float]]:
    got = station.tick(round(seconds / station.vehicle.config.dt))
    return [_fix(m) for m in got if m.get_type() == "GLOBAL_POSITION_INT"]


def test_pause_holds_the_uav_until_continue(station: Station) -> None:
    pause = mavlink.MAV_CMD_DO_PAUSE_CONTINUE
    station.tick(round(20.0 / station.vehicle.config.dt))  # in transit to its first site
    assert station.vehicle.core.mission_state(0)[0] == "transit"
    assert _command(station, pause, 0.0).result == mavlink.MAV_RESULT_ACCEPTED
    beat = station.ask(lambda: None, _mode_beat("hold"), most=200)
    assert beat.base_mode & mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    assert beat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    current = station.ask(lambda: None, _of("MISSION_CURRENT"), most=200)
    assert current.mission_state == mavlink.MISSION_STATE_PAUSED
    station.tick(round(3.0 / station.vehicle.config.dt))  # brakes from cruise speed
    held = _positions(station, 15.0)
    spread = max(math.dist(a, held[0]) for a in held)
    assert len(held) > 10 and spread < 3.0  # hovers (GPS noise only), 75 m at cruise speed
    assert station.vehicle.core.mission_state(0)[0] == "transit"
    # A pause while paused changes nothing; param1 other than 0 or 1 is refused.
    assert _command(station, pause, 0.0).result == mavlink.MAV_RESULT_ACCEPTED
    assert _command(station, pause, 7.0).result == mavlink.MAV_RESULT_DENIED
    assert _command(station, pause, 1.0).result == mavlink.MAV_RESULT_ACCEPTED
    beat = station.ask(lambda: None, _mode_beat("mission"), most=200)
    assert beat.base_mode & mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    moving = _positions(station, 10.0)
    assert math.dist(moving[-1], held[-1]) > 10.0  # on its way again
    log = [c["command"] for c in station.vehicle.command_log]
    assert log == ["pause", "pause", "continue"]


def test_return_to_launch_abandons_the_remaining_stops(plan_path: Path, tmp_path: Path) -> None:
    station = Station(plan_path, tmp_path)
    try:
        summary = _fly_home(station)
    finally:
        station.gcs.close()
    planned = set(station.vehicle.planned_tasks)
    assert {a["task"] for a in summary["abandoned"]} == planned
    assert summary["tasks_performed"] == 0 and summary["tasks_planned"] == len(planned)
    assert summary["status"] == "mission complete"  # landed on its pad
    assert all("return to launch" in a["reason"] for a in summary["abandoned"])


def _fly_home(station: Station) -> dict[str, Any]:
    """Command r1 home 20 s into its flight, fly it to the end; return its summary."""
    rtl = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
    vehicle = station.vehicle
    planned = set(vehicle.planned_tasks)
    station.tick(round(20.0 / vehicle.config.dt))
    assert _command(station, rtl).result == mavlink.MAV_RESULT_ACCEPTED
    station.ask(lambda: None, _mode_beat("return"), most=200)
    assert vehicle.core.mission_state(0) == ("transit", None)  # home, no site
    current = station.ask(lambda: None, _of("MISSION_CURRENT"), most=200)
    items = vehicle.config.mavlink_mission.items  # type: ignore[union-attr]
    assert current.seq == len(items) - 1
    assert items[current.seq].command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
    for _ in range(round(600.0 / vehicle.config.dt)):
        if not vehicle.flying:
            break
        station.tick()
    assert not vehicle.flying and vehicle.core.state.status[0].value == "mission complete"
    landed_at = vehicle.core.dynamics.position[0]
    assert math.dist(landed_at[:2], vehicle.route.pad) < 3.0 and landed_at[2] < 0.5
    assert not vehicle.core.state.events  # no inspection after the command
    assert {a for entry in vehicle.abandoned for a in entry.tasks} == planned
    # Once landed, a command the flight cannot take is denied.
    assert _command(station, rtl).result == mavlink.MAV_RESULT_DENIED
    return vehicle.finish()


def test_return_to_launch_releases_a_paused_uav(station: Station) -> None:
    station.tick(round(20.0 / station.vehicle.config.dt))
    pause, rtl = mavlink.MAV_CMD_DO_PAUSE_CONTINUE, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
    assert _command(station, pause, 0.0).result == mavlink.MAV_RESULT_ACCEPTED
    held = _positions(station, 5.0)
    assert _command(station, rtl).result == mavlink.MAV_RESULT_ACCEPTED
    station.ask(lambda: None, _mode_beat("return"), most=200)
    assert _command(station, pause, 1.0).result == mavlink.MAV_RESULT_ACCEPTED  # not held
    going = _positions(station, 10.0)
    assert math.dist(going[-1], held[-1]) > 10.0  # flies home, not held
    assert station.vehicle.mode.value == "return"


def test_other_commands(station: Station) -> None:
    ack = _command(station, mavlink.MAV_CMD_REQUEST_MESSAGE, 242.0)  # HOME_POSITION
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert _command(station, 21).result == mavlink.MAV_RESULT_UNSUPPORTED  # NAV_LAND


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
    source = load_export_source(plan_path, separation="layers", geoid_separation_m=GEOID_M)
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


def test_mission_current_never_runs_backwards(station: Station) -> None:
    progress = station.vehicle._progress
    assert progress is not None
    # Waypoint 0: back over the leg's first point (a re-shortcut that saw no later waypoint),
    # still the item that left the UAV there: never a later item than the next waypoint's.
    assert progress.current("transit", 0, 0) == progress.takeoff
    for leg in range(1, len(progress.legs)):
        seqs, _ = progress.legs[leg]
        back = progress.current("transit", leg, 0)
        assert back == progress.legs[leg - 1][1]
        ahead = [progress.current("transit", leg, w) for w in range(1, len(seqs) + 1)]
        assert all(back < s for s in [*ahead, progress.current("inspect", leg, 0)])
