"""The CLI's happy paths: plan the example, write a checked plan, check it, validate."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from helpers import run_cli as run
from uavmrta.planning.mission_plan import mission_digest


def test_plan_the_example_then_check_it(monkeypatch, capsys, tmp_path):
    out_file = tmp_path / "p.json"
    code, out, _ = run(monkeypatch, capsys, "plan", "--costs", "transit", "--out", str(out_file))
    assert code == 0
    assert "r3" in out and "68" in out and str(out_file) in out.replace("\n", "")
    plan = json.loads(out_file.read_text())
    assert plan["format"] == "uavmrta-plan" and plan["objective_value"] == 68
    assert [r["id"] for r in plan["robots"] if r["sites"]] == ["r3", "r4"]
    assert plan["mission"]["name"] == "laugui" and len(plan["mission_sha256"]) == 64
    leg = plan["robots"][2]["legs"][0]
    assert leg["cells"][0] == [13, 10] and len(leg["cells"]) - 1 == leg["cost"]
    code, out, _ = run(monkeypatch, capsys, "check", str(out_file))
    assert code == 0 and "valid" in out


def test_check_catches_an_edited_plan(monkeypatch, capsys, tmp_path):
    out_file = tmp_path / "p.json"
    run(monkeypatch, capsys, "plan", "--objective", "minmax", "--out", str(out_file))
    plan = json.loads(out_file.read_text())
    plan["robots"][0]["legs"][0]["cells"].insert(1, [0, 0])  # a jump into an obstacle corner
    plan["objective_value"] = 1.0
    out_file.write_text(json.dumps(plan))
    code, _, err = run(monkeypatch, capsys, "check", str(out_file))
    assert code == 1
    assert "claims objective 1" in err and "r1 leg" in err


def test_same_seed_same_plan_file(monkeypatch, capsys, tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for path in (a, b):
        run(monkeypatch, capsys, "plan", "--seed", "7", "--solver", "ga-paper", "--out", str(path))
    strip = lambda d: {k: v for k, v in d.items() if k != "solver"}  # noqa: E731 - run time differs
    assert strip(json.loads(a.read_text())) == strip(json.loads(b.read_text()))


def test_json_output_is_the_plan(monkeypatch, capsys, tmp_path):
    code, out, _ = run(
        monkeypatch,
        capsys,
        "plan",
        "--json",
        "--solver",
        "ga-paper",
        "--out",
        str(tmp_path / "p.json"),
    )
    assert code == 0
    assert json.loads(out)["routes"] == json.loads((tmp_path / "p.json").read_text())["routes"]


def test_validate_summarises_the_example(monkeypatch, capsys):
    code, out, _ = run(monkeypatch, capsys, "validate")
    assert code == 0
    assert "15 tasks" in out and "(a3, m2)" in out and "valid" in out


@pytest.mark.parametrize("objective", ["minsum", "minmax"])
def test_the_installed_command_runs(tmp_path, objective):
    result = subprocess.run(
        [sys.executable, "-m", "uavmrta.cli", "plan", "--objective", objective],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert (tmp_path / f"laugui-{objective}.plan.json").exists()


def test_simulate_flies_a_plan_and_writes_its_logs(monkeypatch, capsys, tmp_path):
    plan_file = tmp_path / "mm.json"
    run(monkeypatch, capsys, "plan", "--objective", "minmax", "--out", str(plan_file))
    code, out, _ = run(
        monkeypatch,
        capsys,
        "simulate",
        str(plan_file),
        "--out",
        str(tmp_path / "sim"),
        "--wind",
        "3",
        "270",
    )
    assert code == 0
    assert "tasks performed 15/15" in out
    summary = json.loads((tmp_path / "sim" / "summary.json").read_text())
    assert summary["tasks_performed"] == 15
    assert {r["status"] for r in summary["robots"].values()} == {"mission complete"}


def test_simulate_refuses_a_plan_without_mission(monkeypatch, capsys, tmp_path):
    plan_file = tmp_path / "p.json"
    plan_file.write_text(json.dumps({"format": "uavmrta-plan", "routes": [[]], "assignment": []}))
    code, _, err = run(monkeypatch, capsys, "simulate", str(plan_file))
    assert code == 2 and "embeds no mission" in err


def test_simulate_refuses_a_plan_that_does_not_match_its_mission(monkeypatch, capsys, tmp_path):
    plan_file = tmp_path / "mm.json"
    run(monkeypatch, capsys, "plan", "--objective", "minmax", "--out", str(plan_file))
    plan = json.loads(plan_file.read_text())
    plan["mission"]["robots"][0]["sensors"] = ["m2"]  # r1 no longer carries what it was given
    plan_file.write_text(json.dumps(plan))
    code, _, err = run(monkeypatch, capsys, "simulate", str(plan_file))
    assert code == 2 and "mission: the embedded mission was edited after planning" in err
    # With the digest recomputed (a checksum, not a signature), the verification still fails.
    plan["mission_digest"] = mission_digest(plan["mission"])
    plan_file.write_text(json.dumps(plan))
    code, _, err = run(monkeypatch, capsys, "simulate", str(plan_file))
    assert code == 2 and "does not match its mission" in err and "lacks its sensor" in err


@pytest.mark.parametrize(
    "edit",
    [
        lambda m: m["map"].__setitem__("cell_size", m["map"]["cell_size"] * 2),
        lambda m: m["robots"][3].__setitem__("speed", 1.0),
        lambda m: m["sites"][1].__setitem__("radius", 1.0),
        lambda m: m.__setitem__("name", "other"),
    ],
    ids=["cell-size", "speed", "radius", "name"],
)
def test_check_refuses_an_embedded_mission_edited_while_the_plan_still_holds(
    monkeypatch, capsys, tmp_path, edit
):
    # None of these edits breaks a constraint, yet the plan would fly another mission.
    plan_file = tmp_path / "mm.json"
    run(monkeypatch, capsys, "plan", "--objective", "minmax", "--out", str(plan_file))
    plan = json.loads(plan_file.read_text())
    edit(plan["mission"])
    plan_file.write_text(json.dumps(plan))
    code, _, err = run(monkeypatch, capsys, "check", str(plan_file))
    assert code == 2 and "mission: the embedded mission was edited after planning" in err
    del plan["mission_digest"]
    plan_file.write_text(json.dumps(plan))
    code, _, err = run(monkeypatch, capsys, "check", str(plan_file))
    assert code == 2 and "mission_digest: missing" in err


def test_a_plan_that_cannot_be_written_exits_2_naming_the_file(monkeypatch, capsys, tmp_path):
    out_file = tmp_path / "missing-folder" / "p.json"
    code, _, err = run(monkeypatch, capsys, "plan", "--solver", "ga-paper", "--out", str(out_file))
    assert code == 2 and "p.json: cannot write" in err.replace("\n", "")
    assert not (tmp_path / "missing-folder").exists()


def test_one_uav_alone_simulates_without_a_separation(monkeypatch, capsys, tmp_path):
    from helpers import tiny_mission
    from uavmrta.planning.planner import plan_mission

    mission = tiny_mission(
        "\n".join(["......"] * 6),
        ["{id: d, cell: [0, 0], depot: true}", "{id: s1, cell: [4, 4], measurements: [m1]}"],
        ["{id: solo, sensors: [m1, m2]}"],
    )
    path = plan_mission(mission, seed=0).save(tmp_path / "solo.plan.json")
    code, out, _ = run(monkeypatch, capsys, "simulate", str(path), "--out", str(tmp_path / "s"))
    assert code == 0 and "tasks performed 1/1; minimum separation -;" in out.replace("\n", " ")


def test_check_notes_a_prediction_this_version_does_not_make(monkeypatch, capsys, tmp_path):
    out_file = tmp_path / "p.json"
    run(monkeypatch, capsys, "plan", "--objective", "minmax", "--out", str(out_file))
    code, _, err = run(monkeypatch, capsys, "check", str(out_file))
    assert code == 0 and "note:" not in err
    plan = json.loads(out_file.read_text())
    robot = next(iter(plan["predicted"]["robots"]))
    plan["predicted"]["robots"][robot]["time_s"] *= 2
    out_file.write_text(json.dumps(plan))
    code, out, err = run(monkeypatch, capsys, "check", str(out_file))
    assert code == 0 and "valid" in out  # the prediction constrains nothing
    assert f"note: {robot}'s predicted time_s is" in err and "this version predicts" in err
