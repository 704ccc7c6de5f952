"""Calibration recovers known Wh and seconds per cost unit from synthetic logs."""

from __future__ import annotations

import csv
import json

import pytest

from uavmrta.report.calibration import calibrate
from uavmrta.sim.flight_logs import LogError, read_flight_logs


def write_logs(folder, legs, capacity_wh=50.0):
    folder.mkdir(parents=True)
    with (folder / "legs.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            ["robot", "origin", "target", "kind", "planned_cost", "flight_time_s", "energy_wh"]
        )
        writer.writerows(legs)
    with (folder / "inspections.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["robot", "site", "measurement", "task", "t_s", "duration_s", "energy_wh"])
        writer.writerow(["r1", "a", "m1", 0, 10, 15.0, 0.4])
        writer.writerow(["r1", "a", "m2", 1, 10, 15.0, 0.4])  # same stop: counted once
    with (folder / "timeseries.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            [
                "robot",
                "t_s",
                "battery_percent",
                "reported_battery_percent",
                "energy_wh",
                "east_m",
                "north_m",
            ]
        )
        writer.writerow(["r1", 0, 100, 100, 0, 0, 0])
    used = sum(row[6] for row in legs) + 0.4
    (folder / "summary.json").write_text(
        json.dumps(
            {
                "robots": {
                    "r1": {"energy_wh": used, "battery_percent": 100 * (1 - used / capacity_wh)}
                },
                "tasks_planned": 2,
                "tasks_performed": 2,
                "min_separation_m": 10.0,
            }
        )
    )


def test_recovers_slopes_overheads_and_budgets(tmp_path):
    legs = [
        ["r1", "d", "d", "takeoff", 0, 15.0, 0.6],
        ["r1", "d", "a", "transit", 4, 4 * 2.0 + 1.0, 4 * 0.05 + 0.01],
        ["r1", "a", "b", "transit", 7, 7 * 2.0 + 1.0, 7 * 0.05 + 0.01],
        ["r1", "b", "d", "transit", 3, 3 * 2.0 + 1.0, 3 * 0.05 + 0.01],
        ["r1", "d", "d", "landing", 0, 16.0, 0.2],
    ]
    write_logs(tmp_path / "run", legs)
    (result,) = calibrate([read_flight_logs(tmp_path / "run")])
    assert result.legs == 3
    assert result.wh_per_cost == pytest.approx(0.05)
    assert result.s_per_cost == pytest.approx(2.0)
    assert result.wh_per_leg == pytest.approx(0.01)
    assert result.takeoff_landing_wh == pytest.approx(0.8)
    assert result.inspection_wh == pytest.approx(0.4)
    assert result.capacity_wh == pytest.approx(50.0)
    assert result.budget_for(50) == pytest.approx((25.0 - 0.8) / 0.05)


def test_a_folder_without_logs_is_named(tmp_path):
    with pytest.raises(LogError, match=r"legs\.csv"):
        read_flight_logs(tmp_path)


def test_the_printed_airframe_block_loads_into_a_mission(laugui):
    import dataclasses

    import yaml

    from uavmrta.mission.airframe import Airframe
    from uavmrta.mission.load import mission_from_document
    from uavmrta.report.calibration import airframe_block

    fitted = Airframe(mass_kg=1.9, figure_of_merit=0.63, frontal_area_drag_m2=0.021)
    document = laugui.to_document()
    document["fleet"] = yaml.safe_load(airframe_block(fitted))
    loaded = mission_from_document(document)
    for robot in loaded.robots:
        af = robot.airframe
        assert af.mass_kg == pytest.approx(1.9)
        assert af.figure_of_merit == pytest.approx(0.63)
        assert af.frontal_area_drag_m2 == pytest.approx(0.021)
        assert (
            dataclasses.replace(af, mass_kg=1.5, figure_of_merit=0.6, frontal_area_drag_m2=0.015)
            == Airframe()
        )
