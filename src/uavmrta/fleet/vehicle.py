"""One UAV's process: fly its route with the batch simulator's core, talk to the mesh.

`fly_vehicle` is the body of each fleet process (`uavmrta.fleet.runner` starts one per UAV).
It builds a `FlightCore` holding this UAV only, and then, step after step of ``dt`` simulated
seconds paced to the wall clock at ``speed`` times real time (and kept within `CLOCK_SLACK_S`
of the other UAV processes of its host): reads every datagram the transport has, hands the
neighbours heard (`NeighbourTable`) to the core for avoidance and site holds, steps, and every
1/``rate_hz`` simulated seconds sends its packet (and MAVLink, if asked). A UAV that hears
nobody keeps flying its plan; avoidance uses the last positions heard until they age out, then
nothing. Each leg and inspection it completes goes to its journal (`uavmrta.fleet.journal`)
at once, so that a process killed mid-flight loses none of them.
"""

from __future__ import annotations

import csv
import logging
import math
import multiprocessing
import os
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from uavmrta.files import child_path, make_folder, write_json_atomic
from uavmrta.fleet.auth import PacketKey
from uavmrta.fleet.commands import Abandoned, CommandableMissionState, return_to_launch
from uavmrta.fleet.journal import JOURNAL_FILE, JournalWriter
from uavmrta.fleet.mavlink import MavlinkVehicle, VehicleParameters, VehicleState
from uavmrta.fleet.mavlink_mission import MissionProgress, WireMission
from uavmrta.fleet.mesh import DEFAULT_TIMEOUT_S, NeighbourTable
from uavmrta.fleet.packet import FlightMode, TelemetryPacket
from uavmrta.fleet.transport import (
    DEFAULT_GROUP,
    DEFAULT_IFACE,
    DEFAULT_PORT,
    DEFAULT_TTL,
    LossyTransport,
    MulticastTransport,
    Transport,
)
from uavmrta.mission.geo import enu_to_geodetic_fast
from uavmrta.mission.layers import DEFAULT_LAYER_SPACING_M, layered_altitudes, with_altitudes
from uavmrta.mission.model import Mission
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.sim.mission_state import ExitStatus, Phase
from uavmrta.sim.params import SimulationParams
from uavmrta.sim.route import RobotRoute
from uavmrta.sim.simulator import (
    FlightCore,
    Neighbours,
    default_max_time_s,
    plan_routes,
)

logger = logging.getLogger(__name__)

#: Columns of each UAV's ``track.csv``: wall clock (s since the epoch), mission time, true ENU
#: position, whether airborne, the GPS fix sent, the reported battery, the mission state.
TRACK_COLUMNS = (
    "wall_s",
    "t_s",
    "east_m",
    "north_m",
    "up_m",
    "airborne",
    "lat_deg",
    "lon_deg",
    "alt_m",
    "battery_percent",
    "state",
)


