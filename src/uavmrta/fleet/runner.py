"""Start one process per UAV of a plan, watch them, stop them, and summarise the run.

`run_fleet` spawns the UAV processes (`vehicle.vehicle_process`), waits until every one has
built its core, gives them one start time on the wall clock, and watches them: a process that
dies before writing its result is reported lost and the others go on (they drop it from their
tables when it falls silent); what it completed comes from its journal (`fleet.journal`).
Ctrl-C (KeyboardInterrupt) asks every process to stop, waits a little, then terminates and at
last kills what is left: no process outlives `run_fleet`, and every UAV still running or
starting when Ctrl-C came is reported interrupted, not lost. Each UAV also exits by itself if
its parent dies.

The UAV processes keep their mission clocks within `vehicle.CLOCK_SLACK_S` of each other
through one shared array of mission times (``times``); the runner sets a dead process's to
infinity so that nobody waits for it. The summary's ``min_separation_m`` is the least true 3-D
distance between two airborne UAVs, from their ``track.csv`` logs matched on the wall clock
(the mission clocks of UAVs flown by another runner may differ by a late start).
"""

from __future__ import annotations

import contextlib
import csv
import json
import logging
import math
import signal
import tempfile
import threading
import time
import uuid
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavmrta.files import (
    PLAN_COPY,
    OutputFolder,
    child_path,
    make_folder,
    remove_file,
    write_json_atomic,
)
from uavmrta.fleet.auth import PacketKey
from uavmrta.fleet.journal import JOURNAL_FILE, read_journal
from uavmrta.fleet.mavlink_mission import WireMission
from uavmrta.fleet.mesh import DEFAULT_TIMEOUT_S, DROP_REASONS
from uavmrta.fleet.packet import PACKET_FORMAT, PACKET_VERSION
from uavmrta.fleet.transport import DEFAULT_GROUP, DEFAULT_IFACE, DEFAULT_PORT, DEFAULT_TTL
from uavmrta.fleet.vehicle import VehicleConfig, flown_routes, spawn_context, vehicle_process
from uavmrta.mission.layers import DEFAULT_LAYER_SPACING_M
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.sim.flight_logs import LOG_FILES
from uavmrta.sim.mission_state import ExitStatus
from uavmrta.sim.params import SimulationParams
from uavmrta.sim.simulator import default_max_time_s

logger = logging.getLogger(__name__)

FLEET_SUMMARY_FORMAT = "uavmrta.fleet-summary"
FLEET_OUTPUT = OutputFolder(
    "uavmrta fleet logs",
    (
        "summary.json",
        PLAN_COPY,
        "*/",
        *(f"*/{name}" for name in ("track.csv", "vehicle.json", JOURNAL_FILE, *LOG_FILES)),
    ),
    summary="summary.json",
    summary_format=FLEET_SUMMARY_FORMAT,
)
"""What ``uavmrta fleet`` writes into its folder, one subfolder per UAV
(`uavmrta.files.prepare_output_folder`)."""


@dataclass(frozen=True)
class FleetConfig:
    """How to run a fleet (see `VehicleConfig` for the per-UAV fields).

    Attributes:
        speed: simulated seconds per wall-clock second (1: real time).
        group, port, ttl, iface: the multicast mesh.
        loss: share of received datagrams dropped on purpose, in [0, 1).
        out_dir: where logs and ``summary.json`` go (None: a temporary folder, removed).
        mavlink: MAVLink endpoint such as ``udpout:127.0.0.1:14550``, or None.
        mavlink_missions: robot id -> the exported mission its MAVLink vehicle serves.
        seed: seed of the UAVs' random generators (each UAV draws from [seed, index]).
        rate_hz: packets per simulated second.
        timeout_s: silence after which a neighbour is dropped, simulated s.
        start_timeout_s: wall-clock time allowed for the processes to start, s.
        crash_at_s: for tests: robot id -> simulated time at which its process kills itself.
        group_id: the run's id in every packet (None: the plan's name and a random suffix, so
            that two fleets on one multicast group ignore each other).
        robots: fly only these robots of the plan (None: all); with a shared ``group_id`` and
            ``start_at``, runners on several hosts fly one fleet, each its share of the robots.
        start_at: Unix time at which the mission clock starts (None: as soon as every local
            process is ready); hosts sharing it need synchronised clocks (NTP).
        key: the run's packet key, shared by every runner of one fleet (None: a fresh random
            key for this run, which only its own processes hold).
        params: the simulator's tunables.
        separation, layer_spacing_m: each UAV at its own flight level (``layers``, the
            default, as the exports) or at its robot's (``none``) (`vehicle.flown_routes`).
    """

    speed: float = 1.0
    group: str = DEFAULT_GROUP
    port: int = DEFAULT_PORT
    ttl: int = DEFAULT_TTL
    iface: str = DEFAULT_IFACE
    loss: float = 0.0
    out_dir: str | None = None
    mavlink: str | None = None
    mavlink_missions: Mapping[str, WireMission] = field(default_factory=dict)
    seed: int = 0
    rate_hz: float = 5.0
    timeout_s: float = DEFAULT_TIMEOUT_S
    start_timeout_s: float = 120.0
    crash_at_s: Mapping[str, float] = field(default_factory=dict)
    group_id: str | None = None
    robots: tuple[str, ...] | None = None
    start_at: float | None = None
    key: PacketKey | None = field(default=None, repr=False)
    params: SimulationParams = field(default_factory=SimulationParams)
    separation: str = "layers"
    layer_spacing_m: float = DEFAULT_LAYER_SPACING_M


