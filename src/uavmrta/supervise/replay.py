"""What the supervision page draws: the mission scene of a plan, and a simulation to replay.

Both are plain JSON documents (format ``uavmrta-supervise``, version 1) the page fetches:

- the **scene** (`scene_document`): the grid (size, cell size, blocked cells as text rows, north
  row first), the measurement types with their colours, every site (id, centre in ENU metres and
  WGS-84, radius, measurements, depot), the circular obstacles, and per robot its planned stops
  and battery reserve (% of capacity: its airframe's `battery_reserve_fraction`); and the
  mission's background picture's corners in ENU metres, when it has one (`background_corners`);
- the **replay** (`replay_document`): per robot that flew, its track from ``timeseries.csv``
  (time s, east m, north m, reported battery %, and height m, ground speed m/s, heading
  degrees from north when the logs hold them) and final status from ``summary.json``; every
  task with the robot that did it and when (``inspections.csv``), null if it was not done.
  A ``fleet`` output folder replays as one flight: each UAV's own logs (its ``track.csv`` if
  it was lost before writing them), the fleet's statuses, and the tasks a commanded return to
  launch abandoned.

The battery after landing: the reported percentage is the flight controller's, read from the
pack voltage (`uavmrta.sim.battery.VoltageMonitor`). Once the motors stop the load goes and the
cells' polarisation relaxes (tau 20 s), so the reading climbs back several percent with no
charge added. The replay holds each UAV's last reading from before its landing (``landed_t``,
when its run ended "mission complete") and the page labels it "at landing"; the true charge
is in the logs.

Frames: ENU metres from the grid's south-west corner, as the simulator logs them; latitude and
longitude through the one geodesy module.
"""

from __future__ import annotations

import csv
import json
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np

from uavmrta.mission.geo import GeoOrigin, enu_to_geodetic, geodetic_to_enu
from uavmrta.mission.load import read_background_image
from uavmrta.mission.model import Mission
from uavmrta.planning.mission_plan import FORMAT as PLAN_FORMAT
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.sim.flight_logs import LOG_FILES, LogError, read_flight_logs
from uavmrta.supervise.server import Resource

logger = logging.getLogger(__name__)

FORMAT = "uavmrta-supervise"
VERSION = 1
#: The ``format`` of a fleet run's ``summary.json`` (`uavmrta.fleet.runner.FLEET_SUMMARY_FORMAT`).
FLEET_SUMMARY_FORMAT = "uavmrta.fleet-summary"
#: Where the page fetches the background picture.
BACKGROUND_ROUTE = "background"
COMPLETE = "mission complete"


