"""The arc model (``formulation="arcs"``), the paper's: its columns and rows, the GSECs an LP or
an integer solution violates, and the repair of a solution with subtours into a plan.

Variables, per robot r_k (the paper's symbols):

- ``x[i, j, k]`` (binary): r_k flies from site a_i to a_j. Only arcs between the depot and the
  sites where r_k may do a task (``capable``), at finite cost, exist: the model never visits a
  site without a task of the robot, as every other solver.
- ``v[i, k]`` (binary): r_k visits a_i; ``v[0, k]``: r_k leaves the depot (flies at all).
- ``y[t, k]`` (binary, only where r_k is capable of task j_t): r_k performs j_t. The paper's
  equation 7 only asks that *some* robot with the sensor visits the site; explicit assignment
  variables say which one, so the plan assigns every task.
- ``u[i, k]`` (MTZ only, continuous in [1, n_k]): the order of a_i in r_k's tour (equation 5).
- ``z`` (MinMax only): the largest route cost, C_2.

Constraints:

- each task exactly once: ``sum_k y[t, k] = 1``;
- degrees (equations 3 and 4): arcs into and out of a_i both sum to ``v[i, k]``; out of the
  depot to ``v[0, k] <= 1``. The paper's equation 3 writes ``= 1``, which would force every robot
  to fly, whereas the paper's own MinSum plan on Laugui uses two of its four robots; an unused
  robot stays at the depot (empty route);
- linking, each a valid cut that tightens the LP: ``y[t, k] <= v[site(t), k]`` (a task only
  with a visit), ``v[i, k] <= sum_{t at a_i} y[t, k]`` (a visit only with a task, so a route
  lists the sites of its tasks), ``v[i, k] <= v[0, k]`` (a visit needs the robot to fly);
- subtour elimination, by default **generalised subtour elimination constraints** (GSECs)
  ``sum_{i, j in S} x[i, j, k] <= sum_{i in S - m} v[i, k]`` for every m in S: those of the
  two-site sets from the start (robots with at most 20 sites), the others as the LP or a
  solution shows them violated (see below). ``subtours="mtz"`` keeps the earlier model, MTZ
  with the Desrochers-Laporte lifting
  ``u_i - u_j + n_k x[i, j, k] + (n_k - 2) x[j, i, k] <= n_k - 1``, whose LP bound is far
  weaker (17% of the paper-size cases proven within 1 s, against 41% with GSECs);
- budgets B_k (equation 6), for robots that have one;
- symmetry breaking between identical robots (same costs, sensors and budget): the lower index
  flies if the higher does, and its route costs at least as much. Any plan can be permuted to
  meet both, so no optimum is lost, and the search does not explore every permutation.

GSECs are found in two ways. First, at the root, LP rounds: solve the LP relaxation, and for
each robot and visited site m a max flow from the depot to m on the arc values; a cut below
v[m, k] is a violated GSEC (cut-set form ``arcs into S >= v[m, k]``), added, and the LP solved
again (at most `_ROOT_SHARE` of the time). Then in the MIP by iterating: find the subtours of
the integer solution per robot, add their GSECs for every robot whose sites contain them, and solve
again with the best plan so far as HiGHS's start (``setSolution``), until a solution has none.
A solution without subtours is a plan; when HiGHS proved it optimal for the relaxed model it is
optimal for the full one. A solution with subtours is repaired (each robot's sites joined into
one tour by cheapest insertion) into a plan that may improve the incumbent. Every round's dual
bound is a bound of the full model (the rounds solve relaxations of it).

"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavmrta.planning.checker import check_plan
from uavmrta.planning.plan import Plan, tour_cost
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers.milp.rows import (
    _BUDGET_TOLERANCE,
    _assignment_columns,
    _canonical,
    _each_task_once,
    _identical_groups,
    _Rows,
)

_PAIR_GSEC_MAX_SITES = 20


@dataclass
class _ArcModel:
    """Column layout of the arc model; arrays index columns of the HiGHS model."""

    arcs: list[NDArray[np.int64]]  # arcs[k]: (n, 2) site pairs (i, j) of robot k
    arc_col: list[NDArray[np.int64]]  # column of each arc
    arc_lookup: list[dict[tuple[int, int], int]]  # (i, j) -> column, per robot
    nodes: list[NDArray[np.int64]]  # nodes[k]: sites robot k may visit (depot excluded)
    visit_col: list[dict[int, int]]  # site -> column of v[i, k]; site 0: the robot flies
    order_col: list[NDArray[np.int64]]  # column of u[i, k] for each of nodes[k] (MTZ only)
    assign_col: dict[tuple[int, int], int]  # (t, k) -> column of y[t, k]
    z_col: int | None
    num_cols: int
    col_costs: NDArray[np.float64]  # cost of every arc, in cost_cols order
    mtz: bool  # subtours eliminated by MTZ rows, not by GSECs

    @property
    def cost_cols(self) -> NDArray[np.int64]:
        """Columns that carry a cost, in ``col_costs`` order."""
        return np.concatenate(self.arc_col) if self.arc_col else np.zeros(0, np.int64)

    # the Formulation protocol (formulation.py)

    @property
    def highs_options(self) -> dict[str, Any]:
        return {}

    @property
    def separates_lp(self) -> bool:
        return not self.mtz

    def continuous_columns(self) -> list[tuple[NDArray[np.int64], float, float]]:
        """Return the MTZ order columns u[i, k], in [1, n_k] (none with GSECs)."""
        return [
            (cols, 1.0, max(1.0, float(len(nodes))))
            for cols, nodes in zip(self.order_col, self.nodes, strict=True)
        ]

    def encode(self, problem: ProblemData, plan: Plan) -> NDArray[np.float64] | None:
        return _start_vector(problem, self, plan)

    def route_cost(self, problem: ProblemData, k: int, route: Sequence[int]) -> float:
        """Return the route's own cost (its arcs)."""
        return tour_cost(problem.cost[k], route)

    def plan_and_cuts(
        self, problem: ProblemData, value: NDArray[np.float64]
    ) -> tuple[Plan | None, _Rows]:
        """Return the plan of a solution without subtours; for one with subtours, its repair
        (`_repair`, None when that breaks a budget or the model cannot take it as a start) and
        the GSECs of its subtours, for every robot whose sites contain them."""
        cycles = [] if self.mtz else _subtours(self, value)
        if not cycles:
            return _plan_of(problem, self, value), _Rows()
        plan = _repair(problem, self, value)
        if plan is not None:
            # the next round's start: its insertions may have reordered the route
            # costs of identical robots, and a plan the model cannot take is no start
            plan = _canonical(problem, plan)
            if self.encode(problem, plan) is None:
                plan = None
        return plan, _gsec_rows(self, [c for _, c in cycles])

    def separate(self, value: NDArray[np.float64]) -> _Rows:
        return _separate(self, value)