def new_group_id(plan: MissionPlan) -> str:
    """Return a fresh id for a fleet run: the plan's name and a random suffix."""
    return f"{plan.name}-{uuid.uuid4().hex[:8]}"


def run_fleet(plan: MissionPlan, config: FleetConfig | None = None) -> dict[str, Any]:
    """Fly a plan with one process per UAV over the mesh; return the JSON-ready summary.

    The summary holds ``tasks_planned``, ``tasks_performed``, ``min_separation_m``, ``lost``
    (robot ids whose process died), ``abandoned`` (the tasks a ground station's return to
    launch dropped, each with its robot, time and reason), ``altitudes_m`` (each UAV's level), ``status`` (``complete``, ``lost UAVs``, ``interrupted``,
    ``wall-clock limit``: the run outlived its simulated time limit by a minute of wall clock),
    ``packets`` (accepted and dropped by reason, over every UAV: `packet_totals`) and per robot
    its status, energy, flight time, packet counts and exit code.
    """
    cfg = config if config is not None else FleetConfig()
    if cfg.speed <= 0.0:
        raise ValueError(f"speed must be > 0, got {cfg.speed}")
    mission, routes = flown_routes(plan, cfg.params, cfg.separation, cfg.layer_spacing_m)
    if cfg.robots is not None:
        flying = {r.robot_id for r in routes}
        unknown = sorted(set(cfg.robots) - flying)
        if unknown:
            raise ValueError(
                f"robots {', '.join(unknown)} fly no route in this plan; it flies {', '.join(sorted(flying))}"
            )
        routes = [r for r in routes if r.robot_id in cfg.robots]
    max_time_s = default_max_time_s(routes, mission, cfg.params)
    temp = tempfile.TemporaryDirectory(prefix="uavmrta-fleet-") if cfg.out_dir is None else None
    out = make_folder(temp.name if temp is not None else str(cfg.out_dir))
    # An earlier run's results in this folder must not pass for this run's (the CLI clears
    # the whole earlier output first; this guards a direct call).
    remove_file(out / "summary.json")
    if temp is None:  # the plan flown, beside its logs (`uavmrta supervise --replay`)
        plan.save(out / PLAN_COPY)
    for r in routes:
        for name in ("vehicle.json", "track.csv", JOURNAL_FILE):
            remove_file(child_path(out, r.robot_id) / name)
    group_id = cfg.group_id or new_group_id(plan)
    key = cfg.key if cfg.key is not None else PacketKey.generate()
    ctx = spawn_context()
    go, stop, start_wall = ctx.Event(), ctx.Event(), ctx.Value("d", 0.0)
    times = ctx.Array("d", len(routes), lock=False)  # each UAV's mission time (`vehicle._Clock`)
    procs: dict[str, Any] = {}
    ready: dict[str, Any] = {}
    for r in routes:
        vc = VehicleConfig(
            plan=plan,
            robot_id=r.robot_id,
            group_id=group_id,
            key=key,
            speed=cfg.speed,
            seed=cfg.seed,
            rate_hz=cfg.rate_hz,
            timeout_s=cfg.timeout_s,
            max_time_s=max_time_s,
            group=cfg.group,
            port=cfg.port,
            ttl=cfg.ttl,
            iface=cfg.iface,
            loss=cfg.loss,
            out_dir=str(out),
            mavlink=cfg.mavlink,
            mavlink_mission=cfg.mavlink_missions.get(r.robot_id),
            crash_at_s=cfg.crash_at_s.get(r.robot_id),
            params=cfg.params,
            separation=cfg.separation,
            layer_spacing_m=cfg.layer_spacing_m,
        )
        ready[r.robot_id] = ctx.Event()
        procs[r.robot_id] = ctx.Process(
            target=vehicle_process,
            args=(vc, ready[r.robot_id], go, start_wall, stop, times, len(procs)),
            name=f"uav-{r.robot_id}",
            daemon=True,
        )
    wall0 = time.monotonic()
    status = "complete"
    lost: list[str] = []
    reported: set[str] = set()
    interrupted: set[str] = set()
    try:
        with _sigint_held():
            for p in procs.values():
                p.start()
        logger.info(
            "fleet %s: %d UAV processes on %s:%d via %s at %gx",
            group_id, len(procs), cfg.group, cfg.port, cfg.iface, cfg.speed,
        )  # fmt: skip
        deadline = time.monotonic() + cfg.start_timeout_s
        while time.monotonic() < deadline and not all(
            ready[k].is_set() or not p.is_alive() for k, p in procs.items()
        ):
            time.sleep(0.02)
        if cfg.start_at is not None and cfg.start_at < time.time():
            logger.warning("fleet: the start time has passed; starting now")
        start_wall.value = max(cfg.start_at or 0.0, time.time() + 0.1)
        go.set()
        wall_limit = (
            time.monotonic()
            + max(0.0, start_wall.value - time.time())
            + max_time_s / cfg.speed
            + 60.0
        )
        while any(p.is_alive() for p in procs.values()):
            _release_dead(procs, times)
            _report_deaths(procs, out, reported, lost)
            if time.monotonic() > wall_limit:
                logger.error("fleet: wall-clock limit reached, stopping every UAV")
                status = "wall-clock limit"
                stop.set()
                break
            time.sleep(0.05)
        _report_deaths(procs, out, reported, lost)
    except KeyboardInterrupt:
        status = "interrupted"
        when = "in flight" if go.is_set() else "while starting"
        stop.set()
        go.set()
        n_ready = sum(e.is_set() for e in ready.values())
        logger.warning(
            "fleet: interrupted %s (%d of %d UAVs ready), stopping every UAV",
            when, n_ready, len(procs),
        )  # fmt: skip
        # The ones dead by now are lost; the others were stopped, however they end.
        _report_deaths(procs, out, reported, lost)
        interrupted = set(procs) - reported
        reported |= interrupted
    finally:
        _stop_all(procs)
    _report_deaths(procs, out, reported, lost)
    if lost and status == "complete":
        status = "lost UAVs"
    summary = _summary(plan, cfg, routes, out, procs, lost, interrupted, group_id, status)
    summary["wall_time_s"] = round(time.monotonic() - wall0, 3)
    if temp is None:
        write_json_atomic(out / "summary.json", summary)
        summary["out_dir"] = str(out)
    else:
        temp.cleanup()
    return summary