@dataclass(frozen=True)
class VehicleConfig:
    """What one UAV process needs (picklable: it crosses a spawn).

    Attributes:
        plan: the mission plan flown.
        robot_id: which robot of the plan this process flies.
        group_id: the fleet run's id, in every packet.
        key: the run's key, which tags every packet (it crosses the spawn pickled, never on a
            command line; its repr is hidden).
        speed: simulated seconds per wall-clock second.
        seed: seed of this UAV's random generator.
        dt: step, s.
        rate_hz: packets per simulated second.
        timeout_s: silence after which a neighbour is dropped, simulated s.
        min_silence_wall_s: and at least this long on the wall clock, s (`NeighbourTable`).
        max_time_s: simulated time limit (None: the batch simulator's default).
        group, port, ttl, iface: the multicast mesh.
        loss: share of received datagrams dropped on purpose.
        out_dir: where this UAV writes its logs.
        mavlink: MAVLink endpoint, or None.
        mavlink_mission: the UAV's exported mission the MAVLink vehicle serves (None: none).
        crash_at_s: for tests, simulated time at which the process kills itself (SIGKILL).
        track_every: steps between two rows of ``track.csv``.
        separation: ``layers``: each flying UAV its own flight level (`flown_routes`, as the
            exports); ``none``: each its robot's (the mission's) level.
        layer_spacing_m: the levels' vertical distance with ``layers``, m.
    """

    plan: MissionPlan
    robot_id: str
    group_id: str
    key: PacketKey = field(repr=False)
    speed: float = 1.0
    seed: int = 0
    dt: float = 0.02
    rate_hz: float = 5.0
    timeout_s: float = DEFAULT_TIMEOUT_S
    min_silence_wall_s: float = 0.5
    max_time_s: float | None = None
    group: str = DEFAULT_GROUP
    port: int = DEFAULT_PORT
    ttl: int = DEFAULT_TTL
    iface: str = DEFAULT_IFACE
    loss: float = 0.0
    out_dir: str = "fleet-out"
    mavlink: str | None = None
    mavlink_mission: WireMission | None = None
    crash_at_s: float | None = None
    track_every: int = 5
    params: SimulationParams = field(default_factory=SimulationParams)
    separation: str = "layers"
    layer_spacing_m: float = DEFAULT_LAYER_SPACING_M


#: How a fleet may separate its UAVs (the exports' ``holds`` are timed waits in a mission file:
#: the fleet waits for a busy site by itself, from what it hears).
SEPARATIONS = ("layers", "none")


def flown_routes(
    plan: MissionPlan,
    params: SimulationParams,
    separation: str = "layers",
    layer_spacing_m: float = DEFAULT_LAYER_SPACING_M,
) -> tuple[Mission, list[RobotRoute]]:
    """Return the mission and the routes a fleet flies: the simulator's (`plan_routes`), each
    at its level of `layered_altitudes` over all the plan's flying robots with ``layers`` (the
    very levels ``export --separation layers`` writes, so that what flies is what is
    exported), at its robot's own with ``none``."""
    if separation not in SEPARATIONS:
        raise ValueError(f"separation must be one of {', '.join(SEPARATIONS)}, not {separation!r}")
    mission, routes = plan_routes(plan, params)
    if separation == "layers":
        flying = [entry.index for entry in plan.flying_robots]
        levels = layered_altitudes(mission, flying, layer_spacing_m)
        mission = with_altitudes(mission, levels)
        routes = [replace(r, altitude_m=levels[r.robot]) for r in routes]
    return mission, routes


#: Second word of the seed of the GPS bias shared by the whole fleet (any constant works).
_SHARED_SKY = 0x5C1E5

#: How far a UAV's mission clock may run ahead of the slowest UAV process of its host, s of
#: mission time (5 steps). Paced to the wall clock alone, a process the host leaves unscheduled
#: falls behind and then catches up flat out, so the UAVs meet at other moments of their flights
#: than planned, one of them sprinting: beside two CPU burners the bundled MinMax plan's
#: closest pass at 30x came down to 5.0 m (5.5-6.4 m idle, 5.87 m in lockstep). Held within
#: 0.1 s, the others wait for the laggard, so the fleet's mission clock slows instead: 5.55-6.04 m
#: under the same load; in lockstep with emulated starvation 5.7-5.9 m, and down to 5.4 m with
#: 0.2 s (docs/fleet.md, "One mission clock on a loaded host").
CLOCK_SLACK_S = 0.1