def find_plan(folder: str | Path) -> Path:
    """Return the one plan file inside a simulation output folder; `LogError` if not one."""
    found = []
    for candidate in sorted(Path(folder).glob("*.json")):
        try:
            head = json.loads(candidate.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            continue
        if isinstance(head, dict) and head.get("format") == PLAN_FORMAT:
            found.append(candidate)
    if len(found) != 1:
        what = "no plan file" if not found else f"{len(found)} plan files"
        raise LogError(f"holds {what}: give the plan with --plan", location=str(folder))
    return found[0]


def background_corners(mission: Mission) -> dict[str, float] | None:
    """Return the mission's background picture's edges in ENU metres of the map (``west``,
    ``south``, ``east``, ``north``) and where the page fetches it; None without one."""
    block = mission.document.get("background")
    if not isinstance(block, dict):
        return None
    (south, west), (north, east) = block["bounds"]
    georef = mission.georef
    origin = GeoOrigin(georef.latitude, georef.longitude, georef.altitude)
    e, n, _ = geodetic_to_enu(
        np.array([south, north]), np.array([west, east]), georef.altitude, origin
    )
    return {
        "west": round(float(e[0]), 3),
        "south": round(float(n[0]), 3),
        "east": round(float(e[1]), 3),
        "north": round(float(n[1]), 3),
    }


def find_background(plan: MissionPlan, *folders: str | Path | None) -> tuple[bytes, str] | None:
    """Return the bytes and media type of the plan's mission's background picture, or None
    when it names none, or when no folder holds it (logged).

    The picture is read from the folder of the mission file the plan was made from (the plan's
    ``mission_source``), else from each of ``folders`` in turn (the plan's own folder, say), and
    checked there as loading a mission checks it (`read_background_image`: inside the folder,
    bounded, a PNG or a JPEG).
    """
    mission = plan.mission
    block = mission.document.get("background") if mission is not None else None
    if not isinstance(block, dict):
        return None
    where = [Path(plan.mission_source).parent] if plan.mission_source else []
    where += [Path(f) for f in folders if f is not None]
    problems = []
    for folder in dict.fromkeys(where):
        try:
            return read_background_image(folder, str(block["image"]))
        except ValueError as exc:
            problems.append(str(exc))
    logger.warning("no background picture: %s", "; ".join(problems) or "no folder to look in")
    return None


def background_files(background: tuple[bytes, str] | None) -> dict[str, Resource]:
    """Return the server's ``files`` route of a background picture (none without one)."""
    if background is None:
        return {}
    return {BACKGROUND_ROUTE: Resource(background[0], background[1])}


def scene_document(plan: MissionPlan, background: bool = False) -> dict[str, Any]:
    """Return the scene of a mission plan: grid, measurements, sites, obstacles, robots, and
    with ``background`` (its picture is served) where the background picture goes."""
    mission = plan.require_mission("supervised")
    grid = mission.grid
    origin = GeoOrigin(mission.georef.latitude, mission.georef.longitude, mission.georef.altitude)
    centres = [grid.centre_m(site.cell) for site in mission.sites]
    lat, lon, _ = enu_to_geodetic([c[0] for c in centres], [c[1] for c in centres], 0.0, origin)
    sites = [
        {
            "id": site.id,
            "index": n,
            "east": centres[n][0],
            "north": centres[n][1],
            "lat": float(lat[n]),
            "lon": float(lon[n]),
            "radius": site.radius,
            "measurements": list(site.measurements),
            "depot": site.is_depot,
        }
        for n, site in enumerate(mission.sites)
    ]
    reserve = {r.id: 100.0 * r.airframe.battery_reserve_fraction for r in mission.robots}
    robots = [
        {
            "id": robot.id,
            "reserve_percent": reserve.get(robot.id),
            "stops": [
                {"site": s.site_id, "tasks": list(s.tasks), "measurements": list(s.measurements)}
                for s in robot.stops
            ],
        }
        for robot in plan.robots
    ]
    return {
        "format": FORMAT,
        "version": VERSION,
        "name": mission.name,
        "objective": plan.objective,
        "grid": {
            "nx": grid.nx,
            "ny": grid.ny,
            "cell_size": grid.cell_size,
            "rows": grid.rows_text(grid.blocked).splitlines(),
        },
        "measurements": [
            {"id": m.id, "name": m.name, "color": m.color} for m in mission.measurements
        ],
        "sites": sites,
        "obstacles": [
            {"east": c.east, "north": c.north, "radius": c.radius} for c in mission.obstacle_circles
        ],
        "tasks": [
            {"index": t, "site": mission.sites[task.site].id, "measurement": task.measurement}
            for t, task in enumerate(mission.tasks)
        ],
        "robots": robots,
        "background": (
            {"url": f"/api/{BACKGROUND_ROUTE}", **corners}
            if background and (corners := background_corners(mission)) is not None
            else None
        ),
    }


def replay_document(folder: str | Path) -> dict[str, Any]:
    """Return a simulation or fleet output folder as tracks, statuses and task completions."""
    summary = _summary_of(Path(folder))
    if summary.get("format") == FLEET_SUMMARY_FORMAT:
        return _fleet_replay(Path(folder), summary)
    logs = read_flight_logs(folder)
    robots = _robot_tracks(logs, _motions(Path(folder) / "timeseries.csv"))
    duration = max((r["t"][-1] for r in robots if r["t"]), default=0.0)
    return {
        "format": FORMAT,
        "version": VERSION,
        "duration_s": float(logs.summary.get("simulated_time_s", duration)),
        "robots": robots,
        "inspections": _inspections(logs.inspections),
        "abandoned": [],
    }


def _summary_of(folder: Path) -> dict[str, Any]:
    # The folder's summary.json, or {} (read_flight_logs then says what is missing).
    try:
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return {}
    return summary if isinstance(summary, dict) else {}


def _robot_tracks(logs: Any, motions: dict[str, dict[str, list[float]]]) -> list[dict[str, Any]]:
    """Return each robot's track of one simulation's logs, its battery held after landing."""
    robots = []
    for robot in logs.robots:
        series = logs.timeseries.get(robot)
        if series is None:
            continue
        entry = logs.summary["robots"][robot]
        status = entry.get("status")
        landed_t = float(entry["flight_time_s"]) if status == COMPLETE else None
        robots.append(
            {
                "id": robot,
                "status": status,
                "t": _rounded(series["t_s"], 3),
                "east": _rounded(series["east_m"], 2),
                "north": _rounded(series["north_m"], 2),
                "battery": _held_after(series["t_s"], series["reported_battery_percent"], landed_t),
                "landed_t": landed_t,
                **motions.get(robot, {}),
            }
        )
    return robots


def _held_after(t: Any, battery: Any, landed_t: float | None) -> list[float]:
    """Return the reported battery, % (0.1), held from ``landed_t`` s on at its last reading
    before it (the voltage-based reading recovers at rest: see the module's docstring)."""
    values = np.asarray(battery, dtype=float).copy()
    if landed_t is not None and len(values):
        times = np.asarray(t, dtype=float)
        last = max(0, int(np.searchsorted(times, landed_t, side="right")) - 1)
        values[last:] = values[last]
    return _rounded(values, 1)


def _inspections(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    done = [
        {
            "task": int(row["task"]),
            "site": row["site"],
            "measurement": row["measurement"],
            "robot": row["robot"],
            "t": row["t_s"],
        }
        for row in rows
        if str(row.get("task", "")).isdigit()
    ]
    return sorted(done, key=lambda d: d["t"])


def _fleet_replay(folder: Path, summary: dict[str, Any]) -> dict[str, Any]:
    """Return a fleet output folder as one replay: each UAV's logs (or, for one lost before
    it wrote them, its ``track.csv``) with the fleet summary's statuses."""
    entries = summary.get("robots")
    if not isinstance(entries, dict) or not entries:
        raise LogError("fleet summary has no 'robots' table", location=str(folder / "summary.json"))
    robots: list[dict[str, Any]] = []
    inspections: list[dict[str, Any]] = []
    for robot, entry in entries.items():
        sub = folder / str(robot)
        if sub.name != str(robot) or not sub.is_dir():  # a robot id is a plain name
            raise LogError(f"no folder of UAV {robot!r}", location=str(folder))
        status = entry.get("status") if isinstance(entry, dict) else None
        if all((sub / name).is_file() for name in LOG_FILES):
            logs = read_flight_logs(sub)
            track = next(
                (
                    r
                    for r in _robot_tracks(logs, _motions(sub / "timeseries.csv"))
                    if r["id"] == robot
                ),
                None,
            )
            inspections += _inspections(logs.inspections)
        else:
            track = _track_csv(sub / "track.csv", robot)
        if track is not None:
            track["status"] = status
            robots.append(track)
    abandoned = [
        {"task": int(a["task"]), "robot": str(a["robot"]), "t": float(a["t_s"]),
         "reason": str(a.get("reason", ""))}
        for a in summary.get("abandoned", [])
        if isinstance(a, dict) and str(a.get("task", "")).isdigit()
    ]  # fmt: skip
    duration = max((r["t"][-1] for r in robots if r["t"]), default=0.0)
    return {
        "format": FORMAT,
        "version": VERSION,
        "duration_s": duration,
        "robots": robots,
        "inspections": sorted(inspections, key=lambda d: d["t"]),
        "abandoned": abandoned,
    }


def _track_csv(path: Path, robot: str) -> dict[str, Any] | None:
    """Return a lost UAV's track from its fleet ``track.csv`` (None if it has none)."""
    t, east, north, battery, height = [], [], [], [], []
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            for row in csv.DictReader(fh):
                t.append(round(float(row["t_s"]), 3))
                east.append(round(float(row["east_m"]), 2))
                north.append(round(float(row["north_m"]), 2))
                height.append(round(float(row["up_m"]), 1))
                battery.append(round(float(row["battery_percent"]), 1))
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError, csv.Error) as exc:
        raise LogError(f"malformed track: {exc}", location=str(path)) from None
    if not t:
        return None
    return {"id": robot, "t": t, "east": east, "north": north, "battery": battery,
            "height": height, "landed_t": None}  # fmt: skip


def _motions(path: Path) -> dict[str, dict[str, list[float]]]:
    """Return per robot its height above the ground (m), ground speed (m/s) and heading
    (degrees clockwise from north) of ``timeseries.csv``; none for logs without those columns.

    `read_flight_logs` reads only what the report needs; these columns are the page's alone.
    """
    columns = {"height_m": "height", "speed_m_s": "speed", "yaw_rad": "heading"}
    found: dict[str, dict[str, list[float]]] = {}
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            for row in csv.DictReader(fh):
                if any(row.get(c) in (None, "") for c in columns):
                    return {}
                mine = found.setdefault(row["robot"], {name: [] for name in columns.values()})
                mine["height"].append(round(float(row["height_m"]), 1))
                mine["speed"].append(round(float(row["speed_m_s"]), 2))
                compass = (90.0 - math.degrees(float(row["yaw_rad"]))) % 360.0
                mine["heading"].append(round(compass, 1))
    except (OSError, UnicodeDecodeError, ValueError, csv.Error):
        return {}  # read_flight_logs has read this file: a column it does not need is bad
    return found


def _rounded(values: Any, decimals: int) -> list[float]:
    return [round(float(v), decimals) for v in values]
