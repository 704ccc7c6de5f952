"""Batch simulation of the Laugui MinMax plan: tasks, obstacles, energy, determinism, separation."""

from __future__ import annotations

import csv
import itertools
import json
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from uavmrta.costs.clearance import segment_clearance_ok
from uavmrta.errors import InputError
from uavmrta.mission import Mission
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.planning.planner import plan_mission
from uavmrta.sim.dynamics import GpsNoiseParams
from uavmrta.sim.flight_logs import FlightResult, TimeSeries, read_flight_logs, write_outputs
from uavmrta.sim.mission_state import ExitStatus
from uavmrta.sim.params import SimulationParams
from uavmrta.sim.simulator import FlightCore, plan_routes, simulate

#: Least 3-D distance between two airborne UAVs the Laugui MinMax run holds, m: half the
#: avoidance D-bar. The field starts pushing at D-bar and two UAVs closing at cruise speed need
#: several metres to stop, so it does not hold D-bar itself (seed 0: 5.9 m with GPS noise).
MIN_SEPARATION_M = 5.0


@pytest.fixture(scope="module")
def plan(laugui: Mission) -> MissionPlan:
    return plan_mission(laugui, objective="minmax", seed=0)


@pytest.fixture(scope="module")
def noisy(plan: MissionPlan) -> FlightResult:
    return simulate(plan, seed=0, dt=0.02)


@pytest.fixture(scope="module")
def exact_gps(plan: MissionPlan) -> FlightResult:
    return simulate(plan, seed=0, params=SimulationParams(gps=GpsNoiseParams.perfect()))


def _planned_tasks(plan: MissionPlan) -> set[tuple[str, str, str]]:
    return {
        (r.id, stop.site_id, q) for r in plan.robots for stop in r.stops for q in stop.measurements
    }


@pytest.mark.parametrize("run", ["noisy", "exact_gps"])
def test_every_planned_task_is_performed(
    plan: MissionPlan, run: str, request: pytest.FixtureRequest
) -> None:
    result: FlightResult = request.getfixturevalue(run)
    done = {(e.robot, e.site, e.measurement) for e in result.inspections}
    assert done == _planned_tasks(plan)
    assert result.summary["tasks_performed"] == result.summary["tasks_planned"] == len(plan.tasks)
    assert {r["status"] for r in result.summary["robots"].values()} == {
        ExitStatus.MISSION_COMPLETE.value
    }
    # One transit row per plan leg, carrying the plan's cost; one take-off and one landing each.
    transit = [leg for leg in result.legs if leg.kind == "transit"]
    assert len(transit) == sum(len(r.legs) for r in plan.robots)
    flying = [r.id for r in plan.robots if r.legs]
    for kind in ("takeoff", "landing"):
        rows = [leg for leg in result.legs if leg.kind == kind]
        assert sorted(leg.robot for leg in rows) == sorted(flying)
        assert all(leg.planned_cost == 0 and leg.flight_time_s > 0 for leg in rows)
    for r in plan.robots:
        flown = sum(leg.planned_cost for leg in result.legs if leg.robot == r.id)
        assert flown == pytest.approx(r.route_cost)
        assert result.summary["robots"][r.id]["planned_cost"] == pytest.approx(r.route_cost)


def test_no_uav_enters_an_obstacle_cell(exact_gps: FlightResult, laugui: Mission) -> None:
    # With exact GPS the true path is the controlled one. With GPS noise the UAV flies offset by
    # the receiver bias (sigma 2 m per axis), which the 4.5 m clearances cover on this flight
    # (test below) but no margin of a 10 m grid can bound in general.
    assert exact_gps.summary["obstacle_incursion_steps"] == 0  # checked at every step
    grid = laugui.grid
    for series in exact_gps.timeseries.values():
        cell = np.floor(np.stack([series.east_m, series.north_m], axis=1) / grid.cell_size)
        cell = cell.astype(int)
        assert np.all((cell >= 0) & (cell < [grid.nx, grid.ny]))
        assert not grid.blocked[cell[:, 1], cell[:, 0]].any()


