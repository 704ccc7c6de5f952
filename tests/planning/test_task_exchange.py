"""The decentralised improvement after the auction (`uavmrta.planning.task_exchange`): own-route
local search, and task transfers over the lossy mesh that settle agreed, keep the plan valid,
never make the objective worse, and bring MinMax near ga-lns."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import random_problem
from uavmrta.planning.cbba import NOBODY, auction, round_cap
from uavmrta.planning.checker import check_plan
from uavmrta.planning.plan import Plan, objective_value, tour_cost
from uavmrta.planning.planner import solve
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.remaining import REPLAN_OPTIONS
from uavmrta.planning.solvers.two_opt import two_opt
from uavmrta.planning.task_exchange import exchange, polish_route

LOSSES = (0.0, 0.1, 0.3)


def _remaining_like(seed: int, objective: str, budget_slack: float | None = None) -> ProblemData:
    """A random problem shaped like a remaining one: node 0 each robot's own start (out of it
    its own distances, into it the depot's), so the matrix is asymmetric there."""
    p = random_problem(
        seed, sites=9, tasks=14, robots=4, objective=objective, budget_slack=budget_slack
    )
    rng = np.random.default_rng(seed + 1000)
    cost = np.array(p.transit)
    for k in range(p.num_robots):
        cost[k, 0, 1:] = cost[k, 0, 1:] * rng.uniform(0.3, 1.0) + rng.uniform(0.0, 30.0)
    return p.replaced(cost=cost)


def _value(problem: ProblemData, plan: Plan) -> float:
    costs = [tour_cost(problem.cost[k], r) for k, r in enumerate(plan.routes)]
    return objective_value(problem.objective, costs)


def test_the_own_route_polish_never_lengthens_and_leaves_no_2opt_move() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        xy = rng.uniform(0, 100, size=(12, 2))
        cost = np.linalg.norm(xy[:, None] - xy[None, :], axis=2)
        route = [int(i) for i in rng.permutation(np.arange(1, 12))]
        polished = polish_route(route, cost)
        assert sorted(polished) == sorted(route)
        assert tour_cost(cost, polished) <= tour_cost(cost, route) + 1e-9
        assert tour_cost(cost, two_opt(polished, cost)) >= tour_cost(cost, polished) - 1e-9


@pytest.mark.parametrize("objective", ["minmax", "minsum"])
@pytest.mark.parametrize("loss", LOSSES)
def test_transfers_settle_agreed_valid_and_never_worse(objective: str, loss: float) -> None:
    for seed in range(6):
        problem = _remaining_like(seed, objective, budget_slack=1.5 if seed % 2 else None)
        start = auction(problem, loss=loss, seed=seed)
        assert start.agreed
        outcome = exchange(problem, start.plan, loss=loss, seed=seed)
        assert outcome.agreed, (seed, loss)
        assert outcome.rounds <= 2 * round_cap(problem.num_tasks, loss)
        report = check_plan(
            problem.replaced(
                task_site=problem.task_site[[t for t, k in enumerate(outcome.plan.assignment)
                                             if k != NOBODY]],
                task_measurement=problem.task_measurement[
                    [t for t, k in enumerate(outcome.plan.assignment) if k != NOBODY]
                ],
            ),
            Plan.of(outcome.plan.routes, [k for k in outcome.plan.assignment if k != NOBODY]),
        )  # fmt: skip
        assert report.ok, report.violations  # budgets, sensors, each task once
        # The auction's unassigned tasks stay so; every other is held by exactly one UAV.
        assert [k == NOBODY for k in outcome.plan.assignment] == [
            k == NOBODY for k in start.plan.assignment
        ]
        assert _value(problem, outcome.plan) <= _value(problem, start.plan) * (1 + 1e-9)
        if loss > 0.0:
            assert 0 < outcome.dropped < outcome.messages


def test_transfers_bring_minmax_within_ten_percent_of_ga_lns_on_average() -> None:
    ratios = []
    for seed in range(8):
        problem = _remaining_like(seed, "minmax")
        start = auction(problem, loss=0.1, seed=seed)
        improved = exchange(problem, start.plan, loss=0.1, seed=seed)
        central, _ = solve(problem, solver="ga-lns", seed=seed, options=dict(REPLAN_OPTIONS))
        ratios.append(_value(problem, improved.plan) / _value(problem, central.plan))
    assert float(np.mean(ratios)) < 1.10, ratios


def test_the_exchange_is_deterministic_for_a_seed() -> None:
    problem = _remaining_like(4, "minmax")
    start = auction(problem, loss=0.3, seed=1)
    a = exchange(problem, start.plan, loss=0.3, seed=1)
    b = exchange(problem, start.plan, loss=0.3, seed=1)
    assert a == b
