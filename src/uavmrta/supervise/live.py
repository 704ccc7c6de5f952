"""Live supervision: the state of a flying fleet, from its telemetry packets, for the page.

`LiveState` takes the datagrams of the fleet's multicast group. The fleet's own
`uavmrta.fleet.mesh.NeighbourTable` authenticates, validates and counts them (``malformed``,
``unauthenticated``, ``foreign``, ``duplicate``, ``stale``; nothing raises), so the page is one
more, silent member of the mesh, holding the fleet's key: `uavmrta fleet` hands its page the
run's key in memory, ``uavmrta supervise`` reads it from ``--key-file``. Without a key the page
believes no packet (each is ``unauthenticated``) and its snapshot says why (``hint``).
Per UAV of the plan it keeps the newest packet (position, battery, mission state, current stop
and its tasks, mission time), when it was last heard, and a trail. A UAV not heard for the
fleet's timeout (`DEFAULT_TIMEOUT_S` of mission time, and at least half a second of wall
clock; or the timeout on the wall clock alone, when the whole fleet is silent) is **lost**
until it is heard again; one whose last packet said ``done`` is done, not lost.

Tasks done: a UAV's ``stop`` (its leg, ``FlightCore.state.leg``) moves past a stop only when
the inspection of that stop ends, so every task of the plan's stops before the packet's
``stop`` is done, at the mission time of the first packet that shows it. That survives lost
packets: no single packet needs to arrive.

A UAV whose packets say ``mode`` ``return`` was commanded home by a ground station: the tasks
of its stops not yet done are **abandoned** (listed, not re-allocated). Its battery: the last
reading it sent airborne is held once it has landed (``done``), as in a replay
(`uavmrta.supervise.replay`: the voltage-based reading recovers at rest), with ``landed`` set.

The mission clock is the newest packet time heard. `LiveFeed` reads a `Transport` (the
fleet's `MulticastTransport`, or a `LocalBus` endpoint in tests) into a `LiveState` in a
thread; `LiveSupervisor` serves the page with `/api/live` (the snapshot, JSON) and
`/api/events` (server-sent events: one ``snapshot`` with the trails, then an ``update`` ten
times a second).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

from uavmrta.fleet.auth import PacketKey
from uavmrta.fleet.mesh import DEFAULT_TIMEOUT_S, NeighbourTable, open_datagram
from uavmrta.fleet.packet import TelemetryPacket
from uavmrta.fleet.transport import (
    DEFAULT_GROUP,
    DEFAULT_IFACE,
    DEFAULT_PORT,
    MulticastTransport,
    Transport,
)
from uavmrta.mission.geo import GeoOrigin, geodetic_to_enu
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.sim.simulator import plan_routes
from uavmrta.supervise.replay import FORMAT, VERSION, background_files, scene_document
from uavmrta.supervise.server import DEFAULT_HOST, SupervisionServer
from uavmrta.supervise.server import DEFAULT_PORT as DEFAULT_HTTP_PORT

logger = logging.getLogger(__name__)

#: Least wall-clock silence before a UAV is shown lost, s (as the fleet's `VehicleConfig`).
MIN_SILENCE_WALL_S = 0.5
#: Mission time between two trail points, s.
TRAIL_STEP_S = 0.5
#: Wall-clock time between two server-sent updates, s.
EVENT_PERIOD_S = 0.1
#: Ground speed below which a UAV hovers and its course means nothing, m/s.
HOVER_M_S = 0.2
#: Robot id the supervisor's table uses for itself: not a robot id of a plan.
_OWN_ID = "(supervisor)"
#: Datagrams heard, none authentic, before a page given a key says (once) it may be the wrong one.
WRONG_KEY_AFTER = 50


@dataclass
class _Uav:
    robot: str
    index: int
    stops: list[tuple[str, tuple[int, ...], tuple[str, ...]]]
    packet: TelemetryPacket | None = None
    enu: tuple[float, float, float] = (0.0, 0.0, 0.0)
    heard_wall: float = 0.0
    done_stops: int = 0
    trail: list[tuple[float, float, float]] = field(default_factory=list)
    flight_battery: float | None = None  # the last reading sent airborne, %


def motion(vel_enu: tuple[float, float, float]) -> dict[str, float | None]:
    """Return the ground speed (m/s) and course (degrees clockwise from north, None when
    hovering: a course below 0.2 m/s is noise) of a packet's measured velocity."""
    east, north, _ = vel_enu
    speed = math.hypot(east, north)
    course = math.degrees(math.atan2(east, north)) % 360.0 if speed >= HOVER_M_S else None
    return {"speed": round(speed, 2), "heading": None if course is None else round(course, 1)}


