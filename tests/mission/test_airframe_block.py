"""The mission's `fleet:` block and per-robot airframes, speeds, altitudes and energy budgets."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from uavmrta.errors import MissionError
from uavmrta.mission import parse_mission
from uavmrta.mission.airframe import F450_CLASS, STANDARD_GRAVITY_M_S2, Airframe
from uavmrta.mission.load import mission_from_document

# A 6 x 6 grid, two robots; FLEET and ROBOT_1 are replaced by each test's blocks.
BASE = """\
version: 1
name: airframes
map:
  size: [6, 6]
  cell_size: 10.0
  georef: {latitude: 49.0, longitude: 0.1, flight_altitude: 30.0}
measurements:
  - id: m1
sites:
  - {id: d, cell: [0, 0], depot: true}
  - {id: s1, cell: [3, 3], measurements: [m1]}
FLEET
robots:
  - id: r0
    sensors: [m1]
  - id: r1
    sensors: [m1]
ROBOT_1
"""


def _mission(fleet: str = "", robot_1: str = ""):
    text = BASE.replace("FLEET\n", fleet).replace("ROBOT_1\n", robot_1)
    return parse_mission(text, source="m.yaml")


FLEET = """\
fleet:
  airframe:
    mass_kg: 1.8
    rotors: 6
    rotor_diameter_m: 0.3
    frontal_area_m2: 0.02
    rotor_drag_per_s: 0.3
    figure_of_merit: 0.65
    drivetrain_efficiency: 0.75
    max_tilt_deg: 35
    battery: {capacity_wh: 88.8, voltage_v: 22.2, internal_resistance_ohm: 0.03, reserve_percent: 25}
  speed: 6.0
  inspection_speed: 1.5
  altitude: 40.0
"""


def test_a_file_without_the_blocks_gives_the_default_robots():
    mission = _mission()
    for robot in mission.robots:
        assert robot.airframe == F450_CLASS
        assert (robot.speed, robot.inspection_speed, robot.altitude) == (5.0, 2.0, None)
        assert robot.budget is None and robot.energy_budget_wh is None
    assert "fleet" not in mission.document
    assert "airframe" not in mission.document["robots"][0]


def test_the_fleet_block_sets_every_robot():
    robot = _mission(FLEET).robots[0]
    af = robot.airframe
    assert (af.mass_kg, af.rotor_count, af.rotor_diameter_m) == (1.8, 6, 0.3)
    assert (af.frontal_area_drag_m2, af.rotor_drag_per_s) == (0.02, 0.3)
    assert (af.figure_of_merit, af.drivetrain_efficiency) == (0.65, 0.75)
    assert af.max_tilt_rad == pytest.approx(math.radians(35))
    assert (af.battery_capacity_wh, af.battery_nominal_voltage_v) == (88.8, 22.2)
    assert (af.battery_internal_resistance_ohm, af.battery_reserve_fraction) == (0.03, 0.25)
    assert af.usable_energy_wh == pytest.approx(0.75 * 88.8)
    assert (robot.speed, robot.inspection_speed, robot.altitude) == (6.0, 1.5, 40.0)


def test_a_robots_keys_override_the_fleets_key_by_key():
    own = """\
    speed: 4.0
    altitude: 20.0
    airframe: {mass_kg: 2.0, battery: {capacity_mah: 6000}}
