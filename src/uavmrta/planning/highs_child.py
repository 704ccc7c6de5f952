"""The HiGHS child process of the MILP's arc model: its entry, `run_child`, and its solves.

The parent side, which spawns this process, sends it jobs and kills it at the deadline or on
stop, is `uavmrta.planning.solvers.milp.highs.HighsProcess`; the messages go as tuples on a pipe:
``("solve", job)`` to the child; ``("incumbent", values, objective, bound, nodes)``, ``("bound",
bound, nodes)``, then ``("done", status, info, values)`` or ``("error", traceback)`` back.

Why this module sits outside ``uavmrta.planning.solvers``: a spawned child imports the module
of its entry function, and with it every package above it. So that the child starts fast (some
0.2 s: Python, numpy, highspy), this module imports nothing else at its top; under
``uavmrta.planning.solvers``, whose package imports every solver and numba, the child took 0.7
to 1.4 s to start and answer a first job instead of 0.2 to 0.4 s. The child ignores SIGINT:
Ctrl-C reaches the whole process group, and the parent decides (the first Ctrl-C sets ``stop``,
the parent kills the child). It interrupts HiGHS and exits when its parent is gone. The
deadline is a ``time.perf_counter()`` value, the same clock in both processes
(``CLOCK_MONOTONIC``): the child gives HiGHS the time left until it as ``time_limit``, so HiGHS,
when it does check its limit, ends on its own.
"""

from __future__ import annotations

import os
import signal
import time
import traceback
from typing import Any

import numpy as np

_BOUND_EVERY_S = 0.2
"""Least interval between two dual-bound reports of the child."""


def run_child(conn: Any, parent_pid: int) -> None:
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
