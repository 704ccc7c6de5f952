"""The MILP against brute force, the checker, the GA, a time limit, a stop request and
infeasible budgets; both formulations (route columns, arcs with GSECs) and the earlier MTZ."""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import threading
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from helpers import random_problem
from uavmrta.errors import InfeasibleError, SolverError
from uavmrta.planning.checker import check_plan
from uavmrta.planning.plan import Plan
from uavmrta.planning.planner import solve
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers import milp
from uavmrta.planning.solvers.milp import (
    _canonical,
    _route_layout,
    _start_values,
    _usable_start,
    solve_milp,
)
from uavmrta.planning.solvers.milp.highs import HighsProcess, HighsProcessError

COLD = {"warm_start": "none"}  # the MILP on its own: brute force checks the model, not the GA
MODELS = {
    "routes": {"formulation": "routes"},
    "gsec": {"formulation": "arcs"},
    "mtz": {"formulation": "arcs", "subtours": "mtz"},
}


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("objective", ["minsum", "minmax"])
@pytest.mark.parametrize("budget_slack", [None, 1.1])
@pytest.mark.parametrize("model", list(MODELS))
def test_milp_equals_brute_force_on_tiny_missions(seed, objective, budget_slack, model):
    problem = random_problem(
        seed,
        sites=6,
        tasks=int(4 + seed % 4),
        robots=3,
        objective=objective,
        budget_slack=budget_slack,
    )
    options = {**COLD, **MODELS[model]}
    try:
        _, exact = solve(problem, solver="brute-force")
    except InfeasibleError:
        with pytest.raises(InfeasibleError, match="MILP proves"):
            solve(problem, solver="milp", options=options)
        return
    result, report = solve(problem, solver="milp", options=options)
    assert result.stats["formulation"] == MODELS[model]["formulation"]
    assert report.objective_value == pytest.approx(exact.objective_value, rel=1e-6)
    assert result.stats["status"] == "optimal"
    assert result.stats["gap"] <= 1e-6
    assert result.stats["objective_bound"] == pytest.approx(exact.objective_value, rel=1e-6)
    assert result.stats["objective"] == report.objective_value  # of the final plan
    if objective == "minmax":  # the second solve breaks ties by the sum, as brute force does
        assert result.stats["minmax_tie_break"] == "optimal"
        assert sum(report.route_costs) == pytest.approx(sum(exact.route_costs), rel=1e-6)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 100_000),
    sites=st.integers(2, 9),
    robots=st.integers(1, 4),
    objective=st.sampled_from(["minsum", "minmax"]),
    budget_slack=st.sampled_from([None, 1.0, 1.5]),
    formulation=st.sampled_from(["routes", "arcs"]),
)
def test_milp_plans_pass_the_checker(seed, sites, robots, objective, budget_slack, formulation):
    problem = random_problem(
        seed,
        sites=sites,
        tasks=2 * sites,
        robots=robots,
        objective=objective,
        budget_slack=budget_slack,
    )
    try:
        result, report = solve(problem, solver="milp", options={**COLD, "formulation": formulation})
    except InfeasibleError:
        return  # proven: budgets too tight for the tasks
    assert report.ok
    assert check_plan(problem, result.plan).ok
    assert all(k >= 0 for k in result.plan.assignment)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("objective", ["minsum", "minmax"])
def test_ga_and_milp_agree_on_small_missions(seed, objective):
    problem = random_problem(seed, sites=8, tasks=12, robots=3, objective=objective)
    _, milp = solve(problem, solver="milp", options=COLD)
    _, ga = solve(problem, solver="ga-lns", seed=seed)
    assert ga.objective_value == pytest.approx(milp.objective_value, rel=1e-6)


def test_a_time_limit_returns_the_incumbent_with_its_gap():
    problem = random_problem(11, sites=31, tasks=60, robots=6, objective="minmax")
    result, report = solve(
        problem, solver="milp", time_limit=1.5, options={"warm_start": "ga-paper"}
    )
    assert report.ok
    stats = result.stats
    assert stats["status"] == "time limit"
    assert 0 < stats["gap"] <= 1
    assert stats["objective_bound"] <= report.objective_value + 1e-9
    assert report.objective_value <= stats["start_objective"] + 1e-9  # never worse than the GA
    assert stats["formulation"] == "arcs"  # 31 sites: too many for route columns
    assert result.run_time_s < 1.5 * 1.05 + 0.3  # model building is inside the limit


