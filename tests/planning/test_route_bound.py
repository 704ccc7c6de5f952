"""The route-column LP bound (`route_bound`) and its pricing (`ng_pricing`): never above the
proven optimum, above the trivial bound where the routes matter, exact pricing with full
memory, and reported in the MILP's stats."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from helpers import random_problem
from uavmrta.errors import InfeasibleError
from uavmrta.planning.planner import solve
from uavmrta.planning.solvers.milp.highs import _import_highspy
from uavmrta.planning.solvers.milp.ng_pricing import ng_neighbours, ng_price, ng_transitions
from uavmrta.planning.solvers.milp.route_bound import route_lp_bound, trivial_bound

HIGHSPY = _import_highspy()


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("objective", ["minsum", "minmax"])
@pytest.mark.parametrize("budget_slack", [None, 1.6])
def test_the_bound_never_exceeds_the_proven_optimum(seed, objective, budget_slack):
    problem = random_problem(
        seed, sites=7, tasks=8, robots=3, objective=objective, budget_slack=budget_slack
    )
    try:
        _, exact = solve(problem, solver="brute-force")
    except InfeasibleError:
        pytest.skip("no plan meets the budgets")
    # no start plan: the bound must not lean on one; no deadline: the column generation ends
    bound = route_lp_bound(HIGHSPY, problem, None, deadline=None)
    assert bound.converged
    assert bound.trivial <= bound.bound <= exact.objective_value * (1 + 1e-9) + 1e-7


@pytest.mark.parametrize("ng_size", [1, 3])
def test_the_bound_stays_valid_with_small_neighbourhoods(ng_size):
    problem = random_problem(11, sites=8, tasks=10, robots=2)
    _, exact = solve(problem, solver="brute-force")
    bound = route_lp_bound(HIGHSPY, problem, None, deadline=None, ng_size=ng_size)
    assert bound.bound <= exact.objective_value * (1 + 1e-9)


def test_the_bound_beats_the_trivial_bound_where_routes_matter():
    # one robot, many sites: the tour costs far more than the farthest round trip
    problem = random_problem(3, sites=9, tasks=12, robots=1)
    _, exact = solve(problem, solver="brute-force")
    bound = route_lp_bound(HIGHSPY, problem, None, deadline=None)
    assert bound.bound > 1.2 * trivial_bound(problem)
    assert bound.bound <= exact.objective_value * (1 + 1e-9)


def _elementary_least(arc: np.ndarray, prize: np.ndarray) -> float:
    """Return the least reduced cost over every elementary route (enumerated), or 0."""
    nodes = range(1, arc.shape[0])
    least = 0.0
    for size in range(1, arc.shape[0]):
        for route in itertools.permutations(nodes, size):
            path = (0, *route, 0)
            value = sum(arc[a, b] for a, b in itertools.pairwise(path)) - prize[list(route)].sum()
            least = min(least, value)
    return least


@pytest.mark.parametrize("seed", range(5))
def test_the_pricing_is_exact_with_full_memory_and_a_lower_bound_without(seed):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 10, size=(6, 2))
    arc = np.linalg.norm(xy[:, None] - xy[None], axis=2)
    prize = np.concatenate([[0.0], rng.uniform(0, 12, size=5)])
    exact = _elementary_least(arc, prize)
    full, routes, reduced = ng_price(arc, prize, ng_transitions(ng_neighbours(arc, 5)), 3)
    assert full == pytest.approx(exact, abs=1e-9)
    for route, value in zip(routes, reduced, strict=True):  # the routes are what they cost
        path = [0, *route[route > 0], 0]
        recomputed = sum(arc[a, b] for a, b in itertools.pairwise(path)) - prize[path].sum()
        assert value == pytest.approx(recomputed)
        assert len(set(path[1:-1])) == len(path) - 2  # full memory: elementary
    relaxed, _, _ = ng_price(arc, prize, ng_transitions(ng_neighbours(arc, 2)), 3)
    assert relaxed <= exact + 1e-9


def test_the_milp_reports_the_route_bound_on_arc_missions():
    problem = random_problem(5, sites=12, tasks=16, robots=3)
    options = {"formulation": "arcs", "route_bound_sites": 5, "route_bound_share": 0.5}
    result, report = solve(problem, solver="milp", time_limit=3, options=options)
    stats = result.stats
    assert report.ok
    assert stats["route_lp"] in ("converged", "stopped")
    assert stats["route_lp_bound"] is not None
    assert stats["objective_bound"] >= stats["route_lp_bound"] - 1e-9
    assert stats["objective_bound"] <= report.objective_value + 1e-9
    small, _ = solve(problem, solver="milp", time_limit=1, options={"formulation": "arcs"})
    assert small.stats["route_lp"] == "not run"  # below route_bound_sites: HiGHS's own bound


def test_the_route_bound_share_is_checked():
    problem = random_problem(0, sites=5, tasks=4, robots=2)
    with pytest.raises(ValueError, match="route_bound_share"):
        solve(problem, solver="milp", options={"route_bound_share": 1.5})
