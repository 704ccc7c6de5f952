"""Peer solvers behind uavmrta's solver interface: OR-Tools routing and PyVRP (extra ``peers``).

Both packages are optional (``pip install 'uavmrta[peers]'``) and imported only when their solver
is called; without them the solver raises `MissingExtraError` naming the extra.

Both model the problem the same way: **each task becomes a node** (a client) at its site, at zero
distance from the other tasks of that site, so that a robot can be forbidden one task of a site
and allowed another. A robot's route is read back as the sites of its nodes in order of first
visit, each site listed once. Costs are scaled to integers (``ceil(c * scale)``, budgets
``floor(B * scale)``, so an integer route within its budget is within it in reals).

- ``--solver ortools`` (both objectives): a routing model with one vehicle per robot, a cost
  evaluator per vehicle (its matrix c(., ., k)), parallel cheapest insertion for the first plan
  (path cheapest arc often finds none under budgets), the sensors as the allowed values of each node's
  vehicle variable (OR-Tools 9.15's ``SetAllowedVehiclesForIndex`` rejects Python lists, so the
  variable is restricted directly), a budget dimension with one capacity per vehicle, and MinMax
  as a global span cost on that dimension (span coefficient 100 over the summed arc costs, which
  break ties). Guided local search until the time limit.
- ``--solver pyvrp`` (**MinSum only**): one vehicle type per robot, each with its own distance
  matrix (profile). What PyVRP cannot express, and how this adapter works around it:

  - *sensors*: PyVRP has no allowed-vehicles feature. A node a robot may not serve is made
    unreachable for it by a prohibitive distance on every edge into it, above the robot's
    distance limit (its budget, or a limit just below that distance), so a route serving it is
    infeasible and PyVRP's penalties steer the search away; it is not a hard constraint inside the
    search, and a plan where it remains is reported as no feasible plan;
  - *MinMax*: PyVRP minimises the sum of route costs only; there is no makespan objective (nor in
    VROOM), so MinMax problems are refused;
  - *budgets* map to ``max_distance`` exactly (a hard limit in the final plan, a penalty during
    the search).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavmrta.errors import InfeasibleError, MissingExtraError
from uavmrta.planning.plan import Plan
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers.base import Progress, SolveResult

DEFAULT_SECONDS = 10.0
"""Time given to a peer without ``time_limit``: both search until stopped."""

_LEG_SCALE = 10**6
"""The longest finite leg of a problem, once scaled to integers."""

_SPAN_COEFFICIENT = 100

_WRAP_UP_S = 0.01
"""Time kept back from a peer's search for reading its routes back into a plan."""


def _missing(package: str, exc: ImportError) -> MissingExtraError:
    return MissingExtraError(
        f"--solver {package} needs the optional {package} package: pip install 'uavmrta[peers]'"
        f" ({exc})"
    )


def _prohibitive(problem: ProblemData) -> int:
    """Return the integer cost of a forbidden leg: above any route of real legs.

    Not larger: PyVRP's penalties struggle with data of very different scales.
    """
    return 10 * (problem.num_tasks + 2) * _LEG_SCALE


def _node_matrices(problem: ProblemData) -> tuple[list[NDArray[np.int64]], float]:
    """Return each robot's integer cost between nodes (0 the depot, t + 1 task t), and the scale.

    Legs a robot cannot fly, and legs into a task it may not do, cost `_prohibitive`.
    """
    finite = problem.cost[np.isfinite(problem.cost)]
    largest = float(finite.max()) if finite.size else 1.0
    scale = _LEG_SCALE / max(largest, 1e-9)
    prohibitive = _prohibitive(problem)
    site_of_node = np.concatenate([[0], problem.task_site])
    matrices = []
    for k in range(problem.num_robots):
        c = problem.cost[k][np.ix_(site_of_node, site_of_node)] * scale
        same_site = site_of_node[:, None] == site_of_node[None, :]
        c = np.where(same_site, 0.0, c)
        m = np.where(np.isfinite(c), np.ceil(c - 1e-9), prohibitive).astype(np.int64)
        forbidden = np.concatenate([[False], ~problem.capable[k]])
        m[:, forbidden] = prohibitive
        np.fill_diagonal(m, 0)
        matrices.append(m)
    return matrices, scale