def test_a_stop_request_returns_the_best_plan_so_far():
    problem = random_problem(5, sites=30, tasks=60, robots=6)
    stop = threading.Event()
    timer = threading.Timer(0.3, stop.set)
    started = time.perf_counter()
    timer.start()
    result = solve_milp(
        problem,
        rng=np.random.default_rng(0),
        time_limit=30.0,
        options={"warm_start": "ga-paper"},
        stop=stop,
    )
    assert time.perf_counter() - started < 10  # far from the 30 s limit
    assert result.stats["interrupted"] is True
    assert result.stats["status"] == "interrupted"
    assert check_plan(problem, result.plan).ok


def test_a_stop_during_the_warm_start_returns_its_plan_without_building_the_model():
    problem = random_problem(5, sites=30, tasks=60, robots=6)
    stop = threading.Event()
    timer = threading.Timer(0.3, stop.set)
    timer.start()
    result = solve_milp(
        problem, rng=np.random.default_rng(0), time_limit=30.0, options={}, stop=stop
    )  # the warm start, ga-lns, has 10% of the limit: 3 s
    assert result.stats["status"] == "interrupted" and result.interrupted
    assert result.stats["highs_status"] == "not run" and result.stats["columns"] is None
    assert result.stats["objective_bound"] is None and result.stats["gap"] is None
    report = check_plan(problem, result.plan)
    assert report.ok and report.objective_value == pytest.approx(result.stats["objective"])


def test_a_stop_before_any_plan_raises_keyboard_interrupt():
    stop = threading.Event()
    stop.set()
    with pytest.raises(KeyboardInterrupt):
        solve_milp(
            random_problem(2, sites=8, tasks=12, robots=3),
            rng=np.random.default_rng(0),
            options=COLD,
            stop=stop,
        )


def test_identical_robots_keep_the_optimum():
    # three copies of one robot: symmetry breaking must not cut off the brute-force optimum
    base = random_problem(3, sites=6, tasks=7, robots=1)
    for objective in ("minsum", "minmax"):
        problem = base.replaced(
            objective=objective,
            cost=np.repeat(base.cost, 3, axis=0),
            carries=np.repeat(base.carries, 3, axis=0),
            budget=np.repeat(base.budget, 3),
            robot_ids=("a", "b", "c"),
        )
        _, exact = solve(problem, solver="brute-force")
        for model in MODELS.values():
            _, report = solve(problem, solver="milp", options={**COLD, **model})
            assert report.objective_value == pytest.approx(exact.objective_value, rel=1e-6)
        # a start with the longest route on the last copy is permuted, not rejected
        start, _ = solve(problem, solver="ga-paper")
        reversed_plan = Plan.of(start.plan.routes[::-1], [2 - k for k in start.plan.assignment])
        canonical = _canonical(problem, reversed_plan)
        assert check_plan(problem, canonical).ok
        costs = check_plan(problem, canonical).route_costs
        assert list(costs) == sorted(costs, reverse=True)
        result, report = solve(problem, solver="milp", options={"start_plan": reversed_plan})
        assert result.stats["start_objective"] == pytest.approx(
            check_plan(problem, reversed_plan).objective_value
        )
        assert report.objective_value == pytest.approx(exact.objective_value, rel=1e-6)


def test_a_given_start_plan_is_used():
    problem = random_problem(4, sites=10, tasks=16, robots=3)
    start, _ = solve(problem, solver="ga-paper", options={"population": 20, "generations": 5})
    result, report = solve(problem, solver="milp", options={"start_plan": start.plan})
    assert result.stats["start_objective"] == pytest.approx(
        check_plan(problem, start.plan).objective_value
    )
    assert report.objective_value <= result.stats["start_objective"] + 1e-9


def test_unknown_options_are_refused():
    with pytest.raises(ValueError, match="no option population"):
        solve(
            random_problem(0, sites=4, tasks=4, robots=2), solver="milp", options={"population": 3}
        )


def test_infeasible_budgets_are_proven_infeasible():
    # each round trip (2) fits the budget 3, both sites together (4) do not
    cost = np.array([[[0, 1, 1], [1, 0, 2], [1, 2, 0]]], dtype=float)
    problem = ProblemData.build(
        name="tight",
        objective="minsum",
        cost=cost,
        carries=np.array([[True]]),
        task_site=np.array([1, 2]),
        task_measurement=np.array([0, 0]),
        budget=np.array([3.0]),
        site_ids=("d", "a", "b"),
        robot_ids=("r0",),
        measurement_ids=("m",),
    )
    with pytest.raises(InfeasibleError, match="MILP proves that no plan meets every budget"):
        solve(problem, solver="milp")


