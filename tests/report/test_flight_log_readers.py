"""Real flight logs (PX4 ULog, ArduPilot .bin, MAVLink .tlog), made here from a synthetic flight
of known constants, read into one power series, and every hostile file refused with exit 2."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import yaml
from synthetic_logs import (
    synthetic_flight,
    write_dataflash,
    write_tlog,
    write_ulog,
)

from helpers import run_cli
from uavmrta.mission.airframe import Airframe
from uavmrta.report import flight_log_readers
from uavmrta.report.flight_log_readers import FlightLogError, read_power_series, read_sim_folder

TRUTH = Airframe(figure_of_merit=0.65, frontal_area_drag_m2=0.02)
WRITERS = {"tlog": write_tlog, "ulg": write_ulog, "bin": write_dataflash}


@pytest.fixture(scope="module")
def flight():
    return synthetic_flight(TRUTH, seed=7)


@pytest.mark.parametrize("suffix", sorted(WRITERS))
def test_each_format_reads_power_velocity_and_airborne(tmp_path, flight, suffix):
    path = WRITERS[suffix](tmp_path / f"flight.{suffix}", flight)
    (series,) = read_power_series(path)
    assert series.t_s.size == flight.t_s.size
    assert series.t_s[0] == 0.0
    np.testing.assert_allclose(series.power_w, flight.volts * flight.amps, rtol=2e-3, atol=0.05)
    np.testing.assert_allclose(series.v_up_m_s, -flight.v_ned[:, 2], atol=1e-5)
    np.testing.assert_allclose(
        series.horizontal_speed_m_s, np.hypot(flight.v_ned[:, 0], flight.v_ned[:, 1]), atol=1e-5
    )
    # The tlog's armed flag comes at 1 Hz, held between heartbeats: it lags by up to a second.
    agree = np.mean(series.airborne == flight.airborne)
    assert agree > (0.99 if suffix == "tlog" else 0.999)


@pytest.mark.parametrize("suffix", sorted(WRITERS))
def test_the_fit_recovers_the_known_constants(tmp_path, monkeypatch, capsys, flight, suffix):
    path = WRITERS[suffix](tmp_path / f"flight.{suffix}", flight)
    out_file = tmp_path / "airframe.yaml"
    code, out, err = run_cli(
        monkeypatch, capsys, "calibrate", str(path), "--mass-kg", "1.5", "--out", str(out_file)
    )
    assert code == 0, err
    block = yaml.safe_load(out_file.read_text())["airframe"]
    assert block["figure_of_merit"] == pytest.approx(TRUTH.figure_of_merit, rel=0.02)
    assert block["frontal_area_m2"] == pytest.approx(TRUTH.frontal_area_drag_m2, rel=0.05)
    assert block["drivetrain_efficiency"] == TRUTH.drivetrain_efficiency  # held, not fitted
    assert "hover" in out and "12.0" in out and "residual W" in out


def test_the_block_is_the_mission_files_airframe_block(tmp_path, monkeypatch, capsys, flight):
    path = write_tlog(tmp_path / "flight.tlog", flight)
    code, out, _ = run_cli(
        monkeypatch, capsys, "calibrate", str(path), "--mass-kg", "1.5", "--rotors", "4"
    )
    assert code == 0
    block = out[out.index("airframe:") :]
    keys = [line.split(":")[0].strip() for line in block.splitlines()[1:7]]
    assert keys == [
        "mass_kg",
        "rotors",
        "rotor_diameter_m",
        "frontal_area_m2",
        "figure_of_merit",
        "drivetrain_efficiency",
    ]
    assert all(line.startswith("  ") for line in block.splitlines()[1:7])
    parsed = yaml.safe_load(block)["airframe"]
    assert parsed["mass_kg"] == 1.5 and parsed["rotors"] == 4
    assert parsed["rotor_diameter_m"] == 0.254


def test_a_real_log_needs_the_mass(tmp_path, monkeypatch, capsys, flight):
    path = write_ulog(tmp_path / "flight.ulg", flight)
    code, _, err = run_cli(monkeypatch, capsys, "calibrate", str(path))
    assert code == 2 and "--mass-kg" in err


def test_the_wrong_mass_is_refused_not_fitted(tmp_path, monkeypatch, capsys, flight):
    # 5 kg on these rotors needs far more than the logged hover power: FoM would exceed 1.
    path = write_ulog(tmp_path / "flight.ulg", flight)
    code, _, err = run_cli(monkeypatch, capsys, "calibrate", str(path), "--mass-kg", "5")
    assert code == 2 and "flight.ulg" in err and "momentum theory" in err


def test_too_little_steady_flight_is_refused(tmp_path, monkeypatch, capsys):
    slow = synthetic_flight(TRUTH, seed=1, speeds=(1.5, 2.5))
    path = write_tlog(tmp_path / "slow.tlog", slow)
    code, _, err = run_cli(monkeypatch, capsys, "calibrate", str(path), "--mass-kg", "1.5")
    assert code == 2 and "slow.tlog" in err and "too little steady level flight" in err
    short = synthetic_flight(TRUTH, seed=1, hover_s=1.0)
    path = write_tlog(tmp_path / "short.tlog", short)
    code, _, err = run_cli(monkeypatch, capsys, "calibrate", str(path), "--mass-kg", "1.5")
    assert code == 2 and "too few steady hover samples" in err


def _truncated(path, keep):
    data = path.read_bytes()
    path.write_bytes(data[:keep])
    return path


@pytest.mark.parametrize(
    ("suffix", "damage", "says"),
    [
        ("ulg", lambda p: p.write_bytes(b""), "empty file"),
        ("bin", lambda p: p.write_bytes(b""), "empty file"),
        ("tlog", lambda p: p.write_bytes(b""), "empty file"),
        ("ulg", lambda p: _truncated(p, 10), "not a readable ULog"),
        ("ulg", lambda p: _truncated(p, 16), "battery_status"),
        ("bin", lambda p: _truncated(p, 100), "BAT messages"),
        ("tlog", lambda p: _truncated(p, 30), "BATTERY_STATUS or SYS_STATUS"),
        ("ulg", lambda p: p.write_bytes(bytes(range(256)) * 20), "not a readable ULog"),
        ("bin", lambda p: p.write_bytes(bytes(range(256)) * 20), "BAT messages"),
        ("tlog", lambda p: p.write_bytes(bytes(range(256)) * 20), "BATTERY_STATUS"),
    ],
)
def test_a_bad_file_is_named_with_exit_2(
    tmp_path, monkeypatch, capsys, flight, suffix, damage, says
):
    path = WRITERS[suffix](tmp_path / f"bad.{suffix}", flight)
    damage(path)
    code, out, err = run_cli(monkeypatch, capsys, "calibrate", str(path), "--mass-kg", "1.5")
    assert code == 2
    assert f"bad.{suffix}" in err and says in err
    assert "Traceback" not in err + out and err.count("\n") == 1


def test_a_log_missing_messages_says_which(tmp_path, flight):
    with pytest.raises(FlightLogError, match=r"nobattery\.tlog.*BATTERY_STATUS or SYS_STATUS"):
        read_power_series(write_tlog(tmp_path / "nobattery.tlog", flight, battery=False))
    with pytest.raises(FlightLogError, match=r"novelocity\.tlog.*LOCAL_POSITION_NED"):
        read_power_series(write_tlog(tmp_path / "novelocity.tlog", flight, velocity=False))
    with pytest.raises(FlightLogError, match=r"nobattery\.ulg.*battery_status"):
        read_power_series(write_ulog(tmp_path / "nobattery.ulg", flight, battery=False))


def test_non_finite_samples_are_dropped_not_fitted(tmp_path, flight):
    volts = flight.volts.copy()
    volts[::50] = np.nan
    amps = flight.amps.copy()
    amps[1::50] = np.inf
    damaged = type(flight)(flight.t_s, volts, amps, flight.v_ned, flight.airborne)
    (series,) = read_power_series(write_ulog(tmp_path / "nan.ulg", damaged))
    assert np.all(np.isfinite(series.power_w))
    assert series.t_s.size == flight.t_s.size - np.count_nonzero(~np.isfinite(volts * amps))


def test_oversized_files_are_refused(tmp_path, monkeypatch, flight):
    path = write_dataflash(tmp_path / "big.bin", flight)
    monkeypatch.setattr(flight_log_readers, "MAX_LOG_BYTES", 1000)
    with pytest.raises(FlightLogError, match=r"big\.bin.*more than the 1000 read"):
        read_power_series(path)


def test_too_many_samples_are_refused(tmp_path, monkeypatch, flight):
    path = write_ulog(tmp_path / "long.ulg", flight)
    monkeypatch.setattr(flight_log_readers, "MAX_SAMPLES", 100)
    with pytest.raises(FlightLogError, match=r"long\.ulg.*more than the 100 read"):
        read_power_series(path)


def test_another_file_type_is_refused(tmp_path, monkeypatch, capsys):
    path = tmp_path / "notes.txt"
    path.write_text("hello")
    code, _, err = run_cli(monkeypatch, capsys, "calibrate", str(path), "--mass-kg", "1.5")
    assert code == 2 and "notes.txt" in err and ".ulg, .bin or .tlog" in err


def _sim_timeseries(
    folder, rows, header=("robot", "t_s", "energy_wh", "east_m", "north_m", "height_m")
):
    folder.mkdir(parents=True, exist_ok=True)
    with (folder / "timeseries.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows(rows)


def test_a_simulation_folder_gives_terminal_power(tmp_path):
    # 180 W drawn for 1 s steps while flying east at 5 m/s, 10 m up.
    rows = [["r1", t, 180.0 * t / 3600.0, 5.0 * t, 0.0, 10.0] for t in range(6)]
    _sim_timeseries(tmp_path / "sim", rows)
    af = Airframe()
    (series,) = read_sim_folder(tmp_path / "sim", af)
    current = 180.0 / af.battery_nominal_voltage_v
    expected = 180.0 - af.battery_internal_resistance_ohm * current**2
    np.testing.assert_allclose(series.power_w, expected)
    np.testing.assert_allclose(series.v_east_m_s, 5.0)
    np.testing.assert_allclose(series.t_s, np.arange(5) + 0.5)
    assert series.airborne.all()


def test_a_simulation_folder_missing_a_column_is_named(tmp_path):
    _sim_timeseries(
        tmp_path / "sim",
        [["r1", 0, 0, 0, 0]],
        header=("robot", "t_s", "energy_wh", "east_m", "north_m"),
    )
    with pytest.raises(FlightLogError, match=r"timeseries\.csv.*height_m"):
        read_sim_folder(tmp_path / "sim")
    _sim_timeseries(tmp_path / "sim2", [["r1", 0, "x", 0, 0, 0]])
    with pytest.raises(FlightLogError, match=r"timeseries\.csv.*not a number"):
        read_sim_folder(tmp_path / "sim2")
