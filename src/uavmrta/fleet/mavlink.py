"""A two-way MAVLink 2 vehicle of one UAV for a ground station (QGroundControl, MAVProxy).

Each UAV is its own system (system id = robot index + 1, component 1, autopilot
MAV_AUTOPILOT_GENERIC, type MAV_TYPE_QUADROTOR). `MavlinkVehicle` sends its telemetry on a
wall-clock schedule (`STATUS_HZ`, `POSITION_HZ`, whatever the fleet's ``--speed``) with
``time_boot_ms`` the wall time since it started, and answers, from inside the fleet's step loop
(`poll`, non-blocking, at most `MAX_MESSAGES_PER_POLL` messages a call), the mission protocol
(the exported mission, `uavmrta.fleet.mavlink_mission`), the parameter protocol (`PARAMETERS`)
and COMMAND_LONG: return to launch and pause/continue go to the UAV's flight
(`uavmrta.fleet.commands`, through the ``commands`` callback), and the HEARTBEAT's modes and
MISSION_CURRENT's state say what it does (`CUSTOM_MODES`). Every message received is hostile: one addressed to another system or of a
kind not answered is ignored, one that does not parse is counted, none raises. Altitudes:
``alt`` above mean sea level (the ellipsoidal height less the export's geoid separation N),
``relative_alt`` above home. ENU -> NED happens here and nowhere else.
"""

from __future__ import annotations

import ipaddress
import math
import os
import socket
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from uavmrta.fleet.mavlink_mission import WireMission
from uavmrta.mission.geo import ned_from_enu, ned_yaw_from_enu_yaw

_INT16_MAX, _UINT16_MAX = 32767, 65535
#: HEARTBEAT, SYS_STATUS, BATTERY_STATUS, EXTENDED_SYS_STATE, HOME_POSITION, MISSION_CURRENT:
#: per wall-clock second.
STATUS_HZ = 1.0
#: GLOBAL_POSITION_INT, ATTITUDE, VFR_HUD, GPS_RAW_INT: per wall-clock second (at most one set
#: per step of the fleet's loop).
POSITION_HZ = 5.0
#: Messages `MavlinkVehicle.poll` reads at most per call; the rest wait for the next step.
MAX_MESSAGES_PER_POLL = 32
#: Ground stations a ``udpin`` vehicle answers at most (pymavlink keeps every sender's address).
MAX_CLIENTS = 4
#: COMMAND_LONG commands answered (common.xml).
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_DO_PAUSE_CONTINUE = 193
MAV_CMD_GET_HOME_POSITION = 410
MAV_CMD_REQUEST_MESSAGE = 512
#: HEARTBEAT ``custom_mode`` of each flight mode (`uavmrta.fleet.packet.FlightMode` words):
#: MAV_AUTOPILOT_GENERIC leaves custom modes to the vehicle; docs/fleet.md lists these.
CUSTOM_MODES = {"mission": 0, "hold": 1, "return": 2}
#: What the vehicle asks of its flight: a command word and whether the flight took it.
Commands = Callable[[str], bool]


@dataclass(frozen=True)
class VehicleParameters:
    """The values behind `PARAMETERS` (read-only: PARAM_SET gets the value unchanged)."""

    system_id: int
    cruise_speed_m_s: float
    inspection_speed_m_s: float
    altitude_m: float
    safety_distance_m: float
    speed: float
    geoid_separation_m: float
    mission_items: int

    def values(self) -> list[tuple[str, float]]:
        """Return (param_id, value) in `PARAMETERS` order."""
        return [(name, float(getattr(self, attr))) for name, attr, _ in PARAMETERS]


#: The parameters each vehicle lists: (param_id, `VehicleParameters` field, meaning), all
#: MAV_PARAM_TYPE_REAL32. docs/fleet.md lists them.
PARAMETERS = (
    ("SYSID_THISMAV", "system_id", "MAVLink system id (robot index + 1)"),
    ("UAV_CRUISE_SPD", "cruise_speed_m_s", "cruise ground speed, m/s"),
    ("UAV_INSP_SPD", "inspection_speed_m_s", "speed along a site's contour, m/s"),
    ("UAV_FLIGHT_ALT", "altitude_m", "flight height above home, m"),
    ("UAV_SAFETY_DIST", "safety_distance_m", "avoidance distance, m"),
    ("UAV_SIM_SPEED", "speed", "simulated s per wall-clock s (--speed)"),
    ("UAV_GEOID_SEP", "geoid_separation_m", "geoid separation N used for AMSL, m"),
    ("UAV_MIS_ITEMS", "mission_items", "items of the exported mission"),
)


