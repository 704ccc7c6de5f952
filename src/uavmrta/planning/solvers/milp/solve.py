"""`solve_milp`, the top-level solve: the formulation chosen, the warm start, the model built and
solved within the time limit (the margins kept back from HiGHS are here), the MinMax tie-break's
second solve, and the result with its statistics.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Mapping
from dataclasses import asdict
from typing import Any

import numpy as np

from uavmrta.errors import InfeasibleError
from uavmrta.planning.plan import Plan
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers.base import Progress, SolveResult
from uavmrta.planning.solvers.milp.arc import _arc_layout
from uavmrta.planning.solvers.milp.formulation import Formulation
from uavmrta.planning.solvers.milp.highs import HighsProcess, _hlp, _import_highspy
from uavmrta.planning.solvers.milp.params import MILPParams
from uavmrta.planning.solvers.milp.rounds import _key, _Solver
from uavmrta.planning.solvers.milp.route_bound import RouteBound, route_lp_bound, trivial_bound
from uavmrta.planning.solvers.milp.route_columns import ROUTE_MAX_COLUMNS, _route_layout
from uavmrta.planning.solvers.milp.warm_start import _usable_start, _warm_start_plan

_MARGIN_SHARE = 0.02
"""Share of a time limit kept back from HiGHS: its own overshoot of ``time_limit`` and the work
after it (reading the solution, checking the plan) must fit in the 5% the limit allows."""
_MARGIN_MIN_S = 0.005
_ROUTE_MARGIN_S = 0.25
"""More margin for the larger route models, whose HiGHS runs in this process: HiGHS overran its
own time limit by 0.1 s on a route model of 13 000 columns (11 sites, 8 robots), its presolve
and first heuristics not stopping at the limit nor calling the interrupt callback (on the arc
model, before it ran in a child process: 0.1 s on 20 sites, 0.3 s on 50 and more). At most a
quarter of the time left."""
_CHILD_MARGIN_S = 0.05
"""More margin for the arc model, whose MIP runs in a child process killed at the deadline: the
work after the kill (reaping it, repairing the last incumbent's subtours, the statistics) took
0.01 to 0.03 s on 100 sites. At most a quarter of the time left."""
_ROUTE_SMALL_COLUMNS = 8000
"""Route models up to this size (paper-size: some 4000) stop within the 2% margin."""
_ROOT_SHARE = 0.3
"""At most this share of the time left goes to the LP rounds of GSEC separation."""


def _route_bound(
    highspy: Any,
    problem: ProblemData,
    params: MILPParams,
    formulation: str,
    start: Plan | None,
    deadline: float | None,
    stop: threading.Event | None,
) -> RouteBound | None:
    """Return the route-column LP's bound (`route_bound`) on the arc model's larger missions,
    given its share of the time left (`MILPParams.route_bound_share`); None where it does not
    run."""
    share = params.route_bound_share
    if share is None:
        share = 0.0 if problem.objective == "minmax" else 0.5
    if formulation != "arcs" or problem.num_sites - 1 < params.route_bound_sites or share <= 0:
        return None
    until = None
    if deadline is not None:
        now = time.perf_counter()
        until = now + share * max(0.0, deadline - now)
    return route_lp_bound(
        highspy, problem, start, deadline=until, stop=stop, threads=params.threads
    )


def _route_stats(route_bound: RouteBound | None) -> dict[str, Any]:
    """Return the route-column LP's statistics: its bound (None when it did not run) and
    whether its column generation converged (the bound is then the LP's optimum)."""
    if route_bound is None:
        return {"route_lp_bound": None, "route_lp": "not run"}
    converged = "converged" if route_bound.converged else "stopped"
    return {"route_lp_bound": route_bound.bound, "route_lp": converged}


def _stopped_before_the_model(
    problem: ProblemData, params: MILPParams, start: Plan, started: float, formulation: str
) -> SolveResult:
    """Return the warm start's (checked) plan as an interrupted MILP result: no model, no
    bound."""
    objective = _key(problem, start)[0]
    return SolveResult(
        plan=start,
        solver="milp",
        params=asdict(params),
        run_time_s=time.perf_counter() - started,
        stats={
            "status": "interrupted",
            "highs_status": "not run",
            "objective": objective,
            "objective_bound": None,
            "gap": None,
            "start_objective": objective,
            "nodes": 0,
            "rounds": 0,
            "subtour_cuts": 0,
            "columns": None,
            "rows": None,
            "minmax_tie_break": "skipped" if problem.objective == "minmax" else "none",
            "formulation": formulation,
            "interrupted": True,
            **_route_stats(None),
        },
    )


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
    before the time limit; `KeyboardInterrupt` when ``stop`` is set before any plan exists.
    """
    options = dict(options or {})
    params = MILPParams.from_mapping(options)
    started = time.perf_counter()
    route_columns = sum(
        2 ** len(np.unique(problem.task_site[problem.capable[k]]))
        for k in range(problem.num_robots)
    )
    formulation = params.formulation
    if formulation == "auto":
        formulation = "routes" if route_columns <= ROUTE_MAX_COLUMNS else "arcs"
    # the arc model's MIP runs in a child process, killed at the deadline or on stop (HiGHS's
    # MIP root does not stop); spawned now, its start-up runs alongside the warm start
    child = None
    if formulation == "arcs" and (time_limit is not None or stop is not None):
        child = HighsProcess()
    try:
        if child is not None:
            child.start()
        return _solve_milp(
            problem, params, options, rng, time_limit, progress, stop, started, formulation, child
        )
    finally:
        if child is not None:
            child.close()


def _solve_milp(
    problem: ProblemData,
    params: MILPParams,
    options: Mapping[str, Any],
    rng: np.random.Generator,
    time_limit: float | None,
    progress: Progress | None,
    stop: threading.Event | None,
    started: float,
    formulation: str,
    child: HighsProcess | None,
) -> SolveResult:
    deadline = None
    if time_limit is not None:
        deadline = started + time_limit - max(_MARGIN_MIN_S, _MARGIN_SHARE * time_limit)
    highspy = _import_highspy()
    start = _warm_start_plan(problem, params, options, rng, time_limit, stop)
    if stop is not None and stop.is_set():
        # stopped during the warm start: building the model (0.3-0.6 s on 100 sites, where the
        # stop latency was 0.6-0.9 s) would only delay the answer
        if start is None:
            raise KeyboardInterrupt("the MILP was stopped before it found a plan")
        if progress is not None:
            progress(1.0, _key(problem, start)[0])
        return _stopped_before_the_model(problem, params, start, started, formulation)
    model: Formulation
    if formulation == "routes":
        model, rows = _route_layout(problem)
    else:
        model, rows = _arc_layout(problem, mtz=params.subtours == "mtz")
    lp, arrays = _hlp(highspy, model, rows, problem)
    route_bound = _route_bound(highspy, problem, params, formulation, start, deadline, stop)
    start_objective = None
    if start is not None:
        start = _usable_start(problem, model, start)
    if start is not None:
        start_objective = _key(problem, start)[0]
    seed = int(rng.integers(0, 2**31 - 1))
    margin = (
        _CHILD_MARGIN_S
        if child is not None
        else _ROUTE_MARGIN_S
        if model.num_cols > _ROUTE_SMALL_COLUMNS
        else 0.0
    )
    if deadline is not None and margin:
        # (no margin once the warm start has overrun the deadline: it would move it later)
        deadline -= max(0.0, min(margin, 0.25 * (deadline - time.perf_counter())))
    solver = _Solver(highspy, problem, model, lp, params, seed, deadline, stop, child, arrays)
    now = time.perf_counter()
    root_bound = solver.root_cuts(
        None if deadline is None else now + _ROOT_SHARE * (deadline - now)
    )
    first = solver.solve(start)
    if first.status == "infeasible" and first.plan is None:
        raise InfeasibleError(
            "the MILP proves that no plan meets every budget"
            + ("" if np.isinf(problem.budget).all() else f" (budgets {problem.budget.tolist()})")
        )
    if first.plan is None:
        if first.status == "interrupted":
            raise KeyboardInterrupt("the MILP was stopped before it found a plan")
        raise InfeasibleError(
            f"the MILP found no plan within {time_limit:g} s (HiGHS: {first.status}); "
            "the model is not proven infeasible: give more time"
            if time_limit is not None
            else f"the MILP found no plan (HiGHS: {first.status})"
        )
    plan = first.plan
    optimal = first.status == "optimal"
    objective = _key(problem, plan)[0]
    route_lp = -math.inf if route_bound is None else route_bound.bound
    # the trivial bound (some robot flies each task's cheapest round trip) holds for both
    # objectives: a bound even where HiGHS found none (MinMax on 100 sites)
    best_bound = max(first.bound, root_bound, route_lp, trivial_bound(problem))
    bound = objective if optimal else min(best_bound, objective)
    nodes, rounds = first.nodes, first.rounds
    interrupted = first.status == "interrupted"
    tie_break = "none"
    if model.z_col is not None:
        tie_break = "skipped"
        left = solver._left()
        if optimal and (left is None or left > 0.01) and not interrupted:
            # second solve: the sum of route costs, C_2 held at its optimum (HiGHS's row
            # tolerance, 1e-6, lets z sit that far below the longest route: allow as much)
            col_upper = np.array(lp.col_upper_)
            col_upper[model.z_col] = objective * (1 + 1e-9) + 2e-6
            lp.col_upper_ = col_upper
            second_cost = np.zeros(model.num_cols)
            second_cost[model.cost_cols] = model.col_costs
            lp.col_cost_ = second_cost
            second = solver.solve(plan)
            if second.plan is not None:
                plan = second.plan
                # the tie-break may lengthen the longest route within HiGHS's tolerance
                objective = _key(problem, plan)[0]
            nodes, rounds = nodes + second.nodes, rounds + second.rounds
            interrupted = second.status == "interrupted"
            tie_break = "optimal" if second.status == "optimal" else second.status
    gap: float | None = (
        0.0 if optimal else (abs(objective - bound) / abs(objective) if objective else 0.0)
    )
    if not math.isfinite(bound):  # no dual bound: None, not -inf / inf (not JSON)
        bound_stat, gap = None, None
    else:
        bound_stat = bound
    if progress is not None:
        progress(1.0, objective)
    status = (
        "optimal"
        if optimal
        else "interrupted"
        if interrupted
        else "unproven"
        if first.status in ("infeasible", "error")
        else "time limit"
    )
    return SolveResult(
        plan=plan,
        solver="milp",
        params=asdict(params),
        run_time_s=time.perf_counter() - started,
        stats={
            "status": status,
            "highs_status": first.status,
            "objective": objective,
            "objective_bound": bound_stat,
            "gap": gap,
            "start_objective": start_objective,
            "nodes": nodes,
            "rounds": rounds,
            "subtour_cuts": len(solver.cuts.lower),
            "columns": model.num_cols,
            "rows": len(rows.lower),
            "minmax_tie_break": tie_break,
            "formulation": formulation,
            "interrupted": interrupted,
            **_route_stats(route_bound),
        },
    )