@contextlib.contextmanager
def _sigint_held() -> Iterator[None]:
    """Hold Ctrl-C while the UAV processes are spawned; raise it after, if it came.

    A spawned process inherits the signal mask of the thread that starts it: with SIGINT
    blocked, a Ctrl-C cannot kill a UAV process while its interpreter starts and imports, before
    `vehicle_process` ignores SIGINT (it did: exit -2 or a KeyboardInterrupt traceback, and the
    UAV reported lost). In the main thread a deferring handler also keeps a Ctrl-C that another
    thread received (the supervision page's) from breaking off a half-started process.
    """
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    came: list[int] = []
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, lambda sig, _: came.append(sig)) if main else None
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # a Ctrl-C held is delivered here
        if main and previous is not None:
            signal.signal(signal.SIGINT, previous)
    if came:
        raise KeyboardInterrupt


def _release_dead(procs: dict[str, Any], times: Any) -> None:
    """Set the mission clock of every UAV whose process has ended to infinity: the others
    keep their clocks with the slowest UAV still flying (`vehicle.CLOCK_SLACK_S`), and must not
    wait for a dead one."""
    for slot, p in enumerate(procs.values()):
        if p.exitcode is not None:
            times[slot] = math.inf


def _report_deaths(procs: dict[str, Any], out: Path, reported: set[str], lost: list[str]) -> None:
    for robot, p in procs.items():
        if robot in reported or p.is_alive() or p.exitcode is None:
            continue
        if p.exitcode != 0 or not (out / robot / "vehicle.json").exists():
            lost.append(robot)
            logger.warning("fleet: UAV %s lost (process exit code %s)", robot, p.exitcode)
        reported.add(robot)


