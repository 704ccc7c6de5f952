"""The rounds of HiGHS solves on one model (`_Solver`): the LP rounds of the root separation,
then MIP rounds, each from the best plan so far, with the cuts its solution violates added,
until a solution violates none; and where HiGHS runs, here or in the child process.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavmrta.planning.plan import Plan, plan_key, tour_cost
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers.milp.formulation import Formulation
from uavmrta.planning.solvers.milp.highs import HighsProcess, HighsProcessError, _highs
from uavmrta.planning.solvers.milp.params import MILPParams
from uavmrta.planning.solvers.milp.rows import _Rows

log = logging.getLogger(__name__)


def _key(problem: ProblemData, plan: Plan) -> tuple[float, float]:
    return plan_key(
        problem.objective, [tour_cost(problem.cost[k], r) for k, r in enumerate(plan.routes)]
    )


def _better(key: tuple[float, float], than: tuple[float, float] | None) -> bool:
    """Return whether a plan key beats another, objectives within HiGHS's tolerance tying (the
    MinMax second solve may lengthen the longest route by that much to shorten the sum)."""
    if than is None:
        return True
    tol = 1e-9 * abs(than[0]) + 2e-6
    if key[0] < than[0] - tol:
        return True
    return key[0] <= than[0] + tol and key[1] < than[1] - 1e-9 * abs(than[1])


@dataclass
class _Outcome:
    """What one (possibly multi-round) solve found."""

    plan: Plan | None
    status: str  # "optimal", "infeasible", "time limit", "interrupted", or HiGHS's word
    bound: float
    nodes: int
    rounds: int
    cuts: int


class _Solver:
    """Runs HiGHS on the model, adding the cuts a solution violates (the arc model's GSECs of
    its subtours) until a solution violates none."""

    def __init__(
        self,
        highspy: Any,
        problem: ProblemData,
        model: Formulation,
        lp: Any,
        params: MILPParams,
        seed: int,
        deadline: float | None,
        stop: threading.Event | None,
        child: HighsProcess | None = None,
        arrays: dict[str, Any] | None = None,
    ) -> None:
        self.highspy, self.problem, self.model, self.lp = highspy, problem, model, lp
        self.params, self.seed, self.deadline, self.stop = params, seed, deadline, stop
        self.child, self.arrays = child, arrays  # arrays: of the lp, for the child's jobs
        self.cuts = _Rows()

    def solve(self, start: Plan | None) -> _Outcome:
        """Return the best plan from ``start`` on (None if none), its status and the bound."""
        kind = self.highspy.HighsModelStatus
        h = self._fresh(incumbent=start is not None)
        best, best_key = start, None if start is None else _key(self.problem, start)
        bound, nodes, rounds = -math.inf, 0, 0
        while True:
            if self.stop is not None and self.stop.is_set():
                return _Outcome(best, "interrupted", bound, nodes, rounds, len(self.cuts.lower))
            left = self._left()
            if left is not None and left <= 0:
                return _Outcome(best, "time limit", bound, nodes, rounds, len(self.cuts.lower))
            try:
                status, info, value = self._run(h, best, left)
            except HighsProcessError as exc:
                if best is None:
                    raise
                # the child died (out of memory, a crash): the plan in hand is still checked
                # and valid, only unproven
                log.warning("%s: keeping the best plan so far", exc)
                return _Outcome(best, "error", bound, nodes, rounds, len(self.cuts.lower))
            rounds += 1
            nodes += int(info.mip_node_count)
            if status == kind.kInfeasible:
                # with a plan in hand (checked, and within the model's tolerances) this is
                # HiGHS's tolerances speaking, not a proof: keep the plan, unproven
                return _Outcome(best, "infeasible", bound, nodes, rounds, len(self.cuts.lower))
            if math.isfinite(info.mip_dual_bound):
                bound = max(bound, float(info.mip_dual_bound))
            optimal = status == kind.kOptimal
            stopped = self.stop is not None and self.stop.is_set()
            word = (
                "optimal"
                if optimal
                else "interrupted"
                if status == kind.kInterrupt and stopped
                else "time limit"
                if status in (kind.kTimeLimit, kind.kInterrupt)
                else "time limit"
                if status == kind.kTimeLimit
                else str(getattr(status, "name", status))
            )
            if value is None:
                return _Outcome(best, word, bound, nodes, rounds, len(self.cuts.lower))
            plan, new = self.model.plan_and_cuts(self.problem, value)
            if plan is not None:
                key = _key(self.problem, plan)
                if _better(key, best_key):
                    best, best_key = plan, key
            if not new.lower:
                return _Outcome(best, word, bound, nodes, rounds, len(self.cuts.lower))
            self._add(h, new)
            if not optimal:
                return _Outcome(best, word, bound, nodes, rounds, len(self.cuts.lower))

    def root_cuts(self, until: float | None, max_rounds: int = 50) -> float:
        """Add the GSECs that the LP relaxation violates, round by round, until it violates
        none (or ``until``); return the last LP bound.

        Without them the relaxation ignores subtours, its bound stays 10-20% below the
        optimum and the MIP finds one subtour solution after another; the LPs take
        milliseconds, the separation one small max flow per visited site and robot.
        """
        if not self.model.separates_lp:
            return -math.inf
        integrality = self.lp.integrality_
        self.lp.integrality_ = []
        h = _highs(self.highspy, self.stop, self.params.threads, until)
        h.passModel(self.lp)
        self.lp.integrality_ = integrality
        if self.cuts.lower:
            self._add(h, self.cuts, keep=False)
        bound = -math.inf
        for _ in range(max_rounds):
            if self.stop is not None and self.stop.is_set():
                break
            if until is not None:
                left = until - time.perf_counter()
                if left <= 0:
                    break
                h.setOptionValue("time_limit", left)
            h.run()
            if h.getModelStatus() != self.highspy.HighsModelStatus.kOptimal:
                break
            bound = float(h.getInfo().objective_function_value)
            new = self.model.separate(np.array(h.getSolution().col_value))
            if not new.lower:
                break
            self._add(h, new)
        return bound

    def _left(self) -> float | None:
        return None if self.deadline is None else self.deadline - time.perf_counter()

    def _fresh(self, incumbent: bool) -> Any:
        """Return a HiGHS instance with the model and the cuts so far (a `_InChild` when HiGHS
        runs in the child process); ``incumbent``: a plan exists already (a start, or the best
        so far)."""
        options: dict[str, Any] = {"mip_rel_gap": self.params.mip_gap, "random_seed": self.seed}
        if incumbent:
            # HiGHS's feasibility jump would only look for an incumbent, and on 50 sites it ran
            # 0.2 s past the time limit without an interrupt check
            options["mip_heuristic_run_feasibility_jump"] = False
        options.update(self.model.highs_options)
        if self.child is not None:
            return _InChild({"threads": self.params.threads, **options})
        h = _highs(self.highspy, self.stop, self.params.threads, self.deadline)
        h.passModel(self.lp)
        for name, value in options.items():
            h.setOptionValue(name, value)
        if self.cuts.lower:
            self._add(h, self.cuts, keep=False)
        return h

    def _add(self, h: Any, rows: _Rows, keep: bool = True) -> None:
        if keep:
            self.cuts.extend(rows)
        if isinstance(h, _InChild):  # the child gets the cuts with each job
            return
        matrix = rows.csr(self.model.num_cols)
        h.addRows(
            len(rows.lower),
            np.array(rows.lower),
            np.array(rows.upper),
            matrix.nnz,
            matrix.indptr[:-1].astype(np.int32),
            matrix.indices.astype(np.int32),
            matrix.data,
        )

    def _run(
        self, h: Any, start: Plan | None, left: float | None
    ) -> tuple[Any, Any, NDArray[np.float64] | None]:
        """Run HiGHS once from ``start``; return its status, info and solution (if any).

        The one place that knows where HiGHS runs: in this process, or (a `_InChild` from
        `_fresh`) in the child process, which is killed at the deadline or on ``stop``, the
        result then being the last incumbent and bound it reported.
        """
        if left is not None and not isinstance(h, _InChild):  # the child has the deadline
            h.setOptionValue("time_limit", max(left, 1e-3))
        values = None if start is None else self.model.encode(self.problem, start)
        if start is not None and values is None:
            log.debug("the best plan so far does not fit the model: solving without it")
            start = None
        if isinstance(h, _InChild):
            assert self.child is not None
            result = self.child.solve(
                {
                    **(self.arrays or {}),
                    # the MinMax tie-break changes these two in the lp
                    "col_cost": np.asarray(self.lp.col_cost_),
                    "col_upper": np.asarray(self.lp.col_upper_),
                    "cuts": self._cut_arrays(),
                    "options": h.options,
                    "start": values,
                },
                self.deadline,
                self.stop,
            )
            status = getattr(self.highspy.HighsModelStatus, result.status)
            info, value = result, result.col_value
        else:
            if values is not None:
                solution = self.highspy.HighsSolution()
                solution.col_value = values.tolist()
                solution.value_valid = True
                h.setSolution(solution)
            h.run()
            status, info = h.getModelStatus(), h.getInfo()
            found = info.primal_solution_status == 2  # kSolutionStatusFeasible
            value = np.array(h.getSolution().col_value) if found else None
        if (
            start is not None
            and value is not None
            and not math.isclose(
                float(np.dot(self.lp.col_cost_, value)),
                info.objective_function_value,
                rel_tol=1e-7,
                abs_tol=1e-6,
            )
        ):
            # HiGHS 1.16 can report the optimum of a MIP started with setSolution yet return
            # the start's values; solve again without it rather than return a wrong plan.
            log.info("HiGHS returned its starting values, not its solution: solving without them")
            h = self._fresh(incumbent=True)
            return self._run(h, None, self._left())
        return status, info, value

    def _cut_arrays(self) -> dict[str, Any] | None:
        """Return the cuts so far as the plain arrays of a child job."""
        if not self.cuts.lower:
            return None
        matrix = self.cuts.csr(self.model.num_cols)
        return {
            "lower": np.array(self.cuts.lower),
            "upper": np.array(self.cuts.upper),
            "start": matrix.indptr[:-1].astype(np.int32),
            "index": matrix.indices.astype(np.int32),
            "value": matrix.data,
        }


@dataclass
class _InChild:
    """Stands for a HiGHS instance when the MIP runs in the child process (`HighsProcess`):
    the options of its solves; the model and the cuts go with each job."""

    options: dict[str, Any]
