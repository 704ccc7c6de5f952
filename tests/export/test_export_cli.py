"""``uavmrta export``: files written, and bad input refused with exit status 2."""

from __future__ import annotations

import json
import os
from dataclasses import replace

import pytest
from export_helpers import GOLDEN_PLAN

from helpers import run_cli as run


def test_each_format_is_written(monkeypatch, capsys, tmp_path):
    code, out, _ = run(monkeypatch, capsys, "export", "qgc", str(GOLDEN_PLAN), str(tmp_path / "q"))
    assert code == 0 and out.count("wrote") == 4
    assert sorted(p.name for p in (tmp_path / "q").iterdir()) == [f"r{k}.plan" for k in range(1, 5)]
    code, out, _ = run(monkeypatch, capsys, "export", "wpl", str(GOLDEN_PLAN), str(tmp_path / "w"))
    assert code == 0 and len(list((tmp_path / "w").glob("*.waypoints"))) == 4
    target = tmp_path / "g" / "plan.geojson"
    code, out, _ = run(monkeypatch, capsys, "export", "geojson", str(GOLDEN_PLAN), str(target))
    assert code == 0 and json.loads(target.read_text())["type"] == "FeatureCollection"


def test_an_idle_uav_gets_no_file_and_is_named(monkeypatch, capsys, tmp_path, circles_source):
    code, out, _ = run(monkeypatch, capsys, "export", "qgc", circles_source.path, str(tmp_path))
    assert code == 0 and "no file for r2" in out


def _plan_without_mission(tmp_path):
    document = json.loads(GOLDEN_PLAN.read_text())
    del document["mission"]
    path = tmp_path / "nomission.json"
    path.write_text(json.dumps(document))
    return path


@pytest.mark.parametrize("fmt", ["qgc", "wpl", "geojson"])
def test_bad_input_exits_2_with_a_message(monkeypatch, capsys, tmp_path, fmt):
    out_path = str(tmp_path / "out")
    cases = {
        "missing": (str(tmp_path / "absent.json"), "cannot read plan file"),
        "no mission": (str(_plan_without_mission(tmp_path)), "embeds no mission"),
    }
    edited = json.loads(GOLDEN_PLAN.read_text())
    edited["robots"][0]["legs"][0]["cells"].insert(1, [0, 0])
    (tmp_path / "edited.json").write_text(json.dumps(edited))
    cases["edited"] = (str(tmp_path / "edited.json"), "does not match its mission")
    (tmp_path / "bad.json").write_text("{not json")
    cases["not json"] = (str(tmp_path / "bad.json"), "not valid JSON")
    for plan, message in cases.values():
        code, _, err = run(monkeypatch, capsys, "export", fmt, plan, out_path)
        assert code == 2 and message in err and "Traceback" not in err


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes anywhere")
def test_an_unwritable_folder_exits_2(monkeypatch, capsys, tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    code, _, err = run(monkeypatch, capsys, "export", "qgc", str(GOLDEN_PLAN), str(locked / "x"))
    assert code == 2 and "cannot create the output folder" in err


def test_an_output_path_that_is_a_file_exits_2(monkeypatch, capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    for fmt, target in (("qgc", blocker / "d"), ("wpl", blocker), ("geojson", blocker / "g.json")):
        code, _, err = run(monkeypatch, capsys, "export", fmt, str(GOLDEN_PLAN), str(target))
        assert code == 2 and "error:" in err and "Traceback" not in err, (fmt, err)


@pytest.mark.parametrize("fmt", ["qgc", "wpl"])
def test_a_robot_id_that_slipped_through_cannot_write_outside(
    monkeypatch, capsys, tmp_path, laugui_source, fmt
):
    # Ids are refused where the plan is read; this is the check where the file is written.
    routes = tuple(replace(r, robot_id="../evil") for r in laugui_source.routes[:1])
    tampered = replace(laugui_source, routes=routes)
    monkeypatch.setattr("uavmrta.export.source.load_export_source", lambda path, **_: tampered)
    folder = tmp_path / "deep" / "out"
    code, _, err = run(monkeypatch, capsys, "export", fmt, str(GOLDEN_PLAN), str(folder))
    assert code == 2 and "'../evil." in err and "not a file name inside the folder" in err
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["deep", "out"]


def test_holds_wait_outside_a_shared_site_for_the_scheduled_time(monkeypatch, capsys, tmp_path):
    import json

    from uavmrta.export.source import (
        MAV_CMD_DO_SET_ROI_LOCATION,
        MAV_CMD_NAV_LOITER_TIME,
        stop_holds,
    )
    from uavmrta.planning.mission_plan import MissionPlan
    from uavmrta.sim.params import SimulationParams

    args = ("export", "qgc", str(GOLDEN_PLAN), str(tmp_path / "q"), "--separation", "holds")
    code, _, err = run(monkeypatch, capsys, *args)
    assert code == 0, err
    plan = MissionPlan.load(GOLDEN_PLAN)
    holds = stop_holds(plan, SimulationParams())
    assert any(w > 0 for waits in holds.values() for w in waits)  # the plan shares a site
    for entry in plan.flying_robots:
        doc = json.loads((tmp_path / "q" / f"{entry.id}.plan").read_text())
        items = doc["mission"]["items"]
        # Every UAV at its mission level: the holds, not the layers, keep them apart.
        assert {i["Altitude"] for i in items if i.get("Altitude")} == {30.0}
        loiters = [n for n, i in enumerate(items) if i["command"] == MAV_CMD_NAV_LOITER_TIME]
        waits = [w for w in holds[entry.index] if w > 0]
        assert [items[n]["params"][0] for n in loiters] == [round(w, 1) for w in waits]
        for n in loiters:  # each hold comes right before the inspection it waits for
            assert items[n + 1]["command"] == MAV_CMD_DO_SET_ROI_LOCATION


@pytest.mark.parametrize("value", ["0", "-5", "nan", "inf", "5000"])
def test_a_bad_layer_spacing_exits_2(monkeypatch, capsys, tmp_path, value):
    args = ("export", "wpl", str(GOLDEN_PLAN), str(tmp_path / "w"), "--layer-spacing", value)
    code, _, err = run(monkeypatch, capsys, *args)
    assert code == 2 and "--layer-spacing" in err and "Traceback" not in err


def test_the_levels_are_printed_and_none_keeps_the_mission_level(monkeypatch, capsys, tmp_path):
    code, out, _ = run(
        monkeypatch,
        capsys,
        "export",
        "qgc",
        str(GOLDEN_PLAN),
        str(tmp_path / "a"),
        "--layer-spacing",
        "10",
    )
    assert code == 0 and "r1 30 m, r2 40 m, r3 50 m, r4 60 m" in out
    code, out, _ = run(
        monkeypatch,
        capsys,
        "export",
        "qgc",
        str(GOLDEN_PLAN),
        str(tmp_path / "b"),
        "--separation",
        "none",
    )
    assert code == 0 and "r1 30 m, r2 30 m, r3 30 m, r4 30 m" in out
    levels = {
        json.loads(p.read_text())["mission"]["items"][0]["params"][6]
        for p in (tmp_path / "b").iterdir()
    }
    assert levels == {30.0}