class _Clock:
    """What a fleet process shares with its parent and the other UAV processes of its host
    (multiprocessing primitives): the start signal and time, the stop request, and ``times``,
    every local UAV's mission time (s; infinity once its flight is over or its process died,
    which the parent sets), of which ``times[slot]`` is this UAV's."""

    def __init__(
        self, ready: Any, go: Any, start_wall: Any, stop: Any, times: Any = None, slot: int = 0
    ) -> None:
        self.ready, self.go, self.start_wall, self.stop = ready, go, start_wall, stop
        self.times, self.slot = times, slot

    def publish(self, t_s: float) -> None:
        """Tell the other UAVs that this one's mission time is ``t_s`` s."""
        if self.times is not None:
            self.times[self.slot] = t_s

    def keep_with_fleet(self, t_s: float, speed: float) -> float:
        """Wait while this UAV, at ``t_s`` s, is more than `CLOCK_SLACK_S` ahead of the
        slowest UAV of its host (or until told to stop, or orphaned); return the wall time
        waited, s.

        It sleeps for the time the slowest needs at ``speed`` to come within the slack, at
        least 1 ms: polling every 0.5 ms took the CPU the laggard needed to catch up (the
        fleet fell 20 % behind the wall clock on an idle host).
        """
        if self.times is None:
            return 0.0
        began = checked = time.monotonic()
        while (excess := t_s - min(self.times) - CLOCK_SLACK_S) > 0.0 and not self.stop.is_set():
            time.sleep(max(0.001, excess / speed))
            if time.monotonic() - checked > 0.25:
                if _parent_gone():
                    break
                checked = time.monotonic()
        return time.monotonic() - began


def vehicle_process(
    config: VehicleConfig,
    ready: Any,
    go: Any,
    start_wall: Any,
    stop: Any,
    times: Any = None,
    slot: int = 0,
) -> None:
    """Entry point of a fleet process: set up logging and signals, then `fly_vehicle`."""
    logging.basicConfig(
        level=logging.INFO, format=f"%(asctime)s {config.robot_id} %(levelname)s %(message)s"
    )
    # Ctrl-C reaches the whole process group: the parent handles it and sets ``stop``. The
    # parent started this process with SIGINT blocked, so that a Ctrl-C during its interpreter's
    # start-up and imports could not kill it; ignoring it discards one pending, then unblock.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    fly_vehicle(config, clock=_Clock(ready, go, start_wall, stop, times, slot))


