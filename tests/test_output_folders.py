"""Every command that writes a folder: a fresh folder, or its own earlier output replaced with
--overwrite (the summary gone before any new file), never a mix, never a file it did not write.

The work itself (flight, solve, fleet) is replaced by a stub wherever the test is about the
folder, so that each test runs in well under a second.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from helpers import run_cli, tiny_mission
from uavmrta.planning.planner import plan_mission

GOLDEN_PLAN = Path(__file__).parent / "export" / "golden" / "laugui-minmax.plan.json"


@pytest.fixture(scope="module")
def solo_plan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A one-UAV, one-task plan: a flight of a few simulated minutes."""
    mission = tiny_mission(
        "\n".join(["......"] * 6),
        ["{id: d, cell: [0, 0], depot: true}", "{id: s1, cell: [4, 4], measurements: [m1]}"],
        ["{id: solo, sensors: [m1, m2]}"],
    )
    return plan_mission(mission, seed=0).save(tmp_path_factory.mktemp("plan") / "solo.plan.json")


def one_line_error(code: int, err: str, *fragments: str) -> None:
    assert code == 2, err
    text = err.strip()
    assert text.startswith("error:") and "\n" not in text and "Traceback" not in text, err
    for fragment in fragments:
        assert fragment in text, f"{fragment!r} not in {text!r}"


def _interrupt(*args: object, **kwargs: object) -> None:
    raise KeyboardInterrupt  # Ctrl-C in the middle of the work


def test_simulate_refuses_its_earlier_output_without_overwrite(
    monkeypatch, capsys, tmp_path, solo_plan
):
    folder = tmp_path / "sim"
    code, _, err = run_cli(monkeypatch, capsys, "simulate", str(solo_plan), "--out", str(folder))
    assert code == 0, err
    first = (folder / "timeseries.csv").read_bytes()
    args = ("simulate", str(solo_plan), "--out", str(folder), "--seed", "3")
    code, _, err = run_cli(monkeypatch, capsys, *args)
    one_line_error(code, err, str(folder), "give --overwrite")
    assert (folder / "timeseries.csv").read_bytes() == first
    assert json.loads((folder / "summary.json").read_text())["format"] == "uavmrta.flight-summary"
    code, _, err = run_cli(monkeypatch, capsys, *args, "--overwrite")
    assert code == 0, err
    assert json.loads((folder / "summary.json").read_text())["seed"] == 3


def test_simulate_overwrite_cut_short_leaves_no_summary(monkeypatch, capsys, tmp_path, solo_plan):
    folder = tmp_path / "sim"
    run_cli(monkeypatch, capsys, "simulate", str(solo_plan), "--out", str(folder))
    monkeypatch.setattr("uavmrta.sim.simulator.simulate", _interrupt)
    code, _, _ = run_cli(
        monkeypatch, capsys, "simulate", str(solo_plan), "--out", str(folder), "--overwrite"
    )
    assert code == 130
    assert list(folder.iterdir()) == []  # no summary passing an earlier flight for this one


def test_the_default_folder_is_replaced_by_a_rerun_keeping_the_users_files(
    monkeypatch, capsys, tmp_path, solo_plan
):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(monkeypatch, capsys, "simulate", str(solo_plan))
    assert code == 0, err
    code, _, err = run_cli(monkeypatch, capsys, "simulate", str(solo_plan), "--seed", "2")
    assert code == 0 and "replacing the earlier simulation logs in sim-out" in err
    assert json.loads((tmp_path / "sim-out" / "summary.json").read_text())["seed"] == 2
    (tmp_path / "sim-out" / "notes.txt").write_text("the user's notes")
    code, _, err = run_cli(monkeypatch, capsys, "simulate", str(solo_plan), "--seed", "4")
    assert code == 0, err
    # plan.json is simulate's own now (the plan flown); a user's other file is kept
    assert (tmp_path / "sim-out" / "plan.json").is_file()
    assert (tmp_path / "sim-out" / "notes.txt").read_text() == "the user's notes"
    # Cut short: no summary says the folder is a simulation's, so a stranger in it stops a rerun.
    (tmp_path / "sim-out" / "summary.json").unlink()
    code, _, err = run_cli(monkeypatch, capsys, "simulate", str(solo_plan))
    one_line_error(code, err, "sim-out", "notes.txt", "nothing replaced")
    assert (tmp_path / "sim-out" / "timeseries.csv").exists()


@pytest.mark.parametrize("blocker", ["file", "folder of another command"])
def test_an_out_that_is_not_ours_is_refused_before_the_flight(
    monkeypatch, capsys, tmp_path, solo_plan, blocker
):
    target = tmp_path / "target"
    if blocker == "file":
        target.write_text("")
        fragment = "is a file"
    else:
        (target / "r1").mkdir(parents=True)
        (target / "r1" / "vehicle.json").write_text("{}")
        fragment = "r1/"
    monkeypatch.setattr("uavmrta.sim.simulator.simulate", _interrupt)  # never reached
    code, _, err = run_cli(
        monkeypatch, capsys, "simulate", str(solo_plan), "--out", str(target), "--overwrite"
    )
    one_line_error(code, err, str(target), fragment)


