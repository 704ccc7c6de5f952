"""HiGHS for the MILP: its import, silent instances that watch ``stop`` and the deadline, and
the model as a HighsLp (and as the plain arrays of a job for the child process).
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any

import numpy as np

from uavmrta.errors import MissingExtraError
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers.milp.formulation import Formulation
from uavmrta.planning.solvers.milp.rows import _Rows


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


def _highs(highspy: Any, stop: threading.Event | None, threads: int, deadline: float | None) -> Any:
    """Return a silent HiGHS instance that interrupts its solve once ``stop`` is set or the
    ``deadline`` (``time.perf_counter()``) has passed.

    The deadline is checked here as well as given as HiGHS's ``time_limit``: on 50 sites HiGHS
    overran its own limit by up to 0.3 s, its interrupt callbacks come often enough.
    Every instance gets the same ``threads``: HiGHS's thread scheduler is global, and an
    instance asking for another count than the first one's fails to solve.
    """
    with _quiet_stdout():
        h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("threads", threads)
    if stop is not None or deadline is not None:

        def interrupt(event: Any) -> None:
            if (stop is not None and stop.is_set()) or (
                deadline is not None and time.perf_counter() > deadline
            ):
                event.interrupt()

        h.cbSimplexInterrupt += interrupt
        h.cbMipInterrupt += interrupt
    return h


def _hlp(
    highspy: Any, model: Formulation, rows: _Rows, problem: ProblemData
) -> tuple[Any, dict[str, Any]]:
    """Return the HighsLp of the model, and its plain arrays (a child job's, `HighsProcess`:
    reading them back from the HighsLp, as lists, would take 0.1 s on 100 sites)."""
    col_cost = np.zeros(model.num_cols)
    col_lower = np.zeros(model.num_cols)
    col_upper = np.ones(model.num_cols)
    integer = np.ones(model.num_cols, dtype=np.int8)  # 1: integer, 0: continuous
    for cols, lower, upper in model.continuous_columns():
        col_lower[cols] = lower
        col_upper[cols] = upper
        integer[cols] = 0
    if model.z_col is not None:
        # z is at least every task's cheapest round trip: a free bound for the LP
        round_trip = problem.cost[:, 0, problem.task_site] + problem.cost[:, problem.task_site, 0]
        round_trip = np.where(problem.capable, round_trip, np.inf)
        col_lower[model.z_col] = float(round_trip.min(axis=0).max()) if problem.num_tasks else 0.0
        col_upper[model.z_col] = math.inf
        integer[model.z_col] = 0
        col_cost[model.z_col] = 1.0
    else:
        col_cost[model.cost_cols] = model.col_costs
    matrix = rows.csr(model.num_cols).tocsc()
    arrays = {
        "num_col": model.num_cols,
        "num_row": len(rows.lower),
        "col_cost": col_cost,
        "col_lower": col_lower,
        "col_upper": col_upper,
        "row_lower": np.array(rows.lower),
        "row_upper": np.array(rows.upper),
        "a_start": matrix.indptr.astype(np.int32),
        "a_index": matrix.indices.astype(np.int32),
        "a_value": matrix.data,
        "integrality": integer,
    }
    kinds = np.array([highspy.HighsVarType.kContinuous, highspy.HighsVarType.kInteger])
    lp = highspy.HighsLp()
    lp.num_col_ = model.num_cols
    lp.num_row_ = len(rows.lower)
    lp.col_cost_ = col_cost
    lp.col_lower_ = col_lower
    lp.col_upper_ = col_upper
    lp.row_lower_ = arrays["row_lower"]
    lp.row_upper_ = arrays["row_upper"]
    lp.integrality_ = kinds[integer].tolist()
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = arrays["a_start"]
    lp.a_matrix_.index_ = arrays["a_index"]
    lp.a_matrix_.value_ = arrays["a_value"]
    lp.a_matrix_.num_col_ = lp.num_col_
    lp.a_matrix_.num_row_ = lp.num_row_
    return lp, arrays
