"""``uavmrta campaign``: the same run ids give the same rows on 1 worker, 2 workers, after a
resume, and on a separate Dask scheduler with its workers over TCP; bad options exit 2."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from collections.abc import Iterator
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


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def dask_cluster(tmp_path: Path) -> Iterator[str]:
    """A real ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1."""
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
                    [*dask, "worker", address, "--nthreads", "1", "--host", "127.0.0.1", *common],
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