def test_laugui_optima(laugui):
    from uavmrta.planning.mission_problem import problem_from_mission

    for objective, optimum in (("minsum", 68), ("minmax", 24)):
        problem, _ = problem_from_mission(laugui, objective=objective)
        result, report = solve(problem, solver="milp", options=COLD)
        assert report.objective_value == optimum
        assert result.stats["status"] == "optimal"


def _square_problem(budget: float = np.inf) -> ProblemData:
    """Three identical robots; sites 1-3 at the corners of a unit square with the depot at the
    fourth (cheapest tour 4, the order 1, 3, 2 costs 2 + 2 sqrt 2), site 4 at 2.2 (tour 4.4)."""
    xy = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [2.2, 0]], dtype=float)
    cost = np.linalg.norm(xy[:, None] - xy[None], axis=2)
    return ProblemData.build(
        name="square",
        objective="minsum",
        cost=np.repeat(cost[None], 3, axis=0),
        carries=np.ones((3, 1), dtype=bool),
        task_site=np.array([1, 2, 3, 4]),
        task_measurement=np.zeros(4, dtype=np.int64),
        budget=np.full(3, budget),
        site_ids=("d", "a", "b", "c", "e"),
        robot_ids=("r0", "r1", "r2"),
        measurement_ids=("m",),
    )


def test_a_route_model_start_meets_the_symmetry_rows():
    # by its own order robot 0's route (4.83) is longer than robot 1's (4.4), by the columns
    # (the cheapest tour of each site set) shorter (4 < 4.4): the start must follow the columns
    problem = _square_problem()
    start = Plan.of([[1, 3, 2], [4], []], [0, 0, 0, 1])
    assert check_plan(problem, start).ok
    model, rows = _route_layout(problem)
    usable = _usable_start(problem, model, start)
    assert usable is not None
    value = _start_values(problem, model, usable)
    activity = rows.csr(model.num_cols) @ value
    assert (activity <= np.array(rows.upper) + 1e-9).all()
    assert (activity >= np.array(rows.lower) - 1e-9).all()
    _, exact = solve(problem, solver="brute-force")
    _, report = solve(problem, solver="milp", options={"start_plan": start})
    assert report.objective_value == pytest.approx(exact.objective_value, rel=1e-6)


@pytest.mark.parametrize("model", list(MODELS))
def test_a_start_the_model_cannot_take_is_skipped(model):
    problem = _square_problem()
    exact, _ = solve(problem, solver="brute-force")
    exact_value = check_plan(problem, exact.plan).objective_value
    options = {**COLD, **MODELS[model]}
    # a bare visit: robot 0 flies over site 4 (its task goes to robot 1), which the checker
    # allows but the model, with neither arc nor column for it, cannot encode
    bare = Plan.of([[1, 2, 3, 4], [4], []], [0, 0, 0, 1])
    bare_problem = problem.replaced(
        carries=np.array([[True, False], [True, True], [True, True]]),
        measurement_ids=("m", "n"),
        task_measurement=np.array([0, 0, 0, 1]),
    )
    assert check_plan(bare_problem, bare).ok
    _, bare_exact = solve(bare_problem, solver="brute-force")
    result, report = solve(bare_problem, solver="milp", options={**options, "start_plan": bare})
    assert report.objective_value == pytest.approx(bare_exact.objective_value, rel=1e-6)
    assert result.stats["start_objective"] is None
    # a budget broken within the checker's tolerance (1e-6) but beyond the model's: the
    # optimum (one robot flies all four sites) no longer fits
    tight = problem.replaced(budget=np.full(3, exact_value * (1 - 5e-7)))
    over = exact.plan
    assert check_plan(tight, over).ok
    _, tight_exact = solve(tight, solver="brute-force")
    assert tight_exact.objective_value > exact_value + 1e-3
    result, report = solve(tight, solver="milp", options={**options, "start_plan": over})
    assert report.objective_value == pytest.approx(tight_exact.objective_value, rel=1e-6)
    assert result.stats["status"] == "optimal"


def test_no_dual_bound_is_none_not_infinity():
    # 0.05 s on 31 sites: HiGHS stops with the start and, as a rule, no dual bound yet
    problem = random_problem(11, sites=31, tasks=60, robots=6, objective="minmax")
    start, _ = solve(problem, solver="ga-paper", options={"population": 20, "generations": 5})
    result = solve_milp(
        problem, rng=np.random.default_rng(0), time_limit=0.05, options={"start_plan": start.plan}
    )
    stats = result.stats
    json.dumps(stats, allow_nan=False)  # what a plan file can hold
    assert (stats["objective_bound"] is None) == (stats["gap"] is None)
    assert check_plan(problem, result.plan).ok