@dataclass(frozen=True)
class VehicleState:
    """What the vehicle reports at one moment (its GPS fix, not its true position).

    Attributes:
        lat_deg, lon_deg: fix, degrees; alt_ellipsoid_m: its height above the ellipsoid, m.
        velocity_enu: m/s.
        attitude_enu: (roll, pitch, yaw): roll positive to the right, pitch positive
            accelerating forward, yaw counter-clockwise from east, rad.
        battery_percent, voltage_v, energy_wh: reported battery %, pack voltage, energy drawn.
        airborne: off the ground and not done; state: mission state in words
            (`FlightCore.mission_state`).
        seq: the exported item flown (MISSION_CURRENT).
        mode: its flight mode in words (`CUSTOM_MODES`).
    """

    lat_deg: float
    lon_deg: float
    alt_ellipsoid_m: float
    velocity_enu: tuple[float, float, float]
    attitude_enu: tuple[float, float, float]
    battery_percent: float
    voltage_v: float
    energy_wh: float
    airborne: bool
    state: str
    seq: int
    mode: str = "mission"


def mavutil() -> Any:
    """Return pymavlink's ``mavutil`` with the MAVLink 2 dialect: the one way the package loads
    pymavlink, since the dialect is fixed by whichever import comes first."""
    # pymavlink reads MAVLINK20 when its dialect module is first loaded.
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil as loaded

    return loaded