"""
    r0, r1 = _mission(FLEET, own).robots
    assert r1.airframe.mass_kg == 2.0 and r1.airframe.rotor_count == 6  # the fleet's rotors
    # capacity_mah replaces the fleet's capacity_wh, at the fleet's voltage
    assert r1.airframe.battery_capacity_wh == pytest.approx(6.0 * 22.2)
    assert r1.airframe.battery_reserve_fraction == 0.25
    assert (r1.speed, r1.inspection_speed, r1.altitude) == (4.0, 1.5, 20.0)
    assert r0.airframe.mass_kg == 1.8 and r0.speed == 6.0


def test_the_altitude_defaults_to_the_maps_flight_altitude():
    mission = _mission("fleet: {speed: 6.0}\n")
    assert mission.robots[0].altitude is None and mission.georef.flight_altitude == 30.0


def test_a_voltage_without_resistance_takes_five_milliohm_per_cell():
    af = _mission("fleet: {airframe: {battery: {capacity_wh: 99.9, voltage_v: 22.2}}}\n")
    assert af.robots[0].airframe.battery_internal_resistance_ohm == pytest.approx(6 * 0.005)


def test_max_thrust_sets_the_vertical_acceleration_margin():
    mission = _mission("fleet: {airframe: {mass_kg: 2.0, max_thrust_n: 30}}\n")
    af = mission.robots[0].airframe
    assert af.max_thrust_n == pytest.approx(30.0)
    assert af.max_vertical_accel_m_s2 == pytest.approx(15.0 - STANDARD_GRAVITY_M_S2)


@pytest.mark.parametrize(
    ("budget", "energy_wh"),
    [("{energy_wh: 40}", 40.0), ("{battery_percent: 70}", 0.7 * 55.5), ("120", None)],
)
def test_budgets_in_energy_load_to_their_energy(budget, energy_wh):
    robot = _mission(robot_1=f"    budget: {budget}\n").robots[1]
    if energy_wh is None:
        assert robot.budget == 120 and robot.energy_budget_wh is None
    else:
        assert robot.budget is None and robot.energy_budget_wh == pytest.approx(energy_wh)


def test_a_battery_percent_is_of_the_robots_own_pack():
    own = "    airframe: {battery: {capacity_wh: 100}}\n    budget: {battery_percent: 50}\n"
    assert _mission(robot_1=own).robots[1].energy_budget_wh == pytest.approx(50.0)


def test_a_mission_with_the_blocks_round_trips_through_its_document():
    own = (
        "    airframe: {mass_kg: 2.0, battery: {capacity_mah: 6000}}\n    budget: {energy_wh: 40}\n"
    )
    mission = _mission(FLEET, own)
    again = mission_from_document(json.loads(json.dumps(mission.to_document())))
    assert again.robots == mission.robots
    # what the user wrote is kept, not the merged airframe
    assert mission.document["robots"][1]["airframe"] == {
        "mass_kg": 2.0,
        "battery": {"capacity_mah": 6000.0},
    }
    assert mission.document["fleet"]["altitude"] == 40.0


BAD = {
    "energy-beyond-usable": (
        "", "    budget: {energy_wh: 50}\n",
        ["m.yaml:17", "robots[1] (r1).budget", "50 Wh", "usable 44.4 Wh", "20 % landing reserve"],
    ),
    "percent-beyond-usable": (
        "", "    budget: {battery_percent: 85}\n",
        ["robots[1] (r1).budget", "85 % of the 55.5 Wh pack", "usable 44.4 Wh"],
    ),
    "two-budget-keys": (
        "", "    budget: {energy_wh: 5, battery_percent: 3}\n",
        ["robots[1] (r1).budget", "exactly one of 'energy_wh' and 'battery_percent'"],
    ),
    "negative-mah": (
        "", "    airframe: {battery: {capacity_mah: -4, voltage_v: 11.1}}\n",
        ["robots[1] (r1).airframe.battery.capacity_mah", "greater than 0"],
    ),
    "both-capacities": (
        "", "    airframe: {battery: {capacity_mah: 4, capacity_wh: 3}}\n",
        ["robots[1] (r1).airframe.battery", "not both"],
    ),
    "mah-without-voltage": (
        "", "    airframe: {battery: {capacity_mah: 5000}}\n",
        ["robots[1] (r1).airframe.battery.capacity_mah", "needs the pack's 'voltage_v'"],
    ),
    "thrust-below-weight": (
        "", "    airframe: {mass_kg: 2.0, max_thrust_n: 15}\n",
        ["robots[1] (r1).airframe.max_thrust_n", "cannot lift the 2 kg airframe"],
    ),
    "thrust-below-tilt-margin": (
        "", "    airframe: {mass_kg: 2.0, max_thrust_n: 21}\n",
        ["robots[1] (r1).airframe", "cannot hold the 2 kg airframe level", "30 deg"],
    ),
    "fleet-airframe-refused": (
        "fleet: {airframe: {figure_of_merit: 0.95}}\n", "",
        ["fleet.airframe", "figure_of_merit"],
    ),
    "unknown-airframe-key": (
        "", "    airframe: {wings: 2}\n", ["robots[1] (r1).airframe.wings", "unknown key"],
    ),
    "tilt-out-of-range": (
        "fleet: {airframe: {max_tilt_deg: 95}}\n", "",
        ["fleet.airframe.max_tilt_deg", "less than 90"],
    ),
    "unknown-fleet-key": ("fleet: {budget: 3}\n", "", ["fleet.budget", "unknown key"]),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_blocks_name_the_item(case):
    fleet, own, fragments = BAD[case]
    with pytest.raises(MissionError) as caught:
        _mission(fleet, own)
    for fragment in fragments:
        assert fragment in str(caught.value)


def test_the_cli_refuses_a_bad_block_in_one_line(tmp_path: Path):
    path = tmp_path / "m.yaml"
    path.write_text(BASE.replace("FLEET\n", "").replace("ROBOT_1\n", BAD["negative-mah"][1]))
    done = subprocess.run(
        [sys.executable, "-m", "uavmrta.cli", "validate", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    assert "robots[1] (r1).airframe.battery.capacity_mah" in done.stderr


def test_the_airframe_refuses_a_reserve_outside_zero_to_one():
    with pytest.raises(ValueError, match="battery_reserve_fraction"):
        Airframe(battery_reserve_fraction=1.0)
    assert Airframe(battery_reserve_fraction=0.0).usable_energy_wh == F450_CLASS.battery_capacity_wh


def test_validate_shows_a_budget_in_energy(tmp_path: Path, monkeypatch, capsys):
    from helpers import run_cli

    path = tmp_path / "m.yaml"
    path.write_text(
        BASE.replace("FLEET\n", "").replace("ROBOT_1\n", "    budget: {battery_percent: 50}\n")
    )
    code, out, _ = run_cli(monkeypatch, capsys, "validate", str(path))
    assert code == 0
    assert "r1: sensors m1; budget 27.75 Wh" in out
