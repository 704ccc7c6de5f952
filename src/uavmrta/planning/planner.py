"""Solve, then check: the one way the tool turns a problem into a plan it may write.

A solver's plan reaches the user only after the independent checker passed it. A plan over a
budget is reported as "no feasible plan found" with the budget it exceeds and by how much; any
other violation would be a solver bug and is raised as such, never written.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from typing import Any

import numpy as np

from uavmrta.errors import InfeasibleError
from uavmrta.planning.checker import CheckReport, check_plan
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers import DEFAULT_SOLVER, SOLVERS, Progress, SolveResult


def solve(
    problem: ProblemData,
    *,
    solver: str = DEFAULT_SOLVER,
    seed: int | None = 0,
    time_limit: float | None = None,
    options: Mapping[str, Any] | None = None,
    progress: Progress | None = None,
    stop: threading.Event | None = None,
) -> tuple[SolveResult, CheckReport]:
    """Return a checked plan of ``problem`` and its check report; same seed, same plan.

    ``stop`` is handed to the solver: once set, it returns its best plan so far (marked
    ``result.interrupted``), which is checked like any other, so an interrupted plan that is
    written is as valid as a finished one.
    """
    if solver not in SOLVERS:
        raise ValueError(f"unknown solver {solver!r}; solvers: {', '.join(sorted(SOLVERS))}")
    impossible = problem.impossible_tasks()
    if impossible:
        t = impossible[0]
        raise InfeasibleError(
            f"no robot can perform task {problem.task_name(t)}: {problem.why_no_robot(t)}"
        )
    rng = np.random.default_rng(seed)
    result = SOLVERS[solver](
        problem, rng=rng, time_limit=time_limit, progress=progress, options=options, stop=stop
    )
    report = check_plan(problem, result.plan)
    if report.ok:
        return result, report
    over = [v for v in report.violations if "over its budget" in v]
    if over and len(over) == len(report.violations):
        # Stopped early, the search may simply not have reached a plan within the budgets yet.
        when = f" before the interrupt ({result.run_time_s:.1f} s)" if result.interrupted else ""
        raise InfeasibleError(
            f"no plan within every budget was found{when}; the best plan found breaks: "
            + "; ".join(over),
            best=result.plan,
        )
    raise RuntimeError(
        f"solver {solver} produced an invalid plan (a bug): " + "; ".join(report.violations)
    )