class MavlinkVehicle:
    """The MAVLink 2 side of one UAV on an endpoint such as ``udpout:127.0.0.1:14550``.

    ``udpout:HOST:PORT`` sends to a ground station listening there and hears its replies (on
    loopback its socket is bound to 127.0.0.1); ``udpin:HOST:PORT`` listens there and answers
    whoever spoke (at most `MAX_CLIENTS`). ``counts`` holds what was received: ``handled``,
    ``ignored`` (other systems, kinds not answered) and ``malformed``.
    """

    def __init__(
        self,
        endpoint: str,
        system_id: int,
        mission: WireMission | None,
        parameters: VehicleParameters,
        commands: Commands | None = None,
    ) -> None:
        """Open the connection (any pymavlink connection string) for ``mission`` (None: no
        mission, and home at the first fix); ``commands`` takes ``return``, ``pause`` and
        ``continue`` to the flight (None: those commands are unsupported)."""
        if not 1 <= system_id <= 255:
            raise ValueError(f"MAVLink system id must be in 1..255, got {system_id}")
        loaded = mavutil()
        self._m = loaded.mavlink
        self._conn = loaded.mavlink_connection(
            endpoint, source_system=system_id, source_component=1, robust_parsing=True
        )
        _bind_loopback(self._conn, endpoint)
        self.system_id = system_id
        self.mission = mission
        self.parameters = parameters
        self.commands = commands
        self.home = mission.home if mission is not None else None
        self.geoid_separation_m = mission.geoid_separation_m if mission is not None else 0.0
        self.sent = 0
        self.counts: Counter[str] = Counter(handled=0, ignored=0, malformed=0)
        self._boot: float | None = None
        self._wall = 0.0  # the wall time of the last `update`, s
        self._next_status = self._next_position = -math.inf
        self._last_attitude: tuple[float, tuple[float, float, float]] | None = None
        self._handlers: dict[str, Callable[[Any], None]] = {
            "MISSION_REQUEST_LIST": self._mission_request_list,
            "MISSION_REQUEST_INT": self._mission_request,
            "MISSION_REQUEST": self._mission_request,
            "MISSION_ACK": lambda msg: None,
            "MISSION_COUNT": self._mission_upload,
            "PARAM_REQUEST_LIST": self._param_request_list,
            "PARAM_REQUEST_READ": self._param_request_read,
            "PARAM_SET": self._param_set,
            "COMMAND_LONG": self._command_long,
        }

    def time_boot_ms(self, wall_s: float) -> int:
        """Return the wall time since the vehicle's first `update`, ms (uint32, wraps)."""
        return round((wall_s - (self._boot if self._boot is not None else wall_s)) * 1000.0) & (
            0xFFFFFFFF
        )

    def due(self, wall_s: float) -> bool:
        """Return whether any telemetry is due at monotonic wall time ``wall_s`` s."""
        return wall_s >= min(self._next_status, self._next_position)

    def update(self, wall_s: float, state: VehicleState) -> None:
        """Send what is due at monotonic wall time ``wall_s`` s: status at `STATUS_HZ`,
        position and attitude at `POSITION_HZ`, both on the wall clock."""
        if self._boot is None:
            self._boot = wall_s
        self._wall = wall_s
        if self.home is None:
            self.home = (state.lat_deg, state.lon_deg, self._amsl(state.alt_ellipsoid_m))
        if wall_s >= self._next_status:
            self._send_status(wall_s, state)
            self._next_status = _next_due(self._next_status, 1.0 / STATUS_HZ, wall_s)
        if wall_s >= self._next_position:
            self._send_position(wall_s, state)
            self._next_position = _next_due(self._next_position, 1.0 / POSITION_HZ, wall_s)

    def poll(self) -> None:
        """Answer what the ground station sent since the last call (non-blocking, bounded)."""
        datagrams = isinstance(getattr(self._conn, "port", None), socket.socket)
        for _ in range(MAX_MESSAGES_PER_POLL):
            try:
                if datagrams:
                    messages = self._datagram_messages()
                else:
                    msg = self._conn.recv_msg()
                    messages = [msg] if msg is not None else None
            except Exception:  # hostile bytes must never end the flight, whatever they raise
                self.counts["malformed"] += 1
                continue
            if messages is None:
                break
            for msg in messages:
                self._receive(msg)
        clients = getattr(self._conn, "clients", None)
        if isinstance(clients, set) and len(clients) > MAX_CLIENTS:
            for address in list(clients)[: len(clients) - MAX_CLIENTS]:
                clients.discard(address)

    def _datagram_messages(self) -> list[Any] | None:
        """Return the messages of the next datagram (None: none waiting).

        A datagram holds whole frames: a frame cut short must not swallow the next datagram,
        as pymavlink's stream parser lets it, so what is left of one is dropped (malformed).
        """
        data = self._conn.recv()
        if not data:
            return None
        mav = self._conn.mav
        messages = [m for m in (mav.parse_buffer(bytes(data)) or []) if m is not None]
        if len(mav.buf) - mav.buf_index > 0:
            self.counts["malformed"] += 1
        mav.buf, mav.buf_index = bytearray(), 0  # framing restarts
        mav.expected_length = self._m.HEADER_LEN_V1 + 2
        return messages

    def heartbeat(self, airborne: bool, done: bool, mode: str = "mission") -> None:
        """Send HEARTBEAT: armed while airborne; active, standby on the pad before, or done;
        custom mode `CUSTOM_MODES` [mode], base mode auto (mission, return) or guided (hold)."""
        m = self._m
        base = m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        base |= m.MAV_MODE_FLAG_GUIDED_ENABLED if mode == "hold" else m.MAV_MODE_FLAG_AUTO_ENABLED
        if airborne:
            base |= m.MAV_MODE_FLAG_SAFETY_ARMED
        status = m.MAV_STATE_ACTIVE if airborne else m.MAV_STATE_STANDBY
        if done:
            status = m.MAV_STATE_POWEROFF
        self._conn.mav.heartbeat_send(
            m.MAV_TYPE_QUADROTOR, m.MAV_AUTOPILOT_GENERIC, base, CUSTOM_MODES[mode], status
        )
        self.sent += 1

    def close(self) -> None:
        """Close the connection."""
        self._conn.close()

    # -- telemetry ---------------------------------------------------------------------------

    def _amsl(self, alt_ellipsoid_m: float) -> float:
        return alt_ellipsoid_m - self.geoid_separation_m

    def _send_status(self, wall_s: float, s: VehicleState) -> None:
        m, mav = self._m, self._conn.mav
        self.heartbeat(s.airborne, s.state == "done", s.mode)
        remaining = max(0, min(100, round(s.battery_percent)))
        mv = max(0, min(_UINT16_MAX - 1, round(s.voltage_v * 1000.0)))
        mav.sys_status_send(0, 0, 0, 0, mv, -1, remaining, 0, 0, 0, 0, 0, 0)
        mav.battery_status_send(
            0,
            m.MAV_BATTERY_FUNCTION_ALL,
            m.MAV_BATTERY_TYPE_LIPO,
            _INT16_MAX,
            [mv] + [_UINT16_MAX] * 9,
            -1,
            -1,
            round(s.energy_wh * 36.0),  # hJ
            remaining,
        )
        mav.extended_sys_state_send(m.MAV_VTOL_STATE_UNDEFINED, _landed_state(m, s))
        self._send_home(wall_s)
        count = len(self.mission.items) if self.mission is not None else 0
        if count == 0:
            mission_state = m.MISSION_STATE_NO_MISSION
        elif s.state == "done":
            mission_state = m.MISSION_STATE_COMPLETE
        elif s.mode == "hold":
            mission_state = m.MISSION_STATE_PAUSED
        else:
            mission_state = m.MISSION_STATE_ACTIVE
        mav.mission_current_send(s.seq, count, mission_state)
        self.sent += 5

    def _send_home(self, wall_s: float) -> None:
        if self.home is None:
            return
        lat, lon, amsl = self.home
        self._conn.mav.home_position_send(
            round(lat * 1e7),
            round(lon * 1e7),
            round(amsl * 1000.0),
            0.0,
            0.0,
            0.0,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            self.time_boot_ms(wall_s) * 1000,
        )
        self.sent += 1

    def _send_position(self, wall_s: float, s: VehicleState) -> None:
        mav = self._conn.mav
        boot_ms = self.time_boot_ms(wall_s)
        vn, ve, vd = (float(x) for x in ned_from_enu(s.velocity_enu))
        roll, pitch, yaw_enu = s.attitude_enu
        yaw = float(ned_yaw_from_enu_yaw(yaw_enu))
        heading = math.degrees(yaw) % 360.0
        amsl = self._amsl(s.alt_ellipsoid_m)
        home_amsl = self.home[2] if self.home is not None else amsl
        mav.global_position_int_send(
            boot_ms,
            round(s.lat_deg * 1e7),
            round(s.lon_deg * 1e7),
            round(amsl * 1000.0),
            round((amsl - home_amsl) * 1000.0),
            _clamp16(vn * 100.0),
            _clamp16(ve * 100.0),
            _clamp16(vd * 100.0),
            round(heading * 100.0) % 36000,
        )
        # NED body angles: roll as the simulator's, pitch the other way (nose up positive).
        attitude = (roll, -pitch, yaw)
        rates = (0.0, 0.0, 0.0)
        if self._last_attitude is not None and wall_s > self._last_attitude[0]:
            span = wall_s - self._last_attitude[0]
            rates = tuple(  # type: ignore[assignment]
                math.remainder(a - b, math.tau) / span
                for a, b in zip(attitude, self._last_attitude[1], strict=True)
            )
        self._last_attitude = (wall_s, attitude)
        mav.attitude_send(boot_ms, *attitude, *rates)
        ground = math.hypot(vn, ve)
        cog = round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0) % 36000
        mav.gps_raw_int_send(
            boot_ms * 1000,
            self._m.GPS_FIX_TYPE_3D_FIX,
            round(s.lat_deg * 1e7),
            round(s.lon_deg * 1e7),
            round(amsl * 1000.0),
            _UINT16_MAX,
            _UINT16_MAX,
            min(_UINT16_MAX - 1, round(ground * 100.0)),
            cog if ground > 0.1 else _UINT16_MAX,
            255,
            round(s.alt_ellipsoid_m * 1000.0),
        )
        mav.vfr_hud_send(ground, ground, round(heading) % 360, 0, amsl, -vd)
        self.sent += 4

    # -- what the ground station sends -------------------------------------------------------

    def _receive(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self.counts["malformed"] += 1
            return
        handler = self._handlers.get(kind)
        target = getattr(msg, "target_system", None)
        if handler is None or target not in (0, self.system_id):
            self.counts["ignored"] += 1
            return
        try:
            handler(msg)
        except (ValueError, TypeError, OverflowError, UnicodeError, AttributeError):
            self.counts["malformed"] += 1
            return
        self.counts["handled"] += 1

    def _mission_items(self, mission_type: int) -> tuple[Any, ...]:
        # Only the mission: the fence and rally points are the .plan's, not served here.
        if self.mission is None or mission_type != self._m.MAV_MISSION_TYPE_MISSION:
            return ()
        return self.mission.items

    def _mission_request_list(self, msg: Any) -> None:
        mission_type = int(getattr(msg, "mission_type", 0))
        count = len(self._mission_items(mission_type))
        self._conn.mav.mission_count_send(
            msg.get_srcSystem(), msg.get_srcComponent(), count, mission_type
        )
        self.sent += 1

    def _mission_request(self, msg: Any) -> None:
        m, mav = self._m, self._conn.mav
        mission_type = int(getattr(msg, "mission_type", 0))
        items, seq = self._mission_items(mission_type), int(msg.seq)
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if not 0 <= seq < len(items):
            mav.mission_ack_send(*src, m.MAV_MISSION_INVALID_SEQUENCE, mission_type)
        else:
            item = items[seq]
            mav.mission_item_int_send(
                *src, seq, item.frame, item.command, int(seq == 0), 1,
                *item.params, item.x, item.y, item.z, mission_type,
            )  # fmt: skip
        self.sent += 1

    def _mission_upload(self, msg: Any) -> None:
        # The vehicle flies its plan: a new mission is refused.
        mission_type = int(getattr(msg, "mission_type", 0))
        self._conn.mav.mission_ack_send(
            msg.get_srcSystem(), msg.get_srcComponent(), self._m.MAV_MISSION_DENIED, mission_type
        )
        self.sent += 1

    def _param_value(self, index: int) -> None:
        values = self.parameters.values()
        name, value = values[index]
        self._conn.mav.param_value_send(
            name.encode("ascii"), value, self._m.MAV_PARAM_TYPE_REAL32, len(values), index
        )
        self.sent += 1

    def _param_request_list(self, msg: Any) -> None:
        for index in range(len(PARAMETERS)):
            self._param_value(index)

    def _param_index(self, param_id: Any) -> int | None:
        name = param_id.decode("ascii") if isinstance(param_id, bytes) else str(param_id)
        name = name.split("\x00", 1)[0]
        return next((k for k, p in enumerate(PARAMETERS) if p[0] == name), None)

    def _param_request_read(self, msg: Any) -> None:
        index = int(msg.param_index)
        if index < 0:
            found = self._param_index(msg.param_id)
            if found is None:
                return  # unknown name: no PARAM_VALUE, as the protocol says
            index = found
        if index < len(PARAMETERS):
            self._param_value(index)

    def _param_set(self, msg: Any) -> None:
        index = self._param_index(msg.param_id)
        if index is not None:
            self._param_value(index)  # read-only: the value stays

    def _command_long(self, msg: Any) -> None:
        m = self._m
        command = int(msg.command)
        result = m.MAV_RESULT_UNSUPPORTED
        home = command == MAV_CMD_GET_HOME_POSITION or (
            command == MAV_CMD_REQUEST_MESSAGE
            and round(float(msg.param1)) == m.MAVLINK_MSG_ID_HOME_POSITION
        )
        if home:
            result = m.MAV_RESULT_ACCEPTED if self.home is not None else m.MAV_RESULT_FAILED
        elif command in (MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV_CMD_DO_PAUSE_CONTINUE):
            result = self._flight_command(command, float(msg.param1))
        self._conn.mav.command_ack_send(
            command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )
        self.sent += 1
        if home and result == m.MAV_RESULT_ACCEPTED:
            self._send_home(self._wall)

    def _flight_command(self, command: int, param1: float) -> int:
        """Return the MAV_RESULT of a return to launch or a pause (param1 0) or continue (1)
        handed to the flight: accepted, denied (the flight cannot, e.g. landed), or unsupported
        (no flight to command); any other param1 is denied, the flight untouched."""
        m = self._m
        if self.commands is None:
            return int(m.MAV_RESULT_UNSUPPORTED)
        if command == MAV_CMD_NAV_RETURN_TO_LAUNCH:
            word = "return"
        elif param1 == 0.0:
            word = "pause"
        elif param1 == 1.0:
            word = "continue"
        else:
            return int(m.MAV_RESULT_DENIED)
        return int(m.MAV_RESULT_ACCEPTED if self.commands(word) else m.MAV_RESULT_DENIED)


def _next_due(due: float, period: float, wall_s: float) -> float:
    """Return when a message sent at ``wall_s`` (it was due at ``due``) is next due: on the
    period's beat, or a period from now after a stall (no burst to catch up)."""
    following = due + period
    return following if following > wall_s else wall_s + period


def _landed_state(m: Any, s: VehicleState) -> int:
    if s.state == "takeoff":
        return int(m.MAV_LANDED_STATE_TAKEOFF)
    if s.state == "land":
        return int(m.MAV_LANDED_STATE_LANDING)
    return int(m.MAV_LANDED_STATE_IN_AIR if s.airborne else m.MAV_LANDED_STATE_ON_GROUND)


def _bind_loopback(conn: Any, endpoint: str) -> None:
    """Bind a ``udpout`` socket to 127.0.0.1 when it sends to loopback, before it sends: else
    the kernel binds it to every interface, and anyone on the network could speak to it."""
    kind, _, rest = endpoint.partition(":")
    host = rest.rpartition(":")[0]
    if kind != "udpout":
        return
    try:
        loopback = ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
    except (OSError, ValueError):
        return
    if loopback:
        conn.port.bind(("127.0.0.1", 0))


def _clamp16(x: float) -> int:
    return max(-_INT16_MAX, min(_INT16_MAX, round(x)))
