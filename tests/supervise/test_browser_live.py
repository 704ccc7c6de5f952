"""The live page in headless Chromium while a real four-UAV fleet flies the bundled MinMax plan
at 30x (`uavmrta fleet`, which starts the page): every site and obstacle is drawn, the UAV
markers move as telemetry arrives, tasks turn done. A screenshot stays in the tmp folder.

Skipped when Chromium, Playwright or loopback multicast is missing (``.ci/run`` installs the
first two).
"""

from __future__ import annotations

import json
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest
from supervise_helpers import CHROMIUM, CHROMIUM_FLAGS, csp_violations, golden_plan, wait_until

from uavmrta.fleet.transport import DEFAULT_GROUP, multicast_problem
from uavmrta.planning.mission_plan import MissionPlan, mission_digest

#: A circular obstacle over cells the map already blocks (west of the site), so that the
#: plan's costs stay those of the mission and the page has a circle to draw.
OBSTACLE = {"circle": [15.0, 95.0], "radius": 10.0}


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _markers(page) -> list[tuple[str | None, str | None]]:
    return page.eval_on_selector_all(
        "circle.uav", "cs => cs.map(c => [c.getAttribute('cx'), c.getAttribute('cy')])"
    )


def test_the_live_page_follows_a_flying_fleet(tmp_path):
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api")
    group_port = _free_udp_port()
    problem = multicast_problem(DEFAULT_GROUP, group_port)
    if problem is not None:
        pytest.skip(f"UDP multicast on 127.0.0.1 unavailable: {problem}")
    plan = golden_plan().to_document()
    plan["mission"]["obstacles"] = [OBSTACLE]
    plan["mission_digest"] = mission_digest(plan["mission"])  # edited on purpose
    plan_path = tmp_path / "plan.json"
    plan_path.write_text(json.dumps(plan))
    code = "from uavmrta.cli import main; main()"
    args = [sys.executable, "-c", code, "fleet", str(plan_path), "--speed", "30"]
    args += ["--port", str(group_port), "--supervise-port", "0", "--out", str(tmp_path / "out")]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    fleet = subprocess.Popen(
        args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        start_new_session=True,
    )  # fmt: skip
    lines: queue.Queue[str] = queue.Queue()
    threading.Thread(target=lambda: [lines.put(x) for x in fleet.stdout], daemon=True).start()
    stderr: list[str] = []
    threading.Thread(target=lambda: stderr.extend(fleet.stderr), daemon=True).start()
    try:
        url = None
        deadline = time.monotonic() + 30.0
        while url is None and time.monotonic() < deadline:
            try:
                line = lines.get(timeout=0.5)
            except queue.Empty:
                assert fleet.poll() is None, "".join(stderr)
                continue
            if line.startswith("supervision page: "):
                url = line.split(": ", 1)[1].strip()
        assert url is not None and url.startswith("http://127.0.0.1:"), "".join(stderr)
        with sync_api.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
            try:
                page = browser.new_page(viewport={"width": 1280, "height": 800})
                errors: list[str] = []
                page.on("pageerror", lambda e: errors.append(str(e)))
                outside: list[str] = []
                page.on("request", lambda r: r.url.startswith(url) or outside.append(r.url))
                page.goto(url)
                blocked = csp_violations(page)
                wait_until(page, "window.uavmrta && window.uavmrta.ready", 10.0)
                drawn = page.eval_on_selector_all("g.site", "gs => gs.map(g => g.dataset.site)")
                assert drawn == [s["id"] for s in plan["mission"]["sites"]]
                assert page.locator("circle.obstacle").count() == 1
                assert page.locator("rect.cell-blocked").count() > 0
                assert page.locator("#task-list li.pending").count() == 15
                # every UAV heard (its process started: slow on a loaded host), then every
                # marker moves with the telemetry
                wait_until(page, "document.querySelectorAll('circle.uav[cx]').length === 4", 120.0)
                before = _markers(page)
                t_before = page.evaluate("window.uavmrta.state.t")
                wait_until(
                    page,
                    """(before) => [...document.querySelectorAll('circle.uav')].every(
                        (c, i) => c.getAttribute('cx') !== before[i][0]
                               || c.getAttribute('cy') !== before[i][1])""",
                    60.0,
                    arg=before,
                )
                assert page.evaluate("window.uavmrta.state.t") > t_before
                page.wait_for_selector("#task-list li.done", timeout=120_000)
                assert page.text_content("#clock").startswith("T+0")
                battery = page.text_content("#uav-table tbody tr td.battery")
                assert battery.endswith("%") and float(battery.split()[0]) <= 100
                assert page.text_content("#packets").startswith("accepted ")
                page.screenshot(path=str(tmp_path / "live-midway.png"))
                fleet.wait(timeout=300)
                # the page keeps the last state pushed before the server stopped
                done = page.locator("#task-list li.done").count()
                statuses = page.eval_on_selector_all(
                    "td.status", "ts => ts.map(t => t.textContent)"
                )
                page.screenshot(path=str(tmp_path / "live-end.png"))
                assert not errors and not outside, (errors, outside)
                assert not blocked, blocked  # the page works under its own CSP
            finally:
                browser.close()
    finally:
        if fleet.poll() is None:
            os.killpg(fleet.pid, signal.SIGINT)
            fleet.wait(timeout=30)
    assert fleet.returncode == 0, "".join(stderr)
    assert done == 15 and statuses == ["done"] * 4, (done, statuses)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["tasks_performed"] == 15
    # the fleet's folder holds the plan it flew
    flown = MissionPlan.load(plan_path).to_document()
    assert MissionPlan.load(tmp_path / "out" / "plan.json").to_document() == flown
    assert (tmp_path / "live-midway.png").stat().st_size > 10_000
    print(json.dumps({"screenshots": str(tmp_path)}))
