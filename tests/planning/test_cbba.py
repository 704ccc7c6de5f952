"""The consensus-based bundle auction (`uavmrta.planning.cbba`) on small remaining problems:
it settles within its stated round cap at 0, 10 and 30 % message loss, every agent agrees, the
plan is valid (no task twice, budgets and sensors held), and MinMax stays near ga-lns."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import random_problem
from uavmrta.planning.cbba import NOBODY, auction, quiet_rounds, round_cap
from uavmrta.planning.checker import check_plan
from uavmrta.planning.plan import Plan, objective_value, tour_cost
from uavmrta.planning.planner import solve
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.remaining import REPLAN_OPTIONS

LOSSES = (0.0, 0.1, 0.3)


def _remaining_like(seed: int, objective: str, budget_slack: float | None = None) -> ProblemData:
    """A random problem shaped like a remaining one: each robot's node 0 is its own start
    (out of it, its own distances; into it, the depot's), so the matrix is asymmetric there."""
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


@pytest.mark.parametrize("objective", ["minmax", "minsum"])
@pytest.mark.parametrize("loss", LOSSES)
def test_the_auction_settles_agreed_with_every_capable_task_assigned(
    objective: str, loss: float
) -> None:
    for seed in range(8):
        problem = _remaining_like(seed, objective)
        outcome = auction(problem, loss=loss, seed=seed)
        assert outcome.agreed, (seed, loss)
        assert outcome.rounds < round_cap(problem.num_tasks, loss), (seed, loss)
        assert outcome.rounds >= quiet_rounds(loss)
        assert check_plan(problem, outcome.plan).ok, check_plan(problem, outcome.plan).violations
        # Every task is capable for some robot (random_problem's promise), and no budget: all
        # go to a robot that may do them, each to one.
        assert NOBODY not in outcome.plan.assignment
        for t, k in enumerate(outcome.plan.assignment):
            assert problem.capable[k, t]
            assert problem.task_site[t] in outcome.plan.routes[k]
        if loss > 0.0:
            assert 0 < outcome.dropped < outcome.messages


@pytest.mark.parametrize("loss", LOSSES)
def test_no_bid_breaks_a_budget(loss: float) -> None:
    # Budgets of about one round trip to the farthest site: robots fill up and must refuse.
    refused = 0
    for seed in range(8):
        problem = _remaining_like(seed, "minsum", budget_slack=0.9)
        outcome = auction(problem, loss=loss, seed=seed)
        assert outcome.agreed
        won = [t for t, k in enumerate(outcome.plan.assignment) if k != NOBODY]
        refused += problem.num_tasks - len(won)
        checked = problem.replaced(
            task_site=problem.task_site[won], task_measurement=problem.task_measurement[won]
        )
        plan = Plan.of(outcome.plan.routes, [outcome.plan.assignment[t] for t in won])
        report = check_plan(checked, plan)
        assert report.ok, report.violations
        for k, route in enumerate(plan.routes):
            assert tour_cost(problem.cost[k], route) <= problem.budget[k] * (1 + 1e-9)
    assert refused > 0  # the budgets did bind somewhere, so the test tests something


def test_minmax_stays_near_the_central_ga_lns() -> None:
    # Measured over these 10 seeds at 10 % loss: mean 1.15x, worst 1.56x ga-lns's makespan.
    ratios = []
    for seed in range(10):
        problem = _remaining_like(seed, "minmax")
        central, _ = solve(problem, solver="ga-lns", seed=0, options=dict(REPLAN_OPTIONS))
        outcome = auction(problem, loss=0.1, seed=seed)
        ratios.append(_value(problem, outcome.plan) / _value(problem, central.plan))
    assert np.mean(ratios) <= 1.2
    assert max(ratios) <= 1.7


def test_the_same_seed_gives_the_same_auction() -> None:
    problem = _remaining_like(3, "minmax")
    first, again = auction(problem, loss=0.3, seed=7), auction(problem, loss=0.3, seed=7)
    assert first == again
    other = auction(problem, loss=0.3, seed=8)
    assert other.dropped != first.dropped or other.rounds != first.rounds


def test_a_robot_without_the_sensor_never_wins_the_task() -> None:
    problem = _remaining_like(5, "minmax")
    outcome = auction(problem, loss=0.1, seed=0)
    for t, k in enumerate(outcome.plan.assignment):
        assert problem.carries[k, problem.task_measurement[t]]


@pytest.mark.parametrize("loss", [-0.1, 1.0, 1.5])
def test_a_loss_outside_0_1_is_refused(loss: float) -> None:
    with pytest.raises(ValueError, match="loss"):
        auction(_remaining_like(0, "minmax"), loss=loss)