def test_an_infeasible_verdict_keeps_the_plan_in_hand(monkeypatch):
    # HiGHS calling the model infeasible while a checked start is in hand is its tolerances
    # speaking: the start comes back, unproven, rather than an InfeasibleError
    import highspy

    problem = random_problem(2, sites=6, tasks=6, robots=2)
    start, _ = solve(problem, solver="brute-force")
    verdict = (highspy.HighsModelStatus.kInfeasible, _Info(), None)
    monkeypatch.setattr(milp._Solver, "_run", lambda self, h, start, left: verdict)
    result = solve_milp(problem, rng=np.random.default_rng(0), options={"start_plan": start.plan})
    assert result.plan == start.plan
    assert result.stats["status"] == "unproven"
    assert result.stats["highs_status"] == "infeasible"
    with pytest.raises(InfeasibleError, match="MILP proves"):
        solve_milp(problem, rng=np.random.default_rng(0), options=COLD)


class _Info:
    mip_node_count = 0
    mip_dual_bound = -np.inf


# --- the arc model's MIP in a child process (uavmrta.planning.solvers.milp.highs) ---


def _spy_child(monkeypatch, before=None):
    """Record the child solves; ``before(process)`` runs once the child is up, before each."""
    calls = []
    original = HighsProcess.solve

    def solve(self, job, deadline=None, stop=None):
        calls.append(job["num_col"])
        if before is not None:
            self.start()
            before(self)
        return original(self, job, deadline, stop)

    monkeypatch.setattr(HighsProcess, "solve", solve)
    return calls


@pytest.mark.parametrize("objective", ["minsum", "minmax"])
def test_the_arc_model_solves_in_a_child_process_with_a_time_limit(monkeypatch, objective):
    problem = random_problem(3, sites=8, tasks=12, robots=3, objective=objective)
    calls = _spy_child(monkeypatch)
    options = {**COLD, "formulation": "arcs"}
    result, report = solve(problem, solver="milp", time_limit=20.0, options=options)
    assert calls and calls[0] == result.stats["columns"]  # the arc MIP ran in the child
    _, exact = solve(problem, solver="brute-force")
    assert report.ok
    assert report.objective_value == pytest.approx(exact.objective_value, rel=1e-6)
    stats = result.stats
    assert stats["status"] == "optimal"
    assert stats["gap"] <= 1e-6
    assert stats["objective_bound"] == pytest.approx(exact.objective_value, rel=1e-6)
    if objective == "minmax":  # the tie-break's second solve, in the child too
        assert stats["minmax_tie_break"] == "optimal"
        assert sum(report.route_costs) == pytest.approx(sum(exact.route_costs), rel=1e-6)
    assert not multiprocessing.active_children()


def test_without_limit_nor_stop_the_arc_model_solves_in_process(monkeypatch):
    calls = _spy_child(monkeypatch)
    problem = random_problem(3, sites=6, tasks=8, robots=2)
    result, report = solve(problem, solver="milp", options={**COLD, "formulation": "arcs"})
    assert report.ok and result.stats["status"] == "optimal"
    assert not calls


def test_a_stop_kills_the_child_within_its_mip(monkeypatch):
    problem = random_problem(11, sites=31, tasks=60, robots=6, objective="minmax")
    stop = threading.Event()
    asked: list[float] = []

    def stop_soon(process):
        if not asked:
            asked.append(time.perf_counter() + 0.5)
            threading.Timer(0.5, stop.set).start()

    start, _ = solve(problem, solver="ga-paper", options={"population": 20, "generations": 5})
    calls = _spy_child(monkeypatch, stop_soon)
    result, report = solve(
        problem, solver="milp", time_limit=5.0, options={"start_plan": start.plan}, stop=stop
    )
    latency = time.perf_counter() - asked[0]
    assert calls
    assert latency < 1.5  # the child is killed, not waited for (the MIP has 5 s)
    assert result.stats["status"] == "interrupted"
    assert report.ok
    assert report.objective_value <= result.stats["start_objective"] + 1e-9
    assert not multiprocessing.active_children()


