"""The paper's MILP (equations 1 to 7) on HiGHS (``--solver milp``): an optimum, or a bound.

Variables, per robot r_k (the paper's symbols):

- ``x[i, j, k]`` (binary): r_k flies from site a_i to a_j. Only arcs between the depot and the
  sites where r_k may do a task (``capable``), at finite cost, exist: the model never visits a
  site without a task of the robot, as every other solver.
- ``y[t, k]`` (binary, only where r_k is capable of task j_t): r_k performs j_t. The paper's
  equation 7 only asks that *some* robot with the sensor visits the site; explicit assignment
  variables say which one, so the plan assigns every task.
- ``u[i, k]`` (continuous in [1, n_k], n_k the number of sites r_k may visit): the order of a_i
  in r_k's tour (MTZ, equation 5).
- ``z`` (MinMax only): the largest route cost, C_2.

Constraints:

- each task exactly once: ``sum_k y[t, k] = 1``;
- a task only with a visit: ``y[t, k] <= sum_j x[j, site(t), k]``, and a visit only with a task
  there (``sum_j x[j, i, k] <= sum_{t at a_i} y[t, k]``), so a route lists the sites of its tasks;
- flow conservation (equation 4) and at most one visit of each site per robot;
- **each robot leaves the depot at most once** (``sum_j x[1, j, k] <= 1``): the paper's
  equation 3 writes ``= 1``, which would force every robot to fly, whereas the paper's own MinSum
  plan on Laugui uses two of its four robots. An unused robot stays at the depot (empty route);
  a visited site also needs the robot to leave the depot, a valid cut that tightens the LP;
- MTZ subtour elimination (equation 5) with the Desrochers-Laporte lifting
  ``u_i - u_j + n_k x[i, j, k] + (n_k - 2) x[j, i, k] <= n_k - 1``;
- budgets B_k (equation 6), for robots that have one.

Objectives: MinSum minimises C_1 (equation 1). MinMax minimises z subject to z >= each route cost
(equation 2 made linear); the tie-break by the sum (`plan_key`) is a **second solve**: z is fixed
at its optimum and the sum minimised, starting from the first solution. A weighted sum
``z + w * C_1`` would either be lost within the MIP gap (tiny w) or trade C_2 for C_1 (larger w);
the second solve runs only when the first proved its optimum and time remains.

A starting solution (the GA's plan by default, or any ``start_plan`` given) is passed to HiGHS
with ``setSolution``; it gives the branch and bound an incumbent from the first node, so a time
limit always returns a plan at least as good as the GA's. ``stats`` report ``status``
(``"optimal"`` or ``"time limit"``), ``objective_bound`` (HiGHS's dual bound on the objective)
and ``gap`` (relative, as HiGHS defines it: |objective - bound| / |objective|).
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import os
import sys
import threading
import time
from collections.abc import Iterator, Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix

from uavmrta.errors import InfeasibleError, MissingExtraError
from uavmrta.planning.checker import check_plan
from uavmrta.planning.plan import Plan, tour_cost
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers.base import Progress, SolveResult

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class MILPParams:
    """Tunables of the MILP solve."""

    mip_gap: float = 1e-6
    """Relative gap at which HiGHS stops (its default, 1e-4, would stop short of the optimum
    on float costs: brute force and the MILP must agree to 1e-6)."""
    warm_start: str = "ga-lns"
    """Solver whose plan starts the search: "ga-lns", "ga-paper" or "none"."""
    warm_start_share: float = 0.2
    """Share of a time limit given to the warm-start solver."""
    threads: int = 1
    """HiGHS threads (its MIP search is mostly serial; 1 keeps runs reproducible)."""

    @staticmethod
    def from_mapping(options: Mapping[str, Any]) -> MILPParams:
        """Return the params from options, refusing unknown keys (``start_plan`` excepted)."""
        known = {k: v for k, v in options.items() if k in MILPParams.__dataclass_fields__}
        unknown = set(options) - set(known) - {"start_plan"}
        if unknown:
            raise ValueError(f"the MILP takes no option {', '.join(sorted(unknown))}")
        params = MILPParams(**known)
        if params.warm_start not in ("ga-lns", "ga-paper", "none"):
            raise ValueError(
                f"warm_start must be ga-lns, ga-paper or none, not {params.warm_start}"
            )
        return params


@dataclass
class _Model:
    """Column layout of the MILP; arrays index columns of the HiGHS model."""

    arcs: list[NDArray[np.int64]]  # arcs[k]: (n, 2) site pairs (i, j) of robot k
    arc_col: list[NDArray[np.int64]]  # column of each arc
    nodes: list[NDArray[np.int64]]  # nodes[k]: sites robot k may visit (depot excluded)
    order_col: list[NDArray[np.int64]]  # column of u[i, k] for each of nodes[k]
    assign_col: dict[tuple[int, int], int]  # (t, k) -> column of y[t, k]
    z_col: int | None
    num_cols: int


class _Rows:
    """Accumulates sparse rows as (row, column, value) triplets with their bounds."""

    def __init__(self) -> None:
        self.r: list[NDArray[np.int64]] = []
        self.c: list[NDArray[np.int64]] = []
        self.v: list[NDArray[np.float64]] = []
        self.lower: list[float] = []
        self.upper: list[float] = []

    def add(self, cols: Any, vals: Any, lower: float, upper: float) -> None:
        cols = np.asarray(cols, dtype=np.int64)
        vals = np.broadcast_to(np.asarray(vals, dtype=np.float64), cols.shape)
        self.r.append(np.full(cols.shape, len(self.lower), dtype=np.int64))
        self.c.append(cols)
        self.v.append(vals)
        self.lower.append(lower)
        self.upper.append(upper)

    def add_many(
        self,
        rows: NDArray[np.int64],
        cols: NDArray[np.int64],
        vals: NDArray[np.float64],
        count: int,
        lower: float,
        upper: float,
    ) -> None:
        """Add ``count`` rows at once: ``rows`` numbers them 0..count-1 locally."""
        self.r.append(rows + len(self.lower))
        self.c.append(cols)
        self.v.append(vals)
        self.lower.extend([lower] * count)
        self.upper.extend([upper] * count)


def _layout(problem: ProblemData) -> tuple[_Model, _Rows, NDArray[np.float64]]:
    """Return the columns, the rows and the arc costs of the model of ``problem``."""
    robots = problem.num_robots
    col = 0
    arcs, arc_col, nodes, order_col = [], [], [], []
    arc_costs: list[NDArray[np.float64]] = []
    for k in range(robots):
        sites = np.unique(problem.task_site[problem.capable[k]])
        nodes.append(sites)
        stops = np.concatenate([[0], sites]).astype(np.int64)
        i, j = np.meshgrid(stops, stops, indexing="ij")
        keep = (i != j) & np.isfinite(problem.cost[k][i, j])
        pairs = np.stack([i[keep], j[keep]], axis=1).astype(np.int64)
        arcs.append(pairs)
        arc_col.append(np.arange(col, col + len(pairs), dtype=np.int64))
        arc_costs.append(problem.cost[k][pairs[:, 0], pairs[:, 1]])
        col += len(pairs)
    for k in range(robots):
        order_col.append(np.arange(col, col + len(nodes[k]), dtype=np.int64))
        col += len(nodes[k])
    assign_col: dict[tuple[int, int], int] = {}
    for t in range(problem.num_tasks):
        for robot in np.flatnonzero(problem.capable[:, t]):
            assign_col[(t, int(robot))] = col
            col += 1
    z_col = None
    if problem.objective == "minmax":
        z_col = col
        col += 1
    model = _Model(arcs, arc_col, nodes, order_col, assign_col, z_col, col)

    rows = _Rows()
    for t in range(problem.num_tasks):  # each task exactly once
        task_cols = [assign_col[(t, int(k))] for k in np.flatnonzero(problem.capable[:, t])]
        rows.add(task_cols, 1.0, 1.0, 1.0)
    for k in range(robots):
        pairs, cols = arcs[k], arc_col[k]
        n = len(nodes[k])
        if n == 0:
            continue
        position = {int(s): p for p, s in enumerate(nodes[k])}
        into: dict[int, list[int]] = {int(s): [] for s in nodes[k]}
        out_of: dict[int, list[int]] = {0: [], **{int(s): [] for s in nodes[k]}}
        into[0] = []
        for (a, b), c in zip(pairs.tolist(), cols.tolist(), strict=True):
            out_of[a].append(c)
            into[b].append(c)
        tasks_at: dict[int, list[int]] = {int(s): [] for s in nodes[k]}
        for (t, kk), c in assign_col.items():
            if kk == k:
                tasks_at[int(problem.task_site[t])].append(c)
        rows.add(out_of[0], 1.0, -math.inf, 1.0)  # leave the depot at most once (eq. 3, <=)
        for s in (0, *[int(s) for s in nodes[k]]):  # flow conservation (eq. 4)
            rows.add(out_of[s] + into[s], [1.0] * len(out_of[s]) + [-1.0] * len(into[s]), 0, 0)
        for s in (int(s) for s in nodes[k]):
            rows.add(into[s], 1.0, -math.inf, 1.0)  # at most one visit
            # a visit needs the depot left: sum_in x - sum_out_depot x <= 0
            rows.add(
                into[s] + out_of[0], [1.0] * len(into[s]) + [-1.0] * len(out_of[0]), -math.inf, 0.0
            )
            # a visit only with a task there
            rows.add(
                into[s] + tasks_at[s],
                [1.0] * len(into[s]) + [-1.0] * len(tasks_at[s]),
                -math.inf,
                0.0,
            )
            for c in tasks_at[s]:  # a task only with a visit (eq. 7 with assignment)
                rows.add([c, *into[s]], [1.0] + [-1.0] * len(into[s]), -math.inf, 0.0)
        # MTZ with Desrochers-Laporte lifting, vectorised over the arcs between task sites
        inner = (pairs[:, 0] != 0) & (pairs[:, 1] != 0)
        if inner.any():
            a, b, c = pairs[inner, 0], pairs[inner, 1], cols[inner]
            lookup = {
                (int(p), int(q)): int(cc)
                for (p, q), cc in zip(pairs.tolist(), cols.tolist(), strict=True)
            }
            reverse = np.array(
                [lookup.get((int(q), int(p)), -1) for p, q in zip(a, b, strict=True)]
            )
            ua = order_col[k][[position[int(s)] for s in a]]
            ub = order_col[k][[position[int(s)] for s in b]]
            m = len(a)
            local = np.arange(m, dtype=np.int64)
            has_rev = reverse >= 0
            r_ = np.concatenate([local, local, local, local[has_rev]])
            c_ = np.concatenate([ua, ub, c, reverse[has_rev]])
            v_ = np.concatenate(
                [
                    np.ones(m),
                    -np.ones(m),
                    np.full(m, float(n)),
                    np.full(int(has_rev.sum()), n - 2.0),
                ]
            )
            rows.add_many(r_, c_, v_, m, -math.inf, n - 1.0)
        costs = arc_costs[k]
        if np.isfinite(problem.budget[k]):  # eq. 6
            rows.add(cols, costs, -math.inf, float(problem.budget[k]))
        if z_col is not None:  # z >= route cost of r_k (eq. 2)
            rows.add([*cols.tolist(), z_col], [*costs.tolist(), -1.0], -math.inf, 0.0)
    return model, rows, np.concatenate(arc_costs) if arc_costs else np.zeros(0)


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence C-level stdout: HiGHS prints its banner there when first constructed."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _import_highspy() -> Any:
    try:
        import highspy
    except ImportError as exc:  # a core dependency: only an outdated install lacks it
        raise MissingExtraError(
            "the MILP needs highspy: pip install 'highspy>=1.7' (or reinstall uavmrta)"
        ) from exc
    return highspy


def _highs(highspy: Any) -> Any:
    """Return a silent HiGHS instance."""
    with _quiet_stdout():
        h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    return h


def _start_vector(problem: ProblemData, model: _Model, plan: Plan) -> NDArray[np.float64]:
    """Return the column values of ``plan`` in the model's layout."""
    value = np.zeros(model.num_cols)
    for k, route in enumerate(plan.routes):
        lookup = {
            (int(a), int(b)): int(c)
            for (a, b), c in zip(model.arcs[k].tolist(), model.arc_col[k].tolist(), strict=True)
        }
        stops = [0, *route, 0] if route else []
        for a, b in itertools.pairwise(stops):
            value[lookup[(a, b)]] = 1.0
        order = {int(s): p + 1 for p, s in enumerate(route)}
        for p, s in enumerate(model.nodes[k]):
            value[model.order_col[k][p]] = order.get(int(s), 1)
    for t, k in enumerate(plan.assignment):
        value[model.assign_col[(t, k)]] = 1.0
    if model.z_col is not None:
        value[model.z_col] = max(tour_cost(problem.cost[k], r) for k, r in enumerate(plan.routes))
    return value