def _stop_all(procs: dict[str, Any], grace_s: float = 5.0) -> None:
    """Join every process; terminate the ones still running after ``grace_s``, then kill.

    A second Ctrl-C during the grace period cuts it short: the processes are terminated at
    once, and the run still ends with its summary (it used to escape without one).
    """
    end = time.monotonic() + grace_s
    try:
        for p in procs.values():
            if p.pid is not None:
                p.join(max(0.0, end - time.monotonic()))
    except KeyboardInterrupt:
        logger.warning("fleet: interrupted again, terminating every UAV now")
    for p in procs.values():
        if p.is_alive():
            logger.warning("fleet: %s did not stop within %g s: terminated", p.name, grace_s)
            p.terminate()
            p.join(2.0)
        if p.is_alive():
            p.kill()
            p.join(2.0)


def _read_track(path: Path) -> dict[str, np.ndarray] | None:
    if not path.exists():
        return None
    with path.open(encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    if len(rows) < 2:
        return None
    cols = ("wall_s", "east_m", "north_m", "up_m", "airborne")
    return {c: np.array([float(r[c]) for r in rows]) for c in cols}


def min_separation_from_tracks(out: Path, robots: list[str]) -> float | None:
    """Return the least true 3-D distance of two airborne UAVs in the tracks, m (None if never)."""
    tracks = {r: _read_track(out / r / "track.csv") for r in robots}
    best = math.inf
    names = [r for r, t in tracks.items() if t is not None]
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            ta, tb = tracks[a], tracks[b]
            assert ta is not None and tb is not None
            w = ta["wall_s"]
            keep = (w >= tb["wall_s"][0]) & (w <= tb["wall_s"][-1]) & (ta["airborne"] > 0.5)
            if not keep.any():
                continue
            w = w[keep]
            up_b = np.interp(w, tb["wall_s"], tb["airborne"]) > 0.999
            if not up_b.any():
                continue
            d = np.stack(
                [
                    np.interp(w, tb["wall_s"], tb[c]) - ta[c][keep]
                    for c in ("east_m", "north_m", "up_m")
                ]
            )
            best = min(best, float(np.linalg.norm(d, axis=0)[up_b].min()))
    return best if math.isfinite(best) else None


def _summary(
    plan: MissionPlan,
    cfg: FleetConfig,
    routes: list[Any],
    out: Path,
    procs: dict[str, Any],
    lost: list[str],
    interrupted: set[str],
    group_id: str,
    status: str,
) -> dict[str, Any]:
    robots: dict[str, Any] = {}
    for r in routes:
        path = out / r.robot_id / "vehicle.json"
        if path.exists():
            entry: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
        else:
            # No result written: what the UAV completed before it died or was stopped.
            progress = read_journal(out / r.robot_id / JOURNAL_FILE, group_id, r.robot_id)
            gone = ExitStatus.INTERRUPTED if r.robot_id in interrupted else ExitStatus.LOST
            entry = {
                "status": gone.value,
                "tasks_planned": sum(len(s[1]) for s in r.stops),
                **progress.as_dict(),
            }
        entry["exit_code"] = procs[r.robot_id].exitcode
        if r.robot_id in lost:
            entry["status"] = ExitStatus.LOST.value
        robots[r.robot_id] = entry
    return {
        "format": FLEET_SUMMARY_FORMAT,
        "version": 1,
        "packet_format": f"{PACKET_FORMAT} v{PACKET_VERSION}",
        "plan": plan.name,
        "objective": plan.objective,
        "group_id": group_id,
        "multicast": {"group": cfg.group, "port": cfg.port, "ttl": cfg.ttl, "iface": cfg.iface},
        "speed": cfg.speed,
        "loss": cfg.loss,
        "separation": cfg.separation,
        "altitudes_m": {r.robot_id: r.altitude_m for r in routes},
        "status": status,
        "tasks_planned": sum(len(s[1]) for r in routes for s in r.stops),
        "tasks_performed": sum(int(e.get("tasks_performed", 0)) for e in robots.values()),
        "min_separation_m": min_separation_from_tracks(out, [r.robot_id for r in routes]),
        "lost": sorted(lost),
        # Tasks a ground station's return to launch dropped: reported, not re-allocated.
        "abandoned": [
            {"robot": robot, **entry}
            for robot, e in robots.items()
            for entry in e.get("abandoned", [])
        ],
        "packets": packet_totals(robots.values()),
        "robots": robots,
    }


def packet_totals(robots: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """Return the datagrams every UAV accepted and dropped, by reason (`DROP_REASONS`), summed
    over the robots' summaries (a lost UAV's, never written, counts nothing)."""
    counts = [r.get("packets", {}) for r in robots]
    return {
        "accepted": sum(int(c.get("accepted", 0)) for c in counts),
        "dropped": {k: sum(int(c.get(k, 0)) for c in counts) for k in DROP_REASONS},
    }
