"""The telemetry packet each UAV sends to the mesh: versioned JSON, authenticated, validated.

One UDP datagram holds one UTF-8 JSON object followed by the 32-byte HMAC-SHA256 tag of those
bytes under the run's key (`uavmrta.fleet.auth.PacketKey`; `docs/fleet.md` has the table and
the threat model):

``{"format": "uavmrta.telemetry", "version": 2, "group": ..., "uav": "r1", "index": 0,
"seq": 17, "t": 3.4, "wall": 1767225600.25, "lat": ..., "lon": ..., "alt": ..., "vel_enu":
[e, n, u], "battery": 97.2, "airborne": true, "state": "transit", "site": "a7", "stop": 0,
"tasks": [3, 4], "mode": "mission"}`` + tag

Velocities are ENU (the project's convention inside; NED only on MAVLink). ``t`` is the
sender's mission time in simulated seconds, ``wall`` its clock (Unix time) when it sent,
``alt`` metres above the WGS84 ellipsoid. ``mode`` (`FlightMode`) came after version 2's
first release: a packet without it flies its mission, and a receiver that does not know it
ignores it (unknown keys are ignored), so the version stays 2.
"""

from __future__ import annotations

import enum
import json
import math
from dataclasses import asdict, dataclass
from typing import Any

from uavmrta.fleet.auth import PacketKey

PACKET_FORMAT = "uavmrta.telemetry"
PACKET_VERSION = 2
"""Version 2 added the tag and ``wall``; a version 1 packet has no tag and is unauthenticated."""
#: Largest datagram accepted, tag included, bytes: a packet is about 400; anything far larger
#: is not ours.
MAX_PACKET_BYTES = 2048
MAX_NESTING = 3
"""A packet is an object holding flat lists: deeper JSON is refused before it is parsed, so that
no datagram can reach the parser's recursion limit (``[`` * 1024 did, killing every receiver)."""
MAX_INTEGER = 2**53
"""Integer fields (index, seq, stop, task indices) stay below this: exact as JSON numbers
anywhere, and a float conversion cannot overflow."""
MAX_WALL_S = 1e11
"""Latest ``wall`` a packet may carry, Unix s (year 5138: a bound, not a check of the clock)."""
#: Mission states a packet may carry (`FlightCore.mission_state`).
MISSION_STATES = ("takeoff", "transit", "wait", "approach", "inspect", "land", "done")


class FlightMode(enum.Enum):
    """What a fleet UAV does (`uavmrta.fleet.commands`); the value is the packet's word."""

    MISSION = "mission"  # flies its plan
    HOLD = "hold"  # paused by a ground station: hovers where it was until continued
    RETURN = "return"  # commanded home: lands on its pad, its remaining tasks abandoned


FLIGHT_MODES = tuple(m.value for m in FlightMode)


