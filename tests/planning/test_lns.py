"""The ruin-and-recreate search of ``ga-lns``: seeds, budgets, site visits, stopping."""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from helpers import random_problem
from uavmrta.planning.checker import check_plan
from uavmrta.planning.plan import Plan, tour_cost
from uavmrta.planning.planner import solve
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers.granular import granular_or_opt, granular_two_opt
from uavmrta.planning.solvers.lns import (
    LNSParams,
    _copied,
    _plan_of,
    _search_problem,
    _state_of,
    improve,
)
from uavmrta.planning.solvers.ruin_recreate import (
    SearchParams,
    SearchState,
    _merge_routes,
    anneal,
    seed_numba,
)

GA_FAST = {"population": 30, "generations": 20}
FAST = {**GA_FAST, "iterations": 3000}


def _all_sensor_robot_problem(sites: int = 12) -> ProblemData:
    """Sites on a circle, each needing m0 and m1. r0 carries both; r1 (m0) and r2 (m1) are
    20% cheaper per metre but each can do only half of every site, so the optimum is r0 alone
    on the circle: 1.0 x tour against 0.8 x tour twice."""
    angle = np.linspace(0, 2 * np.pi, sites, endpoint=False)
    xy = np.vstack([[0.0, 0.0], np.c_[100 + 50 * np.cos(angle), 50 * np.sin(angle)]])
    distance = np.linalg.norm(xy[:, None] - xy[None, :], axis=2)
    factor = np.array([1.0, 0.8, 0.8])
    return ProblemData.build(
        name="all-sensor",
        objective="minsum",
        cost=distance[None] * factor[:, None, None],
        carries=np.array([[True, True], [True, False], [False, True]]),
        task_site=np.repeat(np.arange(1, sites + 1), 2),
        task_measurement=np.tile([0, 1], sites),
        budget=np.full(3, np.inf),
        site_ids=tuple(f"s{i}" for i in range(sites + 1)),
        robot_ids=("r0", "r1", "r2"),
        measurement_ids=("m0", "m1"),
    )


def _split_plan(problem: ProblemData) -> Plan:
    """The plan the specialised robots make: r1 does every m0, r2 every m1, in circle order."""
    circle = list(range(1, problem.num_sites))
    assignment = [1 if q == 0 else 2 for q in problem.task_measurement]
    return Plan.of([[], circle, circle], assignment)


def test_a_site_goes_to_one_robot_carrying_all_its_sensors():
    """Reinsertion prices a site's tasks together: from the two-robot plan the search reaches
    the one-robot plan, which a task-by-task reinsertion never prefers (each single task is
    cheaper on a specialised robot)."""
    problem = _all_sensor_robot_problem()
    start = _split_plan(problem)
    assert check_plan(problem, start).ok
    plan, moves, interrupted = improve(
        problem, start, np.random.default_rng(0), LNSParams(iterations=5000)
    )
    report = check_plan(problem, plan)
    assert report.ok and not interrupted and moves == 5000
    assert plan.used_robots() == (0,)
    assert report.objective_value < 0.7 * check_plan(problem, start).objective_value


@pytest.mark.parametrize("objective", ["minsum", "minmax"])
def test_same_seed_same_plan_without_a_time_limit(objective):
    problem = random_problem(3, sites=25, tasks=45, robots=5, objective=objective)
    first, _ = solve(problem, solver="ga-lns", seed=11, options=FAST)
    second, _ = solve(problem, solver="ga-lns", seed=11, options=FAST)
    assert first.plan == second.plan
    assert first.stats["lns_iterations"] == FAST["iterations"]


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("objective", ["minsum", "minmax"])
def test_an_over_budget_start_is_repaired(seed, objective):
    """Every task on the first capable robot is far over its budget; the search, which prices
    budget excess above the objective, ends within every budget."""
    problem = random_problem(seed, sites=20, tasks=35, robots=5, objective=objective)
    problem = problem.replaced(budget=np.full(problem.num_robots, 0.45 * _one_robot_bound(problem)))
    first = [int(np.flatnonzero(problem.capable[:, t])[0]) for t in range(problem.num_tasks)]
    routes = [
        sorted({int(problem.task_site[t]) for t in range(problem.num_tasks) if first[t] == k})
        for k in range(problem.num_robots)
    ]
    start = Plan.of(routes, first)
    assert not check_plan(problem, start).ok
    plan, _, _ = improve(problem, start, np.random.default_rng(seed), LNSParams(iterations=4000))
    assert check_plan(problem, plan).ok, check_plan(problem, plan).violations


