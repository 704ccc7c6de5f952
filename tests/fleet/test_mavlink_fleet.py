"""A pymavlink ground station commands a running fleet: r1 home, r2 paused then continued.

The fleet's UAV processes run as `uavmrta fleet` runs them (`run_fleet`, in a thread here); the
station waits on what the vehicles say (their HEARTBEAT, GLOBAL_POSITION_INT, COMMAND_ACK),
each wait bounded by one deadline, never on a sleep: a loaded host only makes it slower.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from fleet_support import KEY, free_udp_port, skip_without_multicast
from fleet_support import minmax_plan as solved_minmax_plan

from uavmrta.cli.fleet import mavlink_missions
from uavmrta.fleet.mavlink import CUSTOM_MODES
from uavmrta.fleet.runner import FleetConfig, run_fleet

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil

mavlink = mavutil.mavlink
DEADLINE_S = 400.0  # wall clock for the whole flight at 5x on a loaded host


class GroundStation:
    """A pymavlink station on 127.0.0.1 hearing every UAV's vehicle, by system id."""

    def __init__(self, port: int, deadline: float) -> None:
        self.conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=255, source_component=190
        )
        self.deadline = deadline
        self.latest: dict[tuple[int, str], Any] = {}
        self.highest: dict[int, float] = {}  # per system, the highest relative_alt heard, m

    def pump(self) -> Any:
        """Return the next message (None after half a second of silence), keeping the latest
        of each kind per system."""
        msg = self.conn.recv_match(blocking=True, timeout=0.5)
        if msg is not None and msg.get_type() != "BAD_DATA":
            system = msg.get_srcSystem()
            self.latest[(system, msg.get_type())] = msg
            if msg.get_type() == "GLOBAL_POSITION_INT":
                height = msg.relative_alt / 1000.0
                self.highest[system] = max(self.highest.get(system, -math.inf), height)
        return msg

    def wait(self, what: str, condition: Callable[[], bool]) -> None:
        """Read messages until ``condition`` holds; fail at the deadline naming ``what``."""
        while not condition():
            assert time.monotonic() < self.deadline, f"deadline passed waiting for {what}"
            self.pump()

    def heard(self, system: int, kind: str) -> Any:
        return self.latest.get((system, kind))

    def command(self, system: int, command: int, param1: float = 0.0) -> int:
        """Send COMMAND_LONG to ``system`` until its COMMAND_ACK comes; return its result."""
        while True:
            assert time.monotonic() < self.deadline, f"no COMMAND_ACK {command} from {system}"
            self.conn.mav.command_long_send(system, 1, command, 0, param1, 0, 0, 0, 0, 0, 0)
            end = time.monotonic() + 2.0
            while time.monotonic() < end:
                msg = self.pump()
                if (
                    msg is not None
                    and msg.get_type() == "COMMAND_ACK"
                    and msg.get_srcSystem() == system
                    and msg.command == command
                ):
                    return int(msg.result)

    def in_mode(self, system: int, mode: str) -> bool:
        beat = self.heard(system, "HEARTBEAT")
        return beat is not None and beat.custom_mode == CUSTOM_MODES[mode]

    def at_level(self, system: int) -> bool:
        pos = self.heard(system, "GLOBAL_POSITION_INT")
        return pos is not None and pos.relative_alt > 20_000

    def ground_speed(self, system: int) -> float:
        pos = self.heard(system, "GLOBAL_POSITION_INT")
        return math.hypot(pos.vx, pos.vy) / 100.0 if pos is not None else math.inf


def _metres(pos: Any) -> tuple[float, float]:
    return pos.lat * 1e-7 * 111_195.0, pos.lon * 1e-7 * 111_195.0 * math.cos(math.radians(48.0))


def test_a_station_sends_one_uav_home_and_pauses_another(tmp_path: Path) -> None:
    skip_without_multicast()
    plan = solved_minmax_plan()
    plan_path = tmp_path / "minmax.json"
    plan.save(plan_path)
    port = free_udp_port()
    station = GroundStation(port, time.monotonic() + DEADLINE_S)
    config = FleetConfig(
        speed=5.0,
        port=free_udp_port(),
        out_dir=str(tmp_path / "out"),
        mavlink=f"udpout:127.0.0.1:{port}",
        mavlink_missions=mavlink_missions(str(plan_path), 0.0),
        robots=("r1", "r2"),
        key=KEY,
    )
    result: dict[str, Any] = {}
    flight = threading.Thread(target=lambda: result.update(run_fleet(plan, config)), daemon=True)
    flight.start()
    try:
        station.wait(
            "both UAVs at their level", lambda: station.at_level(1) and station.at_level(2)
        )
        assert (
            station.command(1, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == mavlink.MAV_RESULT_ACCEPTED
        )
        assert (
            station.command(2, mavlink.MAV_CMD_DO_PAUSE_CONTINUE, 0.0)
            == mavlink.MAV_RESULT_ACCEPTED
        )
        station.wait("r1 returning", lambda: station.in_mode(1, "return"))
        station.wait("r2 holding", lambda: station.in_mode(2, "hold"))
        station.wait("r2 braked", lambda: station.ground_speed(2) < 0.3)
        held = []
        while len(held) < 20:
            assert time.monotonic() < station.deadline, "r2's positions stopped"
            msg = station.pump()
            if (
                msg is not None
                and msg.get_srcSystem() == 2
                and msg.get_type() == "GLOBAL_POSITION_INT"
            ):
                held.append(_metres(msg))
        assert max(math.dist(p, held[0]) for p in held) < 3.0  # hovering
        assert station.heard(2, "MISSION_CURRENT").mission_state == mavlink.MISSION_STATE_PAUSED
        assert (
            station.command(2, mavlink.MAV_CMD_DO_PAUSE_CONTINUE, 1.0)
            == mavlink.MAV_RESULT_ACCEPTED
        )
        station.wait("r2 flying its mission again", lambda: station.in_mode(2, "mission"))
        while flight.is_alive():
            assert time.monotonic() < station.deadline, "the fleet did not end"
            station.pump()
    finally:
        flight.join(DEADLINE_S)
        station.conn.close()
    summary = result
    robots = summary["robots"]
    assert robots["r1"]["status"] == robots["r2"]["status"] == "mission complete"
    assert robots["r1"]["mode"] == "return" and robots["r2"]["mode"] == "mission"
    abandoned = summary["abandoned"]
    assert abandoned and {a["robot"] for a in abandoned} == {"r1"}
    assert robots["r1"]["tasks_performed"] + len(abandoned) == robots["r1"]["tasks_planned"]
    assert robots["r2"]["tasks_performed"] == robots["r2"]["tasks_planned"]
    # Each flies its layer, 5 m apart, as the export writes them.
    altitudes = summary["altitudes_m"]
    assert altitudes["r2"] - altitudes["r1"] >= 5.0 - 1e-9
    for system, robot in ((1, "r1"), (2, "r2")):
        assert abs(station.highest[system] - altitudes[robot]) < 2.0
