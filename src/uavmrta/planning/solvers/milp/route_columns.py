"""The route-column model (``formulation="routes"``): a column per robot and set of sites it may
visit, at the cost of the set's cheapest tour (Held-Karp), and its rows.

Chosen by ``"auto"`` when the site sets of all robots number at most `ROUTE_MAX_COLUMNS`: its LP
relaxation, a set partitioning's, is much tighter than the arc model's (see the package's
docstring and `_RouteModel`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavmrta.planning.plan import Plan
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers.milp.rows import (
    _BUDGET_TOLERANCE,
    _assignment_columns,
    _each_task_once,
    _identical_groups,
    _Rows,
)

ROUTE_MAX_COLUMNS = 2**14
"""Most route columns (sum over the robots of 2^sites) for the route model: 16 000 columns
(12 sites and 4 robots, 11 and 8) still prove their optimum within 1 s; 12 sites and 12
robots (49 000) did not find a bound in 1 s, and the arc model does better there."""


def _held_karp(cost: NDArray[np.float64], sites: NDArray[np.int64]) -> NDArray[np.float64]:
    """Return ``dp[mask, j]``: the cheapest path depot -> the sites of ``mask`` -> sites[j]
    (inf when j is not in mask), by popcount layers vectorised over the masks."""
    n = len(sites)
    inner = cost[np.ix_(sites, sites)]
    dp = np.full((1 << n, n), np.inf)
    for j in range(n):
        dp[1 << j, j] = cost[0, sites[j]]
    masks = np.arange(1 << n)
    popcount = np.array([bin(m).count("1") for m in range(1 << n)])
    for size in range(2, n + 1):
        layer = masks[popcount == size]
        for j in range(n):
            sel = layer[((layer >> j) & 1) == 1]
            prev = sel ^ (1 << j)
            dp[sel, j] = (dp[prev] + inner[:, j]).min(axis=1)
    return dp


@dataclass
class _RouteModel:
    """Route columns: ``lam[k, S]`` (binary) = r_k flies the cheapest tour of the site set S.

    Every set of sites r_k may visit is a column, at the cost of its cheapest tour (Held-Karp),
    dropped when that breaks r_k's budget: the tours, flow conservation, subtour elimination and
    the budgets hold inside each column, and the LP relaxation is that of a set partitioning,
    far tighter than any arc model's (MinMax included). Assignment ``y[t, k]`` as in the arc
    model; visits are sums of columns. Only for robots with few sites (2^n columns each).
    """

    nodes: list[NDArray[np.int64]]
    dp: list[NDArray[np.float64]]
    col_of: list[dict[int, int]]  # mask -> column, per robot
    route_col: list[NDArray[np.int64]]
    route_mask: list[NDArray[np.int64]]
    assign_col: dict[tuple[int, int], int]
    z_col: int | None
    num_cols: int
    col_costs: NDArray[np.float64]  # cost of every route column, in route_col order
    cost_cols: NDArray[np.int64]

    # the Formulation protocol (formulation.py), with encode and route_cost below

    @property
    def highs_options(self) -> dict[str, Any]:
        # HiGHS's MIP presolve spends some 2 s on the route model's 10^4 columns (10 sites,
        # 4 robots) for hardly a reduction: off, the whole solve takes a few tenths
        return {"presolve": "off"}

    @property
    def separates_lp(self) -> bool:
        return False  # the columns hold no subtours

    def continuous_columns(self) -> list[tuple[NDArray[np.int64], float, float]]:
        return []

    def plan_and_cuts(
        self, problem: ProblemData, value: NDArray[np.float64]
    ) -> tuple[Plan | None, _Rows]:
        """Return the plan of a solution (`decode`), which violates nothing: no cuts."""
        return self.decode(problem, value), _Rows()

    def separate(self, value: NDArray[np.float64]) -> _Rows:
        return _Rows()

    def encode(self, problem: ProblemData, plan: Plan) -> NDArray[np.float64] | None:
        """Return the column values of ``plan``, or None when a route has no column (a site
        without a task the robot can do, or a site set whose cheapest tour breaks the budget)
        or a task goes to a robot without its sensor."""
        value = np.zeros(self.num_cols)
        longest = 0.0
        for k, route in enumerate(plan.routes):
            if not route:
                continue
            column = self.column(k, route)
            if column is None:
                return None
            value[column] = 1.0
            longest = max(longest, self.route_cost(problem, k, route))
        for t, k in enumerate(plan.assignment):
            if (t, k) not in self.assign_col:
                return None
            value[self.assign_col[(t, k)]] = 1.0
        if self.z_col is not None:
            value[self.z_col] = longest
        return value

    def _mask(self, k: int, route: Sequence[int]) -> int | None:
        position = {int(s): p for p, s in enumerate(self.nodes[k])}
        if not set(route) <= position.keys():
            return None
        return sum(1 << position[s] for s in set(route))

    def column(self, k: int, route: Sequence[int]) -> int | None:
        """Return the column of robot k's route (its site set), None if there is none."""
        mask = self._mask(k, route)
        return None if mask is None else self.col_of[k].get(mask)

    def route_cost(self, problem: ProblemData, k: int, route: Sequence[int]) -> float:
        """Return the cost the model gives robot k's route: the cheapest tour of its sites
        (not the route's own order); 0 for an empty route, inf for sites it cannot visit."""
        if not route:
            return 0.0
        mask = self._mask(k, route)
        return math.inf if mask is None else self._tour_cost(problem, k, mask)

    def _tour_cost(self, problem: ProblemData, k: int, mask: int) -> float:
        back = problem.cost[k][self.nodes[k], 0]
        return float((self.dp[k][mask] + back).min())

    def decode(self, problem: ProblemData, value: NDArray[np.float64]) -> Plan:
        routes = []
        for k in range(problem.num_robots):
            chosen = self.route_mask[k][value[self.route_col[k]] > 0.5]
            routes.append(self._tour(problem, k, int(chosen[0])) if len(chosen) else [])
        assignment = [-1] * problem.num_tasks
        for (t, k), c in self.assign_col.items():
            if value[c] > 0.5:
                assignment[t] = k
        return Plan.of(routes, assignment)

    def _tour(self, problem: ProblemData, k: int, mask: int) -> list[int]:
        """Return the cheapest tour of a site set, backwards through the Held-Karp table."""
        cost, sites, dp = problem.cost[k], self.nodes[k], self.dp[k]
        j = int(np.argmin(dp[mask] + cost[sites, 0]))
        order = []
        while True:
            order.append(int(sites[j]))
            prev = mask ^ (1 << j)
            if not prev:
                break
            j = int(np.argmin(dp[prev] + cost[sites, sites[j]]))
            mask = prev
        return order[::-1]