def _one_robot_bound(problem: ProblemData) -> float:
    """The cost of robot 0 visiting every site in index order: a scale for budgets."""
    return tour_cost(problem.cost[0], list(range(1, problem.num_sites)))


@pytest.mark.parametrize("objective", ["minsum", "minmax"])
def test_the_search_never_returns_worse_than_its_start(objective):
    problem = random_problem(5, sites=30, tasks=50, robots=6, objective=objective)
    ga, ga_report = solve(problem, solver="ga-paper", seed=2, options=GA_FAST)
    plan, _, _ = improve(problem, ga.plan, np.random.default_rng(2), LNSParams(iterations=2000))
    report = check_plan(problem, plan)
    assert report.ok
    assert report.objective_value <= ga_report.objective_value + 1e-9


def test_a_set_stop_event_returns_the_start_plan_marked_interrupted():
    problem = random_problem(1, sites=30, tasks=50, robots=6)
    stop = threading.Event()
    stop.set()
    result, report = solve(problem, solver="ga-lns", seed=0, time_limit=30.0, stop=stop)
    assert report.ok
    assert result.stats["interrupted"] is True
    assert result.run_time_s < 10.0


def test_a_stop_during_the_search_ends_it_early_with_a_checked_plan():
    problem = random_problem(2, sites=40, tasks=70, robots=6)
    solve(problem, solver="ga-lns", seed=0, options=FAST)  # compile before timing
    stop = threading.Event()
    ga_share = 1.0 - LNSParams().seconds_share

    def stop_once_the_search_runs(fraction: float, _best: float) -> None:
        # Progress past the GA's share comes from the search's chunks: stop it there, not
        # after a wall-clock delay a loaded machine may spend in the GA.
        if fraction > ga_share:
            stop.set()

    result, report = solve(
        problem, solver="ga-lns", seed=0, time_limit=60.0, stop=stop,
        progress=stop_once_the_search_runs,
    )  # fmt: skip
    assert report.ok
    assert result.stats["interrupted"] is True
    assert result.stats["lns_iterations"] > 0
    assert result.run_time_s < 20.0


def test_the_search_starts_from_a_plan_built_from_empty_routes_when_it_is_better():
    """No move at all: the constructions alone replace the two-specialist start with the
    all-sensor robot's single tour (each site's two tasks priced as one visit)."""
    problem = _all_sensor_robot_problem()
    start = _split_plan(problem)
    plan, moves, _ = improve(
        problem, start, np.random.default_rng(0), LNSParams(iterations=0, constructions=4)
    )
    assert moves == 0
    assert check_plan(problem, plan).ok
    assert plan.used_robots() == (0,)
    unbuilt, _, _ = improve(
        problem, start, np.random.default_rng(0), LNSParams(iterations=0, constructions=0)
    )
    assert unbuilt == start


@pytest.mark.parametrize(
    "bad",
    [{"start_temperature": 0.0}, {"end_temperature": 5.0}, {"string_weight": -1.0},
     {"blink": 1.0}, {"mean_removed": 0.0}],
)  # fmt: skip
def test_bad_search_parameters_are_refused_with_their_names(bad):
    with pytest.raises(ValueError, match="|".join(bad)):
        LNSParams(**bad)