class Vehicle:
    """One UAV of a fleet: its flight core, its view of the mesh, its telemetry and its logs.

    `tick` is one step: read the transport, step the core with the neighbours heard, send
    the packet (and MAVLink) when due, log. `fly_vehicle` paces ticks to the wall clock; tests
    may tick several vehicles in turn on one `LocalBus`.
    """

    def __init__(
        self,
        config: VehicleConfig,
        transport: Transport | None = None,
        clock: Callable[[], float] = time.time,
    ) -> None:
        """Build the UAV on its pad (transport None: `MulticastTransport` of the config).

        ``clock`` is the wall clock, Unix s, that stamps the packets sent and bounds the age of
        those received (tests ticking vehicles in turn may give one of their own).
        """
        self.config, self.clock = config, clock
        mission, routes = flown_routes(
            config.plan, config.params, config.separation, config.layer_spacing_m
        )
        mine = [r for r in routes if r.robot_id == config.robot_id]
        if not mine:
            raise ValueError(f"robot {config.robot_id} has no route in the plan")
        self.mission, self.route = mission, mine[0]
        rng = np.random.default_rng([config.seed, self.route.robot])
        # One seed for the GPS error every receiver of the fleet shares (one sky), its own for
        # the rest: the shared part moves the fleet together and spares the separations.
        self.core = FlightCore(
            mission,
            [self.route],
            rng=rng,
            dt=config.dt,
            params=config.params,
            gps_shared_rng=np.random.default_rng([config.seed, _SHARED_SKY]),
        )
        # Paused by a ground station, this state holds the UAV (`uavmrta.fleet.commands`).
        self.commands = CommandableMissionState.of(self.core)
        self.mode = FlightMode.MISSION
        self._mode_before_hold = FlightMode.MISSION
        self.planned_tasks = tuple(k for _, tasks, _ in self.route.stops for k in tasks)
        self.abandoned: list[Abandoned] = []
        self.command_log: list[dict[str, Any]] = []
        self.max_time_s = (
            config.max_time_s
            if config.max_time_s is not None
            else default_max_time_s(routes, mission, config.params)
        )
        if transport is None:
            transport = MulticastTransport(
                config.group, config.port, ttl=config.ttl, iface=config.iface
            )
        if config.loss > 0.0:
            transport = LossyTransport(transport, config.loss, rng.spawn(1)[0])
        self.transport = transport
        self.table = NeighbourTable(
            config.group_id,
            config.robot_id,
            self.core.origin,
            {s.id: i for i, s in enumerate(mission.sites)},
            config.timeout_s,
            config.min_silence_wall_s,
            stops={r.robot_id: [stop[0] for stop in r.stops] for r in routes},
            zones={
                i: (
                    *mission.grid.centre_m(site.cell),
                    site.radius + config.params.safety_distance_m,
                )
                for i, site in enumerate(mission.sites)
            },
            key=config.key,
            robots={r.robot_id: r.robot for r in routes},
            clock=clock,
        )
        self.mav = _mavlink_vehicle(config, self) if config.mavlink is not None else None
        self._progress = (
            MissionProgress(config.mavlink_mission.items, self.route)
            if config.mavlink_mission is not None
            else None
        )
        self.out = make_folder(child_path(config.out_dir, config.robot_id))
        self._send_every = max(1, round(1.0 / (config.rate_hz * config.dt)))
        self.seq = 0
        self.min_heard_m = math.inf
        self.lag_max_s = 0.0
        self.fleet_wait_s = 0.0
        # Streamed, not atomic: the fleet reads a killed UAV's track back (flushed every 0.5 s);
        # what says this UAV finished is vehicle.json, written last.
        self._track_file = (self.out / "track.csv").open("w", newline="", encoding="utf-8")
        self._track = csv.writer(self._track_file)
        self._track.writerow(TRACK_COLUMNS)
        self.journal = JournalWriter(self.out / JOURNAL_FILE, config.group_id, config.robot_id)
        self.journal.start(sum(len(s[1]) for s in self.route.stops), len(self.route.stops))
        self._journaled = (0, 0)  # legs and inspection events of the core already journaled

    @property
    def flying(self) -> bool:
        """Return whether the mission goes on (not done, within the time limit)."""
        return not self.core.all_done and self.core.t_s < self.max_time_s - 1e-9

    def tick(self, wall_s: float) -> None:
        """Take one step at monotonic wall-clock time ``wall_s`` s."""
        core, cfg, table = self.core, self.config, self.table
        t = core.t_s
        for data in self.transport.receive():
            table.receive(data, t, wall_s)
        neighbours = table.neighbours(t, wall_s)
        if neighbours.active.any() and not core.dynamics.landed[0]:
            d = np.linalg.norm(neighbours.position_enu - core.dynamics.measured_position[0], axis=1)
            self.min_heard_m = min(self.min_heard_m, float(d[neighbours.active].min()))
        step = core.step_count
        if step % self._send_every == 0 or step % cfg.track_every == 0:
            packet = _packet(cfg, core, self.route, self.seq, self.clock(), self.mode)
            if step % self._send_every == 0:
                self.transport.send(packet.encode(cfg.key))
                self.seq += 1
            if step % cfg.track_every == 0:
                e, n, up = (float(x) for x in core.dynamics.position[0])
                self._track.writerow(
                    [f"{time.time():.6f}", f"{t:.6f}", f"{e:.4f}", f"{n:.4f}", f"{up:.4f}",
                     int(packet.airborne), f"{packet.lat:.9f}", f"{packet.lon:.9f}",
                     f"{packet.alt:.3f}", f"{packet.battery:.3f}", packet.state]
                )  # fmt: skip
        if self.mav is not None:
            self.mav.poll()
            if self.mav.due(wall_s):
                self._send_mavlink(wall_s)
        energy_wh = float(core.battery.energy_used_wh[0])
        core.step(neighbours)
        self._journal_records(t, energy_wh)

    def command(self, word: str) -> bool:
        """Carry out a ground station's command: ``return`` (to launch), ``pause`` or
        ``continue``; return whether the flight took it (a landed UAV takes none).

        Return to launch: the remaining stops are abandoned and listed (`abandoned`); taken
        while already returning or landing, it changes nothing. Pause: hover where the UAV
        is, in mode hold, until continue (taken while not held, it changes nothing).
        """
        core, i = self.core, 0
        taken = False
        if int(core.state.phase[i]) == Phase.DONE:
            taken = False
        elif word == "return":
            taken = True
            self.commands.resume(i)  # a held UAV is released: it returns now
            if self.mode != FlightMode.RETURN and self._mode_before_hold != FlightMode.RETURN:
                abandoned = return_to_launch(core, i)
                if abandoned is not None:
                    self.abandoned.append(abandoned)
                    self.route = core.routes[i]
                    logger.warning(
                        "%s: return to launch commanded at t = %.1f s; %d task(s) abandoned",
                        self.route.robot_id, core.t_s, len(abandoned.tasks),
                    )  # fmt: skip
            self.mode = self._mode_before_hold = FlightMode.RETURN
        elif word == "pause":
            taken = True
            if self.mode != FlightMode.HOLD:
                yaw = float(core.dynamics.attitude[i, 2])
                self.commands.pause(i, core.dynamics.measured_position[i].copy(), yaw)
                self._mode_before_hold, self.mode = self.mode, FlightMode.HOLD
        elif word == "continue":
            taken = True
            if self.mode == FlightMode.HOLD:
                self.commands.resume(i)
                self.mode = self._mode_before_hold
        self.command_log.append(
            {"t_s": round(core.t_s, 2), "command": word, "taken": taken, "mode": self.mode.value}
        )
        return taken

    def _journal_records(self, t_s: float, energy_wh: float) -> None:
        # The records the last step added: they all carry its start time and energy.
        state, (legs, events) = self.core.state, self._journaled
        if len(state.legs) == legs and len(state.events) == events:
            return
        for leg in state.legs[legs:]:
            self.journal.leg(leg, t_s, energy_wh)
        self.journal.inspections(state.events[events:], t_s, energy_wh)
        self._journaled = (len(state.legs), len(state.events))

    def flush(self) -> None:
        """Write the track log through to disk (a killed process keeps what was flushed)."""
        self._track_file.flush()

    def finish(self, status: ExitStatus | None = None) -> dict[str, Any]:
        """End the flight, write the logs, close everything; return this UAV's summary.

        Args:
            status: how a flight still under way ends (`ExitStatus.INTERRUPTED` when stopped
                from outside); None: "timeout", the time limit's.
        """
        core, cfg = self.core, self.config
        if core.all_done:
            # A last word, so that the others stop avoiding this UAV now, not after the timeout.
            last = _packet(cfg, core, self.route, self.seq, self.clock(), self.mode)
            self.transport.send(last.encode(cfg.key))
            self.seq += 1
        if self.mav is not None:
            self.mav.heartbeat(False, True, self.mode.value)
            self.mav.close()
        core.finish(status if status is not None else ExitStatus.TIMEOUT)
        self._track_file.close()
        final = core.state.status[0]
        assert final is not None  # core.finish() ended every run
        self.journal.end(final.value, core.state.end_t[0], float(core.battery.energy_used_wh[0]))
        result = core.result(cfg.plan, cfg.seed)
        result.save(self.out)
        robot = dict(result.summary["robots"][cfg.robot_id])
        transport = self.transport
        robot.update(
            {
                "packets_sent": self.seq,
                "packets": dict(self.table.counts),
                "neighbours_heard": sorted(self.table.ever_heard),
                "injected_loss": transport.dropped if isinstance(transport, LossyTransport) else 0,
                "min_separation_heard_m": (
                    self.min_heard_m if math.isfinite(self.min_heard_m) else None
                ),
                "max_lag_s": round(self.lag_max_s, 4),
                "fleet_wait_s": round(self.fleet_wait_s, 4),
                **({"mavlink_received": dict(self.mav.counts)} if self.mav is not None else {}),
                "tasks_planned": len(self.planned_tasks),
                "inspections": [e.site for e in result.inspections],
                "altitude_m": self.route.altitude_m,
                "mode": self.mode.value,
                "commands": self.command_log,
                "abandoned": [
                    {
                        "task": k,
                        "name": _task_name(self.mission, k),
                        "t_s": a.t_s,
                        "reason": a.reason,
                    }
                    for a in self.abandoned
                    for k in a.tasks
                ],
            }
        )
        write_json_atomic(self.out / "vehicle.json", robot)
        transport.close()
        return robot

    def _send_mavlink(self, wall_s: float) -> None:
        assert self.mav is not None
        core = self.core
        packet = _packet(self.config, core, self.route, self.seq, self.clock(), self.mode)
        seq = packet.stop
        if self._progress is not None:
            seq = self._progress.current(packet.state, packet.stop, core.state.waypoint[0])
            if self.mode == FlightMode.RETURN or self.abandoned:
                seq = self._progress.home  # the mission's return-to-launch item
        self.mav.update(
            wall_s,
            VehicleState(
                lat_deg=packet.lat,
                lon_deg=packet.lon,
                alt_ellipsoid_m=packet.alt,
                velocity_enu=packet.vel_enu,
                attitude_enu=tuple(float(a) for a in core.dynamics.attitude[0]),  # type: ignore[arg-type]
                battery_percent=packet.battery,
                voltage_v=float(core.monitor.voltage_v[0]),
                energy_wh=float(core.battery.energy_used_wh[0]),
                airborne=packet.airborne,
                state=packet.state,
                seq=seq,
                mode=self.mode.value,
            ),
        )


