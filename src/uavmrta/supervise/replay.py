"""What the supervision page draws: the mission scene of a plan, and a simulation to replay.

Both are plain JSON documents (format ``uavmrta-supervise``, version 1) the page fetches:

- the **scene** (`scene_document`): the grid (size, cell size, blocked cells as text rows, north
  row first), the measurement types with their colours, every site (id, centre in ENU metres and
  WGS-84, radius, measurements, depot), the circular obstacles, and per robot its planned stops
  and battery reserve (% of capacity: its airframe's `battery_reserve_fraction`);
- the **replay** (`replay_document`): per robot that flew, its track from ``timeseries.csv``
  (time s, east m, north m, reported battery %, and height m, ground speed m/s, heading
  degrees from north when the logs hold them) and final status from ``summary.json``; every
  task with the robot that did it and when (``inspections.csv``), null if it was not done.

Frames: ENU metres from the grid's south-west corner, as the simulator logs them; latitude and
longitude through the one geodesy module.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

from uavmrta.mission.geo import GeoOrigin, enu_to_geodetic
from uavmrta.planning.mission_plan import FORMAT as PLAN_FORMAT
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.sim.flight_logs import LogError, read_flight_logs

FORMAT = "uavmrta-supervise"
VERSION = 1


def find_plan(folder: str | Path) -> Path:
    """Return the one plan file inside a simulation output folder; `LogError` if not one."""
    import json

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


def scene_document(plan: MissionPlan) -> dict[str, Any]:
    """Return the scene of a mission plan: grid, measurements, sites, obstacles, robots."""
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
    }


def replay_document(folder: str | Path) -> dict[str, Any]:
    """Return a simulation output folder as tracks, statuses and task completions."""
    logs = read_flight_logs(folder)
    motions = _motions(Path(folder) / "timeseries.csv")
    robots = []
    for robot in logs.robots:
        series = logs.timeseries.get(robot)
        if series is None:
            continue
        robots.append(
            {
                "id": robot,
                "status": logs.summary["robots"][robot].get("status"),
                "t": _rounded(series["t_s"], 3),
                "east": _rounded(series["east_m"], 2),
                "north": _rounded(series["north_m"], 2),
                "battery": _rounded(series["reported_battery_percent"], 1),
                **motions.get(robot, {}),
            }
        )
    done = [
        {
            "task": int(row["task"]),
            "site": row["site"],
            "measurement": row["measurement"],
            "robot": row["robot"],
            "t": row["t_s"],
        }
        for row in logs.inspections
        if str(row.get("task", "")).isdigit()
    ]
    duration = max((r["t"][-1] for r in robots if r["t"]), default=0.0)
    return {
        "format": FORMAT,
        "version": VERSION,
        "duration_s": float(logs.summary.get("simulated_time_s", duration)),
        "robots": robots,
        "inspections": sorted(done, key=lambda d: d["t"]),
    }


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
