"""HiGHS for the MILP: its import, silent instances that watch ``stop`` and the deadline, the
model as a HighsLp (and as the plain arrays of a job), and `HighsProcess`, the child process that
runs the arc model's MIP and is killed at its deadline or on stop.

Why a process: HiGHS 1.16's MIP root (presolve, the root LP and its cut loop, the first
heuristics) calls neither the interrupt callbacks (``cbMipInterrupt``, ``cbSimplexInterrupt``) nor
checks its own ``time_limit`` for long stretches. On the MILP's arc model of 50 and 100 sites
(some 116 000 columns) one ``run()`` overran a 5 s limit by 11% and a 10 s one by 69%, presolve
and symmetry detection off or a root basis given. ``cancelSolve`` from another thread does not
stop it either, and a thread cannot be abandoned (HiGHS's thread scheduler is process-global).
A process can be killed: the child streams every improving incumbent (and the dual bound, at
most every ``_BOUND_EVERY_S``) to the parent as HiGHS finds it; the parent waits on the pipe,
and at the deadline or once ``stop`` is set it kills the child and keeps the last incumbent
and bound, as HiGHS itself would have returned at a time limit or an interrupt.

The child is **spawned**, not forked: a fork would copy the parent's HiGHS scheduler threads
dead into it. So that it starts fast (some 0.2 s: Python, numpy, highspy), its entry
(`uavmrta.planning.highs_child.run_child`) sits outside ``uavmrta.planning.solvers``, whose
package imports every solver and numba, a second more, and the child does not re-run the
parent's main script (what spawn does to find functions defined there: the CLI's or a
benchmark's imports, another second). One child serves every solve of a `HighsProcess` (the
GSEC rounds) until one is killed; the next solve then spawns another.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavmrta.errors import MissingExtraError, SolverError
from uavmrta.planning.highs_child import run_child
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers.milp.formulation import Formulation
from uavmrta.planning.solvers.milp.rows import _Rows

_POLL_S = 0.01
"""The parent's wait on the pipe between two checks of ``stop`` and the deadline."""


_MAIN_SPEC_LOCK = threading.Lock()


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


class HighsProcessError(SolverError):
    """The child process died (a crash, or the system killed it: out of memory) or failed."""


@dataclass
class HighsResult:
    """What one solve in the child gave: HiGHS's own result, or the last one streamed."""

    status: str
    """HiGHS's model status by name (``"kOptimal"``, ...); ``"kTimeLimit"`` when the parent killed
    the child at the deadline, ``"kInterrupt"`` when it killed it on ``stop``."""
    mip_node_count: int
    mip_dual_bound: float
    primal_solution_status: int
    """2 (HiGHS's kSolutionStatusFeasible) when ``col_value`` holds a solution, else 0."""
    objective_function_value: float
    col_value: NDArray[np.float64] | None
    killed: bool = False


