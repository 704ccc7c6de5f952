"""The mission a UAV's MAVLink vehicle hands a ground station, and where in it the UAV is.

The items are the export's (`uavmrta.export.source.mission_items`, the ones the QGroundControl
``.plan`` holds), made by the command that starts the fleet, which sits above both the export and
the fleet, and handed down as `WireMission`: the fleet cannot import the export (layering), and
builds no item list of its own. `MissionProgress` reads the item list against the UAV's route to
say which item it flies, for MISSION_CURRENT.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol

from uavmrta.sim.route import RobotRoute

#: MAVLink commands (common.xml) `MissionProgress` recognises in the export's items.
MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_TURNS = 18
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_TAKEOFF = 22


class ExportItem(Protocol):
    """What the fleet reads of an export mission item (`uavmrta.export.source.MissionItem`)."""

    @property
    def command(self) -> int: ...
    @property
    def frame(self) -> int: ...
    @property
    def params(self) -> tuple[float, float, float, float]: ...
    @property
    def lat_deg(self) -> float: ...
    @property
    def lon_deg(self) -> float: ...
    @property
    def alt_m(self) -> float: ...
    @property
    def site(self) -> int | None: ...


@dataclass(frozen=True)
class WireItem:
    """One MISSION_ITEM_INT as sent: x, y in degE7, z in m (relative to home in frame 3)."""

    command: int
    frame: int
    params: tuple[float, float, float, float]
    x: int
    y: int
    z: float
    site: int | None = None


@dataclass(frozen=True)
class WireMission:
    """A UAV's exported mission, ready for the MAVLink mission protocol (picklable).

    Attributes:
        items: the `.plan`'s items in order (seq 0 is the first, the take-off: no home item).
        home: the UAV's home, the `.plan`'s ``plannedHomePosition``: lat_deg, lon_deg, m above
            mean sea level.
        geoid_separation_m: N, the geoid's height above the ellipsoid (height AMSL = ellipsoidal
            height - N), the export's.
    """

    items: tuple[WireItem, ...]
    home: tuple[float, float, float]
    geoid_separation_m: float = 0.0

    @classmethod
    def from_export(
        cls,
        items: Iterable[ExportItem],
        home: tuple[float, float, float],
        geoid_separation_m: float = 0.0,
    ) -> WireMission:
        """Return the mission of the export's items of one UAV, its AMSL home and N."""
        wire = tuple(
            WireItem(
                int(i.command),
                int(i.frame),
                tuple(float(p) for p in i.params),  # type: ignore[arg-type]
                round(i.lat_deg * 1e7),
                round(i.lon_deg * 1e7),
                float(i.alt_m),
                i.site,
            )
            for i in items
        )
        return cls(wire, (float(home[0]), float(home[1]), float(home[2])), geoid_separation_m)


class MissionProgress:
    """Which exported item a UAV flies, from its leg, mission state and waypoint.

    The export lays out a route as: take-off, then per leg the leg's inner waypoints (site None)
    and, for a leg to a site, that site's inspection items (site set; among them the loiter, or
    the contour's waypoints), with DO items of no site between; last the return to launch. Read
    in that order, the item list gives each leg's waypoint items and its inspection item.
    """

    def __init__(self, items: Sequence[WireItem], route: RobotRoute) -> None:
        """Index ``items`` (the UAV's `WireMission.items`) against its ``route``."""
        n = len(items)
        self.count = n
        self.takeoff = next((k for k, i in enumerate(items) if i.command == MAV_CMD_NAV_TAKEOFF), 0)
        self.home = next(
            (k for k in range(n - 1, -1, -1) if items[k].command == MAV_CMD_NAV_RETURN_TO_LAUNCH),
            max(0, n - 1),
        )
        self.legs: list[tuple[list[int], int]] = []  # per leg: waypoint seqs, its end's seq
        pos = self.takeoff + 1
        for leg in route.legs:
            inner = max(0, leg.waypoints.shape[0] - 2)
            seqs: list[int] = []
            while pos < n and len(seqs) < inner:
                if items[pos].command == MAV_CMD_NAV_WAYPOINT and items[pos].site is None:
                    seqs.append(pos)
                pos += 1
            end = self.home
            if leg.target != 0:
                while pos < n and items[pos].site != leg.target:
                    pos += 1
                nav = [
                    k
                    for k in range(pos, n)
                    if items[k].site == leg.target
                    and items[k].command in (MAV_CMD_NAV_LOITER_TURNS, MAV_CMD_NAV_WAYPOINT)
                ]
                end = nav[0] if nav else min(pos, self.home)
                while pos < n and items[pos].site == leg.target:
                    pos += 1
            self.legs.append((seqs, end))

    def current(self, state: str, leg: int, waypoint: int) -> int:
        """Return the seq of the item flown in mission state ``state`` (words of
        `FlightCore.mission_state`) on leg ``leg``, heading for its waypoint ``waypoint``."""
        if state == "takeoff":
            return self.takeoff
        if state in ("land", "done") or not 0 <= leg < len(self.legs):
            return self.home
        seqs, end = self.legs[leg]
        if state in ("transit", "wait") and waypoint == 0:
            # Back over the leg's first point (a re-shortcut that saw no later waypoint): the
            # item that left the UAV there, the previous stop's or the take-off.
            return self.legs[leg - 1][1] if leg > 0 else self.takeoff
        if state in ("transit", "wait") and 1 <= waypoint <= len(seqs):
            return seqs[waypoint - 1]
        return end
