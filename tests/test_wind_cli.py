"""``--wind`` on the command line: plan refuses or warns, simulate and run fly the turbulence."""

from __future__ import annotations

import json
import re
import textwrap

import pytest

from helpers import TINY
from helpers import run_cli as run
from uavmrta.cli.wind import TURBULENCE_CHOICES, gusts
from uavmrta.mission.wind import Wind
from uavmrta.sim.dynamics import TURBULENCE_LEVELS, GustParams


def _mission_file(tmp_path):
    text = TINY.format(
        connectivity=4,
        rows=textwrap.indent("\n".join(["....."] * 5), "    "),
        sites="\n".join(
            f"  - {s}"
            for s in (
                "{id: d, cell: [0, 0], depot: true}",
                "{id: e, cell: [4, 0], measurements: [m1]}",
                "{id: n, cell: [0, 4], measurements: [m2]}",
            )
        ),
        robots="  - {id: r1, sensors: [m1, m2]}",
    )
    path = tmp_path / "cross.yaml"
    path.write_text(text)
    return path


def test_plan_refuses_a_wind_the_airframe_cannot_fly_naming_the_leg(monkeypatch, capsys, tmp_path):
    out_file = tmp_path / "p.json"
    args = ("plan", str(_mission_file(tmp_path)), "--out", str(out_file), "--wind", "9.5", "90")
    code, _, err = run(monkeypatch, capsys, *args)
    assert code == 3
    lines = err.splitlines()
    assert lines[0].startswith("infeasible: a wind of 9.5 m/s from 90 deg is more than")
    assert "robot r1 leg d - e: needs 14.50 m/s of airspeed" in lines[1]
    assert not out_file.exists()  # refused before solving


def test_plan_in_a_moderate_wind_plans_and_warns(monkeypatch, capsys, tmp_path):
    out_file = tmp_path / "p.json"
    mission = str(_mission_file(tmp_path))
    code, out, err = run(
        monkeypatch, capsys, "plan", mission, "--out", str(out_file), "--wind", "8", "0"
    )
    assert code == 0 and out_file.exists() and "plan written" in out
    assert err.startswith("warning: a wind of 8 m/s from 0 deg is beyond 80%")
    assert "robot r1 leg d - n: needs 13.00 m/s" in err
    code, _, err = run(
        monkeypatch, capsys, "plan", mission, "--out", str(out_file), "--wind", "3", "0"
    )
    assert code == 0 and "warning" not in err


@pytest.mark.parametrize("value", [("-1", "0"), ("50", "0"), ("nan", "0"), ("3", "inf")])
def test_plan_rejects_a_bad_wind(monkeypatch, capsys, tmp_path, value):
    code, _, err = run(monkeypatch, capsys, "plan", str(_mission_file(tmp_path)), "--wind", *value)
    assert code == 2 and "--wind" in err and len(err.strip().splitlines()) == 1


def test_plan_wind_needs_a_mission(monkeypatch, capsys, tmp_path):
    instance = tmp_path / "i.json"
    instance.write_text("{}")
    code, _, err = run(monkeypatch, capsys, "plan", "--instance", str(instance), "--wind", "3", "0")
    assert code == 2 and "--wind needs a MISSION" in err


def test_turbulence_choices_are_the_simulators(laugui):
    assert TURBULENCE_CHOICES == TURBULENCE_LEVELS
    assert gusts(laugui, None, "wind") is None  # calm air, as without the options
    flown = gusts(laugui, Wind(6.0, 90.0), "wind")
    assert flown == GustParams.for_mission(laugui, 6.0, 90.0)
    assert flown.mean_wind_enu_m_s[0] == pytest.approx(-6.0)
    assert gusts(laugui, Wind(6.0, 90.0), "none").sigma_m_s == (0.0, 0.0, 0.0)
    still = gusts(laugui, None, "moderate")  # turbulence alone, no mean wind
    assert still.mean_wind_enu_m_s == (0.0, 0.0, 0.0) and still.sigma_m_s[2] > 1.5


def _write(tmp_path, sites, robots, connectivity=4, extra=""):
    text = TINY.format(
        connectivity=connectivity,
        rows=textwrap.indent("\n".join(["....."] * 5), "    "),
        sites="\n".join(f"  - {s}" for s in sites),
        robots="\n".join(f"  - {r}" for r in robots),
    )
    path = tmp_path / "m.yaml"
    path.write_text(text + extra)
    return str(path)


DEPOT, EAST = "{id: d, cell: [0, 0], depot: true}", "{id: e, cell: [4, 0], measurements: [m1]}"


def test_plan_avoids_a_leg_one_robot_cannot_fly_when_another_can(monkeypatch, capsys, tmp_path):
    # r1 holds 14.0 m/s of airspeed, d - e needs 14.5 into a 9.5 m/s east wind; r2 (45 deg tilt)
    # holds more, at twice the cost per cell.
    mission = _write(
        tmp_path,
        [DEPOT, EAST],
        [
            "{id: r1, sensors: [m1]}",
            "{id: r2, sensors: [m1], cost_factor: 2, airframe: {max_tilt_deg: 45}}",
        ],
    )
    out_file = tmp_path / "p.json"
    args = ("plan", mission, "--out", str(out_file), "--wind", "9.5", "90")
    code, _, err = run(monkeypatch, capsys, *args)
    assert code == 0, err
    assert "r1" not in err  # r1's leg is not flown: neither refused nor warned about
    plan = json.loads(out_file.read_text())
    assert [r["id"] for r in plan["robots"] if r["sites"]] == ["r2"]
    assert plan["wind"] == {"speed_m_s": 9.5, "from_deg": 90.0}
    code, out, _ = run(monkeypatch, capsys, "check", str(out_file))
    assert code == 0 and "valid" in out


