"""The `Formulation` protocol: what the solve asks of a model, so that it never asks which one.

Two formulations implement it, the arc model (`arc._ArcModel`, built by `arc._arc_layout`) and
the route columns (`route_columns._RouteModel`, built by `route_columns._route_layout`). The
solve loop (`solve`), the HiGHS rounds (`rounds._Solver`), the HighsLp (`highs._hlp`) and the
warm start (`warm_start`) see a model only through these members: its columns and costs, the
HiGHS options of its MIP, how a plan becomes a start, what a solution gives (a plan, and the cuts
it violates), and whether the LP relaxation has cuts to separate at the root.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from uavmrta.planning.plan import Plan
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers.milp.rows import _Rows


class Formulation(Protocol):
    """A model of the problem as HiGHS columns (its rows come with it from its layout)."""

    num_cols: int
    z_col: int | None
    """Column of z, the longest route (MinMax only)."""
    col_costs: NDArray[np.float64]
    """The cost of each of `cost_cols` (the MinSum objective, and the MinMax tie-break's)."""

    @property
    def cost_cols(self) -> NDArray[np.int64]:
        """Columns that carry a cost, in ``col_costs`` order."""
        ...

    @property
    def highs_options(self) -> dict[str, Any]:
        """HiGHS options of the model's MIP solves, besides those every solve sets."""
        ...

    @property
    def separates_lp(self) -> bool:
        """Whether the LP relaxation has cuts to separate (`separate`) before the MIP."""
        ...

    def continuous_columns(self) -> list[tuple[NDArray[np.int64], float, float]]:
        """Return (columns, lower, upper) of the continuous columns other than z; every other
        column is binary."""
        ...

    def encode(self, problem: ProblemData, plan: Plan) -> NDArray[np.float64] | None:
        """Return the column values of ``plan`` (for HiGHS's ``setSolution``), or None when the
        model has no room for it."""
        ...

    def route_cost(self, problem: ProblemData, k: int, route: Sequence[int]) -> float:
        """Return the cost the model's symmetry rows see for robot k's route: the route's own
        for the arc model, the cheapest tour of its sites (its column's cost) for route columns."""
        ...

    def plan_and_cuts(
        self, problem: ProblemData, value: NDArray[np.float64]
    ) -> tuple[Plan | None, _Rows]:
        """Return the plan a MIP solution gives (None when it gives none the model could start
        from) and the rows it violates: none when the solution is a plan, else the cuts to add
        before the next round."""
        ...

    def separate(self, value: NDArray[np.float64]) -> _Rows:
        """Return the cuts an LP solution violates (only asked when `separates_lp`)."""
        ...