class PacketError(ValueError):
    """A datagram that is not a valid telemetry packet; ``reason`` says why in words."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


class AuthenticationError(PacketError):
    """A datagram without the tag of the run's key: forged, of another key, or no packet at all.

    Its body is never parsed.
    """


@dataclass(frozen=True)
class TelemetryPacket:
    """One UAV's state as sent to the mesh.

    Attributes:
        group: the fleet run's id; packets of another group are foreign.
        uav: robot id; index: robot index k of the plan (the site tie-break uses it).
        seq: sequence number, +1 per packet from 0.
        t: sender's mission time, s.
        wall: sender's wall clock when it sent, Unix time, s (the receivers' replay window).
        lat, lon: GPS fix, degrees; alt: m above the WGS84 ellipsoid.
        vel_enu: measured velocity, east/north/up, m/s.
        battery: battery the flight controller reports, %.
        airborne: whether the UAV is off the ground with motors on.
        state: mission state, one of `MISSION_STATES`.
        site: id of the site flown to or inspected, None on the way home.
        stop: index of the current stop (the leg flown), from 0.
        tasks: task indices of that stop.
        mode: its flight mode, one of `FLIGHT_MODES`.
    """

    group: str
    uav: str
    index: int
    seq: int
    t: float
    wall: float
    lat: float
    lon: float
    alt: float
    vel_enu: tuple[float, float, float]
    battery: float
    airborne: bool
    state: str
    site: str | None
    stop: int
    tasks: tuple[int, ...]
    mode: str = FlightMode.MISSION.value

    def encode(self, key: PacketKey) -> bytes:
        """Return the datagram: compact UTF-8 JSON with the format and version first, then the
        tag of ``key``."""
        body = {"format": PACKET_FORMAT, "version": PACKET_VERSION, **asdict(self)}
        return key.seal(json.dumps(body, separators=(",", ":"), allow_nan=False).encode())

    @classmethod
    def decode(cls, data: bytes, key: PacketKey) -> TelemetryPacket:
        """Return the packet in ``data``; raise `PacketError` for anything else.

        Checks the size, then the tag of ``key`` (`AuthenticationError`: nothing of a datagram
        without it is parsed), then the JSON, the format and version, every field's type and
        range (finite numbers, latitude within +-90 deg, battery within 0..100 %).
        """
        if len(data) > MAX_PACKET_BYTES:
            raise PacketError(f"datagram of {len(data)} bytes, more than {MAX_PACKET_BYTES}")
        body = key.open(data)
        if body is None:
            raise AuthenticationError("no valid tag of the run's key")
        return cls._parse(body)

    @classmethod
    def _parse(cls, data: bytes) -> TelemetryPacket:
        depth = _nesting_depth(data)
        if depth > MAX_NESTING:
            raise PacketError(f"JSON nested {depth} deep, more than {MAX_NESTING}")
        try:
            obj = json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError) as exc:
            raise PacketError(f"not UTF-8 JSON: {exc}") from None
        if not isinstance(obj, dict):
            raise PacketError("not a JSON object")
        if obj.get("format") != PACKET_FORMAT:
            raise PacketError(f"format {obj.get('format')!r} is not {PACKET_FORMAT!r}")
        if obj.get("version") != PACKET_VERSION:
            raise PacketError(f"version {obj.get('version')!r} is not {PACKET_VERSION}")
        lat = _number(obj, "lat", -90.0, 90.0)
        lon = _number(obj, "lon", -180.0, 180.0)
        vel = obj.get("vel_enu")
        if not (isinstance(vel, list) and len(vel) == 3):
            raise PacketError("vel_enu is not a list of 3 numbers")
        velocity = tuple(_number({"v": v}, "v") for v in vel)
        site = obj.get("site")
        if site is not None and not isinstance(site, str):
            raise PacketError("site is neither a string nor null")
        tasks = obj.get("tasks")
        if not (
            isinstance(tasks, list) and all(_is_int(x) and 0 <= x < MAX_INTEGER for x in tasks)
        ):
            raise PacketError("tasks is not a list of task indices")
        state = obj.get("state")
        if state not in MISSION_STATES:
            raise PacketError(f"state {state!r} is not one of {', '.join(MISSION_STATES)}")
        airborne = obj.get("airborne")
        if not isinstance(airborne, bool):
            raise PacketError("airborne is not a boolean")
        mode = obj.get("mode", FlightMode.MISSION.value)
        if mode not in FLIGHT_MODES:
            raise PacketError(f"mode {mode!r} is not one of {', '.join(FLIGHT_MODES)}")
        return cls(
            group=_string(obj, "group"),
            uav=_string(obj, "uav"),
            index=_integer(obj, "index"),
            seq=_integer(obj, "seq"),
            t=_number(obj, "t", 0.0),
            wall=_number(obj, "wall", 0.0, MAX_WALL_S),
            lat=lat,
            lon=lon,
            alt=_number(obj, "alt", -1000.0, 100000.0),
            vel_enu=(velocity[0], velocity[1], velocity[2]),
            battery=_number(obj, "battery", 0.0, 100.0),
            airborne=airborne,
            state=str(state),
            site=site,
            stop=_integer(obj, "stop"),
            tasks=tuple(int(x) for x in tasks),
            mode=str(mode),
        )


def _nesting_depth(data: bytes) -> int:
    """Return how deep ``[`` and ``{`` nest in ``data`` outside JSON strings (a bounded scan of
    at most `MAX_PACKET_BYTES` bytes, before any parsing)."""
    depth = deepest = 0
    in_string = escaped = False
    for byte in data:
        if in_string:
            if escaped:
                escaped = False
            elif byte == 0x5C:  # backslash
                escaped = True
            elif byte == 0x22:  # quote
                in_string = False
        elif byte == 0x22:
            in_string = True
        elif byte in (0x5B, 0x7B):  # [ {
            depth += 1
            deepest = max(deepest, depth)
        elif byte in (0x5D, 0x7D):  # ] }
            depth -= 1
    return deepest


def _is_int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _string(obj: dict[str, Any], key: str) -> str:
    value = obj.get(key)
    if not isinstance(value, str) or not value or len(value) > 128:
        raise PacketError(f"{key} is not a non-empty string")
    return value


def _integer(obj: dict[str, Any], key: str) -> int:
    value = obj.get(key)
    if not (isinstance(value, int) and not isinstance(value, bool) and 0 <= value < MAX_INTEGER):
        raise PacketError(f"{key} is not an integer in [0, 2**53)")
    return value


def _number(obj: dict[str, Any], key: str, low: float = -math.inf, high: float = math.inf) -> float:
    value = obj.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise PacketError(f"{key} is not a number")
    if isinstance(value, int) and abs(value) >= MAX_INTEGER:
        raise PacketError(f"{key} is outside [{low}, {high}]")
    x = float(value)
    if not (math.isfinite(x) and low <= x <= high):
        raise PacketError(f"{key} = {value!r} is outside [{low}, {high}]")
    return x