def test_a_generalist_doing_every_site_is_tried_even_when_specialists_win_each_site():
    """Sites alternate between needing (m0, m1) and (m1, m2). Specialist r1 (m0, m1) and r2
    (m1, m2) are 20% cheaper per metre and cover a whole site each, so a greedy build with the
    whole fleet starts them and the circle is flown twice (1.6 x); generalist r0 alone flies it
    once (1.0 x). The construction in which r0 takes every task it can finds that plan."""
    sites = 12
    angle = np.linspace(0, 2 * np.pi, sites, endpoint=False)
    xy = np.vstack([[0.0, 0.0], np.c_[100 + 50 * np.cos(angle), 50 * np.sin(angle)]])
    distance = np.linalg.norm(xy[:, None] - xy[None, :], axis=2)
    needs = [(0, 1) if i % 2 else (1, 2) for i in range(1, sites + 1)]
    problem = ProblemData.build(
        name="generalist",
        objective="minsum",
        cost=distance[None] * np.array([1.0, 0.8, 0.8])[:, None, None],
        carries=np.array([[True, True, True], [True, True, False], [False, True, True]]),
        task_site=np.repeat(np.arange(1, sites + 1), 2),
        task_measurement=np.array([q for pair in needs for q in pair]),
        budget=np.full(3, np.inf),
        site_ids=tuple(f"s{i}" for i in range(sites + 1)),
        robot_ids=("r0", "r1", "r2"),
        measurement_ids=("m0", "m1", "m2"),
    )
    circle = list(range(1, sites + 1))
    split = Plan.of(
        [[], [i for i in circle if i % 2], [i for i in circle if not i % 2]],
        [1 if problem.task_site[t] % 2 else 2 for t in range(problem.num_tasks)],
    )
    assert check_plan(problem, split).ok
    plan, _, _ = improve(
        problem, split, np.random.default_rng(0), LNSParams(iterations=0, constructions=4)
    )
    assert plan.used_robots() == (0,)
    assert (
        check_plan(problem, plan).objective_value < 0.8 * check_plan(problem, split).objective_value
    )


def _anneal_merges_only(problem: ProblemData, start: Plan, moves: int) -> tuple[Any, ...]:
    """Run only merge moves from ``start`` at a temperature that accepts any plan the move
    makes; return the current state after them."""
    current = _state_of(problem, start)
    params = SearchParams(
        ruin_weights=np.array([0.0, 0.0, 0.0, 1.0]),
        order_weights=np.array([4.0, 2.0, 1.0]),
        mean_removed=10.0,
        max_string=10,
        blink=0.0,
        sum_weight=0.0,
        budget_weight=np.inf,
        two_opt=True,
        near=12,
    )
    seed_numba(0)
    anneal(
        _search_problem(problem), params, SearchState(current, _copied(current)), moves, 1e12, 1e12
    )
    return current


def test_a_merge_gives_both_specialists_routes_to_the_robot_carrying_both_sensors():
    """Only r0 can take an r1 or r2 route's tasks (the specialists lack each other's sensor), so
    every merge goes to r0; with r1's and r2's routes both given (half the moves) r0 flies the
    circle alone, each site once, and the arrays stay consistent."""
    problem = _all_sensor_robot_problem()
    split = _split_plan(problem)
    seen = set()
    for seed in range(8):
        state = _state_of(problem, split)
        routes, lens, _, tasks_at, _ = state
        seed_numba(seed)
        changed = np.zeros(problem.num_robots, dtype=bool)
        taker = _merge_routes(_search_problem(problem), state, changed)
        assert taker == 0
        given = tuple(k for k in (1, 2) if lens[k] == 0)
        seen.add(given)
        plan = _plan_of(state)
        assert check_plan(problem, plan).ok
        assert sorted(plan.routes[0]) == list(range(1, problem.num_sites))
        np.testing.assert_array_equal(
            tasks_at[0] > 0, np.isin(np.arange(problem.num_sites), routes[0, : lens[0]])
        )
        assert changed.tolist() == [True] + [k in given for k in (1, 2)]
    assert seen == {(1,), (2,), (1, 2)}


