"""``uavmrta fleet --separation``: the levels the fleet is told to fly and the MAVLink missions
it serves agree with ``export`` (the run itself is replaced: nothing flies here)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from helpers import run_cli
from uavmrta.export.source import load_export_source, mission_items

GOLDEN_PLAN = Path(__file__).parents[1] / "export" / "golden" / "laugui-minmax.plan.json"


def _summary(config: Any) -> dict[str, Any]:
    # What run_fleet would say of a run that lost nothing and dropped r1's last task.
    robots = {"r1": {"status": "mission complete", "tasks_performed": 2, "exit_code": 0}}
    return {
        "robots": robots, "min_separation_m": 6.0, "tasks_performed": 2, "tasks_planned": 3,
        "lost": [], "status": "complete",
        "packets": {"accepted": 10, "dropped": {"malformed": 0}},
        "abandoned": [{"robot": "r1", "task": 8, "name": "(a7, m3)", "t_s": 40.0, "reason": "x"}],
    }  # fmt: skip


@pytest.mark.parametrize(
    ("option", "separation"), [((), "layers"), (("--separation", "none"), "none")]
)
def test_the_fleet_flies_and_serves_the_levels_export_writes(
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    option: tuple[str, ...],
    separation: str,
) -> None:
    seen: list[Any] = []

    def fly(plan: object, config: Any) -> dict[str, Any]:
        seen.append(config)
        return _summary(config)

    monkeypatch.setattr("uavmrta.fleet.runner.run_fleet", fly)
    args = ["fleet", str(GOLDEN_PLAN), "--no-supervise", "--out", str(tmp_path / "out")]
    args += ["--mavlink", "udpout:127.0.0.1:14550", *option]
    code, out, _ = run_cli(monkeypatch, capsys, *args)
    assert code == 1  # a task left undone
    assert "abandoned by a commanded return to launch, not re-allocated: (a7, m3) (r1)" in out
    (config,) = seen
    assert config.separation == separation and config.layer_spacing_m == 5.0
    source = load_export_source(GOLDEN_PLAN, separation=separation)  # type: ignore[arg-type]
    levels = {r.robot_id: r.altitude_m for r in source.routes}
    if separation == "layers":
        assert levels == {"r1": 30.0, "r2": 35.0, "r3": 40.0, "r4": 45.0}
    else:
        assert set(levels.values()) == {30.0}
    for route in source.routes:
        served = config.mavlink_missions[route.robot_id]
        exported = mission_items(source, route)
        assert [i.z for i in served.items] == pytest.approx([i.alt_m for i in exported])
        takeoff = served.items[0]
        assert takeoff.z == pytest.approx(levels[route.robot_id])


def test_a_bad_layer_spacing_is_refused(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ("fleet", str(GOLDEN_PLAN), "--no-supervise", "--layer-spacing", "0")
    code, _, err = run_cli(monkeypatch, capsys, *args)
    assert code == 2 and "--layer-spacing" in err
