"""MAVProxy, a real ground station, downloads a UAV's mission and parameters from its MAVLink
vehicle (issue 17's client check).

MAVProxy runs headless (``--non-interactive``) in its own process with ``wp list`` and ``param
fetch`` as start-up commands, which save the mission (``way.txt``, QGC WPL 110) and parameters
(``mav.parm``) into its folder. The vehicle listens (``udpin`` on 127.0.0.1) before MAVProxy
starts, so that nothing MAVProxy sends first is lost, and is ticked here on the wall clock: a
real client runs in real time. The deadline is generous (a loaded host only makes it slower).
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
from fleet_support import KEY, free_udp_port
from fleet_support import minmax_plan as solved_minmax_plan

from uavmrta.cli.fleet import mavlink_missions
from uavmrta.export.qgc import qgc_plan
from uavmrta.export.source import load_export_source
from uavmrta.fleet.mavlink import PARAMETERS
from uavmrta.fleet.transport import LocalBus
from uavmrta.fleet.vehicle import Vehicle, VehicleConfig

pytest.importorskip("MAVProxy", reason="MAVProxy is not installed (pip install mavproxy)")

DEADLINE_S = 120.0


def test_mavproxy_downloads_the_mission_and_parameters(tmp_path: Path) -> None:
    plan_path = tmp_path / "minmax.json"
    solved_minmax_plan().save(plan_path)
    port = free_udp_port()
    config = VehicleConfig(
        plan=solved_minmax_plan(),
        robot_id="r1",
        group_id="g",
        key=KEY,
        out_dir=str(tmp_path / "out"),
        mavlink=f"udpin:127.0.0.1:{port}",
        mavlink_mission=mavlink_missions(str(plan_path), 0.0)["r1"],
    )
    vehicle = Vehicle(config, LocalBus().endpoint(), clock=lambda: 1e9)
    state = tmp_path / "mavproxy"
    state.mkdir()
    log = (tmp_path / "mavproxy.log").open("w")
    proc = subprocess.Popen(
        [
            sys.executable, "-m", "MAVProxy.mavproxy", f"--master=udpout:127.0.0.1:{port}",
            "--non-interactive", "--default-modules=wp,param", f"--state-basedir={state}",
            "--target-system=1", "--target-component=1", "--cmd=wp list; param fetch",
        ],
        stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, cwd=state,
    )  # fmt: skip
    way, parm = state / "way.txt", state / "mav.parm"
    try:
        end = time.monotonic() + DEADLINE_S
        while time.monotonic() < end and vehicle.flying and proc.poll() is None:
            vehicle.tick(time.monotonic())
            if (
                way.exists()
                and parm.exists()
                and len(parm.read_text().splitlines()) >= len(PARAMETERS)
            ):
                break
            time.sleep(vehicle.config.dt)
    finally:
        vehicle.finish()
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()
    output = (tmp_path / "mavproxy.log").read_text()
    assert way.exists(), f"MAVProxy saved no mission:\n{output[-3000:]}"
    source = load_export_source(plan_path, separation="none")
    route = next(r for r in source.routes if r.robot_id == "r1")
    items = qgc_plan(source, route)["mission"]["items"]
    lines = way.read_text().splitlines()
    assert lines[0] == "QGC WPL 110"
    rows = [line.split("\t") for line in lines[1:]]
    assert len(rows) == len(items)  # no home item: seq 0 is the take-off
    for row, item in zip(rows, items, strict=True):
        *_, lat, lon, alt = item["params"]
        assert (int(row[3]), int(row[2])) == (item["command"], item["frame"])
        assert float(row[8]) == pytest.approx(lat, abs=1e-6)
        assert float(row[9]) == pytest.approx(lon, abs=1e-6)
        assert float(row[10]) == pytest.approx(alt, abs=1e-3)
    params = dict(line.split() for line in parm.read_text().splitlines() if line.strip())
    assert sorted(params) == sorted(p[0] for p in PARAMETERS)
    assert float(params["SYSID_THISMAV"]) == 1.0
