"""The campaign report (``uavmrta campaign``'s report.html) in headless Chromium (Debian's package,
driven by Playwright), opened from disk with the browser offline: it asks for nothing but its
own file, every figure is decoded and drawn, the tables hold a row per plan and mode.

Skipped when Chromium or Playwright is missing; ``.ci/run`` installs both. A screenshot stays
in the tmp folder.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from supervise_helpers import CHROMIUM, CHROMIUM_FLAGS

from helpers import tiny_mission
from uavmrta.planning.planner import plan_mission

pytest.importorskip("distributed")
pytest.importorskip("pyarrow")

FIGURES = [
    "success rate and makespan per re-plan mode",
    "success rate against wind speed",
    "battery left at landing per robot",
    "makespan distribution",
]
"""The report's figures (their alt texts), in page order, when two modes are flown."""


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The report of a small campaign with sampled losses and two re-plan modes."""
    from uavmrta.cli.app import cli

    mission = tiny_mission(
        "\n".join(["........"] * 8),
        [
            "{id: d, cell: [3, 3], depot: true}",
            "{id: a, cell: [1, 6], measurements: [m1]}",
            "{id: b, cell: [6, 1], measurements: [m1]}",
        ],
        ["{id: ra, sensors: [m1]}", "{id: rb, sensors: [m1]}"],
    )
    folder = tmp_path_factory.mktemp("campaign-report")
    plan = folder / "plan.json"
    plan_mission(mission, objective="minmax", seed=0).save(plan)
    out = folder / "out"
    cli.main(
        [
            "campaign", str(plan), "--runs", "3", "--wind", "0:6", "--seed", "2",
            "--loss-prob", "0.5", "--replan", "none,central", "--workers", "1",
            "--out", str(out),
        ],
        standalone_mode=False,
    )  # fmt: skip
    return out / "report.html"


def test_the_campaign_report_opens_offline_with_every_figure_drawn(
    report: Path, tmp_path: Path
) -> None:
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api")
    url = report.resolve().as_uri()
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS, headless=True)
        try:
            context = browser.new_context(offline=True, viewport={"width": 1280, "height": 900})
            page = context.new_page()
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("console", lambda m: m.type == "error" and errors.append(m.text))
            page.on("requestfailed", lambda r: errors.append(f"failed {r.url}"))
            requested: list[str] = []
            page.on("request", lambda r: requested.append(r.url))
            page.goto(url, wait_until="load")
            assert page.title() == "uavmrta campaign report"
            assert page.eval_on_selector_all("img", "is => is.map(i => i.alt)") == FIGURES
            drawn = page.eval_on_selector_all(
                "img",
                """is => is.map(i => [i.complete, i.naturalWidth, i.naturalHeight,
                    i.getBoundingClientRect().width])""",
            )
            for complete, natural_w, natural_h, shown_w in drawn:
                assert complete and natural_w > 300 and natural_h > 200 and shown_w > 300, drawn
            assert page.locator("h2", has_text="With and without re-allocation").count() == 1
            # the plans table and the re-allocation table: a row per (plan, mode) each
            tables = page.eval_on_selector_all(
                "table", "ts => ts.map(t => t.querySelectorAll('tr').length - 1)"
            )
            assert tables == [2, 2]
            modes = page.eval_on_selector_all(
                "table:nth-of-type(2) tr td:nth-child(2)", "ds => ds.map(d => d.textContent)"
            )
            assert modes == ["none", "central"]
            page.screenshot(path=str(tmp_path / "campaign-report.png"), full_page=True)
            # nothing but the page itself: every figure is inside it
            assert requested == [url], requested
            assert not errors, errors
        finally:
            browser.close()
    assert (tmp_path / "campaign-report.png").stat().st_size > 50_000
    print(json.dumps({"screenshot": str(tmp_path / "campaign-report.png")}))