def _arc_layout(problem: ProblemData, mtz: bool) -> tuple[_ArcModel, _Rows]:
    """Return the columns and the rows of the model of ``problem``."""
    robots = problem.num_robots
    col = 0
    arcs, arc_col, arc_lookup, nodes, order_col = [], [], [], [], []
    arc_costs: list[NDArray[np.float64]] = []
    for k in range(robots):
        sites = np.unique(problem.task_site[problem.capable[k]])
        nodes.append(sites)
        stops = np.concatenate([[0], sites]).astype(np.int64)
        i, j = np.meshgrid(stops, stops, indexing="ij")
        keep = (i != j) & np.isfinite(problem.cost[k][i, j])
        pairs = np.stack([i[keep], j[keep]], axis=1).astype(np.int64)
        arcs.append(pairs)
        cols = np.arange(col, col + len(pairs), dtype=np.int64)
        arc_col.append(cols)
        arc_lookup.append(
            {(int(a), int(b)): int(c) for (a, b), c in zip(pairs.tolist(), cols, strict=True)}
        )
        arc_costs.append(problem.cost[k][pairs[:, 0], pairs[:, 1]])
        col += len(pairs)
    visit_col: list[dict[int, int]] = []
    for k in range(robots):
        visits = {}
        if len(nodes[k]):
            for s in (0, *nodes[k].tolist()):
                visits[int(s)] = col
                col += 1
        visit_col.append(visits)
    for k in range(robots):
        count = len(nodes[k]) if mtz else 0
        order_col.append(np.arange(col, col + count, dtype=np.int64))
        col += count
    assign_col, z_col, col = _assignment_columns(problem, col)
    model = _ArcModel(
        arcs,
        arc_col,
        arc_lookup,
        nodes,
        visit_col,
        order_col,
        assign_col,
        z_col,
        col,
        np.concatenate(arc_costs) if arc_costs else np.zeros(0),
        mtz,
    )

    rows = _Rows()
    _each_task_once(problem, assign_col, rows)
    for k in range(robots):
        pairs, cols = arcs[k], arc_col[k]
        n = len(nodes[k])
        if n == 0:
            continue
        visit = visit_col[k]
        into: dict[int, list[int]] = {s: [] for s in visit}
        out_of: dict[int, list[int]] = {s: [] for s in visit}
        for (a, b), c in zip(pairs.tolist(), cols.tolist(), strict=True):
            out_of[a].append(c)
            into[b].append(c)
        tasks_at: dict[int, list[int]] = {s: [] for s in visit}
        for (t, kk), c in assign_col.items():
            if kk == k:
                tasks_at[int(problem.task_site[t])].append(c)
        for s, v in visit.items():  # degrees (eqs. 3 and 4): in = out = v
            rows.add([*into[s], v], [1.0] * len(into[s]) + [-1.0], 0.0, 0.0)
            rows.add([*out_of[s], v], [1.0] * len(out_of[s]) + [-1.0], 0.0, 0.0)
            if s == 0:
                continue
            rows.add([v, visit[0]], [1.0, -1.0], -math.inf, 0.0)  # a visit needs a flight
            # a visit only with a task there
            rows.add([v, *tasks_at[s]], [1.0] + [-1.0] * len(tasks_at[s]), -math.inf, 0.0)
            for c in tasks_at[s]:  # a task only with a visit (eq. 7 with assignment)
                rows.add([c, v], [1.0, -1.0], -math.inf, 0.0)
        lookup = arc_lookup[k]
        # GSECs of two-site sets, for robots with few sites: beyond, they are most of the rows
        # (20 000 on 50 sites and 8 robots) and HiGHS's presolve spends the time limit on them;
        # the root separation adds those the LP violates
        pairs_up_front = n <= _PAIR_GSEC_MAX_SITES and not mtz
        for a, b in itertools.combinations(nodes[k].tolist() if pairs_up_front else [], 2):
            pair = [c for c in (lookup.get((a, b)), lookup.get((b, a))) if c is not None]
            if len(pair) == 2:
                for s in (a, b):
                    rows.add([*pair, visit[s]], [1.0, 1.0, -1.0], -math.inf, 0.0)
        if mtz:  # MTZ with Desrochers-Laporte lifting, vectorised over arcs between task sites
            position = {int(s): p for p, s in enumerate(nodes[k])}
            inner = (pairs[:, 0] != 0) & (pairs[:, 1] != 0)
            if inner.any():
                a_, b_, c_arc = pairs[inner, 0], pairs[inner, 1], cols[inner]
                reverse = np.array(
                    [lookup.get((int(q), int(p)), -1) for p, q in zip(a_, b_, strict=True)]
                )
                ua = order_col[k][[position[int(s)] for s in a_]]
                ub = order_col[k][[position[int(s)] for s in b_]]
                m = len(a_)
                local = np.arange(m, dtype=np.int64)
                has_rev = reverse >= 0
                r_ = np.concatenate([local, local, local, local[has_rev]])
                cc = np.concatenate([ua, ub, c_arc, reverse[has_rev]])
                v_ = np.concatenate(
                    [
                        np.ones(m),
                        -np.ones(m),
                        np.full(m, float(n)),
                        np.full(int(has_rev.sum()), n - 2.0),
                    ]
                )
                rows.add_many(r_, cc, v_, m, -math.inf, n - 1.0)
        costs = arc_costs[k]
        if np.isfinite(problem.budget[k]):  # eq. 6
            rows.add(cols, costs, -math.inf, float(problem.budget[k]))
        if z_col is not None:  # z >= route cost of r_k (eq. 2)
            rows.add([*cols.tolist(), z_col], [*costs.tolist(), -1.0], -math.inf, 0.0)
    for group in _identical_groups(problem):
        for k, k2 in itertools.pairwise(group):
            if not visit_col[k]:
                continue
            # the lower index flies first and flies the longer route: any plan permutes to that
            rows.add([visit_col[k2][0], visit_col[k][0]], [1.0, -1.0], -math.inf, 0.0)
            rows.add(
                [*arc_col[k2].tolist(), *arc_col[k].tolist()],
                [*arc_costs[k2].tolist(), *(-arc_costs[k]).tolist()],
                -math.inf,
                0.0,
            )
    return model, rows


