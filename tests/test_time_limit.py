"""``--time-limit`` counts the whole command, and the first run says it compiles the kernels.

No assertion here is on a duration: the machine may be loaded. What is asserted is the budget's
arithmetic as the plan records it, and which messages appear.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest
from numba import njit

from helpers import random_problem
from helpers import run_cli as run
from uavmrta.cli import command_started, process_started
from uavmrta.cli.app import COMPILING, announce_compiling
from uavmrta.planning.planner import MIN_SOLVER_SLICE_S, solve, solver_seconds


def test_the_solver_gets_what_start_up_and_the_reserve_leave():
    assert solver_seconds(2.0, 0.5, 0.2) == pytest.approx(1.3)
    assert solver_seconds(2.0, 1.9, 0.2) == MIN_SOLVER_SLICE_S
    assert solver_seconds(1.0, 100.0, 0.0) == MIN_SOLVER_SLICE_S


def test_a_limit_start_up_already_used_still_gives_a_checked_plan():
    problem = random_problem(0, sites=8, tasks=10, robots=3)
    started = time.monotonic() - 100.0  # "start-up" took 100 s of a 1 s limit
    result, report = solve(problem, time_limit=1.0, started=started, reserve_s=0.1)
    assert report.ok
    assert result.stats["time_limit_s"] == 1.0
    assert result.stats["solver_time_s"] == MIN_SOLVER_SLICE_S
    # Spent before the solver: start-up, and on a cold cache the compilation it leaves out.
    spent = result.stats["startup_s"] + result.stats.get("compile_s", 0.0)
    assert spent >= 100.0 and result.stats["reserve_s"] == 0.1


def test_without_a_start_the_limit_is_the_solvers():
    problem = random_problem(1, sites=6, tasks=6, robots=2)
    result, _ = solve(problem, time_limit=0.3)
    assert result.stats["time_limit_s"] == 0.3 and result.stats["solver_time_s"] == 0.3
    assert "startup_s" not in result.stats
    result, _ = solve(problem, options={"generations": 3})
    assert "time_limit_s" not in result.stats


def _budget(path) -> dict[str, float]:
    stats = json.loads(path.read_text())["solver"]["stats"]
    keys = ("time_limit_s", "solver_time_s", "startup_s", "reserve_s", "compile_s")
    return {k: stats[k] for k in keys if k in stats}


def test_the_plan_records_the_split_of_the_limit(monkeypatch, capsys, tmp_path):
    out_file = tmp_path / "p.json"
    code, _, _ = run(monkeypatch, capsys, "plan", "--time-limit", "30", "--out", str(out_file))
    assert code == 0
    budget = _budget(out_file)
    assert budget["time_limit_s"] == 30.0 and 0.0 < budget["startup_s"] < 30.0
    left = budget["time_limit_s"] - budget["startup_s"] - budget["reserve_s"]
    assert budget["solver_time_s"] == pytest.approx(max(MIN_SOLVER_SLICE_S, left), abs=1e-3)
    assert budget["reserve_s"] > 0.0


def test_a_limit_shorter_than_start_up_still_writes_a_checked_plan(monkeypatch, capsys, tmp_path):
    out_file = tmp_path / "p.json"
    monkeypatch.setattr("uavmrta.cli.plan.command_started", lambda: time.monotonic() - 50.0)
    code, _, _ = run(monkeypatch, capsys, "plan", "--time-limit", "1", "--out", str(out_file))
    assert code == 0
    budget = _budget(out_file)
    spent = budget["startup_s"] + budget.get("compile_s", 0.0)
    assert budget["solver_time_s"] == MIN_SOLVER_SLICE_S and spent >= 50.0
    code, out, _ = run(monkeypatch, capsys, "check", str(out_file))
    assert code == 0 and "valid" in out


def test_the_console_command_counts_from_the_process_start(tmp_path):
    out_file = tmp_path / "p.json"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    done = subprocess.run(
        [sys.executable, "-m", "uavmrta", "plan", "--time-limit", "2", "--out", str(out_file)],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert COMPILING not in done.stderr  # the kernels were compiled by an earlier test
    budget = _budget(out_file)
    assert budget["time_limit_s"] == 2.0 and budget["startup_s"] > 0.0
    left = budget["time_limit_s"] - budget["startup_s"] - budget["reserve_s"]
    assert budget["solver_time_s"] == pytest.approx(max(MIN_SOLVER_SLICE_S, left), abs=1e-3)


def test_process_start_is_before_now_and_a_command_in_process_starts_now(monkeypatch):
    now = time.monotonic()
    assert now - 10.0 <= process_started(now) <= now
    monkeypatch.setattr("uavmrta.cli._started", None)  # no `main` ran in this process
    before = time.monotonic()
    assert before <= command_started() <= time.monotonic()


def test_the_first_compilation_is_announced_once():
    said: list[str] = []

    @njit(cache=False)
    def twice(x: float) -> float:
        return 2.0 * x

    @njit(cache=False)
    def thrice(x: float) -> float:
        return 3.0 * x

    with announce_compiling(said.append):
        assert twice(1.0) == 2.0 and thrice(1.0) == 3.0  # two compilations, one message
        assert twice(2.0) == 4.0
    assert said == [COMPILING]


def test_kernels_already_compiled_or_cached_are_not_announced():
    from uavmrta.planning.planner import compile_kernels

    compile_kernels()  # loaded from numba's cache, or compiled here, outside the listener
    problem = random_problem(2, sites=6, tasks=6, robots=2)
    said: list[str] = []
    with announce_compiling(said.append):
        solve(problem, options={"generations": 2, "iterations": 10})
    assert said == []


def test_compiling_kernels_is_not_counted_in_the_time_limit(monkeypatch):
    import time

    from uavmrta.planning import planner

    now = time.monotonic()
    started = now - 30.0  # 30 s ago, 29 of them compiling; an earlier command's compile not
    spans = [(started - 50.0, started - 40.0), (started + 0.5, started + 29.5)]
    monkeypatch.setattr(planner.COMPILE_CLOCK, "spans", spans)
    granted, stats = planner._solver_budget(2.0, started, 0.1)
    assert stats["compile_s"] == pytest.approx(29.0)
    assert stats["startup_s"] == pytest.approx(1.0, abs=0.5)
    assert granted == pytest.approx(2.0 - stats["startup_s"] - 0.1, abs=1e-3)
