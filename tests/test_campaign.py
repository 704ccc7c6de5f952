"""``uavmrta campaign``: the same run ids give the same rows on 1 worker, 2 workers, after a
resume, on a separate Dask scheduler with its workers over TCP, and when a worker is killed
mid-campaign; sampled losses, an events file and several re-plan modes fly as ``uavmrta
simulate --events --replan`` flies them; bad options exit 2 naming the option."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict
from pathlib import Path
from typing import Any

import pytest

from helpers import run_cli, tiny_mission
from uavmrta.planning.planner import plan_mission

pq = pytest.importorskip("pyarrow.parquet")
pytest.importorskip("distributed")

RUNS = 6


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # Two robots, one site needing both: a short flight (~90 s simulated) with a shared site.
    mission = tiny_mission(
        "\n".join(["........"] * 8),
        ["{id: d, cell: [3, 3], depot: true}", "{id: s, cell: [6, 6], measurements: [m1, m2]}"],
        ["{id: ra, sensors: [m1]}", "{id: rb, sensors: [m2]}"],
    )
    path = tmp_path_factory.mktemp("campaign") / "tiny.json"
    plan_mission(mission, objective="minmax", seed=0).save(path)
    return path


@pytest.fixture(scope="module")
def shared_plan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # Two alike robots, a site each: the survivor of a loss can take the other's task.
    mission = tiny_mission(
        "\n".join(["........"] * 8),
        [
            "{id: d, cell: [3, 3], depot: true}",
            "{id: a, cell: [1, 6], measurements: [m1]}",
            "{id: b, cell: [6, 1], measurements: [m1]}",
        ],
        ["{id: ra, sensors: [m1]}", "{id: rb, sensors: [m1]}"],
    )
    path = tmp_path_factory.mktemp("shared") / "shared.json"
    plan_mission(mission, objective="minmax", seed=0).save(path)
    return path


EVENTS = "events:\n  - {at: 4, drain: {robot: rb, percent: 5}}\n"
"""The events file of the lossy campaign: one scripted event besides the sampled losses."""


def _campaign(
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    plan: Path,
    out: Path,
    *options: str,
    runs: int = RUNS,
) -> tuple[int, str, str]:
    return run_cli(
        monkeypatch,
        capsys,
        "campaign",
        str(plan),
        "--runs",
        str(runs),
        "--wind",
        "0:6",
        "--seed",
        "7",
        "--out",
        str(out),
        *options,
    )


def _rows(folder: Path) -> list[dict[str, Any]]:
    return pq.read_table(folder / "runs.parquet").to_pylist()


@pytest.fixture(scope="module")
def one_worker(
    plan_file: Path, tmp_path_factory: pytest.TempPathFactory
) -> tuple[Path, list[dict[str, Any]]]:
    from uavmrta.cli.app import cli

    out = tmp_path_factory.mktemp("one") / "out"
    args = ["campaign", str(plan_file), "--runs", str(RUNS), "--wind", "0:6", "--seed", "7"]
    cli.main([*args, "--workers", "1", "--out", str(out)], standalone_mode=False)
    return out, _rows(out)


def test_a_campaign_writes_one_row_per_run_a_summary_and_a_report(
    one_worker: tuple[Path, list[dict[str, Any]]],
) -> None:
    out, rows = one_worker
    assert [r["scenario"] for r in rows] == list(range(RUNS))
    assert len({r["run_id"] for r in rows}) == RUNS
    speeds = [r["wind_speed_m_s"] for r in rows]
    assert all(0.0 <= s <= 6.0 for s in speeds) and len(set(speeds)) == RUNS
    assert all(r["robots"] == ["ra", "rb"] and len(r["battery_percent"]) == 2 for r in rows)
    assert all(r["tasks_planned"] == 2 and r["error"] is None for r in rows)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["format"] == "uavmrta.campaign-summary"
    assert summary["run_count"] == RUNS
    assert summary["success_rate"] == sum(r["success"] for r in rows) / RUNS
    battery = summary["plans"][0]["battery_percent_at_landing"]
    assert set(battery) == {"ra", "rb"} and battery["ra"]["reserve_percent"] == 20.0
    assert battery["ra"]["p01"] <= battery["ra"]["p50"]
    page = (out / "report.html").read_text()
    assert page.count('src="data:image/png;base64,') == 3 and "http" not in page.split("<body>")[1]


def test_a_row_is_the_flight_simulate_gives_for_its_seed_and_wind(
    plan_file: Path, one_worker: tuple[Path, list[dict[str, Any]]]
) -> None:
    from uavmrta.planning.mission_plan import MissionPlan
    from uavmrta.sim.simulator import simulate

    row = one_worker[1][2]
    plan, _ = MissionPlan.load_flyable(plan_file)
    flight = simulate(
        plan, seed=row["flight_seed"], wind=(row["wind_speed_m_s"], row["wind_from_deg"])
    )
    assert [r.battery_percent for r in flight.robots.values()] == row["battery_percent"]
    assert flight.min_separation_m == row["min_separation_m"]


@pytest.fixture(scope="module")
def lossy(
    shared_plan: Path, tmp_path_factory: pytest.TempPathFactory
) -> tuple[Path, Path, list[dict[str, Any]]]:
    """A campaign with sampled losses, an events file, and both --replan none and central."""
    from uavmrta.cli.app import cli

    folder = tmp_path_factory.mktemp("lossy")
    events = folder / "events.yaml"
    events.write_text(EVENTS)
    out = folder / "out"
    args = ["campaign", str(shared_plan), "--runs", "4", "--wind", "0:6", "--seed", "7"]
    lossy = ["--loss-prob", "0.5", "--events", str(events), "--replan", "none,central"]
    cli.main([*args, *lossy, "--workers", "1", "--out", str(out)], standalone_mode=False)
    return out, events, _rows(out)


def test_each_scenario_is_flown_once_per_mode_with_the_same_losses_and_events(
    lossy: tuple[Path, Path, list[dict[str, Any]]],
) -> None:
    out, _, rows = lossy
    assert [(r["scenario"], r["replan"]) for r in rows] == [
        (k, mode) for k in range(4) for mode in ("none", "central")
    ]
    assert len({r["run_id"] for r in rows}) == 8 and all(r["error"] is None for r in rows)
    scenario_columns = ("wind_speed_m_s", "flight_seed", "loss_robots", "loss_at_s")
    for none, central in zip(rows[::2], rows[1::2], strict=True):
        assert [none[c] for c in scenario_columns] == [central[c] for c in scenario_columns]
        assert none["reallocations"] == 0  # --replan none flies on as planned
        # the drain at t = 4 s and every loss of a UAV still flying each trigger a re-plan
        assert central["reallocations"] >= 1 + len(central["lost_robots"])
        assert all(at <= 2000 for at in central["loss_at_s"])
        assert set(none["lost_robots"]) <= set(none["loss_robots"])
    assert any(r["lost_robots"] for r in rows), "seed 7 loses a UAV in some scenario"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["replan"] == ["none", "central"] and summary["loss_prob"] == 0.5
    assert summary["events"] == "events.yaml"
    for mode in ("none", "central"):
        mine = [r for r in rows if r["replan"] == mode]
        assert summary["by_replan"][mode]["success_rate"] == sum(r["success"] for r in mine) / 4
        assert summary["by_replan"][mode]["runs_with_loss"] == sum(
            bool(r["lost_robots"]) for r in mine
        )
    central = next(p for p in summary["plans"] if p["replan"] == "central")
    paired = central["vs_none"]
    assert paired["rescued"] + paired["spoiled"] + paired["same"] == 4
    none_ok = [r["success"] for r in rows[::2]]
    central_ok = [r["success"] for r in rows[1::2]]
    assert paired["rescued"] == sum(c and not n for n, c in zip(none_ok, central_ok, strict=True))
    page = (out / "report.html").read_text()
    assert page.count('src="data:image/png;base64,') == 4
    assert "With and without re-allocation" in page


def test_a_run_with_losses_and_events_flies_again_alone_with_simulate(
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    shared_plan: Path,
    lossy: tuple[Path, Path, list[dict[str, Any]]],
    tmp_path: Path,
) -> None:
    # The run docs/campaigns.md tells how to fly again: its losses added to the events file.
    _, _, rows = lossy
    row = next(r for r in rows if r["replan"] == "central" and r["lost_robots"])
    events = tmp_path / "run-events.yaml"
    events.write_text(
        EVENTS
        + "".join(
            f"  - {{at: {at}, lose: {robot}}}\n"
            for robot, at in zip(row["loss_robots"], row["loss_at_s"], strict=True)
        )
    )
    code, _, err = run_cli(
        monkeypatch,
        capsys,
        "simulate",
        str(shared_plan),
        "--seed",
        str(row["flight_seed"]),
        "--wind",
        repr(row["wind_speed_m_s"]),
        repr(row["wind_from_deg"]),
        "--events",
        str(events),
        "--replan",
        "central",
        "--out",
        str(tmp_path / "alone"),
    )
    assert code == 0, err
    flown = json.loads((tmp_path / "alone" / "summary.json").read_text())
    assert [flown["robots"][r]["battery_percent"] for r in row["robots"]] == row["battery_percent"]
    assert [flown["robots"][r]["status"] for r in row["robots"]] == row["statuses"]
    assert flown["tasks_performed"] == row["tasks_performed"]
    assert len(flown["reallocations"]) == row["reallocations"]


def test_a_scenario_without_events_flies_alike_in_every_mode(
    plan_file: Path, one_worker: tuple[Path, list[dict[str, Any]]]
) -> None:
    from uavmrta.report.campaign import PlanJob, Sampling, fly_batch, plan_digest, sample_scenarios

    text = plan_file.read_text(encoding="utf-8")
    job = PlanJob(label="tiny", text=text, digest=plan_digest(text), robot_ids=("ra", "rb"))
    scenario = sample_scenarios(7, RUNS, Sampling(wind_m_s=(0.0, 6.0)))[3]
    none, central = (asdict(r) for r in fly_batch(job, [(scenario, "none"), (scenario, "central")]))
    assert none["run_id"] != central["run_id"] and central["replan"] == "central"
    assert {**central, "run_id": none["run_id"], "replan": "none"} == none
    assert {k: v for k, v in none.items() if k != "plan"} == {
        k: v for k, v in one_worker[1][3].items() if k != "plan"
    }


def test_two_workers_give_the_rows_of_one(
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    plan_file: Path,
    one_worker: tuple[Path, list[dict[str, Any]]],
    tmp_path: Path,
) -> None:
    code, _, err = _campaign(monkeypatch, capsys, plan_file, tmp_path / "two", "--workers", "2")
    assert code == 0, err
    assert _rows(tmp_path / "two") == one_worker[1]


def test_resume_flies_only_the_missing_runs_and_gives_the_same_rows(
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    plan_file: Path,
    one_worker: tuple[Path, list[dict[str, Any]]],
    tmp_path: Path,
) -> None:
    out = tmp_path / "resumed"
    code, _, err = _campaign(monkeypatch, capsys, plan_file, out, "--workers", "1", runs=4)
    assert code == 0, err
    assert _rows(out) == one_worker[1][:4]  # scenario k depends on the seed and k alone
    code, stdout, err = _campaign(monkeypatch, capsys, plan_file, out, "--workers", "1", "--resume")
    assert code == 0, err
    assert "4 runs already done, 2 to fly" in stdout
    assert _rows(out) == one_worker[1]
    # Nothing left: a resume of a finished campaign flies nothing and starts no cluster.
    code, stdout, err = _campaign(monkeypatch, capsys, plan_file, out, "--resume")
    assert code == 0 and "6 runs already done, 0 to fly" in stdout, err
    assert json.loads((out / "summary.json").read_text())["run_count"] == RUNS


def test_resume_refuses_a_folder_of_another_campaign(
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    plan_file: Path,
    one_worker: tuple[Path, list[dict[str, Any]]],
) -> None:
    out = one_worker[0]
    before = (out / "runs.parquet").read_bytes()
    code, _, err = run_cli(
        monkeypatch,
        capsys,
        "campaign",
        str(plan_file),
        "--runs",
        str(RUNS),
        "--seed",
        "8",
        "--out",
        str(out),
        "--resume",
    )
    assert code == 2 and "not this campaign's" in err
    assert (out / "runs.parquet").read_bytes() == before


@pytest.mark.parametrize(
    ("options", "named"),
    [
        (["--runs", "0"], "--runs"),
        (["--runs", "3", "--wind", "5:1"], "--wind"),
        (["--runs", "3", "--wind", "nan:1"], "--wind"),
        (["--runs", "3", "--wind", "6"], "--wind"),
        (["--runs", "3", "--scheduler", "localhost"], "--scheduler"),
        (["--runs", "3", "--resume", "--overwrite"], "--resume"),
        (["--runs", "3", "--scheduler", "tcp://127.0.0.1:1", "--workers", "2"], "--workers"),
        (["--runs", "3", "--loss-prob", "1.5"], "--loss-prob"),
        (["--runs", "3", "--loss-prob", "nan"], "--loss-prob"),
        (["--runs", "3", "--gps-noise", "3:1"], "--gps-noise"),
        (["--runs", "3", "--gps-noise", "-1:1"], "--gps-noise"),
        (["--runs", "3", "--replan", "none", "--replan", "sometimes"], "--replan"),
        (["--runs", "3", "--replan", "central,bogus"], "--replan"),
        (["--runs", "3", "--events", "no-such-events.yaml"], "--events"),
    ],
)
def test_bad_options_exit_2_naming_the_option(
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    plan_file: Path,
    tmp_path: Path,
    options: list[str],
    named: str,
) -> None:
    code, _, err = run_cli(
        monkeypatch, capsys, "campaign", str(plan_file), *options, "--out", str(tmp_path / "o")
    )
    assert code == 2 and named in err and "Traceback" not in err
    assert not (tmp_path / "o" / "runs.parquet").exists()


@pytest.mark.parametrize(
    ("text", "named"),
    [
        ("events:\n  - {at: 5, lose: nobody}\n", "events[0].lose"),
        ("events:\n  - {at: -1, lose: ra}\n", "events[0].at"),
        ("not: [an, events, file]\n", "events"),
    ],
)
def test_an_events_file_that_does_not_fit_the_plan_exits_2_naming_it(
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    plan_file: Path,
    tmp_path: Path,
    text: str,
    named: str,
) -> None:
    events = tmp_path / "events.yaml"
    events.write_text(text)
    code, _, err = run_cli(
        monkeypatch, capsys, "campaign", str(plan_file), "--runs", "2", "--events", str(events),
        "--out", str(tmp_path / "o"),
    )  # fmt: skip
    assert code == 2 and "--events" in err and named in err and "Traceback" not in err, err
    assert not (tmp_path / "o").exists()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def dask_cluster(tmp_path: Path) -> Iterator[str]:
    """A real ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1."""
    with _dask_processes(tmp_path) as address:
        yield address


@contextmanager
def _dask_processes(tmp_path: Path, *worker_options: str) -> Iterator[str]:
    """Run a ``dask scheduler`` and two ``dask worker`` processes (each given
    ``worker_options``) on 127.0.0.1; yield the scheduler's address once both workers are in."""
    from distributed import Client

    address = f"tcp://127.0.0.1:{_free_port()}"
    port = address.rsplit(":", 1)[1]
    common = ["--no-dashboard"]
    dask = [sys.executable, "-m", "dask"]
    env = dict(os.environ)
    processes = []
    logs = [open(tmp_path / f"dask{n}.log", "w") for n in range(3)]  # noqa: SIM115
    try:
        processes.append(
            subprocess.Popen(
                [*dask, "scheduler", "--host", "127.0.0.1", "--port", port, *common],
                env=env,
                stdout=logs[0],
                stderr=subprocess.STDOUT,
            )
        )
        for n in (1, 2):
            processes.append(
                subprocess.Popen(
                    [
                        *dask,
                        "worker",
                        address,
                        "--nthreads",
                        "1",
                        "--host",
                        "127.0.0.1",
                        *common,
                        *worker_options,
                    ],
                    env=env,
                    stdout=logs[n],
                    stderr=subprocess.STDOUT,
                )
            )
        with Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=120)
        yield address
    finally:
        for process in reversed(processes):
            process.terminate()
        for process in processes:
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        for log in logs:
            log.close()