def _subtours(model: _ArcModel, value: NDArray[np.float64]) -> list[tuple[int, list[int]]]:
    """Return (robot, sites) of every cycle of the solution that misses the depot."""
    found = []
    for k, (pairs, cols) in enumerate(zip(model.arcs, model.arc_col, strict=True)):
        chosen = pairs[value[cols] > 0.5]
        successor = {int(a): int(b) for a, b in chosen.tolist()}
        seen = {0}
        site = successor.get(0, 0)
        while site not in seen:
            seen.add(site)
            site = successor.get(site, 0)
        for first in successor:
            if first in seen:
                continue
            cycle = []
            site = first
            while site not in seen:
                seen.add(site)
                cycle.append(site)
                site = successor.get(site, first)
            found.append((k, cycle))
    return found


def _gsec_rows(model: _ArcModel, cycles: list[list[int]]) -> _Rows:
    """Return the GSECs of each site set, for every robot whose sites contain it."""
    rows = _Rows()
    for cycle in cycles:
        members = set(cycle)
        for k, nodes in enumerate(model.nodes):
            if not members <= set(nodes.tolist()):
                continue
            lookup, visit = model.arc_lookup[k], model.visit_col[k]
            inside = [lookup[(a, b)] for a in cycle for b in cycle if (a, b) in lookup]
            everyone = [visit[s] for s in cycle]
            for m in cycle:
                rows.add(
                    [*inside, *everyone, visit[m]],
                    [1.0] * len(inside) + [-1.0] * len(everyone) + [1.0],
                    -math.inf,
                    0.0,
                )
    return rows


