"""Solve, then check: the one way the tool turns a problem into a plan it may write.

A solver's plan reaches the user only after the independent checker passed it. A plan over a
budget is reported as "no feasible plan found" with the budget it exceeds and by how much; any
other violation would be a solver bug and is raised as such, never written.
"""

from __future__ import annotations

import dataclasses
import functools
import threading
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from uavmrta.costs import SiteCosts
from uavmrta.costs.flight import CostModel
from uavmrta.errors import InfeasibleError
from uavmrta.mission.model import Mission
from uavmrta.mission.wind import Wind
from uavmrta.planning.checker import CheckReport, check_plan
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.planning.mission_problem import problem_from_mission
from uavmrta.planning.problem import Objective, ProblemData
from uavmrta.planning.solvers import DEFAULT_SOLVER, SOLVERS, Progress, SolveResult
from uavmrta.planning.solvers.milp.ng_pricing import compile_ng_kernels

_COMPILED_SOLVERS = frozenset({"ga-paper", "ga-lns", "milp"})
"""Solvers running numba kernels (the MILP starts from ga-lns)."""

MIN_SOLVER_SLICE_S = 0.1
"""The least time a solver is given when the start-up already used the whole time limit: every
solver has a plan by then on the sizes the schema allows (ga-lns its GA's first generation), and
the command ends that much past its limit rather than with nothing."""


def solver_seconds(time_limit: float, spent_s: float, reserve_s: float) -> float:
    """Return the solver's share of a whole-command ``time_limit``: what is left after the
    ``spent_s`` already used (start-up, costs, kernel loading) and the ``reserve_s`` kept for
    what follows the solver (checking, predicting, writing), and never less than
    `MIN_SOLVER_SLICE_S`."""
    return max(MIN_SOLVER_SLICE_S, time_limit - spent_s - reserve_s)


@functools.cache
def compile_kernels() -> None:
    """Compile the GA's and the search's numba kernels, or load them from numba's cache, once
    per process and before any solver's clock starts.

    A cold compile (the first run after installing) takes about 20 s on the project machine; a
    ``--time-limit`` is the search's time and should not count it. Loading from the cache takes
    a fraction of a second.
    """
    from uavmrta.planning.solvers.lns import solve_ga_lns

    xy = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 1.0], [1.0, 2.0], [0.0, 1.0]])
    distance = np.linalg.norm(xy[:, None] - xy[None, :], axis=2)
    tiny = ProblemData.build(  # enough sites that 2-opt and or-opt run, two robots to choose
        name="warm-up",
        objective="minsum",
        cost=np.stack([distance, 1.5 * distance]),
        carries=np.array([[True, True], [True, False]]),
        task_site=np.array([1, 1, 2, 3, 4]),
        task_measurement=np.array([0, 1, 0, 1, 0]),
        budget=np.array([np.inf, np.inf]),
        site_ids=("depot", "s1", "s2", "s3", "s4"),
        robot_ids=("r0", "r1"),
        measurement_ids=("m0", "m1"),
    )
    options = {"population": 4, "generations": 2, "iterations": 20}
    solve_ga_lns(tiny, rng=np.random.default_rng(0), options=options)


class _CompileClock:
    """When numba compiled kernels in this process: top-level compilations, as (start, end)
    `time.monotonic` readings (a kernel compiled while another compiles counts once).

    A first run after installing compiles for tens of seconds; that wait is the install's,
    not the user's search time, so a whole-command ``--time-limit`` does not count it
    (`_solver_budget`). A kernel loaded from numba's cache is no compilation, so the list stays
    short: one entry per kernel compiled, a few dozen at most.
    """

    def __init__(self) -> None:
        self.spans: list[tuple[float, float]] = []
        self._depth = 0
        self._since = 0.0

    def on_start(self) -> None:
        if self._depth == 0:
            self._since = time.monotonic()
        self._depth += 1

    def on_end(self) -> None:
        self._depth = max(self._depth - 1, 0)
        if self._depth == 0:
            self.spans.append((self._since, time.monotonic()))

    def seconds_since(self, started: float) -> float:
        """Return the seconds spent compiling since ``started``."""
        return sum(max(0.0, end - max(start, started)) for start, end in self.spans)


COMPILE_CLOCK = _CompileClock()


def _register_compile_clock() -> None:
    from numba.core import event

    class Listener(event.Listener):
        def on_start(self, _: event.Event) -> None:
            COMPILE_CLOCK.on_start()

        def on_end(self, _: event.Event) -> None:
            COMPILE_CLOCK.on_end()

    event.register("numba:compile", Listener())


_register_compile_clock()