def test_a_child_that_does_not_return_is_killed_at_the_deadline(monkeypatch):
    # a stopped (SIGSTOP) child neither reports nor returns: the deadline alone ends the solve
    problem = random_problem(11, sites=31, tasks=60, robots=6)
    start, _ = solve(problem, solver="ga-paper", options={"population": 20, "generations": 5})
    calls = _spy_child(monkeypatch, lambda process: os.kill(process._process.pid, signal.SIGSTOP))
    started = time.perf_counter()
    result, report = solve(
        problem, solver="milp", time_limit=1.5, options={"start_plan": start.plan}
    )
    assert time.perf_counter() - started < 3.0  # without the kill: never
    assert calls
    assert result.stats["status"] == "time limit"
    assert report.ok
    assert report.objective_value == pytest.approx(result.stats["start_objective"])  # the start
    assert not multiprocessing.active_children()


def test_a_child_that_dies_keeps_the_plan_in_hand_unproven(monkeypatch):
    problem = random_problem(11, sites=31, tasks=60, robots=6)
    start, _ = solve(problem, solver="ga-paper", options={"population": 20, "generations": 5})
    _spy_child(monkeypatch, lambda process: os.kill(process._process.pid, signal.SIGKILL))
    result, report = solve(
        problem, solver="milp", time_limit=5.0, options={"start_plan": start.plan}
    )
    assert result.stats["status"] == "unproven" and result.stats["highs_status"] == "error"
    assert report.ok
    assert report.objective_value == pytest.approx(result.stats["start_objective"])
    assert not multiprocessing.active_children()


def test_a_child_that_dies_before_any_plan_is_a_solver_error(monkeypatch):
    problem = random_problem(11, sites=31, tasks=60, robots=6)
    _spy_child(monkeypatch, lambda process: os.kill(process._process.pid, signal.SIGKILL))
    with pytest.raises(SolverError, match="killed by signal 9"):
        solve(problem, solver="milp", time_limit=5.0, options=COLD)
    assert not multiprocessing.active_children()


def _knapsack_job(n: int = 3) -> dict:
    """A tiny MIP as `HighsProcess` takes it: max sum x subject to sum x <= 1.5, x binary."""
    return {
        "num_col": n,
        "num_row": 1,
        "col_cost": -np.ones(n),
        "col_lower": np.zeros(n),
        "col_upper": np.ones(n),
        "row_lower": np.array([-np.inf]),
        "row_upper": np.array([1.5]),
        "a_start": np.arange(n + 1, dtype=np.int32),
        "a_index": np.zeros(n, dtype=np.int32),
        "a_value": np.ones(n),
        "integrality": np.ones(n, dtype=np.int8),
        "cuts": None,
        "options": {"threads": 1},
        "start": None,
    }


def test_the_child_solves_job_after_job():
    with HighsProcess() as child:
        first = child.solve(_knapsack_job(), deadline=time.perf_counter() + 10)
        job = _knapsack_job()
        # a cut x0 + x1 + x2 <= 0.5 leaves only zero
        job["cuts"] = {
            "lower": np.array([-np.inf]),
            "upper": np.array([0.5]),
            "start": np.array([0], dtype=np.int32),
            "index": np.arange(3, dtype=np.int32),
            "value": np.ones(3),
        }
        second = child.solve(job, stop=threading.Event())
    assert first.status == "kOptimal" and first.objective_function_value == pytest.approx(-1)
    assert second.status == "kOptimal" and second.objective_function_value == pytest.approx(0)
    assert second.primal_solution_status == 2 and list(second.col_value) == [0, 0, 0]
    assert not multiprocessing.active_children()


def test_a_child_that_dies_gives_a_clear_error():
    with HighsProcess() as child:
        child.start()
        os.kill(child._process.pid, signal.SIGKILL)
        with pytest.raises(HighsProcessError, match=r"ended during a solve \(killed by signal 9"):
            child.solve(_knapsack_job(), deadline=time.perf_counter() + 10)
    assert not multiprocessing.active_children()


def test_a_keyboard_interrupt_in_the_parent_leaves_no_child():
    class Interrupting(threading.Event):
        def is_set(self) -> bool:  # the second Ctrl-C, raised in the waiting thread
            raise KeyboardInterrupt

    child = HighsProcess()
    try:
        child.start()
        os.kill(child._process.pid, signal.SIGSTOP)  # a MIP that would not return
        with pytest.raises(KeyboardInterrupt):
            child.solve(_knapsack_job(), stop=Interrupting())
        assert not multiprocessing.active_children()  # solve itself killed the child
    finally:
        child.close()  # (a stopped child left behind would hang multiprocessing's exit)