def _min_cut(
    capacity: NDArray[np.float64], sink: int, enough: float
) -> tuple[float, NDArray[np.bool_]]:
    """Return the max flow from node 0 to ``sink`` (stopping once it reaches ``enough``) and
    the sink side of a minimum cut (Edmonds-Karp on a dense matrix: a robot has few sites)."""
    residual = capacity.copy()
    n = len(residual)
    flow = 0.0
    while True:
        parent = np.full(n, -1)
        parent[0] = 0
        queue = [0]
        for u in queue:
            for w in np.flatnonzero((residual[u] > 1e-9) & (parent < 0)):
                parent[w] = u
                queue.append(int(w))
            if parent[sink] >= 0:
                break
        if parent[sink] < 0 or flow >= enough:
            return flow, parent < 0
        path, node = [], sink
        while node != 0:
            path.append((int(parent[node]), node))
            node = int(parent[node])
        push = min(residual[a, b] for a, b in path)
        for a, b in path:
            residual[a, b] -= push
            residual[b, a] += push
        flow += push


def _separate(model: _ArcModel, value: NDArray[np.float64], tol: float = 1e-4) -> _Rows:
    """Return the GSECs (cut-set form: arcs into S >= v[m, k] for m in S) that an LP solution
    violates, one min cut from the depot to each visited site per robot."""
    rows = _Rows()
    for k, nodes in enumerate(model.nodes):
        if not len(nodes):
            continue
        stops = np.concatenate([[0], nodes])
        position = np.zeros(int(stops.max()) + 1, dtype=np.int64)
        position[stops] = np.arange(len(stops))
        pairs, cols = model.arcs[k], model.arc_col[k]
        a, b = position[pairs[:, 0]], position[pairs[:, 1]]
        capacity = np.zeros((len(stops), len(stops)))
        capacity[a, b] = value[cols]
        found: set[tuple[bytes, int]] = set()
        for p, site in enumerate(nodes.tolist(), start=1):
            visit = value[model.visit_col[k][site]]
            if visit < tol:
                continue
            flow, sink_side = _min_cut(capacity, p, visit)
            if flow >= visit - tol or (sink_side.tobytes(), p) in found:
                continue
            found.add((sink_side.tobytes(), p))
            entering = cols[~sink_side[a] & sink_side[b]]
            rows.add(
                [*entering.tolist(), model.visit_col[k][site]],
                [1.0] * len(entering) + [-1.0],
                0.0,
                math.inf,
            )
    return rows