def _mavlink_vehicle(config: VehicleConfig, vehicle: Vehicle) -> MavlinkVehicle:
    """Open the UAV's MAVLink vehicle (system id = robot index + 1) with its parameters."""
    assert config.mavlink is not None
    robot = vehicle.mission.robots[vehicle.route.robot]
    mission = config.mavlink_mission
    parameters = VehicleParameters(
        system_id=vehicle.route.robot + 1,
        cruise_speed_m_s=robot.speed,
        inspection_speed_m_s=robot.inspection_speed,
        altitude_m=vehicle.route.altitude_m,
        safety_distance_m=config.params.safety_distance_m,
        speed=config.speed,
        geoid_separation_m=mission.geoid_separation_m if mission is not None else 0.0,
        mission_items=len(mission.items) if mission is not None else 0,
    )
    return MavlinkVehicle(
        config.mavlink, vehicle.route.robot + 1, mission, parameters, vehicle.command
    )


def fly_vehicle(
    config: VehicleConfig, transport: Transport | None = None, clock: _Clock | None = None
) -> dict[str, Any]:
    """Fly one UAV to the end of its mission and return its summary (also written to disk).

    Args:
        config: the UAV and the mesh.
        transport: the mesh (None: `MulticastTransport` of the config, with its loss).
        clock: the start signal, stop request and mission clocks of a fleet run (None: start
            now, never stopped from outside, no other UAV to keep with).
    """
    vehicle = Vehicle(config, transport)
    if clock is not None and clock.stop.is_set():
        return _stopped(vehicle, clock)  # stopped while starting: no warm-up
    _warm_up(vehicle.mission, vehicle.route, config)
    if clock is not None:
        clock.ready.set()
        if not _await_go(clock):
            return _stopped(vehicle, clock)
        start = max(float(clock.start_wall.value), time.time())
    else:
        start = time.time()
    status: ExitStatus | None = None
    flushed = time.monotonic()
    core = vehicle.core
    while vehicle.flying:
        if config.crash_at_s is not None and core.t_s >= config.crash_at_s:
            vehicle.flush()
            os.kill(os.getpid(), signal.SIGKILL)
        if clock is not None:
            if clock.stop.is_set():
                status = ExitStatus.INTERRUPTED
                break
            vehicle.fleet_wait_s += clock.keep_with_fleet(core.t_s, config.speed)
        vehicle.tick(time.monotonic())
        if clock is not None:
            clock.publish(core.t_s)
        # Pace to the wall clock: step k ends at start + k dt / speed.
        ahead = start + core.t_s / config.speed - time.time()
        if ahead > 0.002:
            time.sleep(ahead)
        else:
            vehicle.lag_max_s = max(vehicle.lag_max_s, -ahead)
        if time.monotonic() - flushed > 0.5:
            vehicle.flush()
            flushed = time.monotonic()
            if clock is not None and _parent_gone():
                status = ExitStatus.INTERRUPTED
                break
    if clock is not None:
        clock.publish(math.inf)  # the others no longer wait for this UAV
    return vehicle.finish(status)


