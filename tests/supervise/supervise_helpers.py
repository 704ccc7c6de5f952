"""Helpers of the supervision tests: a replay folder of the bundled example's MinMax plan.

Not a conftest.py: other test folders import the root conftest by the name ``conftest``.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path
from typing import Any

from uavmrta.fleet.auth import PacketKey
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.sim.simulator import simulate

GOLDEN_PLAN = Path(__file__).parents[1] / "export" / "golden" / "laugui-minmax.plan.json"
#: Debian's chromium, which Playwright drives by its path (it downloads no browser here).
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
#: The key of the fleet the live tests play.
KEY = PacketKey(b"the live tests' fleet key (32+ B)")
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"]


def replay_folder(folder: Path) -> Path:
    """Fly the golden MinMax plan into ``folder`` (its outputs and a copy of the plan)."""
    simulate(golden_plan(), seed=0).save(folder)
    shutil.copy(GOLDEN_PLAN, folder / "plan.json")
    return folder


def golden_plan() -> MissionPlan:
    """Return the golden MinMax plan of the bundled example."""
    return MissionPlan.load(GOLDEN_PLAN)


def telemetry(
    uav: str,
    seq: int,
    t: float,
    *,
    east: float = 130.0,
    north: float = 100.0,
    state: str = "transit",
    stop: int = 0,
    group: str = "run-1",
    battery: float = 90.0,
    site: str | None = "a7",
    tasks: tuple[int, ...] = (),
    key: PacketKey = KEY,
    wall: float | None = None,
    mode: str = "mission",
    airborne: bool | None = None,
) -> bytes:
    """Return one encoded telemetry packet of ``uav`` at ENU (east, north, 30 m) of the mission,
    tagged with ``key``, sent at Unix time ``wall`` (None: now)."""
    from uavmrta.fleet.packet import TelemetryPacket
    from uavmrta.mission.geo import GeoOrigin, enu_to_geodetic

    georef = json.loads(GOLDEN_PLAN.read_text())["mission"]["map"]["georef"]
    origin = GeoOrigin(georef["latitude"], georef["longitude"], georef.get("altitude", 0.0))
    lat, lon, alt = (float(x) for x in enu_to_geodetic(east, north, 30.0, origin))
    return TelemetryPacket(
        group=group,
        uav=uav,
        index=int(uav[1:]) - 1,
        seq=seq,
        t=t,
        wall=time.time() if wall is None else wall,
        lat=lat,
        lon=lon,
        alt=alt,
        vel_enu=(1.0, 0.0, 0.0),
        battery=battery,
        airborne=state not in ("takeoff", "done") if airborne is None else airborne,
        state=state,
        site=site if state not in ("land", "done") else None,
        stop=stop,
        tasks=tasks,
        mode=mode,
    ).encode(key)


def wait_until(page: Any, expression: str, timeout_s: float, arg: Any = None) -> None:
    """Poll a page until ``expression`` (a function of ``arg`` when given) is true.

    Playwright's ``wait_for_function`` evaluates with ``eval`` inside the page, which the page's
    Content-Security-Policy forbids; ``page.evaluate`` runs through DevTools, which it allows.
    """
    deadline = time.monotonic() + timeout_s
    while not page.evaluate(expression, arg):
        if time.monotonic() > deadline:
            raise TimeoutError(f"the page never got to {expression!r} in {timeout_s:g} s")
        time.sleep(0.05)


def csp_violations(page: Any) -> list[str]:
    """Return a list that collects the page's Content-Security-Policy violations (console)."""
    found: list[str] = []
    page.on(
        "console",
        lambda m: "Content Security Policy" in m.text and found.append(m.text),
    )
    return found


def png_bytes(width: int = 64, height: int = 48) -> bytes:
    """Return a small PNG picture (a gradient: a background the tests draw)."""
    import io

    import numpy as np
    from PIL import Image

    pixels = np.zeros((height, width, 3), dtype=np.uint8)
    pixels[..., 0] = np.linspace(0, 255, width, dtype=np.uint8)[None, :]
    pixels[..., 1] = 120
    buffer = io.BytesIO()
    Image.fromarray(pixels).save(buffer, format="PNG")
    return buffer.getvalue()


#: A small mission (8 x 6 cells of 10 m, two sites, one UAV) that plans and flies in seconds,
#: with a ``background`` block naming ``site.png`` beside it.
TINY_MISSION = """\
version: 1
name: tiny
objective: minsum
map:
  cell_size: 10.0
  size: [8, 6]
  georef: {latitude: 49.5, longitude: 0.1, altitude: 0.0, flight_altitude: 20.0}
measurements:
  - {id: m1, name: Gas, color: "#e41a1c"}
sites:
  - {id: d, cell: [1, 1], depot: true}
  - {id: a, cell: [5, 2], measurements: [m1]}
  - {id: b, cell: [3, 4], measurements: [m1]}
robots:
  - {id: r1, sensors: [m1], speed: 5.0}
"""


def tiny_mission(folder: Path, background: str | None = "site.png", bounds: Any = None) -> Path:
    """Write the tiny mission into ``folder`` (with ``site.png`` and a ``background`` block
    naming ``background``, unless None) and return its path."""
    text = TINY_MISSION
    if background is not None:
        (folder / "site.png").write_bytes(png_bytes())
        corners = bounds or [[49.4999, 0.0999], [49.5006, 0.1012]]
        text += f"background:\n  image: {background}\n  bounds: {json.dumps(corners)}\n"
    path = folder / "mission.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def tiny_replay(folder: Path) -> tuple[Path, MissionPlan]:
    """Plan the tiny mission of ``folder`` (brute force), fly it into ``folder / 'flight'``
    with a copy of the plan; return the replay folder and the plan."""
    from uavmrta.mission import load_mission
    from uavmrta.planning.planner import plan_mission

    plan = plan_mission(load_mission(tiny_mission(folder)), solver="brute-force", seed=0)
    flight = folder / "flight"
    flight.mkdir()
    simulate(plan, seed=0).save(flight)
    plan.save(flight / "plan.json")
    return flight, plan