def _earlier_run(folder: Path) -> None:
    (folder / "minsum" / "flight").mkdir(parents=True)
    (folder / "minsum" / "plan.json").write_text("{}")
    (folder / "minsum" / "flight" / "legs.csv").write_text("")
    (folder / "report.html").write_text("<html>")
    (folder / "summary.json").write_text('{"format": "uavmrta.run-summary", "seed": 0}')


def test_run_refuses_a_non_empty_folder_before_planning(monkeypatch, capsys, tmp_path):
    folder = tmp_path / "run"
    _earlier_run(folder)
    monkeypatch.setattr("uavmrta.report.experiment.plan_mission", _interrupt)  # never reached
    code, _, err = run_cli(monkeypatch, capsys, "run", "--out", str(folder), "--seed", "1")
    one_line_error(code, err, str(folder), "give --overwrite")
    assert (folder / "summary.json").exists() and (folder / "minsum" / "plan.json").exists()


def test_run_overwrite_cut_short_leaves_no_summary_nor_old_report(monkeypatch, capsys, tmp_path):
    folder = tmp_path / "run"
    _earlier_run(folder)
    monkeypatch.setattr("uavmrta.report.experiment.plan_mission", _interrupt)
    code, _, _ = run_cli(monkeypatch, capsys, "run", "--out", str(folder), "--overwrite")
    assert code == 130
    assert list(folder.iterdir()) == []


def _earlier_fleet(folder: Path) -> None:
    for robot in ("r1", "r2"):
        (folder / robot).mkdir(parents=True)
        (folder / robot / "vehicle.json").write_text('{"tasks_performed": 7}')
        (folder / robot / "track.csv").write_text("wall_s\n")
        (folder / robot / "journal.jsonl").write_text('{"event": "start"}\n')
    (folder / "summary.json").write_text('{"format": "uavmrta.fleet-summary"}')


@pytest.fixture
def no_multicast_check(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("uavmrta.fleet.transport.multicast_problem", lambda *a, **k: None)


def test_fleet_refuses_a_non_empty_folder_before_any_uav_starts(
    monkeypatch, capsys, tmp_path, no_multicast_check
):
    folder = tmp_path / "fleet"
    _earlier_fleet(folder)
    monkeypatch.setattr("uavmrta.fleet.runner.run_fleet", _interrupt)  # never reached
    args = ("fleet", str(GOLDEN_PLAN), "--no-supervise", "--out", str(folder))
    code, _, err = run_cli(monkeypatch, capsys, *args)
    one_line_error(code, err, str(folder), "give --overwrite")
    assert (folder / "r1" / "vehicle.json").exists()


def test_fleet_overwrite_removes_every_earlier_result_before_flying(
    monkeypatch, capsys, tmp_path, no_multicast_check
):
    # The case: a second run that lost every UAV read '15/15' from the first run's files.
    folder = tmp_path / "fleet"
    _earlier_fleet(folder)
    seen: list[list[Path]] = []

    def fly(plan: object, config: object) -> None:
        seen.append(sorted(folder.rglob("*")))
        raise KeyboardInterrupt

    monkeypatch.setattr("uavmrta.fleet.runner.run_fleet", fly)
    args = ("fleet", str(GOLDEN_PLAN), "--no-supervise", "--out", str(folder), "--overwrite")
    code, _, _ = run_cli(monkeypatch, capsys, *args)
    assert code == 130 and seen == [[]]


@pytest.mark.parametrize(("fmt", "suffix"), [("qgc", "plan"), ("wpl", "waypoints")])
def test_export_refuses_a_non_empty_folder_and_overwrite_leaves_no_stale_uav(
    monkeypatch, capsys, tmp_path, fmt, suffix
):
    folder = tmp_path / "export"
    folder.mkdir()
    (folder / f"r9.{suffix}").write_text("a UAV of an earlier plan")
    code, _, err = run_cli(monkeypatch, capsys, "export", fmt, str(GOLDEN_PLAN), str(folder))
    one_line_error(code, err, str(folder), "give --overwrite")
    args = ("export", fmt, str(GOLDEN_PLAN), str(folder), "--overwrite")
    code, _, err = run_cli(monkeypatch, capsys, *args)
    assert code == 0, err
    assert sorted(p.name for p in folder.iterdir()) == [f"r{k}.{suffix}" for k in range(1, 5)]
    (folder / "README.txt").write_text("the user's")
    code, _, err = run_cli(monkeypatch, capsys, *args)
    one_line_error(code, err, "README.txt", "nothing replaced")
    assert len(list(folder.iterdir())) == 5
