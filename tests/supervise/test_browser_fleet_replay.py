"""``supervise --replay`` of a ``fleet`` output folder, in headless Chromium: every UAV of the
run on one map and one clock, the one lost mid-flight replayed from its ``track.csv``, and the
tasks a ground station's return to launch abandoned, struck out and alerted.

The folder comes from a real fleet run (`run_fleet`, UAV processes over loopback multicast):
r1 is commanded home by a pymavlink station as soon as it reaches its level, r2 is killed at
t = 30 s. Every wait is on a condition, bounded by one deadline.
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from supervise_helpers import CHROMIUM, CHROMIUM_FLAGS, csp_violations, golden_plan, wait_until

from uavmrta.cli.fleet import mavlink_missions
from uavmrta.fleet.runner import FleetConfig, run_fleet
from uavmrta.fleet.transport import DEFAULT_GROUP, multicast_problem
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.supervise import find_plan, replay_document, scene_document
from uavmrta.supervise.server import SupervisionServer

DEADLINE_S = 400.0


def _free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _fleet_folder(folder: Path) -> dict[str, Any]:
    """Fly r1, r2 and r3 of the golden plan at 10x into ``folder``: r1 commanded home at its
    level, r2 killed at t = 30 s; return the fleet's summary."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    plan = golden_plan()
    plan_path = folder.parent / "plan-flown.json"
    plan.save(plan_path)
    port = _free_udp_port()
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
    config = FleetConfig(
        speed=10.0,
        port=_free_udp_port(),
        out_dir=str(folder),
        mavlink=f"udpout:127.0.0.1:{port}",
        mavlink_missions=mavlink_missions(str(plan_path), 0.0),
        robots=("r1", "r2", "r3"),
        crash_at_s={"r2": 30.0},
    )
    result: dict[str, Any] = {}
    flight = threading.Thread(target=lambda: result.update(run_fleet(plan, config)), daemon=True)
    flight.start()
    deadline = time.monotonic() + DEADLINE_S
    acked = False
    try:
        while flight.is_alive():
            assert time.monotonic() < deadline, "the fleet did not end"
            msg = gcs.recv_match(blocking=True, timeout=0.5)
            if msg is None or msg.get_srcSystem() != 1:
                continue
            kind = msg.get_type()
            if (
                kind == "COMMAND_ACK"
                and msg.command == mavutil.mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
            ):
                acked = msg.result == mavutil.mavlink.MAV_RESULT_ACCEPTED
            elif kind == "GLOBAL_POSITION_INT" and not acked and msg.relative_alt > 20_000:
                gcs.mav.command_long_send(
                    1, 1, mavutil.mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0, 0
                )
    finally:
        flight.join(DEADLINE_S)
        gcs.close()
    assert acked
    return result


def test_a_fleet_folder_replays_as_one_fleet(tmp_path: Path) -> None:
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api")
    problem = multicast_problem(DEFAULT_GROUP, _free_udp_port())
    if problem is not None:
        pytest.skip(f"UDP multicast on 127.0.0.1 unavailable: {problem}")
    folder = tmp_path / "fleet-out"
    summary = _fleet_folder(folder)
    assert summary["lost"] == ["r2"] and summary["abandoned"]
    abandoned = sorted(a["task"] for a in summary["abandoned"])
    # the folder holds its plan: nothing else is needed
    plan = MissionPlan.load(find_plan(folder))
    replay = replay_document(folder)
    assert [r["id"] for r in replay["robots"]] == ["r1", "r2", "r3"]
    statuses = {r["id"]: r["status"] for r in replay["robots"]}
    assert statuses == {"r1": "mission complete", "r2": "lost", "r3": "mission complete"}
    lost = next(r for r in replay["robots"] if r["id"] == "r2")
    assert 25.0 < lost["t"][-1] <= 31.0  # its track.csv, up to its death
    assert sorted(a["task"] for a in replay["abandoned"]) == abandoned
    done = {d["task"] for d in replay["inspections"]}
    assert len(done) == summary["tasks_performed"]
    scene = scene_document(plan)
    documents = {"scene": scene, "replay": replay, "session": {"mode": "replay"}}
    server = SupervisionServer(documents, port=0).start()
    try:
        with sync_api.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
            try:
                page = browser.new_page(viewport={"width": 1280, "height": 800})
                errors: list[str] = []
                page.on("pageerror", lambda e: errors.append(str(e)))
                blocked = csp_violations(page)
                page.goto(server.url)
                wait_until(page, "window.uavmrta && window.uavmrta.ready", 30.0)
                rows = page.eval_on_selector_all(
                    "#uav-table tbody tr", "rs => rs.map(r => r.dataset.robot)"
                )
                assert rows == ["r1", "r2", "r3"]
                page.fill("#seek", "1000")
                page.dispatch_event("#seek", "input")
                shown = page.eval_on_selector_all(
                    "#task-list li.abandoned", "ls => ls.map(l => Number(l.dataset.task))"
                )
                assert sorted(shown) == abandoned
                assert page.locator("#task-list li.done").count() == len(done)
                text = page.locator('#alerts li[data-kind="return"]').text_content()
                assert text.startswith("T+") and "r1 returning to launch (commanded)" in text
                assert page.locator('#alerts li[data-kind="lost"]').count() == 1
                row_status = page.text_content('tr[data-robot="r2"] td.status')
                assert row_status == "lost (lost)"
                page.screenshot(path=str(tmp_path / "fleet-replay.png"))
                assert not errors and not blocked, (errors, blocked)
            finally:
                browser.close()
    finally:
        server.stop()