def _capacity(problem: ProblemData, k: int, scale: float) -> int:
    """Return robot k's integer budget; an unbudgeted robot gets one below a forbidden leg."""
    if np.isfinite(problem.budget[k]):
        return math.floor(problem.budget[k] * scale * (1 + 1e-12))
    return _prohibitive(problem) - 1


def _plan_of(problem: ProblemData, node_routes: list[list[int]]) -> Plan:
    """Return the plan of per-robot node sequences (nodes t + 1), each site listed once."""
    routes: list[list[int]] = []
    assignment = [-1] * problem.num_tasks
    for k, nodes in enumerate(node_routes):
        route: list[int] = []
        for node in nodes:
            t = node - 1
            assignment[t] = k
            site = int(problem.task_site[t])
            if site not in route:
                route.append(site)
        routes.append(route)
    return Plan.of(routes, assignment)


def solve_ortools(
    problem: ProblemData,
    *,
    rng: np.random.Generator,
    time_limit: float | None = None,
    progress: Progress | None = None,
    options: Mapping[str, Any] | None = None,
    stop: threading.Event | None = None,
) -> SolveResult:
    """Return OR-Tools routing's best plan after guided local search until the time limit."""
    try:
        from ortools.constraint_solver import pywrapcp, routing_enums_pb2
    except ImportError as exc:
        raise _missing("ortools", exc) from exc
    if options:
        raise ValueError(f"the ortools solver takes no option {', '.join(sorted(options))}")
    del rng  # OR-Tools' search is deterministic given its time limit
    started = time.perf_counter()
    seconds = DEFAULT_SECONDS if time_limit is None else time_limit
    matrices, scale = _node_matrices(problem)
    num_nodes, robots = problem.num_tasks + 1, problem.num_robots
    manager = pywrapcp.RoutingIndexManager(num_nodes, robots, 0)
    routing = pywrapcp.RoutingModel(manager)
    callbacks = []
    for k in range(robots):
        callback = routing.RegisterTransitMatrix(matrices[k].tolist())
        callbacks.append(callback)
        routing.SetArcCostEvaluatorOfVehicle(callback, k)
    routing.AddDimensionWithVehicleTransitAndCapacity(
        callbacks, 0, [_capacity(problem, k, scale) for k in range(robots)], True, "cost"
    )
    if problem.objective == "minmax":
        routing.GetDimensionOrDie("cost").SetGlobalSpanCostCoefficient(_SPAN_COEFFICIENT)
    for t in range(problem.num_tasks):
        barred = [int(k) for k in np.flatnonzero(~problem.capable[:, t])]
        if barred:
            routing.VehicleVar(manager.NodeToIndex(t + 1)).RemoveValues(barred)
    search = pywrapcp.DefaultRoutingSearchParameters()
    search.first_solution_strategy = (
        routing_enums_pb2.FirstSolutionStrategy.PARALLEL_CHEAPEST_INSERTION
    )
    search.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    )
    if stop is not None:
        # OR-Tools calls back into Python only at a new solution: that is where it can stop.
        def finish_if_stopped() -> None:
            if stop.is_set():
                routing.solver().FinishCurrentSearch()

        routing.AddAtSolutionCallback(finish_if_stopped)
    # The time limit covers the search only: the model built so far comes out of it.
    left = max(0.01, seconds - (time.perf_counter() - started) - _WRAP_UP_S)
    search.time_limit.FromMilliseconds(max(1, int(left * 1000)))
    solution = routing.SolveWithParameters(search)
    interrupted = stop is not None and stop.is_set()
    if solution is None and interrupted:
        raise KeyboardInterrupt
    if solution is None:
        raise InfeasibleError(
            f"OR-Tools found no plan within every budget in {seconds:g} s "
            f"(routing status {routing.status()})"
        )
    node_routes = []
    for k in range(robots):
        nodes, index = [], routing.Start(k)
        index = solution.Value(routing.NextVar(index))
        while not routing.IsEnd(index):
            nodes.append(manager.IndexToNode(index))
            index = solution.Value(routing.NextVar(index))
        node_routes.append(nodes)
    if progress is not None:
        progress(1.0, solution.ObjectiveValue() / scale)
    return SolveResult(
        plan=_plan_of(problem, node_routes),
        solver="ortools",
        params={"time_limit_s": seconds, "span_coefficient": _SPAN_COEFFICIENT, "scale": scale},
        run_time_s=time.perf_counter() - started,
        stats={"routing_objective": solution.ObjectiveValue(), "interrupted": interrupted},
    )


