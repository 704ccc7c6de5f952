"""The live page in headless Chromium, fed packets by the test over the in-process bus: markers
hidden until a UAV's first fix, labels above markers, each UAV's altitude, ground speed and
heading, alerts with their time (low battery, dropped packets, lost UAV), and the
"disconnected" banner once the packets stop and once the server goes. Every wait is for a
condition, with generous timeouts.

Skipped when Chromium or Playwright is missing (``.ci/run`` installs both).
"""

from __future__ import annotations

import re
import threading

import pytest
from supervise_helpers import (
    CHROMIUM,
    CHROMIUM_FLAGS,
    KEY,
    csp_violations,
    golden_plan,
    telemetry,
    wait_until,
)

from uavmrta.fleet.auth import PacketKey
from uavmrta.fleet.transport import LocalBus
from uavmrta.supervise import scene_document
from uavmrta.supervise.live import LiveSupervisor

HIDDEN = """(id) => { const c = document.querySelector(`circle.uav[data-robot="${id}"]`);
    return getComputedStyle(c).display === 'none'; }"""
ALERT = """([kind, words]) => [...document.querySelectorAll(`#alerts li[data-kind="${kind}"]`)]
    .some((li) => li.textContent.includes(words))"""
BANNER = "() => document.getElementById('banner').hidden ? '' : document.getElementById('banner').textContent"


def _feed(bus: LocalBus, label_at: tuple[float, float], feeding: threading.Event) -> None:
    """Send r1 (battery below its 20 % reserve), r3 (on a site's label) every 0.1 s of wall
    clock at 0.2 s of mission time each, and r2 only at first (it turns lost); r4 never."""
    uav = bus.endpoint()
    uav.send(telemetry("r2", 9999, 0.0, key=PacketKey(b"not the fleet's key, 32 bytes+ .")))
    k = 0
    while feeding.is_set():
        t = 0.2 * k
        uav.send(telemetry("r1", k, t, battery=10.0))
        uav.send(telemetry("r3", k, t, east=label_at[0], north=label_at[1]))
        if k < 3:
            uav.send(telemetry("r2", k, t, east=60.0, north=60.0))
        k += 1
        feeding.wait(0.1)
        if not feeding.is_set():
            break


def test_the_live_page_shows_fixes_fields_alerts_and_disconnection(tmp_path):
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api")
    plan = golden_plan()
    site = next(s for s in scene_document(plan)["sites"] if not s["depot"])
    # the middle of the site's label (its baseline is above the outermost ring)
    label_at = (
        site["east"],
        site["north"] + site["radius"] + 2.5 + 0.9 * len(site["measurements"]) + 1.2,
    )
    bus = LocalBus()
    supervisor = LiveSupervisor(plan, port=0, transport=bus.endpoint(), key=KEY).start()
    feeding = threading.Event()
    feeder = threading.Thread(target=_feed, args=(bus, label_at, feeding), daemon=True)
    stopped = False
    try:
        with sync_api.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
            try:
                page = browser.new_page(viewport={"width": 1400, "height": 900})
                errors: list[str] = []
                page.on("pageerror", lambda e: errors.append(str(e)))
                blocked = csp_violations(page)
                page.goto(supervisor.url)
                wait_until(page, "window.uavmrta && window.uavmrta.ready", 30.0)
                # before any fix: no marker and no trail shows (none sits at the map's corner)
                for robot in ("r1", "r2", "r3", "r4"):
                    assert page.evaluate(HIDDEN, robot), robot
                assert page.locator("polyline.trail.unfixed").count() == 4
                feeding.set()
                feeder.start()
                wait_until(page, f"() => !({HIDDEN})('r1') && !({HIDDEN})('r3')", 30.0)
                assert page.evaluate(HIDDEN, "r4")  # never heard: still hidden
                # per UAV: altitude above the origin, ground speed and heading (1 m/s east)
                row = page.locator('#uav-table tr[data-robot="r1"]')
                wait_until(
                    page,
                    "() => document.querySelector('tr[data-robot=\"r1\"] td.speed').textContent !== ''",
                    30.0,
                )
                assert row.locator("td.alt").text_content() == "30.0 m"
                assert row.locator("td.speed").text_content() == "1.0 m/s"
                assert row.locator("td.heading").text_content() == "90\u00b0"
                # r3 sits on the site's label: the label is still what is on top
                on_top = page.evaluate(
                    """(id) => {
                        const label = document.querySelector(`text.site-label[data-site="${id}"]`);
                        const marker = document.querySelector('circle.uav[data-robot="r3"]');
                        const a = label.getBoundingClientRect(), b = marker.getBoundingClientRect();
                        const overlap = a.left < b.right && b.left < a.right
                            && a.top < b.bottom && b.top < a.bottom;
                        const x = (Math.max(a.left, b.left) + Math.min(a.right, b.right)) / 2;
                        const y = (Math.max(a.top, b.top) + Math.min(a.bottom, b.bottom)) / 2;
                        return [overlap, document.elementFromPoint(x, y) === label];
                    }""",
                    site["id"],
                )
                assert on_top == [True, True]
                # alerts, each with its mission time
                wait_until(
                    page, ALERT, 30.0, arg=["battery", "r1 battery 10.0 % below its 20 % reserve"]
                )
                wait_until(page, ALERT, 30.0, arg=["dropped", "unauthenticated packet"])
                wait_until(page, ALERT, 60.0, arg=["lost", "r2 lost"])
                times = page.eval_on_selector_all(
                    "#alerts li time", "ts => ts.map(t => t.textContent)"
                )
                assert times and all(re.fullmatch(r"T\+\d\d:\d\d\.\d", t) for t in times), times
                wait_until(page, f"() => ({BANNER})() === ''", 30.0)  # packets flowing: no banner
                # the packets stop: the banner says so, and counts the time since the last one
                feeding.clear()
                feeder.join(timeout=30)
                wait_until(page, f"() => ({BANNER})().startsWith('disconnected: no packet')", 60.0)
                first = _seconds(page.evaluate(BANNER))
                wait_until(
                    page, f"(s) => {{ const m = ({BANNER})().match(/([0-9.]+) s ago/); return m && Number(m[1]) > s; }}",
                    30.0, arg=first,
                )  # fmt: skip
                # the server goes (the fleet ended): the banner says that
                supervisor.stop()
                stopped = True
                wait_until(
                    page,
                    f"() => ({BANNER})().startsWith('disconnected from the supervision server')",
                    60.0,
                )
                assert "last packet" in page.evaluate(BANNER)
                page.screenshot(path=str(tmp_path / "live-disconnected.png"))
                assert not errors, errors
                assert not blocked, blocked
            finally:
                browser.close()
    finally:
        feeding.clear()
        if not stopped:
            supervisor.stop()


def _seconds(banner: str) -> float:
    found = re.search(r"([0-9.]+) s ago", banner)
    assert found, banner
    return float(found.group(1))