def _plan_of(problem: ProblemData, model: _Model, value: NDArray[np.float64]) -> Plan:
    """Return the plan a MILP solution encodes: follow each robot's arcs from the depot."""
    routes = []
    for k in range(problem.num_robots):
        successor = {
            int(a): int(b)
            for (a, b), c in zip(model.arcs[k].tolist(), model.arc_col[k].tolist(), strict=True)
            if value[c] > 0.5
        }
        route: list[int] = []
        site = successor.get(0, 0)
        while site != 0 and len(route) <= len(model.nodes[k]):
            route.append(site)
            site = successor.get(site, 0)
        routes.append(route)
    assignment = [-1] * problem.num_tasks
    for (t, k), c in model.assign_col.items():
        if value[c] > 0.5:
            assignment[t] = k
    return Plan.of(routes, assignment)


def _warm_start_plan(
    problem: ProblemData,
    params: MILPParams,
    options: Mapping[str, Any],
    rng: np.random.Generator,
    time_limit: float | None,
) -> Plan | None:
    """Return the plan to start from, if any, and only if it is feasible."""
    plan = options.get("start_plan")
    if plan is None and params.warm_start != "none":
        from uavmrta.planning.solvers.ga import solve_ga_paper
        from uavmrta.planning.solvers.lns import solve_ga_lns

        start_solver = solve_ga_lns if params.warm_start == "ga-lns" else solve_ga_paper
        limit = None if time_limit is None else time_limit * params.warm_start_share
        plan = start_solver(problem, rng=rng, time_limit=limit).plan
    if plan is None:
        return None
    if not isinstance(plan, Plan):
        raise ValueError("start_plan must be a Plan")
    report = check_plan(problem, plan)
    if not report.ok:
        log.info("starting plan ignored: %s", "; ".join(report.violations))
        return None
    return plan


