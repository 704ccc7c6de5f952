"""The rows and columns both formulations share, and the symmetry between identical robots.

`_Rows` accumulates the sparse rows of either model (and the cuts added later); the assignment
columns ``y[t, k]`` and ``z`` and the each-task-once rows are numbered and added here for both
(`_assignment_columns`, `_each_task_once`). Identical robots (same costs, sensors and budget,
`_identical_groups`) get symmetry-breaking rows in both models, and a plan must be permuted to
meet them before HiGHS takes it as a start (`_canonical`). Both models allow a budget the same
slight excess (`_BUDGET_TOLERANCE`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix

from uavmrta.planning.plan import Plan, tour_cost
from uavmrta.planning.problem import ProblemData

_BUDGET_TOLERANCE = 1e-9
"""Relative excess over a budget the model allows (route columns kept, starts accepted): a
start plan within the checker's looser tolerance but beyond this one is not given to HiGHS,
which could not take it (no column, or a budget row it breaks)."""


class _Rows:
    """Accumulates sparse rows as (row, column, value) triplets with their bounds (plain lists:
    the arc model of 50 sites has some 20 000 rows, and numpy per row costs a quarter second)."""

    def __init__(self) -> None:
        self.r: list[int] = []
        self.c: list[int] = []
        self.v: list[float] = []
        self.lower: list[float] = []
        self.upper: list[float] = []

    def add(self, cols: Any, vals: Any, lower: float, upper: float) -> None:
        cols = [int(c) for c in cols]
        if isinstance(vals, (int, float)):
            vals = [float(vals)] * len(cols)
        self.r.extend([len(self.lower)] * len(cols))
        self.c.extend(cols)
        self.v.extend(float(v) for v in vals)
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
        self.r.extend((rows + len(self.lower)).tolist())
        self.c.extend(cols.tolist())
        self.v.extend(vals.tolist())
        self.lower.extend([lower] * count)
        self.upper.extend([upper] * count)

    def extend(self, other: _Rows) -> None:
        """Append the rows of ``other``."""
        self.r.extend(r + len(self.lower) for r in other.r)
        self.c.extend(other.c)
        self.v.extend(other.v)
        self.lower.extend(other.lower)
        self.upper.extend(other.upper)

    def csr(self, num_cols: int) -> Any:
        """Return the rows as a CSR matrix (for ``Highs.addRows``)."""
        return coo_matrix(
            (
                np.array(self.v, dtype=np.float64),
                (np.array(self.r, dtype=np.int64), np.array(self.c, dtype=np.int64)),
            ),
            shape=(len(self.lower), num_cols),
        ).tocsr()


def _identical_groups(problem: ProblemData) -> list[list[int]]:
    """Return the groups (two or more) of robots with the same costs, sensors and budget."""
    groups: list[list[int]] = []
    for k in range(problem.num_robots):
        for group in groups:
            first = group[0]
            if (
                problem.budget[first] == problem.budget[k]
                and np.array_equal(problem.carries[first], problem.carries[k])
                and np.array_equal(problem.cost[first], problem.cost[k])
            ):
                group.append(k)
                break
        else:
            groups.append([k])
    return [g for g in groups if len(g) > 1]


def _assignment_columns(
    problem: ProblemData, col: int
) -> tuple[dict[tuple[int, int], int], int | None, int]:
    """Number the columns both formulations share from ``col`` on: y[t, k] for every task and
    capable robot, then z (the longest route) under MinMax; return them and the next column."""
    assign_col: dict[tuple[int, int], int] = {}
    for t in range(problem.num_tasks):
        for robot in np.flatnonzero(problem.capable[:, t]):
            assign_col[(t, int(robot))] = col
            col += 1
    z_col = None
    if problem.objective == "minmax":
        z_col = col
        col += 1
    return assign_col, z_col, col


def _each_task_once(
    problem: ProblemData, assign_col: dict[tuple[int, int], int], rows: _Rows
) -> None:
    """Add the rows sum_k y[t, k] = 1: each task done exactly once, by a capable robot."""
    for t in range(problem.num_tasks):
        task_cols = [assign_col[(t, int(k))] for k in np.flatnonzero(problem.capable[:, t])]
        rows.add(task_cols, 1.0, 1.0, 1.0)


def _canonical(
    problem: ProblemData, plan: Plan, cost: Callable[[int, Sequence[int]], float] | None = None
) -> Plan:
    """Return the plan with the routes of identical robots permuted as the symmetry breaking
    rows want them (longer first, by ``cost(k, route)``: the cost the model gives the route,
    by default its tour cost): otherwise HiGHS would reject it as a start."""
    if cost is None:
        cost = lambda k, route: tour_cost(problem.cost[k], route)  # noqa: E731
    routes = list(plan.routes)
    robot_of = list(range(problem.num_robots))
    for group in _identical_groups(problem):
        order = sorted(group, key=lambda k: (-cost(k, routes[k]), not routes[k], k))
        for new, old in zip(group, order, strict=True):
            robot_of[old] = new
        moved = [routes[old] for old in order]
        for new, route in zip(group, moved, strict=True):
            routes[new] = route
    return Plan.of(routes, [robot_of[k] for k in plan.assignment])