def test_a_merge_that_would_break_a_budget_is_never_made():
    """With r0's budget below the circle, no merge fits: even at a temperature that accepts any
    trial, the specialists' plan stays; without the budget the merges happen. (The split plan
    enters the circle at its far side: polished, the circle costs r0 0.68 of that.)"""
    problem = _all_sensor_robot_problem()
    split = _split_plan(problem)
    circle = tour_cost(problem.cost[0], list(range(1, problem.num_sites)))
    tight = problem.replaced(budget=np.array([0.6 * circle, np.inf, np.inf]))
    assert _anneal_merges_only(tight, split, 50)[1][0] == 0
    assert _anneal_merges_only(problem, split, 50)[1][0] > 0


def _circle_costs(sites: int, skew: float = 0.0) -> NDArray[np.float64]:
    """Costs between the depot (centre) and ``sites`` points on a circle; ``skew`` > 0 makes
    them asymmetric (clockwise legs dearer)."""
    angle = np.linspace(0, 2 * np.pi, sites, endpoint=False)
    xy = np.vstack([[0.0, 0.0], np.c_[100 * np.cos(angle), 100 * np.sin(angle)]])
    cost = np.linalg.norm(xy[:, None] - xy[None, :], axis=2)
    return np.ascontiguousarray(cost + skew * np.triu(cost))


def _proximity_lists(cost: NDArray[np.float64]) -> NDArray[np.int64]:
    sites = np.arange(1, cost.shape[0])
    near = np.minimum(cost, cost.T)
    return np.array([sites[np.argsort(near[s, sites], kind="stable")] for s in range(len(cost))])


def _cost_of(tour: NDArray[np.int64], cost: NDArray[np.float64]) -> float:
    return float(cost[tour[:-1], tour[1:]].sum())


def test_granular_polish_untangles_a_long_route() -> None:
    """60 sites in circle order but for three reversed arcs and two sites out of place: the
    granular 2-opt and or-opt, trying moves to the 4 nearest sites only, find the circle."""
    cost = _circle_costs(60)
    order = list(range(1, 61))
    for a, b in ((5, 14), (25, 31), (40, 52)):
        order[a:b] = order[a:b][::-1]
    order.insert(20, order.pop(50))
    order.insert(3, order.pop(35))
    tour = np.array([0, *order, 0], dtype=np.int64)
    lists = _proximity_lists(cost)
    granular_two_opt(tour, cost, lists, 4, np.ones(61, dtype=bool))
    granular_or_opt(tour, cost, lists, 4, np.ones(61, dtype=bool))
    circle = np.array([0, *range(1, 61), 0])
    assert sorted(tour.tolist()) == sorted(circle.tolist()) and tour[0] == tour[-1] == 0
    assert _cost_of(tour, cost) == pytest.approx(_cost_of(circle, cost))


def test_granular_polish_never_lengthens_an_asymmetric_tour() -> None:
    """A reversed segment is priced in its new direction: on asymmetric costs no move makes
    the tour dearer, from any start."""
    cost = _circle_costs(40, skew=0.5)
    lists = _proximity_lists(cost)
    rng = np.random.default_rng(3)
    for _ in range(10):
        tour = np.array([0, *rng.permutation(np.arange(1, 41)), 0], dtype=np.int64)
        before = _cost_of(tour, cost)
        granular_two_opt(tour, cost, lists, 3, np.ones(41, dtype=bool))
        granular_or_opt(tour, cost, lists, 3, np.ones(41, dtype=bool))
        assert sorted(tour[1:-1].tolist()) == list(range(1, 41))
        assert _cost_of(tour, cost) <= before + 1e-9


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_granular_polish_gives_checked_plans(seed: int) -> None:
    """With ``near=2`` every route of more than 4 sites is polished granularly: the plans pass
    the checker, with budgets, and the same seed gives the same plan."""
    problem = random_problem(seed, sites=40, tasks=70, robots=3, budget_slack=4.0)
    options = {**FAST, "near": 2}
    first, report = solve(problem, solver="ga-lns", seed=seed, options=options)
    again, _ = solve(problem, solver="ga-lns", seed=seed, options=options)
    assert report.ok and check_plan(problem, first.plan).ok
    assert first.plan == again.plan
    assert max(len(r) for r in first.plan.routes) > 4  # the granular polish ran