def _route_layout(problem: ProblemData) -> tuple[_RouteModel, _Rows]:
    """Return the route-column model of ``problem`` and its rows."""
    robots = problem.num_robots
    col = 0
    nodes: list[NDArray[np.int64]] = []
    dps: list[NDArray[np.float64]] = []
    col_of: list[dict[int, int]] = []
    route_col: list[NDArray[np.int64]] = []
    route_mask: list[NDArray[np.int64]] = []
    costs: list[NDArray[np.float64]] = []
    for k in range(robots):
        sites = np.unique(problem.task_site[problem.capable[k]]).astype(np.int64)
        nodes.append(sites)
        if len(sites) == 0:
            dps.append(np.zeros((1, 0)))
            col_of.append({})
            route_col.append(np.zeros(0, np.int64))
            route_mask.append(np.zeros(0, np.int64))
            costs.append(np.zeros(0))
            continue
        dp = _held_karp(problem.cost[k], sites)
        tour = (dp + problem.cost[k][sites, 0]).min(axis=1)
        tour[0] = np.inf  # the empty set: no column, the robot stays
        keep = np.isfinite(tour) & (tour <= problem.budget[k] * (1 + _BUDGET_TOLERANCE))
        masks = np.flatnonzero(keep)
        dps.append(dp)
        cols = np.arange(col, col + len(masks), dtype=np.int64)
        col += len(masks)
        col_of.append(dict(zip(masks.tolist(), cols.tolist(), strict=True)))
        route_col.append(cols)
        route_mask.append(masks)
        costs.append(tour[masks])
    assign_col, z_col, col = _assignment_columns(problem, col)
    model = _RouteModel(
        nodes,
        dps,
        col_of,
        route_col,
        route_mask,
        assign_col,
        z_col,
        col,
        np.concatenate(costs) if costs else np.zeros(0),
        np.concatenate(route_col) if route_col else np.zeros(0, np.int64),
    )
    rows = _Rows()
    _each_task_once(problem, assign_col, rows)
    for k in range(robots):
        cols, masks = route_col[k], route_mask[k]
        if not len(cols):
            continue
        rows.add(cols, 1.0, -math.inf, 1.0)  # one tour at most
        for p, site in enumerate(nodes[k].tolist()):
            visiting = cols[((masks >> p) & 1) == 1]
            tasks = [
                c for (t, kk), c in assign_col.items() if kk == k and problem.task_site[t] == site
            ]
            # a visit only with a task there; a task only with a visit
            rows.add(
                [*visiting, *tasks], [1.0] * len(visiting) + [-1.0] * len(tasks), -math.inf, 0.0
            )
            for c in tasks:
                rows.add([c, *visiting], [1.0] + [-1.0] * len(visiting), -math.inf, 0.0)
        if z_col is not None:
            rows.add([*cols.tolist(), z_col], [*costs[k].tolist(), -1.0], -math.inf, 0.0)
    for group in _identical_groups(problem):
        for k, k2 in itertools.pairwise(group):
            if not len(route_col[k]):
                continue
            rows.add(
                [*route_col[k2], *route_col[k]],
                [1.0] * len(route_col[k2]) + [-1.0] * len(route_col[k]),
                -math.inf,
                0.0,
            )
            rows.add([*route_col[k2], *route_col[k]], [*costs[k2], *(-costs[k])], -math.inf, 0.0)
    return model, rows