class LiveState:
    """What the supervisor knows of a flying fleet; thread-safe (a lock guards everything).

    Attributes:
        group_id: the fleet run's id followed (None until the first authentic packet of a plan
            UAV).
        counts: datagrams by outcome, as `NeighbourTable.counts` (also for the datagrams heard
            before a group was chosen).
        authenticating: whether the state was given a key (without one it believes nothing).
    """

    def __init__(
        self,
        plan: MissionPlan,
        group_id: str | None = None,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        min_silence_wall_s: float = MIN_SILENCE_WALL_S,
        *,
        key: PacketKey | None = None,
        clock: Callable[[], float] = time.time,
    ) -> None:
        """Follow the fleet flying ``plan`` (a mission plan).

        Args:
            plan: the plan flown.
            group_id: the fleet run's id to follow; None follows the first one heard from a
                UAV of the plan, and a newer one once every UAV of the followed run has been
                silent for ``timeout_s`` of wall clock (the next run of the same plan).
            timeout_s: silence after which a UAV is lost, s of mission time (the fleet's).
            min_silence_wall_s: and at least this long on the wall clock, s.
            key: the fleet's key; None: no packet can be authenticated (the state holds a
                random key no fleet has, so that every datagram takes the one same path).
            clock: the wall clock, Unix s, of the replay window (`NeighbourTable`).
        """
        self.mission, routes = plan_routes(plan)
        sites = self.mission.sites
        tasks = self.mission.tasks
        self._routes = [
            (
                r.robot_id,
                r.robot,
                [
                    (sites[s].id, tuple(t), tuple(tasks[k].measurement for k in t))
                    for s, t, _ in r.stops
                ],
            )
            for r in routes
        ]
        self.origin = GeoOrigin(
            self.mission.georef.latitude,
            self.mission.georef.longitude,
            self.mission.georef.altitude,
        )
        self._robots = {rid: k for rid, k, _ in self._routes}
        self.authenticating = key is not None
        self._key = key if key is not None else PacketKey.generate()
        self._clock = clock
        # Set once a packet was kept or the wrong-key warning given: nothing more to say.
        self._key_settled = False
        self.pinned = group_id is not None
        self.group_id = group_id
        self.timeout_s, self.min_silence_wall_s = timeout_s, min_silence_wall_s
        self._lock = threading.Lock()
        self._extra: Counter[str] = Counter()
        #: Re-allocations to show as alerts, each ``{"t": mission s, "text": words}``: the hook
        #: of the re-allocation still to be built (issue 17); nothing fills it yet.
        self.reallocations: list[dict[str, Any]] = []
        self._reset(group_id)

    def _reset(self, group_id: str | None) -> None:
        self.group_id = group_id
        self.t = 0.0
        self._uavs = {rid: _Uav(rid, k, stops) for rid, k, stops in self._routes}
        self._inspections: list[dict[str, Any]] = []
        self._table = (
            NeighbourTable(
                group_id,
                _OWN_ID,
                self.origin,
                {},
                key=self._key,
                robots=self._robots,
                clock=self._clock,
            )
            if group_id is not None
            else None
        )
        self._old_counts: Counter[str] = Counter()

    @property
    def counts(self) -> dict[str, int]:
        """Return the datagrams counted by outcome since the start."""
        with self._lock:
            return dict(self._counts())

    def _counts(self) -> Counter[str]:
        total = self._extra + self._old_counts
        if self._table is not None:
            total += self._table.counts
        return total

    def receive(self, data: bytes, wall_s: float | None = None) -> bool:
        """Take one datagram received at monotonic wall clock ``wall_s``; return if kept."""
        wall = time.monotonic() if wall_s is None else wall_s
        with self._lock:
            if self._table is None or (not self.pinned and self._silent(wall)):
                # Which run to follow: that of the first authentic packet of a UAV of the plan.
                heard = open_datagram(data, self._key, self._robots)
                if isinstance(heard, str):
                    if self._table is None:
                        self._extra[heard] += 1
                        self._warn_if_wrong_key()
                        return False
                elif self._table is None or heard.group != self._table.group:
                    self._follow(heard.group)
            assert self._table is not None
            packet = self._table.receive(data, self.t, wall)
            uav = self._uavs.get(packet.uav) if packet is not None else None
            if packet is None or uav is None:
                self._warn_if_wrong_key()
                return False
            self._keep(uav, packet, wall)
            self._key_settled = True
            return True

    def _silent(self, wall: float) -> bool:
        # Every UAV of the followed run silent for the timeout on the wall clock: it is over.
        heard = [u.heard_wall for u in self._uavs.values() if u.packet is not None]
        return not heard or wall - max(heard) > self.timeout_s

    def _follow(self, group: str) -> None:
        """Follow fleet run ``group`` from now on, keeping the counts so far."""
        if self._table is not None:
            logger.info("supervision: fleet %s silent, following %s", self.group_id, group)
            old = self._old_counts + self._table.counts
            self._reset(group)
            self._old_counts = old
        else:
            logger.info("supervision: following fleet %s", group)
            self._reset(group)

    def _warn_if_wrong_key(self) -> None:
        # Once, on the console, when nothing was ever kept: the page says it too (`hint`).
        if self._key_settled or not self.authenticating:
            return
        refused = self._extra["unauthenticated"]
        if self._table is not None:
            refused += self._table.counts["unauthenticated"]
        if refused >= WRONG_KEY_AFTER:
            self._key_settled = True
            logger.warning(
                "supervision: %d datagrams heard, none with the tag of the given key: is "
                "--key-file the fleet's key?",
                refused,
            )

    def _hint(self, counts: Counter[str]) -> str | None:
        """Return why the page shows no UAV when that is a matter of keys, else None."""
        if not self.authenticating:
            return "no key given (--key-file): no packet can be authenticated"
        if counts["unauthenticated"] and not counts["accepted"]:
            return "no packet heard has the tag of the given key: is it the fleet's key file?"
        return None

    def _keep(self, uav: _Uav, packet: TelemetryPacket, wall: float) -> None:
        e, n, u = geodetic_to_enu(packet.lat, packet.lon, packet.alt, self.origin)
        uav.packet, uav.enu, uav.heard_wall = packet, (float(e), float(n), float(u)), wall
        if packet.airborne:
            uav.flight_battery = packet.battery
        self.t = max(self.t, packet.t)
        if not uav.trail or packet.t - uav.trail[-1][0] >= TRAIL_STEP_S:
            uav.trail.append((round(packet.t, 2), round(uav.enu[0], 2), round(uav.enu[1], 2)))
        reached = min(packet.stop, len(uav.stops))
        for k in range(uav.done_stops, reached):
            site, tasks, measurements = uav.stops[k]
            for task, q in zip(tasks, measurements, strict=True):
                self._inspections.append(
                    {
                        "task": task,
                        "site": site,
                        "measurement": q,
                        "robot": uav.robot,
                        "t": packet.t,
                    }
                )
        uav.done_stops = max(uav.done_stops, reached)

    def status(self, uav: str, wall_s: float | None = None) -> str:
        """Return a UAV's status: ``not heard``, ``lost``, ``done`` or its mission state."""
        wall = time.monotonic() if wall_s is None else wall_s
        with self._lock:
            return self._status(self._uavs[uav], wall)

    def _status(self, uav: _Uav, wall: float) -> str:
        p = uav.packet
        if p is None:
            return "not heard"
        if p.state == "done":
            return "done"
        silent_wall = wall - uav.heard_wall
        silent_t = self.t - p.t
        if silent_wall >= self.min_silence_wall_s and (
            silent_t > self.timeout_s or silent_wall > self.timeout_s
        ):
            return "lost"
        return p.state

    def snapshot(self, wall_s: float | None = None, trails: bool = False) -> dict[str, Any]:
        """Return the live document: clock, counts, each UAV's latest state, the tasks done."""
        wall = time.monotonic() if wall_s is None else wall_s
        with self._lock:
            robots = []
            for uav in self._uavs.values():
                p = uav.packet
                entry: dict[str, Any] = {"id": uav.robot, "index": uav.index}
                entry["status"] = self._status(uav, wall)
                if p is not None:
                    landed = p.state == "done" and uav.flight_battery is not None
                    battery = uav.flight_battery if landed else p.battery
                    abandoned = (
                        [k for _, tasks, _ in uav.stops[uav.done_stops :] for k in tasks]
                        if p.mode == "return"
                        else []
                    )
                    entry.update(
                        {
                            "t": p.t,
                            "east": round(uav.enu[0], 2),
                            "north": round(uav.enu[1], 2),
                            "up": round(uav.enu[2], 2),
                            **motion(p.vel_enu),
                            "lat": p.lat,
                            "lon": p.lon,
                            "battery": round(battery if battery is not None else p.battery, 1),
                            "landed": landed,
                            "mode": p.mode,
                            "abandoned": abandoned,
                            "airborne": p.airborne,
                            "state": p.state,
                            "site": p.site,
                            "stop": p.stop,
                            "tasks": list(p.tasks),
                            "silent_s": round(wall - uav.heard_wall, 2),
                        }
                    )
                if trails:
                    entry["trail"] = [list(x) for x in uav.trail]
                robots.append(entry)
            counts = self._counts()
            return {
                "format": FORMAT,
                "version": VERSION,
                "mode": "live",
                "group": self.group_id,
                "t": self.t,
                "timeout_s": self.timeout_s,
                "counts": dict(counts),
                "hint": self._hint(counts),
                "robots": robots,
                "inspections": list(self._inspections),
                "reallocations": list(self.reallocations),
            }

    def events(self, stop: threading.Event) -> Iterator[tuple[str, dict[str, Any]]]:
        """Yield the server-sent events: a ``snapshot`` with trails, then ``update`` s until
        ``stop`` is set."""
        yield "snapshot", self.snapshot(trails=True)
        while not stop.wait(EVENT_PERIOD_S):
            yield "update", self.snapshot()


