"""What an operator sees of the ground-station features, in headless Chromium: the mission's
background picture under the map, a fleet's output folder replayed as one fleet (with the tasks
a commanded return to launch abandoned), and the battery held at its in-flight reading after
landing, in a replay and live. Every wait is for a condition, with generous timeouts.

Skipped when Chromium or Playwright is missing (``.ci/run`` installs both).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from supervise_helpers import (
    CHROMIUM,
    CHROMIUM_FLAGS,
    KEY,
    csp_violations,
    golden_plan,
    png_bytes,
    replay_folder,
    telemetry,
    tiny_replay,
    wait_until,
)

from uavmrta.fleet.transport import LocalBus
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.sim.flight_logs import read_flight_logs
from uavmrta.supervise import find_plan, replay_document, scene_document
from uavmrta.supervise.live import LiveSupervisor
from uavmrta.supervise.replay import background_files, find_background
from uavmrta.supervise.server import SupervisionServer

ALERT = """([kind, words]) => [...document.querySelectorAll(`#alerts li[data-kind="${kind}"]`)]
    .some((li) => li.textContent.includes(words))"""
BATTERY = """(id) => document.querySelector(`tr[data-robot="${id}"] td.battery`).textContent"""


@contextmanager
def _browser_page(url: str) -> Iterator[tuple[Any, list[str]]]:
    """Yield a page open at ``url`` and the list of its problems (errors, CSP violations,
    requests leaving the server)."""
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            problems: list[str] = []
            page.on("pageerror", lambda e: problems.append(str(e)))
            page.on("requestfailed", lambda r: problems.append(f"failed {r.url}"))
            page.on("request", lambda r: r.url.startswith(url) or problems.append(r.url))
            blocked = csp_violations(page)
            page.goto(url)
            yield page, problems
            problems += blocked
        finally:
            browser.close()


def _replay_server(folder: Path) -> tuple[SupervisionServer, dict[str, Any]]:
    """Serve ``folder`` as ``supervise --replay`` does (its plan, its background if any)."""
    plan = MissionPlan.load(find_plan(folder))
    background = find_background(plan, folder)
    scene = scene_document(plan, background=background is not None)
    documents = {"scene": scene, "replay": replay_document(folder), "session": {"mode": "replay"}}
    server = SupervisionServer(documents, port=0, files=background_files(background))
    return server.start(), scene


def _seek_end(page: Any) -> None:
    page.fill("#seek", "1000")
    page.dispatch_event("#seek", "input")


def test_the_background_picture_lies_under_the_map_where_its_corners_say(tmp_path: Path) -> None:
    folder, plan = tiny_replay(tmp_path)
    server, scene = _replay_server(folder)
    corners = scene["background"]
    assert corners is not None and corners["url"] == "/api/background"
    try:
        with _browser_page(server.url) as (page, problems):
            wait_until(page, "window.uavmrta && window.uavmrta.ready", 30.0)
            image = page.locator("#background-image")
            assert image.count() == 1
            # served from memory by the page's server, the file's very bytes
            got = page.evaluate(
                """() => fetch('/api/background').then(async (r) =>
                    [r.status, r.headers.get('content-type'), (await r.arrayBuffer()).byteLength])"""
            )
            assert got == [200, "image/png", len(png_bytes())]
            wait_until(
                page,
                "() => document.getElementById('background-image').getBBox().width > 0",
                30.0,
            )
            # on screen: the picture spans its corners, at the map's scale, under the cells
            placed = page.evaluate(
                """() => {
                    const img = document.getElementById('background-image').getBoundingClientRect();
                    const map = document.querySelector('rect.cell-free').getBoundingClientRect();
                    const order = [...document.getElementById('world').children].map((g) => g.id);
                    return [img.left, img.top, img.width, img.height,
                            map.left, map.bottom, map.width, order.indexOf('background'),
                            order.indexOf('cells')];
                }"""
            )
            left, top, width, height, map_left, map_bottom, map_width, below, cells = placed
            metres = map_width / (scene["grid"]["nx"] * scene["grid"]["cell_size"])  # px per m
            assert width == pytest.approx((corners["east"] - corners["west"]) * metres, rel=0.01)
            assert height == pytest.approx((corners["north"] - corners["south"]) * metres, rel=0.01)
            assert left == pytest.approx(map_left + corners["west"] * metres, abs=1.0)
            assert top + height == pytest.approx(map_bottom - corners["south"] * metres, abs=1.0)
            assert below < cells  # drawn first: the obstacle cells and sites stay on top
            page.screenshot(path=str(tmp_path / "background.png"))
        assert not problems, problems
    finally:
        server.stop()
    assert plan.mission is not None and plan.mission.document["background"]["image"] == "site.png"


def test_a_replay_holds_the_battery_reading_at_landing(tmp_path: Path) -> None:
    folder = replay_folder(tmp_path / "flight")
    logs = read_flight_logs(folder)
    replay = replay_document(folder)
    # the cause, in the logs: after an early UAV lands, its voltage-based reading recovers
    early = min(replay["robots"], key=lambda r: r["landed_t"])
    series = logs.timeseries[early["id"]]
    after = series["t_s"] >= early["landed_t"]
    raw = series["reported_battery_percent"]
    at_landing = raw[~after][-1]
    assert raw[after].max() > at_landing + 0.5  # rises with no charge added
    assert series["battery_percent"][after].max() <= series["battery_percent"][~after][-1] + 1e-9
    held = early["battery"]
    assert max(held[len(held) - int(after.sum()) :]) == pytest.approx(at_landing, abs=0.05)
    server, _ = _replay_server(folder)
    try:
        with _browser_page(server.url) as (page, problems):
            wait_until(page, "window.uavmrta && window.uavmrta.ready", 30.0)
            _seek_end(page)
            text = page.evaluate(BATTERY, early["id"])
            assert text == f"{at_landing:.1f} % (at landing)"
            page.evaluate("(t) => { window.uavmrta.state.t = t; window.uavmrta.render(); }",
                          early["landed_t"] / 2)  # fmt: skip
            assert "at landing" not in page.evaluate(BATTERY, early["id"])  # in flight
        assert not problems, problems
    finally:
        server.stop()


def _feed_live(bus: LocalBus, feeding: threading.Event) -> None:
    """r1 commanded home after its first stop (mode return, stop 1); r2 flies at 50 %, then
    lands (done) and its reading recovers to 60 %."""
    uav = bus.endpoint()
    k = 0
    while feeding.is_set():
        t = 0.2 * k
        uav.send(telemetry("r1", k, t, stop=1, site=None, mode="return"))
        if k < 5:
            uav.send(telemetry("r2", k, t, battery=50.0))
        else:
            uav.send(telemetry("r2", k, t, state="done", battery=60.0))
        k += 1
        feeding.wait(0.1)


def test_live_a_commanded_return_and_a_landed_battery(tmp_path: Path) -> None:
    plan = golden_plan()
    scene = scene_document(plan)
    r1 = next(r for r in scene["robots"] if r["id"] == "r1")
    abandoned = [k for stop in r1["stops"][1:] for k in stop["tasks"]]
    names = {t["index"]: f"{t['site']} {t['measurement']}" for t in scene["tasks"]}
    assert abandoned  # r1 has stops after its first
    bus = LocalBus()
    supervisor = LiveSupervisor(plan, port=0, transport=bus.endpoint(), key=KEY).start()
    feeding = threading.Event()
    feeding.set()
    feeder = threading.Thread(target=_feed_live, args=(bus, feeding), daemon=True)
    feeder.start()
    try:
        with _browser_page(supervisor.url) as (page, problems):
            wait_until(page, "window.uavmrta && window.uavmrta.ready", 30.0)
            words = f"r1 returning to launch (commanded): {len(abandoned)} task"
            wait_until(page, ALERT, 30.0, arg=["return", words])
            alert = page.locator('#alerts li[data-kind="return"]').text_content()
            assert "not re-allocated" in alert
            assert all(names[k] in alert for k in abandoned)
            shown = page.eval_on_selector_all(
                "#task-list li.abandoned", "ls => ls.map(l => Number(l.dataset.task))"
            )
            assert sorted(shown) == sorted(abandoned)
            wait_until(page, f"() => ({BATTERY})('r2').includes('at landing')", 30.0)
            assert page.evaluate(BATTERY, "r2") == "50.0 % (at landing)"
        assert not problems, problems
    finally:
        feeding.clear()
        feeder.join(timeout=10)
        supervisor.stop()