def _stopped(vehicle: Vehicle, clock: _Clock) -> dict[str, Any]:
    # Told to stop before the flight began.
    clock.publish(math.inf)
    return vehicle.finish(ExitStatus.INTERRUPTED)


def _await_go(clock: _Clock) -> bool:
    """Wait for the start; return False if told to stop (Ctrl-C) or orphaned first."""
    while not clock.go.wait(0.1):
        if clock.stop.is_set() or _parent_gone():
            return False
    return not clock.stop.is_set()


def _parent_gone() -> bool:
    parent = multiprocessing.parent_process()
    if parent is not None and not parent.is_alive():
        logger.error("parent process gone: stopping")
        return True
    return False


def _task_name(mission: Mission, task: int) -> str:
    """Return a task as the user knows it: ``(a3, m2)``."""
    t = mission.tasks[task]
    return f"({mission.sites[t.site].id}, {t.measurement})"


def _packet(
    config: VehicleConfig,
    core: FlightCore,
    route: Any,
    seq: int,
    wall: float,
    mode: FlightMode = FlightMode.MISSION,
) -> TelemetryPacket:
    """Return the packet of the core's only UAV now, sent at Unix time ``wall``: its GPS fix,
    not its true position."""
    mp = core.dynamics.measured_position[0]
    lat, lon, alt = (float(x) for x in enu_to_geodetic_fast(mp[0], mp[1], mp[2], core.origin))
    state, site = core.mission_state(0)
    leg = core.state.leg[0]
    ve, vn, vu = (float(v) for v in core.dynamics.measured_velocity[0])
    return TelemetryPacket(
        group=config.group_id,
        uav=config.robot_id,
        index=route.robot,
        seq=seq,
        t=round(core.t_s, 6),
        wall=round(wall, 6),
        lat=lat,
        lon=lon,
        alt=alt,
        vel_enu=(ve, vn, vu),
        battery=min(100.0, max(0.0, float(core.reported_battery_percent[0]))),
        airborne=not bool(core.dynamics.landed[0]) and state != "done",
        state=state,
        site=core.mission.sites[site].id if site is not None else None,
        stop=leg,
        tasks=tuple(route.stops[leg][1]) if leg < len(route.stops) else (),
        mode=mode.value,
    )


def _warm_up(mission: Any, route: Any, config: VehicleConfig) -> None:
    # Load every compiled kernel (numba's cache) before the start, not in the first steps of
    # the flight, where it would put this UAV a few hundred ms behind the others.
    core = FlightCore(mission, [route], rng=np.random.default_rng(0), dt=config.dt)
    near = core.dynamics.measured_position + np.array([[1.0, 0.0, 0.0]])
    lat, lon, alt = enu_to_geodetic_fast(near[:, 0], near[:, 1], near[:, 2], core.origin)
    close = Neighbours(lat, lon, alt, near, np.ones(1, dtype=bool), {})
    for _ in range(3):
        core.step(close)
    TelemetryPacket.decode(
        _packet(config, core, route, 0, time.time()).encode(config.key), config.key
    )


def spawn_context() -> Any:
    """Return the multiprocessing context of fleet processes: spawn (no forked numba state)."""
    return multiprocessing.get_context("spawn")