@pytest.mark.parametrize("costs", ["flight", "transit"])
def test_plan_refuses_after_solving_when_every_tour_flies_the_leg(
    monkeypatch, capsys, tmp_path, costs
):
    # 8-connected, in a wind from the south-east: d - e and d - n need 13.5 m/s of airspeed,
    # the diagonal e - n 14.5, more than the airframe holds; the one robot must fly all three.
    # Under flight costs its battery budget breaks first, for the leg's penalty.
    mission = _write(
        tmp_path,
        [DEPOT, EAST, "{id: n, cell: [0, 4], measurements: [m2]}"],
        ["{id: r1, sensors: [m1, m2]}"],
        connectivity=8,
    )
    out_file = tmp_path / "p.json"
    args = ("plan", mission, "--out", str(out_file), "--wind", "9.5", "135", "--costs", costs)
    code, _, err = run(monkeypatch, capsys, *args)
    assert code == 3 and not out_file.exists()
    assert "1 leg(s) the plan flies" in err
    assert re.search(r"robot r1 leg (e - n|n - e): needs 14\.50 m/s", err)


def test_the_missions_wind_block_prices_the_plan_and_the_option_wins(monkeypatch, capsys, tmp_path):
    block = "wind: {speed_m_s: 6, from_deg: 90, turbulence: light}\n"
    mission = _write(tmp_path, [DEPOT, EAST], ["{id: r1, sensors: [m1]}"], extra=block)
    out_file = tmp_path / "p.json"
    assert run(monkeypatch, capsys, "plan", mission, "--out", str(out_file))[0] == 0
    windy = json.loads(out_file.read_text())
    assert windy["wind"] == {"speed_m_s": 6.0, "from_deg": 90.0}
    assert (
        run(monkeypatch, capsys, "plan", mission, "--out", str(out_file), "--wind", "0", "0")[0]
        == 0
    )
    calm = json.loads(out_file.read_text())
    assert "wind" not in calm and calm["objective_value"] < windy["objective_value"]
    calm["wind"] = windy["wind"]  # a calm plan claiming the wind: its costs are the calm ones
    out_file.write_text(json.dumps(calm))
    code, _, err = run(monkeypatch, capsys, "check", str(out_file))
    assert code == 1 and "leg costs are not c(i, i', k)" in err


@pytest.mark.parametrize(
    ("block", "item"),
    [
        ("{speed_m_s: 50, from_deg: 0}", "wind.speed_m_s"),
        ("{speed_m_s: 5, from_deg: 400}", "wind.from_deg"),
        ("{speed_m_s: 5, from_deg: 0, turbulence: gale}", "wind.turbulence"),
        ("{speed_m_s: 5, from_deg: 0, gusts: 3}", "wind.gusts"),
        ("{from_deg: 0}", "wind.speed_m_s"),
    ],
)
def test_validate_names_a_bad_wind_block(monkeypatch, capsys, tmp_path, block, item):
    mission = _write(tmp_path, [DEPOT, EAST], ["{id: r1, sensors: [m1]}"], extra=f"wind: {block}\n")
    code, _, err = run(monkeypatch, capsys, "validate", mission)
    assert code == 2 and item in err and len(err.strip().splitlines()) == 1


def test_a_flight_flies_the_missions_wind_unless_told_otherwise(make_tiny):
    mission = make_tiny(
        ".....",
        [DEPOT, EAST],
        ["{id: r1, sensors: [m1]}"],
        extra="wind: {speed_m_s: 6, from_deg: 90, turbulence: none}\n",
    )
    assert mission.wind == Wind(6.0, 90.0, "none")
    assert gusts(mission, None, None) == GustParams.for_mission(mission, 6.0, 90.0, "none")
    assert gusts(mission, None, "light") == GustParams.for_mission(mission, 6.0, 90.0, "light")
    assert gusts(mission, Wind(3.0, 0.0), None) == GustParams.for_mission(mission, 3.0, 0.0)


def test_simulate_flies_the_wind_the_plan_was_priced_in(monkeypatch, capsys, tmp_path):
    plan_file, logs = tmp_path / "p.json", tmp_path / "logs"
    mission = str(_mission_file(tmp_path))
    run(monkeypatch, capsys, "plan", mission, "--out", str(plan_file), "--wind", "3", "45")
    assert json.loads(plan_file.read_text())["wind"] == {"speed_m_s": 3.0, "from_deg": 45.0}
    code, out, _ = run(monkeypatch, capsys, "simulate", str(plan_file), "--out", str(logs))
    assert code == 0 and "flying in a 3 m/s wind from 45 deg (the plan's)" in out
    summary = json.loads((logs / "summary.json").read_text())
    assert summary["wind"] == {"speed_m_s": 3.0, "from_deg": 45.0, "turbulence": "wind"}
    code, out, _ = run(
        monkeypatch, capsys, "simulate", str(plan_file), "--out", str(logs), "--overwrite",
        "--wind", "0", "0",
    )  # fmt: skip
    assert code == 0 and "flying in a" not in out
    summary = json.loads((logs / "summary.json").read_text())
    # The Dryden level scaled on the wind: none at 0 m/s.
    assert summary["wind"] == {"speed_m_s": 0.0, "from_deg": 0.0, "turbulence": "wind"}
