"""Flight logs read as one power time series: simulation folders, PX4 ULog, ArduPilot logs.

`uavmrta calibrate` fits the airframe's power model (`uavmrta.report.calibration`) to what a
UAV drew while it flew. Every source comes back as the same `PowerSeries`: time, electrical
power at the battery terminals V * I, ground velocity (north, east, up) and an airborne mask, so
that the fit knows nothing of file formats.

- a simulation output folder (`uavmrta simulate` / `run`): one series per robot, power from the
  energy counter less the pack's internal loss (`uavmrta.sim.battery`), velocity from positions;
- a PX4 ULog (``.ulg``, via pyulog): ``battery_status`` voltage_v * current_a,
  ``vehicle_local_position`` vx/vy/vz (or ``vehicle_gps_position`` vel_n/e/d_m_s), airborne from
  ``vehicle_land_detected.landed`` (or ``vehicle_status`` armed);
- an ArduPilot DataFlash log (``.bin``, via pymavlink): ``BAT`` Volt * Curr, ``XKF1`` VN/VE/VD
  (or ``GPS`` Spd/GCrs/VZ), airborne from ``ARM`` ArmState (or the armed/disarmed ``EV`` events);
- a MAVLink telemetry log (``.tlog``, via pymavlink): ``BATTERY_STATUS`` (or ``SYS_STATUS``)
  voltage and current, ``LOCAL_POSITION_NED`` (or ``GLOBAL_POSITION_INT``) velocity, airborne
  from ``EXTENDED_SYS_STATE`` landed state (or the vehicle's ``HEARTBEAT`` armed flag).

Every file is hostile until read: one larger than `MAX_LOG_BYTES`, a series longer than
`MAX_SAMPLES`, a file the parser cannot read, one missing the messages above or holding no finite
sample raises `FlightLogError` naming the file and what is missing. Armed-only airborne masks
count ground idle after arming as flight; the fit drops the first and last seconds of each
airborne stretch for that reason.
"""

from __future__ import annotations

import contextlib
import csv
import os
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavmrta.errors import InputError
from uavmrta.fleet.mavlink import mavutil
from uavmrta.mission.airframe import F450_CLASS, Airframe
from uavmrta.sim.flight_logs import TimeSeries

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Largest log file read, bytes. A long PX4 flight at the default logging profile is tens to a
#: few hundred MB; the parsers hold what they read in memory.
MAX_LOG_BYTES = 1 << 30
#: Largest number of samples in one series (a 10 Hz battery stream for 55 hours).
MAX_SAMPLES = 2_000_000
#: Longest gap in the velocity stream bridged by interpolation, s; power samples farther from
#: any velocity sample are dropped rather than given a made-up speed.
MAX_VELOCITY_GAP_S = 1.0
#: Height above the ground above which a simulated UAV counts as airborne, m.
SIM_AIRBORNE_HEIGHT_M = 0.3

SUFFIXES = (".ulg", ".bin", ".tlog")


class FlightLogError(InputError):
    """A flight log cannot be read, or lacks what the calibration needs."""


@dataclass(frozen=True)
class PowerSeries:
    """One flight as the calibration sees it; arrays of shape (S,), time ascending.

    ``power_w`` is the electrical power at the battery terminals, W; velocities are over the
    ground, m/s (``v_up_m_s`` positive climbing); ``airborne`` True while the UAV flies.
    """

    source: str
    t_s: FloatArray
    power_w: FloatArray
    v_north_m_s: FloatArray
    v_east_m_s: FloatArray
    v_up_m_s: FloatArray
    airborne: BoolArray

    @property
    def horizontal_speed_m_s(self) -> FloatArray:
        """Return the horizontal ground speed, m/s."""
        return np.asarray(np.hypot(self.v_north_m_s, self.v_east_m_s), dtype=float)


def read_power_series(path: str | Path, airframe: Airframe = F450_CLASS) -> list[PowerSeries]:
    """Return the flights in ``path``: a simulation folder (one per robot), or a log file.

    ``airframe`` gives a simulated pack's nominal voltage and internal resistance, whose loss
    the simulator's energy counter includes and a real log's V * I does not.
    """
    path = Path(path)
    if path.is_dir():
        return read_sim_folder(path, airframe)
    readers: dict[str, Callable[[Path], PowerSeries]] = {
        ".ulg": read_ulog,
        ".bin": read_dataflash,
        ".tlog": read_tlog,
    }
    reader = readers.get(path.suffix.lower())
    if reader is None:
        raise FlightLogError(
            f"not a flight log: expected a simulation folder or a {', '.join(SUFFIXES)} file",
            location=str(path),
        )
    return [reader(path)]


