"""One HiGHS MIP solve in a child process that the parent kills at its deadline or on stop.

Why a process: HiGHS 1.16's MIP root (presolve, the root LP and its cut loop, the first
heuristics) calls neither the interrupt callbacks (``cbMipInterrupt``, ``cbSimplexInterrupt``) nor
checks its own ``time_limit`` for long stretches. On the MILP's arc model of 50 and 100 sites
(some 116 000 columns) one ``run()`` overran a 5 s limit by 11% and a 10 s one by 69%, presolve
and symmetry detection off or a root basis given. ``cancelSolve`` from another thread does not
stop it either, and a thread cannot be abandoned (HiGHS's thread scheduler is process-global).
A process can be killed: the child streams every improving incumbent (and the dual bound, at
most every `_BOUND_EVERY_S`) to the parent as HiGHS finds it; the parent waits on the pipe,
and at the deadline or once ``stop`` is set it kills the child and keeps the last incumbent
and bound, as HiGHS itself would have returned at a time limit or an interrupt.

The child is **spawned**, not forked: a fork would copy the parent's HiGHS scheduler threads
dead into it. So that it starts fast (some 0.2 s: Python, numpy, highspy), this module imports
nothing else at its top (it sits outside ``uavmrta.planning.solvers``, whose package imports
every solver and numba, a second more), and the child does not re-run the parent's main script
(what spawn does to find functions defined there: the CLI's or a benchmark's imports, another
second). One child serves every solve of a `HighsProcess` (the GSEC rounds) until one is killed;
the next solve then spawns another. The child ignores SIGINT: Ctrl-C reaches the whole process
group, and the parent decides (the first Ctrl-C sets ``stop``, the parent kills the child). It
interrupts HiGHS and exits when its parent is gone. The deadline is a ``time.perf_counter()``
value, the same clock in both processes (``CLOCK_MONOTONIC``): the child gives HiGHS the time
left until it as ``time_limit``, so HiGHS, when it does check its limit, ends on its own.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavmrta.errors import SolverError

_BOUND_EVERY_S = 0.2
"""Least interval between two dual-bound reports of the child."""
_POLL_S = 0.01
"""The parent's wait on the pipe between two checks of ``stop`` and the deadline."""


_MAIN_SPEC_LOCK = threading.Lock()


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
            target=_child_main, args=(child, os.getpid()), name="highs", daemon=True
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
    named ``__main__``, so present it so while the child starts (this module's target does not
    live in the main script)."""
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


def _child_main(conn: Any, parent_pid: int) -> None:
    """The child: solve the jobs the parent sends until the pipe closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    devnull = os.open(os.devnull, os.O_WRONLY)  # HiGHS prints its banner on C-level stdout
    os.dup2(devnull, 1)
    os.close(devnull)
    import highspy

    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return
        try:
            _solve_in_child(highspy, conn, message[1], parent_pid)
        except (BrokenPipeError, EOFError, OSError):
            return
        except Exception:
            conn.send(("error", traceback.format_exc()))


def _solve_in_child(highspy: Any, conn: Any, job: dict[str, Any], parent_pid: int) -> None:
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    for name, value in job["options"].items():
        h.setOptionValue(name, value)
    status = h.passModel(
        job["num_col"],
        job["num_row"],
        len(job["a_index"]),
        0,  # no Hessian
        int(highspy.MatrixFormat.kColwise),
        int(highspy.HessianFormat.kTriangular),
        int(highspy.ObjSense.kMinimize),
        0.0,
        job["col_cost"],
        job["col_lower"],
        job["col_upper"],
        job["row_lower"],
        job["row_upper"],
        job["a_start"][: job["num_col"]],
        job["a_index"],
        job["a_value"],
        np.zeros(0, np.int32),
        np.zeros(0, np.int32),
        np.zeros(0),
        job["integrality"].astype(np.int32),
    )
    if status == highspy.HighsStatus.kError:
        raise ValueError(f"HiGHS refused the model: {status}")
    cuts = job.get("cuts")
    if cuts is not None and len(cuts["lower"]):
        h.addRows(
            len(cuts["lower"]),
            cuts["lower"],
            cuts["upper"],
            len(cuts["index"]),
            cuts["start"],
            cuts["index"],
            cuts["value"],
        )
    if job.get("start") is not None:
        solution = highspy.HighsSolution()
        solution.col_value = np.asarray(job["start"], dtype=np.float64).tolist()
        solution.value_valid = True
        h.setSolution(solution)
    last_bound = [0.0]

    def improving(event: Any) -> None:
        out = event.data_out
        value = np.array(out.mip_solution, dtype=np.float64)
        conn.send(
            (
                "incumbent",
                value,
                float(out.objective_function_value),
                float(out.mip_dual_bound),
                int(out.mip_node_count),
            )
        )

    def interrupt(event: Any) -> None:
        if os.getppid() != parent_pid:  # the parent is gone: stop, and exit after the run
            event.interrupt()
            return
        now = time.perf_counter()
        if event.data_out is not None and now - last_bound[0] >= _BOUND_EVERY_S:
            last_bound[0] = now
            out = event.data_out
            conn.send(("bound", float(out.mip_dual_bound), int(out.mip_node_count)))

    h.cbMipImprovingSolution += improving
    h.cbMipInterrupt += interrupt
    if job.get("deadline") is not None:
        h.setOptionValue("time_limit", max(job["deadline"] - time.perf_counter(), 1e-3))
    h.run()
    if os.getppid() != parent_pid:
        raise EOFError
    info = h.getInfo()
    found = info.primal_solution_status == 2  # kSolutionStatusFeasible
    value = np.array(h.getSolution().col_value) if found else None
    conn.send(
        (
            "done",
            h.getModelStatus().name,
            {
                "mip_node_count": int(info.mip_node_count),
                "mip_dual_bound": float(info.mip_dual_bound),
                "primal_solution_status": int(info.primal_solution_status),
                "objective_function_value": float(info.objective_function_value),
            },
            value,
        )
    )
