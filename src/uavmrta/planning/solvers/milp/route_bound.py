"""A lower bound beyond paper size: the route-column LP relaxation by column generation, with a
Lagrangian bound at every round so that a time limit still leaves a valid bound.

The LP (the route model's relaxation, `route_columns`, over columns generated as needed): a
column per robot k and route r, ``lam[r]`` >= 0, covering every task it may do at the sites it
visits; rows: each task covered at least once (dual ``pi[t] >= 0``), each robot at most one
route. MinSum minimises the routes' cost; MinMax minimises z with z >= each robot's
``sum(c_r lam[r])`` (dual ``nu[k] >= 0``) and z at least the trivial bound z0, the largest over
the tasks of their cheapest round trip.

Whatever the duals, the Lagrangian relaxation of the covering rows (and, MinMax, the makespan
rows) is a lower bound of the integer optimum (the routes of robot k priced at ``c_r - pi a_r``,
MinMax ``nu_k c_r - pi a_r``, and each robot takes its least one or none)::

    MinSum:  L = sum(pi) + sum_k min(0, min_r (c_r - pi a_r))
    MinMax:  L = sum(pi) + z0 (1 - sum(nu)) + sum_k min(0, min_r (nu_k c_r - pi a_r)),
             with nu scaled to sum(nu) <= 1

The inner minimum is over **ng-routes** (`ng_pricing`), a superset of the elementary routes, so
L stays valid; once no column prices out, L equals the LP value. What is relaxed, and so
weakens but never invalidates the bound: ng-routes may revisit a site (a column covers it once
per visit), and the budgets B_k are left out of the pricing (they already restrict ``capable``:
a task out of a robot's round-trip budget is never priced for it). Service costs are in
``problem.cost``. The bound is the best L of all rounds, and at least z0 (valid for either
objective).

The restricted LP starts from the warm-start plan's routes and every robot's single-site round
trips, with a costly slack per task so that it is always feasible (slacks are the LP's device,
not part of L). Robots with the same costs and sensors share a MinSum pricing.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavmrta.planning.plan import Plan
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers.milp.highs import _highs
from uavmrta.planning.solvers.milp.ng_pricing import ng_neighbours, ng_price, ng_transitions

_LOG = logging.getLogger(__name__)

NG_SIZE = 3
"""Sites in each ng-neighbourhood: 2^6 memories per site keep a pricing of 100 sites in some
tens of milliseconds."""
COLUMNS_PER_PRICING = 20
"""Most negative routes added to the LP from one pricing."""
SMOOTHING = 0.9
"""Wentges smoothing: the pricing's duals are this share of the best bound's plus the rest of
the LP's."""
_REDUCED_COST_TOLERANCE = 1e-7


@dataclass(frozen=True)
class RouteBound:
    """The column generation's outcome: ``bound`` is a valid lower bound of the objective."""

    bound: float
    lp_value: float
    converged: bool
    rounds: int
    columns: int
    trivial: float


@dataclass
class _Pricing:
    """One pricing graph: the depot and the sites a robot may visit, their tasks, the ng table."""

    sites: NDArray[np.int64]  # node b >= 1 is site sites[b - 1]
    cost: NDArray[np.float64]  # node-indexed c(., ., k)
    table: NDArray[np.int16]
    tasks: NDArray[np.int64]  # the tasks the robot may do
    task_node: NDArray[np.int64]  # their nodes


def trivial_bound(problem: ProblemData) -> float:
    """Return z0: the largest over the tasks of their cheapest capable round trip (a lower
    bound of either objective, every task being done by some robot)."""
    sites = problem.task_site
    trip = problem.cost[:, 0, sites] + problem.cost[:, sites, 0]
    trip = np.where(problem.capable, trip, np.inf)
    cheapest = trip.min(axis=0)
    return float(cheapest.max()) if len(cheapest) and np.isfinite(cheapest).all() else 0.0


def _pricing(problem: ProblemData, k: int, ng_size: int) -> _Pricing:
    tasks = np.flatnonzero(problem.capable[k]).astype(np.int64)
    sites = np.unique(problem.task_site[tasks]).astype(np.int64)
    nodes = np.concatenate([[0], sites])
    cost = np.ascontiguousarray(problem.cost[k][np.ix_(nodes, nodes)])
    table = (
        ng_transitions(ng_neighbours(cost, ng_size))
        if len(sites)
        else np.zeros((1, 1, 1), np.int16)
    )
    task_node = np.searchsorted(sites, problem.task_site[tasks]) + 1
    return _Pricing(sites, cost, table, tasks, task_node.astype(np.int64))


def _classes(problem: ProblemData) -> list[list[int]]:
    """Return the robots grouped by equal costs and sensors (one pricing each, MinSum)."""
    groups: list[list[int]] = []
    for k in range(problem.num_robots):
        for group in groups:
            j = group[0]
            if np.array_equal(problem.capable[j], problem.capable[k]) and np.array_equal(
                problem.cost[j], problem.cost[k]
            ):
                group.append(k)
                break
        else:
            groups.append([k])
    return groups


