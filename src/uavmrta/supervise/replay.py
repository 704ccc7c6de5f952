"""What the supervision page draws: the mission scene of a plan, and a simulation to replay.

Both are plain JSON documents (format ``uavmrta-supervise``, version 1) the page fetches:

- the **scene** (`scene_document`): the grid (size, cell size, blocked cells as text rows, north
  row first), the measurement types with their colours, every site (id, centre in ENU metres and
  WGS-84, radius, measurements, depot), the circular obstacles, and per robot its planned stops;
- the **replay** (`replay_document`): per robot that flew, its track from ``timeseries.csv``
  (time s, east m, north m, reported battery %) and final status from ``summary.json``; every
  task with the robot that did it and when (``inspections.csv``), null if it was not done.

Frames: ENU metres from the grid's south-west corner, as the simulator logs them; latitude and
longitude through the one geodesy module.
"""

from __future__ import annotations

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
    robots = [
        {
            "id": robot.id,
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


def _rounded(values: Any, decimals: int) -> list[float]:
    return [round(float(v), decimals) for v in values]
