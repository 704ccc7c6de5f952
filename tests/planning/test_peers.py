"""The peer adapters (OR-Tools, PyVRP): checked plans, sensors, budgets, and a missing extra."""

from __future__ import annotations

import sys
import threading
import time

import pytest

from helpers import random_problem
from uavmrta.errors import InfeasibleError, MissingExtraError
from uavmrta.planning.planner import solve

SECONDS = 0.3


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("objective", ["minsum", "minmax"])
@pytest.mark.parametrize("budget_slack", [None, 1.3])
def test_ortools_plans_pass_the_checker(seed, objective, budget_slack):
    pytest.importorskip("ortools")
    problem = random_problem(
        seed, sites=9, tasks=14, robots=3, objective=objective, budget_slack=budget_slack
    )
    try:
        result, report = solve(problem, solver="ortools", time_limit=SECONDS)
    except InfeasibleError:
        assert budget_slack is not None  # only budgets can make a plan impossible here
        return
    assert report.ok  # solve() raises on any violation; the sensors held
    assert all(k >= 0 for k in result.plan.assignment)
    assert result.run_time_s < SECONDS + 0.5


@pytest.mark.filterwarnings("ignore::UserWarning")  # PyVRP warns on instances with no plan
@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("budget_slack", [None, 1.3])
def test_pyvrp_plans_pass_the_checker(seed, budget_slack):
    pytest.importorskip("pyvrp")
    problem = random_problem(seed, sites=9, tasks=14, robots=3, budget_slack=budget_slack)
    try:
        result, report = solve(problem, solver="pyvrp", time_limit=SECONDS)
    except InfeasibleError:
        assert budget_slack is not None
        return
    assert report.ok
    assert all(k >= 0 for k in result.plan.assignment)


@pytest.mark.parametrize("solver", ["ortools", "pyvrp"])
def test_peers_reach_the_optimum_on_a_small_mission(solver):
    pytest.importorskip(solver)
    problem = random_problem(2, sites=6, tasks=8, robots=3)
    _, exact = solve(problem, solver="brute-force")
    _, peer = solve(problem, solver=solver, time_limit=SECONDS)
    assert peer.objective_value == pytest.approx(exact.objective_value, rel=1e-6)


def test_pyvrp_refuses_minmax():
    pytest.importorskip("pyvrp")
    with pytest.raises(ValueError, match="no MinMax objective"):
        solve(random_problem(0, sites=5, tasks=5, robots=2, objective="minmax"), solver="pyvrp")


@pytest.mark.parametrize("solver", ["ortools", "pyvrp"])
def test_a_missing_extra_names_it(solver, monkeypatch):
    for name in [m for m in sys.modules if m == solver or m.startswith(f"{solver}.")]:
        monkeypatch.setitem(sys.modules, name, None)  # import fails as if not installed
    monkeypatch.setitem(sys.modules, solver, None)
    with pytest.raises(MissingExtraError, match=r"pip install 'uavmrta\[peers\]'"):
        solve(random_problem(0, sites=4, tasks=4, robots=2), solver=solver)


def test_a_missing_extra_exits_2_through_the_cli(monkeypatch, tmp_path, capsys):
    from uavmrta import cli

    for name in [m for m in sys.modules if m == "ortools" or m.startswith("ortools.")]:
        monkeypatch.setitem(sys.modules, name, None)
    monkeypatch.setitem(sys.modules, "ortools", None)
    out = tmp_path / "plan.json"
    monkeypatch.setattr(sys, "argv", ["uavmrta", "plan", "--solver", "ortools", "--out", str(out)])
    with pytest.raises(SystemExit) as exit_:
        cli.main()
    assert exit_.value.code == 2
    assert "uavmrta[peers]" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("when", ["before", "during"])
@pytest.mark.parametrize("solver", ["ortools", "pyvrp"])
def test_peers_stop_with_their_best_plan_checked(solver, when):
    """OR-Tools stops at its next solution, PyVRP at its next iteration: both long before 60 s."""
    pytest.importorskip(solver)
    problem = random_problem(5, sites=60, tasks=120, robots=6)
    stop = threading.Event()
    if when == "before":
        stop.set()
    else:
        timer = threading.Timer(0.5, stop.set)
        timer.daemon = True
        timer.start()
    started = time.perf_counter()
    result, report = solve(problem, solver=solver, time_limit=60, stop=stop)
    assert time.perf_counter() - started < 30
    assert result.interrupted and report.ok


@pytest.mark.parametrize("solver", ["ortools", "pyvrp"])
def test_peers_not_stopped_are_not_interrupted(solver):
    pytest.importorskip(solver)
    result, report = solve(
        random_problem(5, sites=8, tasks=12, robots=3),
        solver=solver,
        time_limit=0.3,
        stop=threading.Event(),
    )
    assert report.ok and not result.interrupted


def test_ortools_asked_to_stop_before_its_first_plan_raises_keyboard_interrupt():
    """Budgets under which OR-Tools finds no plan: stopped, it has none to give."""
    pytest.importorskip("ortools")
    problem = random_problem(5, sites=60, tasks=120, robots=6, budget_slack=1.5)
    with pytest.raises(InfeasibleError):
        solve(problem, solver="ortools", time_limit=0.5)
    stop = threading.Event()
    stop.set()
    with pytest.raises(KeyboardInterrupt):
        solve(problem, solver="ortools", time_limit=0.5, stop=stop)