def solve_milp(
    problem: ProblemData,
    *,
    rng: np.random.Generator,
    time_limit: float | None = None,
    progress: Progress | None = None,
    options: Mapping[str, Any] | None = None,
    stop: threading.Event | None = None,
) -> SolveResult:
    """Return the MILP's best plan: optimal, or the incumbent at the time limit with its gap.

    Raise `InfeasibleError` when HiGHS proves that no plan meets every budget, or finds no plan
    before the time limit.
    """
    options = dict(options or {})
    params = MILPParams.from_mapping(options)
    started = time.perf_counter()
    highspy = _import_highspy()
    start = _warm_start_plan(problem, params, options, rng, time_limit)
    start_objective = None
    if start is not None:
        costs = [tour_cost(problem.cost[k], r) for k, r in enumerate(start.routes)]
        start_objective = max(costs) if problem.objective == "minmax" else sum(costs)

    model, rows, arc_costs = _layout(problem)
    lp = highspy.HighsLp()
    lp.num_col_ = model.num_cols
    lp.num_row_ = len(rows.lower)
    col_cost = np.zeros(model.num_cols)
    col_lower = np.zeros(model.num_cols)
    col_upper = np.ones(model.num_cols)
    integrality = np.full(model.num_cols, highspy.HighsVarType.kInteger)
    all_arc_cols = np.concatenate(model.arc_col) if model.arc_col else np.zeros(0, np.int64)
    for k, cols in enumerate(model.order_col):
        col_lower[cols] = 1.0
        col_upper[cols] = max(1.0, float(len(model.nodes[k])))
        integrality[cols] = highspy.HighsVarType.kContinuous
    if model.z_col is not None:
        # z is at least every task's cheapest round trip: a free bound for the LP
        round_trip = problem.cost[:, 0, problem.task_site] + problem.cost[:, problem.task_site, 0]
        round_trip = np.where(problem.capable, round_trip, np.inf)
        col_lower[model.z_col] = float(round_trip.min(axis=0).max()) if problem.num_tasks else 0.0
        col_upper[model.z_col] = math.inf
        integrality[model.z_col] = highspy.HighsVarType.kContinuous
        col_cost[model.z_col] = 1.0
    else:
        col_cost[all_arc_cols] = arc_costs
    lp.col_cost_ = col_cost
    lp.col_lower_ = col_lower
    lp.col_upper_ = col_upper
    lp.row_lower_ = np.array(rows.lower)
    lp.row_upper_ = np.array(rows.upper)
    lp.integrality_ = integrality.tolist()
    matrix = coo_matrix(
        (np.concatenate(rows.v), (np.concatenate(rows.r), np.concatenate(rows.c))),
        shape=(lp.num_row_, lp.num_col_),
    ).tocsc()
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = matrix.indptr.astype(np.int32)
    lp.a_matrix_.index_ = matrix.indices.astype(np.int32)
    lp.a_matrix_.value_ = matrix.data
    lp.a_matrix_.num_col_ = lp.num_col_
    lp.a_matrix_.num_row_ = lp.num_row_
    seed = int(rng.integers(0, 2**31 - 1))
    kind = highspy.HighsModelStatus

    def run(value: NDArray[np.float64] | None) -> tuple[Any, Any, NDArray[np.float64] | None]:
        """Solve ``lp`` afresh (a modified HiGHS model re-solved kept a stale objective)."""
        h = _highs(highspy)
        h.passModel(lp)
        h.setOptionValue("mip_rel_gap", params.mip_gap)
        h.setOptionValue("threads", params.threads)
        h.setOptionValue("random_seed", seed)
        if time_limit is not None:
            left = time_limit - (time.perf_counter() - started)
            h.setOptionValue("time_limit", max(left, 1e-3))
        if value is not None:
            solution = highspy.HighsSolution()
            solution.col_value = value.tolist()
            solution.value_valid = True
            h.setSolution(solution)
        h.run()
        info = h.getInfo()
        found = info.primal_solution_status == 2  # kSolutionStatusFeasible
        solution_value = np.array(h.getSolution().col_value) if found else None
        if (
            value is not None
            and solution_value is not None
            and not math.isclose(
                float(np.dot(lp.col_cost_, solution_value)),
                info.objective_function_value,
                rel_tol=1e-7,
                abs_tol=1e-6,
            )
        ):
            # HiGHS 1.16 can report the optimum of a MIP started with setSolution yet return
            # the start's values; solve again without it rather than return a wrong plan.
            log.info("HiGHS returned its starting values, not its solution: solving without them")
            return run(None)
        return h.getModelStatus(), info, solution_value

    status, info, value = run(None if start is None else _start_vector(problem, model, start))
    status_text = str(getattr(status, "name", status))
    if status == kind.kInfeasible:
        raise InfeasibleError(
            "the MILP proves that no plan meets every budget"
            + ("" if np.isinf(problem.budget).all() else f" (budgets {problem.budget.tolist()})")
        )
    if value is None:
        raise InfeasibleError(
            f"the MILP found no plan within {time_limit:g} s (HiGHS: {status_text}); "
            "the model is not proven infeasible: give more time"
            if time_limit is not None
            else f"the MILP found no plan (HiGHS: {status_text})"
        )
    optimal = status == kind.kOptimal
    objective = float(info.objective_function_value)
    bound = float(info.mip_dual_bound)
    gap = max(0.0, float(info.mip_gap))
    nodes = int(info.mip_node_count)
    tie_break = "none"
    if model.z_col is not None:
        tie_break = "skipped"
        left = None if time_limit is None else time_limit - (time.perf_counter() - started)
        if optimal and (left is None or left > 0.01):
            # second solve: the sum of route costs, C_2 held at its optimum (HiGHS's row
            # tolerance, 1e-6, lets z sit that far below the longest route: allow as much)
            lp.col_upper_ = np.where(
                np.arange(model.num_cols) == model.z_col, objective * (1 + 1e-9) + 2e-6, col_upper
            )
            second_cost = np.zeros(model.num_cols)
            second_cost[all_arc_cols] = arc_costs
            lp.col_cost_ = second_cost
            second, _second_info, second_value = run(value)
            if second_value is not None:
                value = second_value
            tie_break = "optimal" if second == kind.kOptimal else "time limit"
    plan = _plan_of(problem, model, value)
    if progress is not None:
        progress(1.0, objective)
    return SolveResult(
        plan=plan,
        solver="milp",
        params=asdict(params),
        run_time_s=time.perf_counter() - started,
        stats={
            "status": "optimal" if optimal else "time limit",
            "highs_status": status_text,
            "objective": objective,
            "objective_bound": bound,
            "gap": gap,
            "start_objective": start_objective,
            "nodes": nodes,
            "columns": model.num_cols,
            "rows": len(rows.lower),
            "minmax_tie_break": tie_break,
        },
    )