class LiveFeed:
    """A thread that reads every datagram of a transport into a `LiveState`."""

    def __init__(self, state: LiveState, transport: Transport, poll_s: float = 0.01) -> None:
        """Read ``transport`` every ``poll_s`` s once started."""
        self.state, self.transport, self.poll_s = state, transport, poll_s
        self._halt = threading.Event()
        self._thread = threading.Thread(target=self._run, name="supervise-feed", daemon=True)

    def start(self) -> LiveFeed:
        """Start reading; return self."""
        self._thread.start()
        return self

    def _run(self) -> None:
        while not self._halt.wait(self.poll_s):
            try:
                datagrams = self.transport.receive()
            except OSError as exc:  # a socket error is news, not the end of the page
                logger.warning("supervision: receive failed: %s", exc)
                continue
            for data in datagrams:
                self.state.receive(data)

    def stop(self) -> None:
        """Stop reading and close the transport."""
        self._halt.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5)
        self.transport.close()


class LiveSupervisor:
    """The live page of a fleet: the server, the mesh listener and the state between them."""

    def __init__(
        self,
        plan: MissionPlan,
        *,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_HTTP_PORT,
        transport: Transport | None = None,
        group: str = DEFAULT_GROUP,
        group_port: int = DEFAULT_PORT,
        iface: str = DEFAULT_IFACE,
        group_id: str | None = None,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        key: PacketKey | None = None,
        background: tuple[bytes, str] | None = None,
    ) -> None:
        """Join the mesh (``transport``, or the multicast group ``group:group_port`` on
        ``iface``) and bind the page's server to ``host:port``; ``key`` is the fleet's
        (`LiveState`: None believes no packet); ``background`` the mission's picture, its
        bytes and media type (`uavmrta.supervise.replay.find_background`), served from memory.

        Raises:
            OSError: the group cannot be joined or the port bound.
        """
        self.state = LiveState(plan, group_id=group_id, timeout_s=timeout_s, key=key)
        if transport is None:
            transport = MulticastTransport(group, group_port, iface=iface)
        try:
            self.server = SupervisionServer(
                {
                    "scene": scene_document(plan, background=background is not None),
                    "session": {"mode": "live"},
                },
                host=host,
                port=port,
                dynamic={"live": lambda: self.state.snapshot(trails=True)},
                streams={"events": self.state.events},
                files=background_files(background),
            )
        except OSError:
            transport.close()
            raise
        self.feed = LiveFeed(self.state, transport)

    @property
    def url(self) -> str:
        """Return the page's URL."""
        return self.server.url

    def start(self) -> LiveSupervisor:
        """Listen and serve in background threads; return self."""
        self.feed.start()
        self.server.start()
        return self

    def serve_forever(self) -> None:
        """Listen in a thread and serve in this one until interrupted."""
        self.feed.start()
        self.server.serve_forever()

    def stop(self) -> None:
        """Stop serving and listening; release the sockets."""
        self.server.stop()
        self.feed.stop()