class _MasterLP:
    """The restricted LP in HiGHS: rows, slacks, z (MinMax), and the route columns added."""

    def __init__(
        self,
        highspy: Any,
        problem: ProblemData,
        threads: int,
        deadline: float | None,
        stop: threading.Event | None,
        z0: float,
    ) -> None:
        self.problem = problem
        self.h = _highs(highspy, stop, threads, deadline)
        # interior-point duals without crossover: more central than a vertex's, they brought
        # the bound of 50 sites within 3% in 6 s where the simplex's took twice as long
        self.h.setOptionValue("solver", "ipm")
        self.h.setOptionValue("run_crossover", "off")
        self.inf = highspy.kHighsInf
        tasks, robots = problem.num_tasks, problem.num_robots
        self.minmax = problem.objective == "minmax"
        lower = [1.0] * tasks + [-self.inf] * robots
        upper = [self.inf] * tasks + [1.0] * robots
        if self.minmax:
            lower += [-self.inf] * robots
            upper += [0.0] * robots
        self.h.addRows(
            len(lower),
            np.array(lower),
            np.array(upper),
            0,
            np.zeros(0, np.int32),
            np.zeros(0, np.int32),
            np.zeros(0),
        )
        sites = problem.task_site
        trip = problem.cost[:, 0, sites] + problem.cost[:, sites, 0]
        big = 10.0 * float(np.where(problem.capable, trip, 0.0).max(axis=0).sum()) + 1.0
        self._add(
            np.full(tasks, big), np.zeros(tasks), [[t] for t in range(tasks)], [[1.0]] * tasks
        )
        if self.minmax:
            makespan_rows = list(range(tasks + robots, tasks + 2 * robots))
            self._add(np.ones(1), np.array([z0]), [makespan_rows], [[-1.0] * robots])
        self.tasks_at = [
            {int(s): np.flatnonzero(problem.capable[k] & (sites == s)) for s in np.unique(sites)}
            for k in range(robots)
        ]
        self.seen: set[tuple[int, tuple[int, ...]]] = set()
        self.columns = 0

    def _add(
        self,
        cost: NDArray[np.float64],
        lower: NDArray[np.float64],
        rows: list[list[int]],
        values: list[list[float]],
    ) -> None:
        starts = np.cumsum([0] + [len(r) for r in rows[:-1]]).astype(np.int32)
        index = np.array([i for r in rows for i in r], dtype=np.int32)
        value = np.array([v for vs in values for v in vs], dtype=np.float64)
        self.h.addCols(
            len(cost), cost, lower, np.full(len(cost), self.inf), len(index), starts, index, value
        )

    def add_routes(self, routes: list[tuple[int, tuple[int, ...]]]) -> int:
        """Add the routes (robot, sites) not yet in the LP; return how many were new."""
        problem = self.problem
        tasks, robots = problem.num_tasks, problem.num_robots
        costs, rows, values = [], [], []
        for k, route in routes:
            if not route or (k, route) in self.seen:
                continue
            self.seen.add((k, route))
            row: list[int] = []
            value: list[float] = []
            for site, visits in Counter(route).items():
                covered = self.tasks_at[k].get(site, np.zeros(0, np.int64))
                row += covered.tolist()
                value += [float(visits)] * len(covered)
            path = np.array([0, *route, 0])
            c = float(problem.cost[k][path[:-1], path[1:]].sum())
            row.append(tasks + k)
            value.append(1.0)
            if self.minmax:
                row.append(tasks + robots + k)
                value.append(c)
            costs.append(0.0 if self.minmax else c)
            rows.append(row)
            values.append(value)
        if costs:
            self._add(np.array(costs), np.zeros(len(costs)), rows, values)
            self.columns += len(costs)
        return len(costs)

    def solve(
        self,
    ) -> tuple[bool, float, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Return (solved, LP value, pi, convexity duals mu <= 0, makespan duals nu >= 0)."""
        self.h.run()
        tasks, robots = self.problem.num_tasks, self.problem.num_robots
        if self.h.getModelStatus() != self.h.getModelStatus().kOptimal:
            return False, np.nan, np.zeros(tasks), np.zeros(robots), np.zeros(robots)
        dual = np.array(self.h.getSolution().row_dual)
        pi = np.maximum(dual[:tasks], 0.0)
        mu = np.minimum(dual[tasks : tasks + robots], 0.0)
        nu = np.maximum(-dual[tasks + robots :], 0.0) if self.minmax else np.ones(robots)
        return True, float(self.h.getInfo().objective_function_value), pi, mu, nu


def route_lp_bound(
    highspy: Any,
    problem: ProblemData,
    start: Plan | None,
    *,
    deadline: float | None,
    stop: threading.Event | None = None,
    threads: int = 1,
    ng_size: int = NG_SIZE,
    smoothing: float = SMOOTHING,
) -> RouteBound:
    """Return the best Lagrangian bound of the route-column LP found by column generation
    before ``deadline`` (``time.perf_counter()``) or ``stop``, the LP value, and whether the
    column generation converged (the bound is then the LP's value).

    The pricing runs at duals smoothed towards those of the best bound so far (Wentges:
    ``smoothing`` times those plus the rest times the LP's), which damps the oscillation of
    the duals; a route joins the LP when its reduced cost at the LP's own duals is negative,
    and a round that finds none prices again at the LP's duals before declaring convergence.
    """
    z0 = trivial_bound(problem)
    minmax = problem.objective == "minmax"
    master = _MasterLP(highspy, problem, threads, deadline, stop, z0)
    initial: list[tuple[int, tuple[int, ...]]] = []
    if start is not None:
        initial += [(k, tuple(r)) for k, r in enumerate(start.routes) if r]
    for k in range(problem.num_robots):
        initial += [(k, (int(s),)) for s in np.unique(problem.task_site[problem.capable[k]])]
    master.add_routes(initial)
    shared = _classes(problem)
    classes = [[k] for k in range(problem.num_robots)] if minmax else shared
    pricings = {group[0]: _pricing(problem, group[0], ng_size) for group in shared}
    owner = {k: group[0] for group in shared for k in group}

    def out_of_time() -> bool:
        return (stop is not None and stop.is_set()) or (
            deadline is not None and time.perf_counter() > deadline
        )

    def prizes(pricing: _Pricing, pi: NDArray[np.float64]) -> NDArray[np.float64]:
        prize = np.zeros(len(pricing.sites) + 1)
        np.add.at(prize, pricing.task_node, pi[pricing.tasks])
        return prize

    robots = np.arange(problem.num_robots)

    def price(
        pi: NDArray[np.float64],
        nu: NDArray[np.float64],
        current: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
    ) -> tuple[float, list[tuple[int, tuple[int, ...]]]] | None:
        """Return L at (pi, nu) and the routes found, for the robots of the pricing that found
        them at whose LP duals they are negative; None if stopped."""
        pi_now, mu_now, nu_now = current
        lagrangian = float(pi.sum()) + (z0 * (1.0 - float(nu.sum())) if minmax else 0.0)
        found: set[tuple[int, tuple[int, ...]]] = set()
        for g, group in enumerate(classes):
            if out_of_time():
                return None
            pricing = pricings[owner[group[0]]]
            if not len(pricing.sites):
                continue
            scale = float(nu[group[0]]) if minmax else 1.0
            least, routes, _ = ng_price(
                scale * pricing.cost, prizes(pricing, pi), pricing.table, COLUMNS_PER_PRICING
            )
            lagrangian += least * len(group)
            found.update((g, tuple(pricing.sites[r[r > 0] - 1].tolist())) for r in routes)
        prize_site = np.zeros((problem.num_robots, problem.num_sites))
        for k in robots:
            np.add.at(prize_site[k], problem.task_site, np.where(problem.capable[k], pi_now, 0.0))
        new: list[tuple[int, tuple[int, ...]]] = []
        for g, sites in found:
            stops = np.array(sites)
            path = np.concatenate([[0], stops, [0]])
            cost = problem.cost[:, path[:-1], path[1:]].sum(axis=1)
            reduced = nu_now * cost - prize_site[:, stops].sum(axis=1) - mu_now
            new += [(k, sites) for k in classes[g] if reduced[k] < -_REDUCED_COST_TOLERANCE]
        return lagrangian, new

    lp_value, rounds, converged = np.nan, 0, False
    # the centre starts at no prizes, where L is 0 (MinSum) or z0 (MinMax, nu = 0): the
    # smoothed duals then grow from it instead of starting from the first LP's extreme ones
    center = (np.zeros(problem.num_tasks), np.zeros(problem.num_robots))
    best = z0 if minmax else 0.0
    while not out_of_time():
        solved, lp_value, pi, mu, nu = master.solve()
        if not solved:
            break
        if minmax and nu.sum() > 1.0:
            nu = nu / nu.sum()
        rounds += 1
        points = [(pi, nu)]
        if smoothing > 0:
            mixed = (
                smoothing * center[0] + (1 - smoothing) * pi,
                smoothing * center[1] + (1 - smoothing) * nu,
            )
            points.insert(0, mixed)
        added = 0
        for point in points:
            priced = price(*point, (pi, mu, nu))
            if priced is None:
                break
            lagrangian, new = priced
            if lagrangian > best:
                best, center = lagrangian, point
            added = master.add_routes(new)
            if added:
                break
        else:
            converged = True  # nothing prices out at the LP's own duals
            break
        if not added:
            break  # stopped
        _LOG.debug(
            "route LP round %d: LP %.6g, bound %.6g, %d columns",
            rounds,
            lp_value,
            best,
            master.columns,
        )
    return RouteBound(max(best, z0), lp_value, converged, rounds, master.columns, z0)
