"""The scene and replay documents the page reads, and the ``supervise`` command's refusals."""

from __future__ import annotations

import json
import shutil
import sys

import pytest
from supervise_helpers import replay_folder

from uavmrta.cli import main
from uavmrta.errors import InputError
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.supervise import find_plan, replay_document, scene_document


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return replay_folder(tmp_path_factory.mktemp("replay"))


def test_the_scene_holds_every_site_obstacle_task_and_robot(folder):
    plan = MissionPlan.load(find_plan(folder))
    mission = plan.mission
    assert mission is not None
    scene = scene_document(plan)
    assert [s["id"] for s in scene["sites"]] == [s.id for s in mission.sites]
    assert scene["sites"][0]["depot"] and 49.49 < scene["sites"][0]["lat"] < 49.50
    assert len(scene["tasks"]) == 15 and len(scene["robots"]) == 4
    assert scene["grid"]["rows"][0] == "#" * 17 and len(scene["grid"]["rows"]) == 19
    assert {m["color"] for m in scene["measurements"]} == {
        "#e41a1c",
        "#377eb8",
        "#4daf4a",
        "#984ea3",
    }
    json.dumps(scene)


def test_the_replay_holds_each_track_and_every_task_done(folder):
    replay = replay_document(folder)
    assert [r["id"] for r in replay["robots"]] == ["r1", "r2", "r3", "r4"]
    for robot in replay["robots"]:
        assert len(robot["t"]) == len(robot["east"]) == len(robot["battery"]) > 100
        assert robot["status"] == "mission complete"
    assert sorted(e["task"] for e in replay["inspections"]) == list(range(15))
    assert replay["duration_s"] > 100


def test_a_folder_without_one_plan_is_refused(folder, tmp_path):
    for name in ("timeseries.csv", "legs.csv", "inspections.csv", "summary.json"):
        shutil.copy(folder / name, tmp_path / name)
    with pytest.raises(InputError, match="no plan file"):
        find_plan(tmp_path)
    shutil.copy(folder / "plan.json", tmp_path / "a.json")
    shutil.copy(folder / "plan.json", tmp_path / "b.json")
    with pytest.raises(InputError, match="2 plan files"):
        find_plan(tmp_path)


def run(monkeypatch, capsys, *args):
    monkeypatch.setattr(sys, "argv", ["uavmrta", *args])
    code = 0
    try:
        main()
    except SystemExit as exc:
        code = int(exc.code or 0)
    return code, capsys.readouterr().err


def test_supervise_refuses_bad_input_with_exit_2(monkeypatch, capsys, folder, tmp_path):
    assert run(monkeypatch, capsys, "supervise")[0] == 2
    code, err = run(monkeypatch, capsys, "supervise", "--replay", str(tmp_path / "absent"))
    assert code == 2 and "not a simulation output folder" in err
    code, err = run(monkeypatch, capsys, "supervise", "--replay", str(tmp_path))
    assert code == 2
    bare = tmp_path / "bare"
    shutil.copytree(folder, bare)
    (bare / "plan.json").unlink()
    code, err = run(monkeypatch, capsys, "supervise", "--replay", str(bare))
    assert code == 2 and "give the plan with --plan" in err
    code, err = run(
        monkeypatch, capsys, "supervise", "--replay", str(bare), "--plan", str(bare / "nope.json")
    )
    assert code == 2 and "cannot read plan file" in err


def test_a_simulate_folder_replays_without_plan(monkeypatch, capsys, tmp_path):
    """`simulate` writes its plan beside its logs, so `supervise --replay DIR` needs no --plan;
    and `--overwrite` knows that file as its own, even in a folder whose writing was cut."""
    import urllib.request

    from supervise_helpers import GOLDEN_PLAN

    from uavmrta.supervise.server import SupervisionServer

    out = tmp_path / "sim"
    assert run(monkeypatch, capsys, "simulate", str(GOLDEN_PLAN), "--out", str(out))[0] == 0
    assert MissionPlan.load(out / "plan.json").to_document() == golden_document()
    served: dict[str, dict] = {}

    def serve_once(server: SupervisionServer) -> None:
        server.start()
        for name in ("scene", "replay"):
            with urllib.request.urlopen(f"{server.url}api/{name}", timeout=30) as answer:
                served[name] = json.loads(answer.read())
        raise KeyboardInterrupt

    monkeypatch.setattr(SupervisionServer, "serve_forever", serve_once)
    code, err = run(monkeypatch, capsys, "supervise", "--replay", str(out), "--port", "0")
    assert code == 0, err
    assert [r["id"] for r in served["replay"]["robots"]] == ["r1", "r2", "r3", "r4"]
    assert len(served["scene"]["tasks"]) == 15
    (out / "summary.json").unlink()  # a run cut short: the folder is still simulate's own
    args = ("simulate", str(GOLDEN_PLAN), "--out", str(out), "--overwrite")
    assert run(monkeypatch, capsys, *args)[0] == 0
    assert (out / "summary.json").is_file() and (out / "plan.json").is_file()


def golden_document() -> dict:
    from supervise_helpers import golden_plan

    return golden_plan().to_document()