def _repair(problem: ProblemData, model: _ArcModel, value: NDArray[np.float64]) -> Plan | None:
    """Return the plan of a solution with subtours: each robot's sites in one tour (cheapest
    insertion into its depot tour), or None when a repaired tour breaks a budget."""
    assignment = [-1] * problem.num_tasks
    for (t, k), c in model.assign_col.items():
        if value[c] > 0.5:
            assignment[t] = k
    routes = []
    for k in range(problem.num_robots):
        cost = problem.cost[k]
        route = _depot_tour(model, k, value)
        wanted = {int(problem.task_site[t]) for t, kk in enumerate(assignment) if kk == k}
        for site in sorted(wanted - set(route)):
            stops = [0, *route, 0]
            extra = [
                cost[a, site] + cost[site, b] - cost[a, b] for a, b in itertools.pairwise(stops)
            ]
            best = int(np.argmin(extra))
            route.insert(best, site)
        routes.append(route)
    plan = Plan.of(routes, assignment)
    return plan if check_plan(problem, plan).ok else None


def _depot_tour(model: _ArcModel, k: int, value: NDArray[np.float64]) -> list[int]:
    """Return robot k's route: its arcs followed from the depot."""
    chosen = model.arcs[k][value[model.arc_col[k]] > 0.5]
    successor = {int(a): int(b) for a, b in chosen.tolist()}
    route: list[int] = []
    site = successor.get(0, 0)
    while site != 0 and len(route) <= len(model.nodes[k]):
        route.append(site)
        site = successor.get(site, 0)
    return route


def _start_vector(problem: ProblemData, model: _ArcModel, plan: Plan) -> NDArray[np.float64] | None:
    """Return the column values of ``plan`` in the model's layout, or None when the model has
    no room for it: an arc it lacks (a site without a task the robot can do), a task given
    to a robot without its sensor, or a route over its budget beyond `_BUDGET_TOLERANCE`."""
    value = np.zeros(model.num_cols)
    for k, route in enumerate(plan.routes):
        lookup = model.arc_lookup[k]
        stops = [0, *route, 0] if route else []
        for a, b in itertools.pairwise(stops):
            if (a, b) not in lookup:
                return None
            value[lookup[(a, b)]] = 1.0
        if route and tour_cost(problem.cost[k], route) > problem.budget[k] * (
            1 + _BUDGET_TOLERANCE
        ):
            return None
        for s in route:
            value[model.visit_col[k][s]] = 1.0
        if route:
            value[model.visit_col[k][0]] = 1.0
        order = {int(s): p + 1 for p, s in enumerate(route)}
        for p, c in enumerate(model.order_col[k]):
            value[c] = order.get(int(model.nodes[k][p]), 1)
    for t, k in enumerate(plan.assignment):
        if (t, k) not in model.assign_col:
            return None
        value[model.assign_col[(t, k)]] = 1.0
    if model.z_col is not None:
        value[model.z_col] = max(tour_cost(problem.cost[k], r) for k, r in enumerate(plan.routes))
    return value


def _plan_of(problem: ProblemData, model: _ArcModel, value: NDArray[np.float64]) -> Plan:
    """Return the plan a subtour-free MILP solution encodes."""
    routes = [_depot_tour(model, k, value) for k in range(problem.num_robots)]
    assignment = [-1] * problem.num_tasks
    for (t, k), c in model.assign_col.items():
        if value[c] > 0.5:
            assignment[t] = k
    return Plan.of(routes, assignment)
