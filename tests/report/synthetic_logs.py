"""Synthetic flights and the three real log formats, written here from their published specs.

We cannot commit logs we did not fly, so the tests make them: `synthetic_flight` flies a known
airframe through take-off, hover, steady legs at rising speeds and landing, its power following
`uavmrta.costs.power` plus seeded noise; `write_tlog`, `write_ulog` and `write_dataflash` store
it as a MAVLink telemetry log (pymavlink's own packer), a PX4 ULog (the ULog file-format spec:
header, flag bits, formats, subscriptions, data) and an ArduPilot DataFlash log (FMT messages
then BAT/XKF1/ARM records).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uavmrta.mission.airframe import Airframe
from uavmrta.report.calibration import level_flight_power_w

RATE_HZ = 10.0
PACK_V = 11.1


@dataclass(frozen=True)
class Flight:
    """Arrays at `RATE_HZ`: time (s), volts, amps, velocity NED (m/s), airborne."""

    t_s: np.ndarray
    volts: np.ndarray
    amps: np.ndarray
    v_ned: np.ndarray
    airborne: np.ndarray


def synthetic_flight(
    truth: Airframe,
    seed: int = 0,
    speeds: tuple[float, ...] = (2.0, 4.0, 6.0, 8.0, 10.0, 12.0),
    hover_s: float = 30.0,
    leg_s: float = 20.0,
    power_noise_w: float = 3.0,
) -> Flight:
    """Return a flight of ``truth``: its model power, noisy, with the velocity it flew."""
    dt = 1.0 / RATE_HZ
    phases: list[tuple[float, float, float, bool]] = [(5.0, 0.0, 0.0, False)]  # (s, V, Vz, air)
    phases += [(5.0, 0.0, 2.0, True), (hover_s, 0.0, 0.0, True)]
    for v in speeds:
        phases.append((leg_s, v, 0.0, True))
    phases += [(hover_s / 3, 0.0, 0.0, True), (5.0, 0.0, -1.0, True), (5.0, 0.0, 0.0, False)]
    target_v, vz, air = [], [], []
    for seconds, v, climb, flying in phases:
        n = round(seconds * RATE_HZ)
        target_v += [v] * n
        vz += [climb] * n
        air += [flying] * n
    # Speed changes at 1.5 m/s^2 towards each leg's speed.
    speed = np.zeros(len(target_v))
    for i in range(1, speed.size):
        step = np.clip(target_v[i] - speed[i - 1], -1.5 * dt, 1.5 * dt)
        speed[i] = speed[i - 1] + step
    vz_a = np.array(vz)
    air_a = np.array(air)
    rng = np.random.default_rng(seed)
    power = level_flight_power_w(truth, speed) + truth.weight_n * np.maximum(vz_a, 0.0) / (
        truth.drivetrain_efficiency
    )
    power = np.where(air_a, power + rng.normal(0.0, power_noise_w, speed.size), 4.0)
    heading = np.radians(30.0)
    volts = PACK_V - 0.015 * power / PACK_V + rng.normal(0.0, 0.01, speed.size)
    v_ned = np.stack(
        [
            speed * np.cos(heading) + rng.normal(0.0, 0.03, speed.size),
            speed * np.sin(heading) + rng.normal(0.0, 0.03, speed.size),
            -vz_a + rng.normal(0.0, 0.03, speed.size),
        ],
        axis=1,
    )
    t = 100.0 + np.arange(speed.size) * dt
    return Flight(t, volts, power / volts, v_ned, air_a)


# --- MAVLink telemetry (.tlog): 8-byte big-endian microseconds before each packet ----------


def write_tlog(path: Path, flight: Flight, *, battery: bool = True, velocity: bool = True) -> Path:
    """Write ``flight`` as a .tlog: HEARTBEAT (1 Hz, armed flag), BATTERY_STATUS, LOCAL_POSITION_NED."""
    from pymavlink.dialects.v20 import common as mavlink

    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    with path.open("wb") as handle:

        def put(t: float, msg: object) -> None:
            handle.write(struct.pack(">Q", round(t * 1e6)) + msg.pack(mav))  # type: ignore[attr-defined]

        for i, t in enumerate(flight.t_s):
            if i % round(RATE_HZ) == 0:
                armed = mavlink.MAV_MODE_FLAG_SAFETY_ARMED if flight.airborne[i] else 0
                put(t, mavlink.MAVLink_heartbeat_message(2, 3, armed, 0, 4, 3))
                gcs = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)  # a GCS: ignored
                put(t, gcs)
            if battery:
                cells = [round(flight.volts[i] * 1000)] + [65535] * 9
                put(
                    t,
                    mavlink.MAVLink_battery_status_message(
                        0, 0, 0, 2500, cells, round(flight.amps[i] * 100), -1, -1, 80
                    ),
                )
            if velocity:
                vn, ve, vd = flight.v_ned[i]
                put(
                    t,
                    mavlink.MAVLink_local_position_ned_message(
                        round(t * 1000), 0.0, 0.0, -10.0, vn, ve, vd
                    ),
                )
    return path


# --- PX4 ULog ----------------------------------------------------------------------------

_ULOG_MAGIC = b"ULog\x01\x12\x35"


def _ulog_message(kind: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), kind[0]) + payload


def write_ulog(path: Path, flight: Flight, *, battery: bool = True) -> Path:
    """Write ``flight`` as a ULog (version 1) of battery_status, vehicle_local_position and
    vehicle_land_detected, per the ULog file-format spec."""
    topics = {
        "battery_status": ("uint64_t timestamp;float voltage_v;float current_a;", "<Qff"),
        "vehicle_local_position": ("uint64_t timestamp;float vx;float vy;float vz;", "<Qfff"),
        "vehicle_land_detected": ("uint64_t timestamp;bool landed;", "<QB"),
    }
    if not battery:
        del topics["battery_status"]
    out = bytearray(_ULOG_MAGIC + b"\x01" + struct.pack("<Q", 0))
    out += _ulog_message(b"B", bytes(8) + bytes(8) + bytes(24))
    for name, (fields, _) in topics.items():
        out += _ulog_message(b"F", f"{name}:{fields}".encode())
    ids = {name: i for i, name in enumerate(topics)}
    for name, msg_id in ids.items():
        out += _ulog_message(b"A", struct.pack("<BH", 0, msg_id) + name.encode())
    for i, t in enumerate(flight.t_s):
        us = round(t * 1e6)
        rows = {
            "battery_status": (us, flight.volts[i], flight.amps[i]),
            "vehicle_local_position": (us, *flight.v_ned[i]),
            "vehicle_land_detected": (us, 0 if flight.airborne[i] else 1),
        }
        for name, msg_id in ids.items():
            body = struct.pack(topics[name][1], *rows[name])
            out += _ulog_message(b"D", struct.pack("<H", msg_id) + body)
    path.write_bytes(bytes(out))
    return path


# --- ArduPilot DataFlash (.bin): 0xA3 0x95 <type> <packed record> -------------------------


def _df_record(msg_type: int, fmt: str, *values: object) -> bytes:
    return bytes([0xA3, 0x95, msg_type]) + struct.pack("<" + fmt, *values)


_DF_FORMATS = {  # type: (name, DataFlash format letters, struct format, columns)
    129: ("BAT", "QBff", "QBff", "TimeUS,Instance,Volt,Curr"),
    130: ("XKF1", "QBfff", "QBfff", "TimeUS,C,VN,VE,VD"),
    131: ("ARM", "QB", "QB", "TimeUS,ArmState"),
}


def write_dataflash(path: Path, flight: Flight) -> Path:
    """Write ``flight`` as a DataFlash log: FMT for FMT and each record, then BAT, XKF1, ARM."""
    out = bytearray()
    fmt_self = ("FMT", "BBnNZ", "Type,Length,Name,Format,Columns")
    out += _df_record(
        128, "BB4s16s64s", 128, 89, fmt_self[0].encode(), fmt_self[1].encode(), fmt_self[2].encode()
    )
    for msg_type, (name, letters, packed, columns) in _DF_FORMATS.items():
        length = 3 + struct.calcsize("<" + packed)
        out += _df_record(
            128, "BB4s16s64s", msg_type, length, name.encode(), letters.encode(), columns.encode()
        )
    armed = None
    for i, t in enumerate(flight.t_s):
        us = round(t * 1e6)
        if flight.airborne[i] != armed:
            armed = bool(flight.airborne[i])
            out += _df_record(131, "QB", us, int(armed))
        out += _df_record(129, "QBff", us, 0, flight.volts[i], flight.amps[i])
        out += _df_record(130, "QBfff", us, 0, *flight.v_ned[i])
    path.write_bytes(bytes(out))
    return path