def _check_size(path: Path) -> None:
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise FlightLogError(f"cannot read: {exc.strerror}", location=str(path)) from None
    if size == 0:
        raise FlightLogError("empty file", location=str(path))
    if size > MAX_LOG_BYTES:
        raise FlightLogError(
            f"{size} bytes, more than the {MAX_LOG_BYTES} read", location=str(path)
        )


@contextlib.contextmanager
def _silenced() -> Iterator[None]:
    """Send whatever is written to stdout and stderr, by Python or by a compiled extension
    (pymavlink's DataFlash indexer prints from C), to nowhere while a parser runs."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        with (
            open(os.devnull, "w") as null,
            contextlib.redirect_stdout(null),
            contextlib.redirect_stderr(null),
        ):
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)


@contextlib.contextmanager
def _parsing(path: Path, kind: str) -> Iterator[None]:
    """Silence a parser's prints and turn whatever it raises on a bad file into one line.

    pyulog and pymavlink print warnings about corrupt data and raise assorted exceptions
    (struct.error, IndexError, ValueError, ...) on truncated or garbled files; none of them
    may reach the user as a traceback.
    """
    try:
        with _silenced():
            yield
    except FlightLogError:
        raise
    except Exception as exc:
        raise FlightLogError(
            f"not a readable {kind}: {type(exc).__name__}: {exc}", location=str(path)
        ) from None


def _missing(path: Path, what: str) -> FlightLogError:
    return FlightLogError(f"holds no {what}", location=str(path))


def _column(values: list[float]) -> FloatArray:
    return np.asarray(values, dtype=np.float64)


def combine(
    path: Path,
    power: tuple[FloatArray, FloatArray],
    velocity: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    state: tuple[FloatArray, BoolArray],
) -> PowerSeries:
    """Return the series on the power samples' times from three streams of a log.

    Args:
        path: the log, to name in errors.
        power: (t_s, W) of the battery stream.
        velocity: (t_s, north, east, up) of the velocity stream, m/s; interpolated onto the
            power times, never across a gap over `MAX_VELOCITY_GAP_S` nor beyond its ends.
        state: (t_s, airborne) of the flight-state stream, held from one message to the next;
            before the first one the UAV is on the ground.
    """
    t, watts = power
    keep = np.isfinite(t) & np.isfinite(watts) & (watts >= 0.0)
    t, watts = t[keep], watts[keep]
    if t.size == 0:
        raise _missing(path, "finite battery voltage and current")
    tv, vn, ve, vu = velocity
    ok = np.isfinite(tv) & np.isfinite(vn) & np.isfinite(ve) & np.isfinite(vu)
    tv, vn, ve, vu = tv[ok], vn[ok], ve[ok], vu[ok]
    if tv.size < 2:
        raise _missing(path, "finite velocity samples")
    for name, times in (("battery", t), ("velocity", tv)):
        if times.size > MAX_SAMPLES:
            raise FlightLogError(
                f"{times.size} {name} samples, more than the {MAX_SAMPLES} read",
                location=str(path),
            )
    order = np.argsort(t, kind="stable")
    t, watts = t[order], watts[order]
    order = np.argsort(tv, kind="stable")
    tv, vn, ve, vu = tv[order], vn[order], ve[order], vu[order]
    after = np.clip(np.searchsorted(tv, t), 1, tv.size - 1)
    gap = np.minimum(np.abs(t - tv[after - 1]), np.abs(tv[after] - t))
    inside = (t >= tv[0]) & (t <= tv[-1]) & (gap <= MAX_VELOCITY_GAP_S)
    if not inside.any():
        raise FlightLogError(
            "battery and velocity samples do not overlap in time", location=str(path)
        )
    t, watts = t[inside], watts[inside]
    ts, flying = state
    fine = np.isfinite(ts)
    ts, flying = ts[fine], flying[fine]
    if ts.size == 0:
        raise _missing(path, "flight state (landed or armed) messages")
    order = np.argsort(ts, kind="stable")
    ts, flying = ts[order], flying[order]
    last = np.searchsorted(ts, t, side="right") - 1
    airborne = np.where(last >= 0, flying[np.maximum(last, 0)], False)
    start = float(t[0])
    return PowerSeries(
        source=str(path),
        t_s=t - start,
        power_w=watts,
        v_north_m_s=np.interp(t, tv, vn),
        v_east_m_s=np.interp(t, tv, ve),
        v_up_m_s=np.interp(t, tv, vu),
        airborne=np.asarray(airborne, dtype=bool),
    )


# --- PX4 ULog -------------------------------------------------------------------------------

_ULOG_TOPICS = [
    "battery_status",
    "vehicle_local_position",
    "vehicle_gps_position",
    "vehicle_land_detected",
    "vehicle_status",
]
#: ``vehicle_status.arming_state`` of an armed vehicle (PX4's ARMING_STATE_ARMED).
_PX4_ARMED = 2


def read_ulog(path: Path) -> PowerSeries:
    """Return the series of a PX4 ULog (topics in the module docstring)."""
    _check_size(path)
    with _parsing(path, "ULog"):
        from pyulog import ULog

        log = ULog(str(path), _ULOG_TOPICS)
    topics = {d.name: d.data for d in log.data_list if d.multi_id == 0}

    def series(topic: str, *names: str) -> list[FloatArray] | None:
        data = topics.get(topic)
        if data is None or any(n not in data for n in ("timestamp", *names)):
            return None
        return [np.asarray(data[n], dtype=np.float64) for n in ("timestamp", *names)]

    battery = series("battery_status", "voltage_v", "current_a")
    if battery is None:
        raise _missing(path, "battery_status voltage_v and current_a")
    t, volts, amps = battery
    amps = np.where(amps < 0.0, np.nan, amps)  # PX4 logs -1 for an unknown current
    local = series("vehicle_local_position", "vx", "vy", "vz")
    gps = series("vehicle_gps_position", "vel_n_m_s", "vel_e_m_s", "vel_d_m_s")
    velocity = local or gps
    if velocity is None:
        raise _missing(path, "vehicle_local_position vx/vy/vz or vehicle_gps_position velocity")
    tv, vn, ve, vd = velocity
    landed = series("vehicle_land_detected", "landed")
    status = series("vehicle_status", "arming_state")
    if landed is not None:
        state = (landed[0] * 1e-6, landed[1] == 0)
    elif status is not None:
        state = (status[0] * 1e-6, status[1] == _PX4_ARMED)
    else:
        raise _missing(path, "vehicle_land_detected or vehicle_status")
    return combine(path, (t * 1e-6, volts * amps), (tv * 1e-6, vn, ve, -vd), state)


# --- ArduPilot DataFlash and MAVLink telemetry ----------------------------------------------

#: ArduPilot's ``EV`` ids for ARMED and DISARMED (AP_Logger LogEvent).
_EV_ARMED, _EV_DISARMED = 10, 11


def _messages(reader: Any, types: list[str]) -> dict[str, list[Any]]:
    found: dict[str, list[Any]] = {name: [] for name in types}
    while True:
        msg = reader.recv_match(type=types)
        if msg is None:
            return found
        name = msg.get_type()
        if name in found:
            found[name].append(msg)
            if len(found[name]) > MAX_SAMPLES:
                raise FlightLogError(
                    f"more than {MAX_SAMPLES} {name} messages", location=str(reader.filename)
                )


def _instance(msgs: list[Any], field: str) -> list[Any]:
    """Return the messages of the first instance (battery, EKF core, GPS) when they say one."""
    if msgs and hasattr(msgs[0], field):
        first = getattr(msgs[0], field)
        return [m for m in msgs if getattr(m, field) == first]
    return msgs


def read_dataflash(path: Path) -> PowerSeries:
    """Return the series of an ArduPilot DataFlash ``.bin`` log (messages in the module doc)."""
    _check_size(path)
    with _parsing(path, "DataFlash log"):
        mavutil()  # the MAVLink 2 dialect, before DFReader loads one
        from pymavlink import DFReader

        reader = DFReader.DFReader_binary(str(path))
        reader.filename = str(path)
        msgs = _messages(reader, ["BAT", "XKF1", "GPS", "ARM", "EV"])

        def us(ms: list[Any]) -> FloatArray:
            return _column([m.TimeUS * 1e-6 for m in ms])

        bat = _instance(msgs["BAT"], "Instance")
        if not bat:
            raise _missing(path, "BAT messages (battery Volt and Curr)")
        power = (us(bat), _column([m.Volt * m.Curr for m in bat]))
        ekf = _instance(msgs["XKF1"], "C")
        gps = _instance(msgs["GPS"], "I")
        if ekf:
            velocity = (
                us(ekf),
                _column([m.VN for m in ekf]),
                _column([m.VE for m in ekf]),
                _column([-m.VD for m in ekf]),
            )
        elif gps:
            course = np.radians(_column([m.GCrs for m in gps]))
            speed = _column([m.Spd for m in gps])
            velocity = (
                us(gps),
                speed * np.cos(course),
                speed * np.sin(course),
                _column([-m.VZ for m in gps]),
            )
        else:
            raise _missing(path, "XKF1 or GPS messages (velocity)")
        if msgs["ARM"]:
            state = (us(msgs["ARM"]), np.array([bool(m.ArmState) for m in msgs["ARM"]]))
        else:
            events = [m for m in msgs["EV"] if m.Id in (_EV_ARMED, _EV_DISARMED)]
            if not events:
                raise _missing(path, "ARM messages or armed/disarmed EV events")
            state = (us(events), np.array([m.Id == _EV_ARMED for m in events]))
    return combine(path, power, velocity, state)


_MAV_TYPE_GCS = 6
_MAV_AUTOPILOT_INVALID = 8
_MAV_MODE_FLAG_SAFETY_ARMED = 128
_MAV_LANDED_STATE_ON_GROUND = 1
_MAV_LANDED_STATE_UNDEFINED = 0
_UNUSED_CELL_MV = 65535


def read_tlog(path: Path) -> PowerSeries:
    """Return the series of a MAVLink telemetry ``.tlog`` (messages in the module docstring)."""
    _check_size(path)
    with _parsing(path, "MAVLink telemetry log"):
        reader = mavutil().mavlink_connection(str(path), robust_parsing=True)
        reader.filename = str(path)
        types = [
            "BATTERY_STATUS",
            "SYS_STATUS",
            "LOCAL_POSITION_NED",
            "GLOBAL_POSITION_INT",
            "EXTENDED_SYS_STATE",
            "HEARTBEAT",
        ]
        try:
            msgs = _messages(reader, types)
        finally:
            reader.close()

        def stamps(ms: list[Any]) -> FloatArray:
            return _column([m._timestamp for m in ms])

        battery = [m for m in _instance(msgs["BATTERY_STATUS"], "id") if m.current_battery >= 0]
        if battery:
            volts = _column(
                [sum(v for v in m.voltages if v != _UNUSED_CELL_MV) * 1e-3 for m in battery]
            )
            amps = _column([m.current_battery * 1e-2 for m in battery])
            power = (stamps(battery), volts * amps)
        else:
            status = [m for m in msgs["SYS_STATUS"] if m.current_battery >= 0]
            if not status:
                raise _missing(path, "BATTERY_STATUS or SYS_STATUS with a battery current")
            power = (
                stamps(status),
                _column([m.voltage_battery * 1e-3 * m.current_battery * 1e-2 for m in status]),
            )
        local, globl = msgs["LOCAL_POSITION_NED"], msgs["GLOBAL_POSITION_INT"]
        if local:
            velocity = (
                stamps(local),
                _column([m.vx for m in local]),
                _column([m.vy for m in local]),
                _column([-m.vz for m in local]),
            )
        elif globl:
            velocity = (
                stamps(globl),
                _column([m.vx * 1e-2 for m in globl]),
                _column([m.vy * 1e-2 for m in globl]),
                _column([-m.vz * 1e-2 for m in globl]),
            )
        else:
            raise _missing(path, "LOCAL_POSITION_NED or GLOBAL_POSITION_INT (velocity)")
        landed = [
            m for m in msgs["EXTENDED_SYS_STATE"] if m.landed_state != _MAV_LANDED_STATE_UNDEFINED
        ]
        vehicle = [
            m
            for m in msgs["HEARTBEAT"]
            if m.type != _MAV_TYPE_GCS and m.autopilot != _MAV_AUTOPILOT_INVALID
        ]
        if landed:
            state = (
                stamps(landed),
                np.array([m.landed_state != _MAV_LANDED_STATE_ON_GROUND for m in landed]),
            )
        elif vehicle:
            state = (
                stamps(vehicle),
                np.array([bool(m.base_mode & _MAV_MODE_FLAG_SAFETY_ARMED) for m in vehicle]),
            )
        else:
            raise _missing(path, "EXTENDED_SYS_STATE or vehicle HEARTBEAT (armed flag)")
    return combine(path, power, velocity, state)


# --- simulation output folders --------------------------------------------------------------

_SIM_COLUMNS = ("t_s", "energy_wh", "east_m", "north_m", "height_m")


def read_sim_folder(folder: Path, airframe: Airframe = F450_CLASS) -> list[PowerSeries]:
    """Return one series per robot of a simulation output folder's ``timeseries.csv``.

    Power is the energy counter's rise over each sample interval, less the pack's internal
    loss R I^2 with I = P_drawn / V_oc (the inverse of `uavmrta.sim.battery`), so that it is the
    terminal power a real log's V * I measures; velocity is the position's change over the same
    interval, so both belong to the interval's midpoint.
    """
    path = folder / "timeseries.csv"
    if not path.is_file():
        raise FlightLogError("holds no timeseries.csv", location=str(folder))
    _check_size(path)
    known = {f.name for f in fields(TimeSeries)}
    rows: dict[str, list[list[float]]] = {}
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            reader = csv.DictReader(handle)
            header = set(reader.fieldnames or ())
            lacking = [c for c in _SIM_COLUMNS if c not in header or c not in known]
            if lacking or "robot" not in header:
                raise FlightLogError(
                    f"columns missing: {', '.join(lacking or ['robot'])}", location=str(path)
                )
            for n, row in enumerate(reader):
                if n >= MAX_SAMPLES:
                    raise FlightLogError(f"more than {MAX_SAMPLES} samples", location=str(path))
                rows.setdefault(row["robot"], []).append([float(row[c]) for c in _SIM_COLUMNS])
    except FlightLogError:
        raise
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise FlightLogError(f"cannot read: {exc}", location=str(path)) from None
    except (TypeError, ValueError) as exc:
        raise FlightLogError(f"a value is not a number ({exc})", location=str(path)) from None
    if not rows:
        raise FlightLogError("holds no samples", location=str(path))
    return [
        _sim_series(f"{folder}:{robot}", np.asarray(data, dtype=np.float64), airframe)
        for robot, data in sorted(rows.items())
    ]


def _sim_series(source: str, data: FloatArray, airframe: Airframe) -> PowerSeries:
    t, wh, east, north, height = data.T
    dt = np.diff(t)
    good = (dt > 0.0) & np.isfinite(dt)
    for col in (wh, east, north, height):
        good &= np.isfinite(np.diff(col)) & np.isfinite(col[1:]) & np.isfinite(col[:-1])

    def rate(x: FloatArray) -> FloatArray:
        return np.diff(x)[good] / dt[good]

    drawn = rate(wh) * 3600.0
    current = drawn / airframe.battery_nominal_voltage_v
    power = drawn - airframe.battery_internal_resistance_ohm * current * current
    airborne = (height[1:] > SIM_AIRBORNE_HEIGHT_M) & (height[:-1] > SIM_AIRBORNE_HEIGHT_M)
    mid = 0.5 * (t[1:] + t[:-1])
    return PowerSeries(
        source=source,
        t_s=mid[good],
        power_w=power,
        v_north_m_s=rate(north),
        v_east_m_s=rate(east),
        v_up_m_s=rate(height),
        airborne=airborne[good] & (drawn > 0.0),
    )


def is_log_file(path: Path) -> bool:
    """Return whether ``path`` names a real flight log by its suffix."""
    return path.suffix.lower() in SUFFIXES


__all__ = [
    "MAX_LOG_BYTES",
    "MAX_SAMPLES",
    "FlightLogError",
    "PowerSeries",
    "combine",
    "is_log_file",
    "read_dataflash",
    "read_power_series",
    "read_sim_folder",
    "read_tlog",
    "read_ulog",
]