def test_no_uav_enters_an_obstacle_cell_with_gps_noise_in_calm_air(noisy: FlightResult) -> None:
    # The route and contour clearances (4.5 m) cover the receiver's bias on this flight; before
    # them r4 strayed into the wall east of a6 and r2 into the one beside its leg to a8 (297
    # steps). Neither the true position nor the GPS fix the controller flies enters one.
    assert noisy.summary["obstacle_incursion_steps"] == 0
    assert noisy.summary["obstacle_incursion_steps_fix"] == 0


def test_a_leg_from_a_contour_point_keeps_the_clearance(plan: MissionPlan) -> None:
    # r4 ends its inspection of a6 (a contour shrunk to 1 m by the wall east of it) at the
    # contour point east of the site centre; the straight line from there to the leg's next
    # waypoint runs closer than the clearance to that wall, so the leg starts back over the
    # site centre instead.
    clear = 4.5
    mission, routes = plan_routes(plan)
    core = FlightCore(
        mission, routes, rng=np.random.default_rng(0), params=SimulationParams(clearance_m=clear)
    )
    i = next(k for k, r in enumerate(routes) if r.robot_id == "r4")
    state, grid = core.state, mission.grid
    a6 = mission.site_index("a6")
    state.leg[i] = next(n for n, leg in enumerate(routes[i].legs) if leg.origin == a6)
    wps = routes[i].legs[state.leg[i]].waypoints
    east_x, north_y = grid.centre_m(mission.sites[a6].cell)
    here = np.array([east_x + 1.0, north_y, 30.0])
    assert not segment_clearance_ok(grid, here[:2], wps[1], clear)
    state._start_leg(i, here)
    # Back to the leg's first point, the site centre 1 m away, from which the leg was checked.
    assert state.waypoint[i] == 0 and np.allclose(wps[0], grid.centre_m(mission.sites[a6].cell))
    assert segment_clearance_ok(grid, wps[0], wps[1], clear)


@pytest.mark.parametrize("run", ["noisy", "exact_gps"])
def test_energy_never_decreases(run: str, request: pytest.FixtureRequest) -> None:
    result: FlightResult = request.getfixturevalue(run)
    for robot, series in result.timeseries.items():
        assert np.all(np.diff(series.energy_wh) >= 0.0)
        assert np.all(np.diff(series.battery_percent) <= 0.0)
        assert series.energy_wh[-1] == pytest.approx(result.summary["robots"][robot]["energy_wh"])
        assert series.energy_wh[-1] > 0.0


def test_same_seed_same_result(plan: MissionPlan, noisy: FlightResult) -> None:
    again = simulate(plan, seed=0, dt=0.02)
    assert again.summary == noisy.summary
    assert again.inspections == noisy.inspections
    assert again.legs == noisy.legs
    for robot, series in noisy.timeseries.items():
        for f in fields(TimeSeries):
            assert np.array_equal(getattr(again.timeseries[robot], f.name), getattr(series, f.name))
    other = simulate(plan, seed=1, dt=0.02, max_time_s=20.0)
    first = noisy.timeseries["r1"]
    n = other.timeseries["r1"].east_m.size
    assert not np.array_equal(other.timeseries["r1"].east_m, first.east_m[:n])


@pytest.mark.parametrize("run", ["noisy", "exact_gps"])
def test_min_separation_holds(run: str, request: pytest.FixtureRequest) -> None:
    result: FlightResult = request.getfixturevalue(run)
    assert result.summary["min_separation_m"] >= MIN_SEPARATION_M


def test_timeout_and_status_words(plan: MissionPlan) -> None:
    short = simulate(plan, seed=0, max_time_s=5.0)
    assert {r["status"] for r in short.summary["robots"].values()} == {"timeout"}
    assert short.summary["simulated_time_s"] == pytest.approx(5.0)
    assert short.summary["tasks_performed"] == 0


def test_a_flight_stopped_from_outside_ends_interrupted_not_timed_out(
    plan: MissionPlan, caplog: pytest.LogCaptureFixture
) -> None:
    mission, routes = plan_routes(plan)
    core = FlightCore(mission, routes, rng=np.random.default_rng(0))
    core.state.end(0, ExitStatus.BATTERY_DEPLETED, 0.0)  # already over: keeps its status
    with caplog.at_level("WARNING"):
        core.finish(ExitStatus.INTERRUPTED)
    statuses = list(core.state.status)
    assert statuses == [ExitStatus.BATTERY_DEPLETED] + [ExitStatus.INTERRUPTED] * (len(routes) - 1)
    assert "interrupted at t = 0.0 s" in caplog.text and "timeout" not in caplog.text


