"""The replay page in headless Chromium (Debian's package, driven by Playwright): every site and
obstacle is drawn, the UAV markers move, tasks turn done. A screenshot stays in the tmp folder.

Skipped when Chromium or Playwright is missing; ``.ci/run`` installs both. Playwright never
downloads a browser here: it drives the system one by its path.
"""

from __future__ import annotations

import json
import re

import pytest
from supervise_helpers import CHROMIUM, CHROMIUM_FLAGS, csp_violations, replay_folder, wait_until

from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.supervise import find_plan, replay_document, scene_document
from uavmrta.supervise.server import SupervisionServer


@pytest.fixture(scope="module")
def page_url(tmp_path_factory):
    folder = replay_folder(tmp_path_factory.mktemp("replay"))
    plan = MissionPlan.load(find_plan(folder))
    # a circular obstacle too, so that the page draws one (the bundled example has none)
    scene = scene_document(plan)
    scene["obstacles"] = [{"east": 75.0, "north": 60.0, "radius": 6.0}]
    documents = {"scene": scene, "replay": replay_document(folder), "session": {"mode": "replay"}}
    server = SupervisionServer(documents, port=0)
    server.start()
    yield server.url, scene
    server.stop()


def test_the_replay_draws_everything_and_moves(page_url, tmp_path):
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api")
    url, scene = page_url
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            blocked = csp_violations(page)
            page.on("requestfailed", lambda r: errors.append(f"failed {r.url}"))
            outside = []
            page.on("request", lambda r: r.url.startswith(url) or outside.append(r.url))
            page.goto(url)
            wait_until(page, "window.uavmrta && window.uavmrta.ready", 10.0)
            drawn_sites = page.eval_on_selector_all("g.site", "gs => gs.map(g => g.dataset.site)")
            assert drawn_sites == [s["id"] for s in scene["sites"]]
            assert page.locator("circle.obstacle").count() == len(scene["obstacles"]) == 1
            assert page.locator("#legend li").count() >= len(scene["measurements"])
            assert page.locator("#task-list li.pending").count() == 15

            def markers() -> list[tuple[str, str]]:
                return page.eval_on_selector_all(
                    "circle.uav", "cs => cs.map(c => [c.getAttribute('cx'), c.getAttribute('cy')])"
                )

            before = markers()
            assert len(before) == 4
            page.select_option("#speed", "50")
            page.click("#play")
            wait_until(page, "window.uavmrta.state.t > 20", 10.0)
            page.click("#play")  # pause
            paused_at = page.evaluate("window.uavmrta.state.t")
            after = markers()
            assert all(a != b for a, b in zip(before, after, strict=True)), "every UAV moved"
            page.wait_for_timeout(300)
            assert page.evaluate("window.uavmrta.state.t") == paused_at
            # the clock shows the paused time (how far past 20 s depends on the host's speed)
            minutes, seconds = divmod(paused_at, 60.0)
            assert page.text_content("#clock") == f"T+{int(minutes):02d}:{seconds:04.1f}"
            battery = page.text_content("#uav-table tbody tr td.battery")
            assert battery.endswith("%") and float(battery.split()[0]) < 100
            # altitude, ground speed and heading of the logs, at the paused time
            row = page.locator("#uav-table tbody tr").first
            assert re.fullmatch(r"\d+\.\d m", row.locator("td.alt").text_content())
            assert re.fullmatch(r"\d+\.\d m/s", row.locator("td.speed").text_content())
            assert re.fullmatch(r"\d{1,3}\u00b0", row.locator("td.heading").text_content())
            # a scale bar as long on screen as the metres it says, and a north arrow
            metres = float(page.get_attribute("#scale-bar", "data-metres"))
            assert page.text_content("#scale-bar text") == f"{metres:g} m"
            ratio = page.evaluate(
                """() => document.querySelector('#scale-bar rect.bar').getBoundingClientRect().width
                    / document.querySelector('rect.cell-free').getBoundingClientRect().width"""
            )
            width_m = scene["grid"]["nx"] * scene["grid"]["cell_size"]
            assert ratio == pytest.approx(metres / width_m, rel=0.01)
            assert 0 < metres <= width_m / 4
            assert page.text_content("#north-arrow text") == "N"
            assert page.locator("#north-arrow path").is_visible()
            page.screenshot(path=str(tmp_path / "replay-midway.png"))
            # the end of the replay: every task done, every UAV home
            page.fill("#seek", "1000")
            page.dispatch_event("#seek", "input")
            assert page.locator("#task-list li.done").count() == 15
            statuses = page.eval_on_selector_all("td.status", "ts => ts.map(t => t.textContent)")
            assert statuses == ["mission complete"] * 4
            page.screenshot(path=str(tmp_path / "replay-end.png"))
            assert not errors and not outside, (errors, outside)
            assert not blocked, blocked  # the page works under its own CSP
        finally:
            browser.close()
    assert (tmp_path / "replay-midway.png").stat().st_size > 10_000
    print(json.dumps({"screenshots": str(tmp_path)}))