class HighsProcess:
    """A child process that runs HiGHS MIP solves, killed at a deadline or on ``stop``.

    Use as a context manager (or call `close`): the child never outlives it.
    """

    def __init__(self) -> None:
        self._process: Any = None
        self._conn: Any = None
        self._sender: _Sender | None = None

    def __enter__(self) -> HighsProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        """Spawn the child, unless it runs already (to have its start-up behind a solve)."""
        if self._process is not None:
            return
        context = multiprocessing.get_context("spawn")
        parent, child = context.Pipe()
        process = context.Process(
            target=run_child, args=(child, os.getpid()), name="highs", daemon=True
        )
        with _main_not_rerun():
            process.start()
        child.close()
        self._process, self._conn = process, parent

    def close(self) -> None:
        """Kill the child (if any) and reap it."""
        process, conn, sender = self._process, self._conn, self._sender
        self._process = self._conn = self._sender = None
        if process is not None:
            if process.is_alive():
                process.kill()
            process.join()
            process.close()
        if sender is not None:  # its send fails once the child is dead
            sender.join(5.0)
        if conn is not None:
            conn.close()

    def solve(
        self,
        job: dict[str, Any],
        deadline: float | None = None,
        stop: threading.Event | None = None,
    ) -> HighsResult:
        """Run one MIP in the child and return its result.

        ``job``, plain data: a minimisation MIP (``num_col``, ``num_row``, ``col_cost``,
        ``col_lower``, ``col_upper``, ``row_lower``, ``row_upper``, the column-wise matrix
        ``a_start`` (``num_col + 1`` entries), ``a_index``, ``a_value``, and ``integrality``, 1
        for an integer column and 0 for a continuous one), ``cuts`` (rows added to it: ``lower``,
        ``upper`` and CSR ``start``, ``index``, ``value``, or None), ``options`` (HiGHS option
        values) and ``start`` (column values for ``setSolution``, or None). At ``deadline``
        (``time.perf_counter()``) or once ``stop`` is set, the child is killed and the result is
        the last incumbent and bound it streamed. Raise `HighsProcessError` when the child dies
        on its own or fails.
        """
        best = HighsResult("kNotset", 0, -np.inf, 0, np.inf, None)
        try:
            if stop is not None and stop.is_set():  # no child spawned for nothing
                best.status = "kInterrupt"
                return best
            if deadline is not None and time.perf_counter() >= deadline:
                best.status = "kTimeLimit"
                return best
            self.start()
            conn = self._conn
            # sent from a thread: a child that does not read (stuck, stopped) would otherwise
            # block the parent in send() past the deadline, the pipe's buffer full of the model
            sender = self._sender = _Sender(conn, ("solve", {**job, "deadline": deadline}))
            while True:
                if sender.failed:  # BrokenPipeError or the like: the child is gone
                    raise self._died()
                stopped = stop is not None and stop.is_set()
                if stopped or (deadline is not None and time.perf_counter() >= deadline):
                    # what the child sent before the kill (its last incumbent, or its end)
                    # counts: read what is waiting first
                    while conn.poll(0):
                        done = self._take(conn, best)
                        if done is not None:
                            return done
                    self.close()
                    best.status = "kInterrupt" if stopped else "kTimeLimit"
                    best.killed = True
                    return best
                wait = _POLL_S
                if deadline is not None:
                    wait = max(0.0, min(wait, deadline - time.perf_counter()))
                if not conn.poll(wait):
                    if not self._process.is_alive():
                        raise self._died()
                    continue
                done = self._take(conn, best)
                if done is not None:
                    return done
        except BaseException:
            # KeyboardInterrupt (a second Ctrl-C) included: no child outlives the solve
            self.close()
            raise

    def _take(self, conn: Any, best: HighsResult) -> HighsResult | None:
        """Read one message of the child: fold an incumbent or a bound into ``best``; return
        the final result when the child is done."""
        try:
            kind, *payload = conn.recv()
        except (EOFError, OSError):  # ConnectionResetError included
            raise self._died() from None
        if kind == "incumbent":
            value, objective, bound, nodes = payload
            best.col_value, best.objective_function_value = value, objective
            best.primal_solution_status = 2
            best.mip_dual_bound, best.mip_node_count = bound, nodes
        elif kind == "bound":
            best.mip_dual_bound, best.mip_node_count = payload
        elif kind == "done":
            status, info, value = payload
            return HighsResult(status, **info, col_value=value)
        else:  # "error"
            self.close()
            raise HighsProcessError(f"HiGHS failed in its child process:\n{payload[0]}")
        return None

    def _died(self) -> HighsProcessError:
        if self._process is None:
            return HighsProcessError("HiGHS's child process ended during a solve")
        process = self._process
        process.join(1.0)
        code = process.exitcode
        self.close()
        if code is None:
            how = "it closed its pipe"
        elif code < 0:
            how = f"killed by signal {-code}" + (
                ", perhaps for want of memory" if code == -9 else ""
            )
        else:
            how = f"exit code {code}"

        return HighsProcessError(f"HiGHS's child process ended during a solve ({how})")


class _Sender(threading.Thread):
    """Sends one message on a connection, in the background; ``failed`` once that failed."""

    def __init__(self, conn: Any, message: object) -> None:
        super().__init__(name="highs-job", daemon=True)
        self.conn, self.message, self.failed = conn, message, False
        self.start()

    def run(self) -> None:
        try:
            self.conn.send(self.message)
        except OSError:  # BrokenPipeError included: the child is gone
            self.failed = True
        finally:
            self.message = None


@contextlib.contextmanager
def _main_not_rerun() -> Iterator[None]:
    """Have a spawned child skip re-running the parent's main script: spawn skips a main module
    named ``__main__``, so present it so while the child starts (the child's target, `run_child`,
    does not live in the main script)."""
    main = sys.modules.get("__main__")
    if main is None:
        yield
        return
    with _MAIN_SPEC_LOCK:  # two solves in threads must not restore each other's stand-in
        missing = object()
        saved = main.__dict__.get("__spec__", missing)
        main.__spec__ = SimpleNamespace(name="__main__")  # type: ignore[assignment]
        try:
            yield
        finally:
            if saved is missing:
                del main.__spec__
            else:
                main.__spec__ = saved