def test_samples_at_2_hz_at_the_flight_altitude(exact_gps: FlightResult) -> None:
    # Exact GPS: with noise the UAV holds 30 m of *measured* height, off by the vertical bias.
    series = exact_gps.timeseries["r1"]
    assert np.allclose(np.diff(series.t_s)[:-1], 0.5)
    assert 29.0 < float(np.median(series.height_m[series.height_m > 1.0])) < 31.0
    assert np.all(np.isfinite(series.lat_deg)) and np.all(np.abs(series.lat_deg - 49.4944) < 0.01)


def test_write_outputs(noisy: FlightResult, tmp_path: Path) -> None:
    paths = write_outputs(noisy, tmp_path)
    summary = json.loads(paths["summary"].read_text())
    assert summary["tasks_performed"] == 15
    with paths["inspections"].open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 15 and {"robot", "site", "measurement", "t_s", "lat_deg"} <= set(rows[0])
    with paths["legs"].open() as fh:
        legs = list(csv.DictReader(fh))
    assert {
        "robot",
        "origin",
        "target",
        "planned_cost",
        "flight_time_s",
        "energy_wh",
        "kind",
    } == set(legs[0])
    with paths["timeseries"].open() as fh:
        header = next(csv.reader(fh))
    assert header[:4] == ["robot", "t_s", "lat_deg", "lon_deg"] and "battery_percent" in header


def test_logs_cut_short_keep_no_summary_and_no_half_file(
    noisy: FlightResult, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    earlier = write_outputs(noisy, tmp_path)
    legs_before = earlier["legs"].read_bytes()

    def interrupted(self: object, row: object) -> None:
        raise KeyboardInterrupt  # Ctrl-C while the legs are written

    monkeypatch.setattr(csv.DictWriter, "writerow", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_outputs(noisy, tmp_path)
    assert earlier["legs"].read_bytes() == legs_before
    # No summary: the folder is not taken for a complete flight (its timeseries is the new one).
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["inspections.csv", "legs.csv", "timeseries.csv"]
    with pytest.raises(InputError, match=r"summary\.json missing"):
        read_flight_logs(tmp_path)


def test_times_are_whole_steps_without_float_drift(noisy: FlightResult) -> None:
    # t = step * dt, rounded to the microsecond: no 16.459999999999738 in the files.
    times = [e.t_s for e in noisy.inspections] + [noisy.summary["simulated_time_s"]]
    times += [leg.flight_time_s for leg in noisy.legs]
    times += [r["flight_time_s"] for r in noisy.summary["robots"].values()]
    for t in times:
        assert t == round(t, 6)
        assert round(t / 0.02, 6) == round(t / 0.02)


@pytest.fixture(scope="module")
def shared_site_flight() -> FlightResult:
    # Two robots, one site needing both their sensors: they arrive together, one must wait.
    from helpers import tiny_mission

    mission = tiny_mission(
        "\n".join(["........"] * 8),
        ["{id: d, cell: [3, 3], depot: true}", "{id: s, cell: [6, 6], measurements: [m1, m2]}"],
        ["{id: ra, sensors: [m1]}", "{id: rb, sensors: [m2]}"],
    )
    return simulate(plan_mission(mission, objective="minmax", seed=0))


def test_two_uavs_never_inspect_one_site_at_once(shared_site_flight: FlightResult) -> None:
    flight = shared_site_flight
    visits: dict[str, list[tuple[float, float]]] = {}
    for e in flight.inspections:
        visits.setdefault(e.site, []).append((e.t_s - e.duration_s, e.t_s))
    for site, spans in visits.items():
        spans = sorted(set(spans))
        for (_, end), (start, _) in itertools.pairwise(spans):
            assert start >= end - 1e-9, f"two UAVs inspect {site} at once"
    waits = [leg for leg in flight.legs if leg.kind == "wait"]
    assert len(waits) == 1 and waits[0].origin == waits[0].target == "s"
    assert waits[0].flight_time_s > 10.0  # about one inspection turn
    assert flight.summary["tasks_performed"] == flight.summary["tasks_planned"] == 2