def test_a_separate_scheduler_and_workers_give_the_rows_of_the_embedded_cluster(
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    plan_file: Path,
    one_worker: tuple[Path, list[dict[str, Any]]],
    dask_cluster: str,
    tmp_path: Path,
) -> None:
    code, _, err = _campaign(
        monkeypatch, capsys, plan_file, tmp_path / "tcp", "--scheduler", dask_cluster
    )
    assert code == 0, err
    assert _rows(tmp_path / "tcp") == one_worker[1]


def test_an_unreachable_scheduler_exits_2(
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    plan_file: Path,
    tmp_path: Path,
) -> None:
    from uavmrta.cli import campaign

    monkeypatch.setattr(campaign, "SCHEDULER_TIMEOUT_S", 2)
    code, _, err = _campaign(
        monkeypatch,
        capsys,
        plan_file,
        tmp_path / "o",
        "--scheduler",
        f"tcp://127.0.0.1:{_free_port()}",
    )
    assert code == 2 and "cannot reach the Dask scheduler" in err, err


KILLER = """
# Preloaded in each test worker: the first batch any worker starts kills that worker's
# process (SIGKILL, as the OOM killer or a lost machine would), once for the whole cluster.
import os
import signal

import uavmrta.report.campaign as campaign

# Dask imports a preload file twice (nanny and worker): wrap the real function, once.
_fly_batch = getattr(campaign.fly_batch, "unwrapped", campaign.fly_batch)


def fly_batch(job, runs):
    try:
        marker = os.open({marker!r}, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        marker = None
    if marker is None:  # the kill is done: fly as usual
        return _fly_batch(job, runs)
    os.write(marker, str(os.getpid()).encode())
    os.close(marker)
    os.kill(os.getpid(), signal.SIGKILL)


fly_batch.unwrapped = _fly_batch
campaign.fly_batch = fly_batch
"""


def test_a_worker_killed_mid_campaign_loses_no_run(
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    plan_file: Path,
    one_worker: tuple[Path, list[dict[str, Any]]],
    tmp_path: Path,
) -> None:
    # No timing: the kill happens inside the first task, whenever it runs; Dask gives that
    # batch to a worker still alive (or to the one the nanny restarted).
    marker = tmp_path / "killed"
    preload = tmp_path / "kill_first_batch.py"
    preload.write_text(KILLER.format(marker=str(marker)))
    with _dask_processes(tmp_path, "--preload", str(preload)) as address:
        code, _, err = _campaign(
            monkeypatch, capsys, plan_file, tmp_path / "out", "--scheduler", address
        )
    assert code == 0, err
    killed = int(marker.read_text())
    with pytest.raises(ProcessLookupError):
        os.kill(killed, 0)  # that worker process is gone
    assert _rows(tmp_path / "out") == one_worker[1]
