"""``--wind`` on the command line: plan refuses or warns, simulate and run fly the turbulence."""

from __future__ import annotations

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