def solve_pyvrp(
    problem: ProblemData,
    *,
    rng: np.random.Generator,
    time_limit: float | None = None,
    progress: Progress | None = None,
    options: Mapping[str, Any] | None = None,
    stop: threading.Event | None = None,
) -> SolveResult:
    """Return PyVRP's best MinSum plan after its hybrid genetic search until the time limit."""
    try:
        import pyvrp
    except ImportError as exc:
        raise _missing("pyvrp", exc) from exc
    if options:
        raise ValueError(f"the pyvrp solver takes no option {', '.join(sorted(options))}")
    if problem.objective != "minsum":
        raise ValueError(
            "PyVRP has no MinMax objective (it minimises the sum of route costs): "
            "use --solver ortools, milp or ga-lns for MinMax"
        )
    started = time.perf_counter()
    seconds = DEFAULT_SECONDS if time_limit is None else time_limit
    matrices, scale = _node_matrices(problem)
    model = pyvrp.Model()
    locations = [model.add_location(0, 0) for _ in range(problem.num_tasks + 1)]
    model.add_depot(locations[0])
    for t in range(problem.num_tasks):
        model.add_client(locations[t + 1], name=problem.task_name(t))
    profiles = [model.add_profile() for _ in range(problem.num_robots)]
    for k in range(problem.num_robots):
        model.add_vehicle_type(
            1,
            max_distance=_capacity(problem, k, scale),
            profile=profiles[k],
            name=problem.robot_ids[k],
        )
    # Matrices straight into the data: edge by edge would be R (T + 1)^2 Python calls.
    distances: list[Any] = list(matrices)  # PyVRP's stubs want square int matrices
    durations: list[Any] = [np.zeros_like(m) for m in matrices]
    data = model.data().replace(distance_matrices=distances, duration_matrices=durations)
    # An absolute deadline, not MaxRuntime: that starts its clock at its first call, after
    # PyVRP's initial local search, which takes a second on 100 sites.
    deadline = started + max(0.01, seconds - _WRAP_UP_S)
    criterion = _PyVRPStop(deadline, stop)
    result = pyvrp.solve(data, stop=criterion, seed=int(rng.integers(0, 2**31 - 1)), display=False)
    interrupted = stop is not None and stop.is_set()
    if not result.is_feasible() and interrupted:
        raise KeyboardInterrupt
    if not result.is_feasible():
        raise InfeasibleError(
            f"PyVRP found no plan within every budget and sensor restriction in {seconds:g} s"
        )
    node_routes: list[list[int]] = [[] for _ in range(problem.num_robots)]
    for route in result.best.routes():
        node_routes[route.vehicle_type()] = [a.idx + 1 for a in route if a.is_client()]
    if progress is not None:
        progress(1.0, result.cost() / scale)
    return SolveResult(
        plan=_plan_of(problem, node_routes),
        solver="pyvrp",
        params={"time_limit_s": seconds, "scale": scale},
        run_time_s=time.perf_counter() - started,
        stats={
            "iterations": result.num_iterations,
            "pyvrp_cost": result.cost(),
            "interrupted": interrupted,
        },
    )


class _PyVRPStop:
    """PyVRP's stopping criterion (called with the best cost each iteration): the deadline or
    the user's stop, whichever comes first."""

    def __init__(self, deadline: float, stop: threading.Event | None) -> None:
        self.deadline = deadline
        self.stop = stop

    def __call__(self, best_cost: float) -> bool:
        del best_cost
        return time.perf_counter() >= self.deadline or (
            self.stop is not None and self.stop.is_set()
        )