def _solver_budget(
    time_limit: float | None, started: float | None, reserve_s: float
) -> tuple[float | None, dict[str, float]]:
    """Return the solver's time limit, and the split to record in its stats (`solve`)."""
    if time_limit is None:
        return None, {}
    if started is None:
        return time_limit, {"time_limit_s": time_limit, "solver_time_s": time_limit}
    compiling = COMPILE_CLOCK.seconds_since(started)
    spent = time.monotonic() - started - compiling
    granted = solver_seconds(time_limit, spent, reserve_s)
    return granted, {
        "time_limit_s": time_limit,
        "solver_time_s": round(granted, 4),
        "startup_s": round(spent, 4),
        "reserve_s": reserve_s,
        **({"compile_s": round(compiling, 4)} if compiling > 0 else {}),
    }


def solve(
    problem: ProblemData,
    *,
    solver: str = DEFAULT_SOLVER,
    seed: int | None = 0,
    time_limit: float | None = None,
    options: Mapping[str, Any] | None = None,
    progress: Progress | None = None,
    stop: threading.Event | None = None,
    started: float | None = None,
    reserve_s: float = 0.0,
) -> tuple[SolveResult, CheckReport]:
    """Return a checked plan of ``problem`` and its check report; same seed, same plan.

    ``time_limit`` is the solver's own unless ``started`` is given: then it counts from that
    `time.monotonic` reading (the command's start), and the solver gets what is left once the
    kernels are loaded, less ``reserve_s`` for the work after it (`solver_seconds`). The
    result's stats record the split: ``time_limit_s`` given, ``solver_time_s`` granted, and
    with ``started`` also ``startup_s`` spent before the solver and ``reserve_s``.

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
    if solver in _COMPILED_SOLVERS:
        compile_kernels()
    if solver == "milp":
        compile_ng_kernels()  # the route LP's pricing (beyond 30 sites)
    granted, budget = _solver_budget(time_limit, started, reserve_s)
    rng = np.random.default_rng(seed)
    result = SOLVERS[solver](
        problem, rng=rng, time_limit=granted, progress=progress, options=options, stop=stop
    )
    if budget:
        result = dataclasses.replace(result, stats={**result.stats, **budget})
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


def plan_problem(
    problem: ProblemData,
    *,
    solver: str = DEFAULT_SOLVER,
    seed: int | None = 0,
    time_limit: float | None = None,
    progress: Progress | None = None,
    stop: threading.Event | None = None,
    mission: Mission | None = None,
    costs: SiteCosts | None = None,
    instance: str | None = None,
    wind: Wind | None = None,
    started: float | None = None,
    reserve_s: float = 0.0,
    **params: Any,
) -> MissionPlan:
    """Return the checked plan of a problem (`solve`) as a `MissionPlan`.

    ``started`` and ``reserve_s`` make ``time_limit`` the whole command's (`solve`).

    ``mission`` and ``costs`` (its Dijkstra paths) make it a mission plan the simulator can
    fly; ``instance`` names the precomputed-cost file of an instance plan; ``wind`` the wind
    ``problem`` was priced in, which the plan records.
    """
    result, report = solve(
        problem,
        solver=solver,
        seed=seed,
        time_limit=time_limit,
        options=params,
        progress=progress,
        stop=stop,
        started=started,
        reserve_s=reserve_s,
    )
    return MissionPlan.from_solution(
        problem,
        result,
        report,
        seed=seed,
        mission=mission,
        costs=costs,
        instance=instance,
        wind=wind,
    )


def plan_mission(
    mission: Mission,
    *,
    objective: Objective | None = None,
    solver: str = DEFAULT_SOLVER,
    seed: int | None = 0,
    time_limit: float | None = None,
    progress: Progress | None = None,
    stop: threading.Event | None = None,
    cost_model: CostModel = "transit",
    **params: Any,
) -> MissionPlan:
    """Return a checked plan of a mission: Dijkstra costs per robot, the solver, the checker.

    ``cost_model`` "flight" prices take-off, landing and each inspection stop too
    (`uavmrta.costs.flight`); "transit", the default here, is the paper's model (the public
    `uavmrta.plan` and the CLI default to "flight").

    ``objective`` overrides the mission's; ``params`` are the solver's settings (for the GAs
    ``population`` and ``generations``, for ga-lns also its `LNSParams`, for the MILP its
    `MILPParams`), and a solver refuses one it does not know (`ValueError`). `InfeasibleError`
    when no plan within every budget is found; `MissionError` when the mission is impossible
    (a site no robot reaches, a task no robot can do).
    """
    problem, costs = problem_from_mission(mission, objective=objective, cost_model=cost_model)
    return plan_problem(
        problem,
        solver=solver,
        seed=seed,
        time_limit=time_limit,
        progress=progress,
        stop=stop,
        mission=mission,
        costs=costs,
        wind=mission.wind,
        **params,
    )
