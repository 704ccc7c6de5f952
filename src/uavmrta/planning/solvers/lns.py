"""Large-neighbourhood search after the paper's GA (``--solver ga-lns``, the default).

The paper's GA converges to deep local optima on its own scenario: on Laugui under MinSum it
ends at 70 in most seeds, where the optimum (68, robots r3 and r4 only) needs three tasks to
change robot at once. Ruin and recreate makes such moves: remove every task of one robot, or of a
few random sites, then reinsert each removed task where it costs least (a robot already at the
site takes it for free), then 2-opt the routes that changed. A move is kept when the plan is not
worse, so the search walks plateaus. Budgets are never exceeded by a reinsertion.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavmrta.planning.plan import Plan, plan_key, tour_cost
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers.base import Progress, SolveResult
from uavmrta.planning.solvers.ga import solve_ga_paper
from uavmrta.planning.solvers.two_opt import two_opt


@dataclass(frozen=True)
class LNSParams:
    """Tunables of the search after the GA."""

    iterations: int = 2000
    """Moves made without a time limit (with one, the search uses its share of it)."""
    max_removed_sites: int = 4
    removed_share: float = 0.1
    """A move removes up to this share of the sites, or ``max_removed_sites`` if more."""
    start_temperature: float = 0.01
    """Annealing temperature at the start, as a share of the starting objective."""
    seconds_share: float = 0.5
    """Share of a ``--time-limit`` left to the search; the GA gets the rest."""


def _routes_of(
    problem: ProblemData, assignment: list[int], order: list[list[int]]
) -> list[list[int]]:
    """Drop from each route the sites where the robot no longer has a task (-1: unassigned)."""
    needed: list[set[int]] = [set() for _ in range(problem.num_robots)]
    for t, k in enumerate(assignment):
        if k >= 0:
            needed[k].add(int(problem.task_site[t]))
    return [[i for i in route if i in needed[k]] for k, route in enumerate(order)]


def _cheapest_insertion(cost: np.ndarray, route: list[int], site: int) -> tuple[float, int]:
    """Return (added cost, position) of the best place for ``site`` in ``route``."""
    stops = np.array([0, *route, 0])
    before, after = stops[:-1], stops[1:]
    deltas = cost[before, site] + cost[site, after] - cost[before, after]
    best = int(np.argmin(deltas))
    return float(deltas[best]), best


def recreate(
    problem: ProblemData,
    assignment: list[int],
    routes: list[list[int]],
    removed: list[int],
    rng: np.random.Generator,
) -> bool:
    """Reinsert the removed tasks one by one at their best place; False if one fits nowhere."""
    costs = [tour_cost(problem.cost[k], r) for k, r in enumerate(routes)]
    minmax = problem.objective == "minmax"
    for t in (int(t) for t in rng.permutation(removed)):
        site = int(problem.task_site[t])
        best: tuple[tuple[float, float], int, int] | None = None
        for k in (int(k) for k in np.flatnonzero(problem.capable[:, t])):
            if site in routes[k]:
                delta, position = 0.0, -1
            else:
                delta, position = _cheapest_insertion(problem.cost[k], routes[k], site)
            new_cost = costs[k] + delta
            if new_cost > problem.budget[k] * (1 + 1e-9):
                continue
            key = (max(new_cost, max(costs)) if minmax else delta, delta)
            if best is None or key < best[0]:
                best = (key, k, position)
        if best is None:
            return False
        _, chosen, position = best
        assignment[t] = chosen
        if position >= 0:
            routes[chosen].insert(position, site)
            costs[chosen] = tour_cost(problem.cost[chosen], routes[chosen])
    return True


def _removal(
    problem: ProblemData,
    assignment: list[int],
    routes: list[list[int]],
    proximity: NDArray[np.float64],
    rng: np.random.Generator,
    params: LNSParams,
) -> list[int]:
    """Return the tasks one ruin move takes out: all of one robot's, or those of a few sites
    chosen at random or close to a random seed site (related removal: sites near each other are
    the ones a better plan would swap between robots)."""
    used = [k for k, r in enumerate(routes) if r]
    draw = rng.random()
    if used and draw < 0.2:
        victim = int(rng.choice(used))
        return [t for t, k in enumerate(assignment) if k == victim]
    sites = np.unique(problem.task_site)
    most = max(params.max_removed_sites, int(params.removed_share * sites.size))
    count = min(sites.size, int(rng.integers(1, most + 1)))
    if draw < 0.6:
        chosen = set(rng.choice(sites, size=count, replace=False).tolist())
    else:
        seed = int(rng.choice(sites))
        nearest = sites[np.argsort(proximity[seed, sites], kind="stable")]
        chosen = set(nearest[:count].tolist())
    return [t for t in range(problem.num_tasks) if int(problem.task_site[t]) in chosen]


def improve(
    problem: ProblemData,
    plan: Plan,
    rng: np.random.Generator,
    params: LNSParams,
    deadline: float | None = None,
    progress: Progress | None = None,
) -> tuple[Plan, int]:
    """Return a plan no worse than ``plan`` after ruin-and-recreate moves, and the moves made.

    Acceptance is simulated annealing on the objective: a worse plan is kept with probability
    exp(-increase / T), T falling geometrically from ``start_temperature`` (a share of the
    starting objective) to a hundredth of it over the run, so the search leaves local optima
    early and settles late. The best plan seen is returned. With a ``deadline`` the search runs
    until it; without one, for ``params.iterations`` moves.
    """

    def key_of(routes: list[list[int]]) -> tuple[float, float]:
        costs = [tour_cost(problem.cost[k], r) for k, r in enumerate(routes)]
        return plan_key(problem.objective, costs)

    started = time.perf_counter()
    proximity = problem.cost.min(axis=0)
    assignment = list(plan.assignment)
    routes = [list(r) for r in plan.routes]
    current_key = best_key = key_of(routes)
    best = (assignment, routes)
    start_t = params.start_temperature * max(current_key[0], 1e-9)
    iteration = 0
    while True:
        if deadline is not None:
            span = max(deadline - started, 1e-9)
            fraction = (time.perf_counter() - started) / span
        else:
            fraction = iteration / max(params.iterations, 1)
        if fraction >= 1.0:
            break
        iteration += 1
        temperature = start_t * 0.01**fraction
        removed = _removal(problem, assignment, routes, proximity, rng, params)
        out = set(removed)
        trial_assignment = [-1 if t in out else k for t, k in enumerate(assignment)]
        trial_routes = _routes_of(problem, trial_assignment, routes)
        if not recreate(problem, trial_assignment, trial_routes, removed, rng):
            continue
        trial_routes = [  # only the routes the move changed can gain from 2-opt
            r if r == routes[k] else two_opt(r, problem.cost[k]) for k, r in enumerate(trial_routes)
        ]
        trial_key = key_of(trial_routes)
        increase = trial_key[0] - current_key[0]
        if trial_key <= current_key or rng.random() < math.exp(-increase / max(temperature, 1e-12)):
            assignment, routes, current_key = trial_assignment, trial_routes, trial_key
            if current_key < best_key:
                best, best_key = (assignment, routes), current_key
        if progress is not None and iteration % 50 == 0:
            progress(min(fraction, 1.0), best_key[0])
    return Plan.of(best[1], best[0]), iteration


def solve_ga_lns(
    problem: ProblemData,
    *,
    rng: np.random.Generator,
    time_limit: float | None = None,
    progress: Progress | None = None,
    options: Mapping[str, Any] | None = None,
    stop: threading.Event | None = None,
) -> SolveResult:
    """Return the paper's GA + 2-opt plan improved by ruin-and-recreate search."""
    options = dict(options or {})
    own = [k for k in options if k in LNSParams.__dataclass_fields__]
    lns = LNSParams(**{k: options.pop(k) for k in own})
    started = time.perf_counter()
    ga_limit = None if time_limit is None else time_limit * (1 - lns.seconds_share)

    def ga_progress(fraction: float, best: float) -> None:
        if progress is not None:
            progress(0.5 * fraction, best)

    def lns_progress(fraction: float, best: float) -> None:
        if progress is not None:
            progress(0.5 + 0.5 * fraction, best)

    seeded = solve_ga_paper(
        problem, rng=rng, time_limit=ga_limit, progress=ga_progress, options=options
    )
    deadline = None if time_limit is None else started + time_limit
    plan, moves = improve(problem, seeded.plan, rng, lns, deadline, lns_progress)
    return SolveResult(
        plan=plan,
        solver="ga-lns",
        params={**seeded.params, **asdict(lns)},
        run_time_s=time.perf_counter() - started,
        stats={**seeded.stats, "lns_iterations": moves},
    )
