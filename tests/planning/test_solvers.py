"""The GA (paper's and with search) against brute force, the checker, seeds and the paper."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from helpers import random_problem
from uavmrta.errors import InfeasibleError
from uavmrta.planning.checker import check_plan
from uavmrta.planning.mission_problem import problem_from_mission
from uavmrta.planning.planner import solve
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers.chromosome import decode, evaluate
from uavmrta.planning.solvers.ga import initial_population

FAST = {"population": 30, "generations": 20}


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 100_000),
    sites=st.integers(2, 12),
    robots=st.integers(1, 5),
    objective=st.sampled_from(["minsum", "minmax"]),
    solver=st.sampled_from(["ga-paper", "ga-lns"]),
)
def test_every_plan_passes_the_checker(seed, sites, robots, objective, solver):
    problem = random_problem(seed, sites=sites, tasks=2 * sites, robots=robots, objective=objective)
    options = dict(FAST, **({"iterations": 50} if solver == "ga-lns" else {}))
    result, report = solve(problem, solver=solver, seed=seed, options=options)
    assert report.ok
    assert sorted(t for k in range(robots) for t in result.plan.tasks_of(k)) == list(
        range(problem.num_tasks)
    )


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("objective", ["minsum", "minmax"])
def test_ga_with_two_opt_finds_the_brute_force_optimum_on_small_missions(seed, objective):
    problem = random_problem(seed, sites=5, tasks=int(3 + seed % 4), robots=3, objective=objective)
    assert problem.num_tasks <= 6
    exact, _ = solve(problem, solver="brute-force")
    _, exact_report = solve(problem, solver="brute-force")
    _, paper = solve(problem, solver="ga-paper", seed=seed)
    assert paper.objective_value == pytest.approx(exact_report.objective_value)
    _, best = solve(problem, solver="ga-lns", seed=seed)
    assert best.objective_value == pytest.approx(exact_report.objective_value)
    assert exact.solver == "brute-force"


def test_numba_fitness_agrees_with_the_checker():
    problem = random_problem(7, sites=10, tasks=18, robots=4, objective="minmax")
    rng = np.random.default_rng(0)
    orders, robots = initial_population(problem, 50, rng)
    fitness = evaluate(
        orders,
        robots,
        problem.task_site,
        np.ascontiguousarray(problem.cost),
        problem.budget,
        True,
    )
    from uavmrta.planning.plan import Plan

    for n in range(50):
        routes, assignment = decode(orders[n], robots[n], problem.task_site, problem.num_robots)
        report = check_plan(problem, Plan.of(routes, assignment))
        assert report.ok
        assert fitness[n, 1] == pytest.approx(report.objective_value)
        assert fitness[n, 2] == pytest.approx(sum(report.route_costs))


@pytest.mark.parametrize("solver", ["ga-paper", "ga-lns"])
def test_same_seed_same_plan(solver):
    problem = random_problem(3, sites=15, tasks=30, robots=5)
    first, _ = solve(problem, solver=solver, seed=42)
    second, _ = solve(problem, solver=solver, seed=42)
    assert first.plan == second.plan


def test_laugui_minsum_uses_only_r3_and_r4_as_the_paper_reports(laugui):
    problem, _ = problem_from_mission(laugui, objective="minsum")
    result, report = solve(problem)
    assert [problem.robot_ids[k] for k in result.plan.used_robots()] == ["r3", "r4"]
    assert report.objective_value == 68  # the brute-force optimum (tests/planning, by hand)


def test_laugui_minmax_uses_all_four_robots(laugui):
    problem, _ = problem_from_mission(laugui, objective="minmax")
    result, report = solve(problem)
    assert len(result.plan.used_robots()) == 4
    assert report.objective_value == 24


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("solver", ["ga-paper", "ga-lns"])
def test_budgets_are_hard(seed, solver):
    # Budgets 10% above the route costs of a known plan: a feasible plan exists, and an
    # unbudgeted solver tends to break them (it balances nothing under MinSum).
    free = random_problem(seed, sites=10, tasks=14, robots=3)
    _, reference_report = solve(free, solver="ga-lns", seed=seed, options=FAST)
    budget = np.array([max(c, 1.0) * 1.1 for c in reference_report.route_costs])
    problem = free.replaced(name="budgeted", budget=budget)
    _, report = solve(problem, solver=solver, seed=seed)
    assert report.ok
    assert all(c <= b + 1e-9 for c, b in zip(report.route_costs, budget, strict=True))


def test_a_task_no_robot_may_take_is_refused_before_solving():
    problem = random_problem(5, sites=8, tasks=10, robots=3, budget_slack=0.6)
    assert problem.impossible_tasks()
    with pytest.raises(InfeasibleError, match=r"no robot can perform task \(s\d, m\d\)"):
        solve(problem)


def test_infeasible_budgets_are_reported_with_the_excess():
    # one robot, two sites in opposite directions: each round trip (2) fits the budget 3, both
    # together (4) do not, so no plan exists.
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
    with pytest.raises(InfeasibleError, match=r"r0's tour costs 4, over its budget 3 by 1"):
        solve(problem, solver="ga-paper", options=FAST)


def _stop(when: str) -> threading.Event:
    """Return a stop event already set, or set by a timer a moment into the solve."""
    stop = threading.Event()
    if when == "before":
        stop.set()
    else:
        timer = threading.Timer(0.3, stop.set)
        timer.daemon = True
        timer.start()
    return stop


@pytest.mark.parametrize("when", ["before", "during"])
def test_ga_paper_stops_with_its_best_plan_checked(when):
    problem = random_problem(4, sites=40, tasks=80, robots=6)
    started = time.perf_counter()
    result, report = solve(
        problem,
        solver="ga-paper",
        options={"generations": 1_000_000},
        time_limit=60,
        stop=_stop(when),
    )
    assert time.perf_counter() - started < 30  # neither the limit nor the generations ended it
    assert result.interrupted and report.ok
    assert result.stats["generations_run"] < 1_000_000
    if when == "before":
        assert result.stats["generations_run"] == 0


def test_ga_paper_not_stopped_is_not_interrupted_and_keeps_its_seeded_plan():
    problem = random_problem(4, sites=10, tasks=20, robots=3)
    a, _ = solve(problem, solver="ga-paper", options=FAST, seed=3)
    b, _ = solve(problem, solver="ga-paper", options=FAST, seed=3, stop=threading.Event())
    assert not a.interrupted and not b.interrupted
    assert a.plan == b.plan and a.stats["generations_run"] == FAST["generations"]


def test_ga_paper_ends_by_its_time_limit_with_many_generations_left():
    problem = random_problem(4, sites=40, tasks=80, robots=6)
    started = time.perf_counter()
    result, report = solve(
        problem, solver="ga-paper", options={"generations": 1_000_000}, time_limit=0.5
    )
    assert time.perf_counter() - started < 10  # generous: the benchmark measures the 5%
    assert report.ok and not result.interrupted
    assert 0 < result.stats["generations_run"] < 1_000_000


def _assignments(problem: ProblemData) -> int:
    return int(np.prod([problem.capable[:, t].sum() for t in range(problem.num_tasks)]))


def test_brute_force_stops_with_the_best_of_the_assignments_tried():
    problem = random_problem(13, sites=6, tasks=12, robots=3)
    assert _assignments(problem) > 1000  # more than the 256 tried between checks
    stop = threading.Event()
    stop.set()
    result, report = solve(problem, solver="brute-force", stop=stop)
    assert result.interrupted and report.ok
    assert result.stats["complete"] is False
    assert result.stats["tried"] < result.stats["assignments"]
    full, _ = solve(problem, solver="brute-force")
    assert not full.interrupted and full.stats["complete"] is True


def test_brute_force_ends_by_its_time_limit_and_says_it_is_incomplete():
    problem = random_problem(13, sites=6, tasks=12, robots=3)
    result, report = solve(problem, solver="brute-force", time_limit=1e-6)
    assert report.ok and not result.interrupted and result.stats["complete"] is False


def test_brute_force_asked_to_stop_before_any_plan_fits_raises_keyboard_interrupt():
    # Robot r0 (tried first) can fly to any one site but not two: every assignment among the
    # first 256 gives it tasks at several sites and breaks its budget; r1 has no budget.
    sites = 8
    angle = np.linspace(0, 2 * np.pi, sites, endpoint=False)
    xy = np.vstack([[0.0, 0.0], 10 * np.column_stack([np.cos(angle), np.sin(angle)])])
    distance = np.linalg.norm(xy[:, None] - xy[None, :], axis=2)
    problem = ProblemData.build(
        name="one-site-each",
        objective="minsum",
        cost=np.stack([distance, distance]),
        carries=np.ones((2, 2), dtype=bool),
        task_site=np.repeat(np.arange(1, sites + 1), 2),
        task_measurement=np.tile([0, 1], sites),
        budget=np.array([21.0, np.inf]),
        site_ids=tuple(f"s{i}" for i in range(sites + 1)),
        robot_ids=("r0", "r1"),
        measurement_ids=("m0", "m1"),
    )
    stop = threading.Event()
    stop.set()
    with pytest.raises(KeyboardInterrupt):
        solve(problem, solver="brute-force", stop=stop)


def test_an_interrupted_search_over_budget_says_it_was_interrupted():
    # Stopped before its first generation, the GA's best random plan breaks these budgets.
    problem = random_problem(4, sites=40, tasks=80, robots=6, budget_slack=1.5)
    stop = threading.Event()
    stop.set()
    with pytest.raises(InfeasibleError, match=r"found before the interrupt \(\d"):
        solve(problem, solver="ga-paper", stop=stop)
