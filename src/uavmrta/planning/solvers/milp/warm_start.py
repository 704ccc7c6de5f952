"""The plan the MILP starts from: the warm-start solver's, or the ``start_plan`` given, checked,
and fitted to the model (its symmetry rows) or skipped when the model cannot take it.

A start gives the branch and bound an incumbent from the first node, so that a time limit
always returns a plan at least as good as the start.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavmrta.errors import InfeasibleError
from uavmrta.planning.checker import check_plan
from uavmrta.planning.plan import Plan
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers.milp.formulation import Formulation
from uavmrta.planning.solvers.milp.params import MILPParams
from uavmrta.planning.solvers.milp.rows import _BUDGET_TOLERANCE, _canonical

log = logging.getLogger(__name__)


def _warm_start_plan(
    problem: ProblemData,
    params: MILPParams,
    options: Mapping[str, Any],
    rng: np.random.Generator,
    time_limit: float | None,
    stop: threading.Event | None,
) -> Plan | None:
    """Return the plan to start from, if any, and only if it is feasible."""
    plan = options.get("start_plan")
    if plan is None and params.warm_start != "none":
        from uavmrta.planning.solvers.ga import solve_ga_paper
        from uavmrta.planning.solvers.lns import solve_ga_lns

        start_solver = solve_ga_lns if params.warm_start == "ga-lns" else solve_ga_paper
        limit = None if time_limit is None else time_limit * params.warm_start_share
        try:
            plan = start_solver(problem, rng=rng, time_limit=limit, stop=stop).plan
        except InfeasibleError:
            plan = None  # the MILP proves infeasibility, or finds a plan the GA missed
    if plan is None:
        return None
    if not isinstance(plan, Plan):
        raise ValueError("start_plan must be a Plan")
    report = check_plan(problem, plan)
    if not report.ok:
        log.info("starting plan ignored: %s", "; ".join(report.violations))
        return None
    return plan


def _start_values(
    problem: ProblemData, model: Formulation, plan: Plan
) -> NDArray[np.float64] | None:
    """Return the column values of ``plan`` for HiGHS's ``setSolution``, None if it has none."""
    return model.encode(problem, plan)


def _usable_start(problem: ProblemData, model: Formulation, plan: Plan) -> Plan | None:
    """Return the start permuted for the symmetry rows (`_canonical`), or None (logged) when
    the model cannot take it: the solve then goes on without a start."""
    plan = _canonical(problem, plan, lambda k, route: model.route_cost(problem, k, route))
    if _start_values(problem, model, plan) is None:
        log.info(
            "starting plan ignored: the model has no room for it (a site without a task the "
            "robot can do, or a budget broken by more than %g relative)",
            _BUDGET_TOLERANCE,
        )
        return None
    return plan
