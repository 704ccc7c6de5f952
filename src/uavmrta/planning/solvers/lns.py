"""``--solver ga-lns`` (the default): the paper's GA, then ruin-and-recreate search.

The paper's GA converges to deep local optima: on Laugui under MinSum it ends at 70 in most
seeds, where the optimum (68, robots r3 and r4 only) needs three tasks to change robot at once,
and at 100 sites its plans cost three times what a routing heuristic finds. Ruin and recreate
makes the moves it cannot: take tasks out of the plan and put them back where they cost least.
The search is SISR-style simulated annealing (`uavmrta.planning.solvers.ruin_recreate`, compiled
with numba); this module prepares its arrays, runs it in chunks of moves so that it can watch
the clock and the user's stop request, and turns its best arrays back into a `Plan`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavmrta.planning.plan import Plan, plan_key, tour_cost
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers.base import Progress, SolveResult
from uavmrta.planning.solvers.ga import solve_ga_paper
from uavmrta.planning.solvers.ruin_recreate import (
    PlanArrays,
    SearchParams,
    SearchProblem,
    SearchState,
    anneal,
    construct,
    seed_numba,
)

_CHUNK_SECONDS = 0.02
"""Wall time of one call into the compiled search: the clock and Ctrl-C are looked at between."""


@dataclass(frozen=True)
class LNSParams:
    """Tunables of the search after the GA (SISR's names where it has them)."""

    iterations: int = 20_000
    """Moves made without a time limit (with one, the search uses its share of it)."""
    mean_removed: float = 10.0
    """SISR's c-bar: the average number of sites a string ruin removes."""
    max_string: int = 10
    """SISR's L_max: the longest string of consecutive sites removed from one route."""
    blink: float = 0.01
    """Probability of skipping a candidate position while reinserting."""
    string_weight: float = 0.7
    random_tasks_weight: float = 0.2
    whole_routes_weight: float = 0.02
    merge_weight: float = 0.02
    """How often a move ruins strings of sites, random tasks, or every task of one to three
    robots, or gives every task of one or two robots to another one (relative weights)."""
    start_temperature: float = 3.0
    end_temperature: float = 0.01
    """Annealing temperatures, as shares of the starting plan's mean leg cost."""
    sum_weight: float = 0.01
    """Under MinMax, the annealed value is the longest route plus this share of the total."""
    budget_weight: float = float("inf")
    """Price per unit of cost over a budget in the search (inf: budgets are never broken);
    the plan returned is always within budgets if the start or any plan seen was."""
    two_opt: bool = True
    """Run 2-opt, then or-opt, on the routes each move changed (SISR itself does not)."""
    near: int = 12
    """Routes of more than twice this many sites are polished by granular 2-opt and or-opt:
    a move must join a site to one of its ``near`` nearest on the route (0: always in full)."""
    constructions: int = 8
    """Plans built from nothing with the whole fleet before the search, plus one per robot taking
    every task it can; the search starts from the best of them and the GA's (0: the GA's)."""
    seconds_share: float = 0.8
    """Share of a ``--time-limit`` left to the search; the GA gets the rest."""

    def __post_init__(self) -> None:
        if self.iterations < 0 or self.constructions < 0 or self.near < 0 or self.max_string < 1:
            raise ValueError("iterations, constructions and near must be >= 0, max_string >= 1")
        if not 0 < self.end_temperature <= self.start_temperature:
            raise ValueError("temperatures must satisfy 0 < end_temperature <= start_temperature")
        weights = (
            self.string_weight, self.random_tasks_weight, self.whole_routes_weight,
            self.merge_weight,
        )  # fmt: skip
        if min(weights) < 0 or sum(weights[:3]) <= 0:
            raise ValueError(
                "string_weight, random_tasks_weight, whole_routes_weight and merge_weight must "
                "be >= 0, the first three with a positive sum"
            )
        if not 0 <= self.blink < 1 or not 0 <= self.seconds_share <= 1:
            raise ValueError("blink must be in [0, 1) and seconds_share in [0, 1]")
        if self.mean_removed <= 0 or self.sum_weight < 0 or self.budget_weight < 0:
            raise ValueError("mean_removed must be > 0, sum_weight and budget_weight >= 0")


def _search_problem(problem: ProblemData) -> SearchProblem:
    """Return the problem as the compiled search reads it (CSR lists for the per-task loops)."""
    by_site = np.argsort(problem.task_site, kind="stable").astype(np.int64)
    site_ptr = np.searchsorted(problem.task_site[by_site], np.arange(problem.num_sites + 1)).astype(
        np.int64
    )
    # Relatedness of sites: the cheapest any robot flies between them, both ways.
    proximity = problem.cost.min(axis=0)
    proximity = np.minimum(proximity, proximity.T)
    sites = np.arange(1, problem.num_sites)
    neighbours = np.array(
        [sites[np.argsort(proximity[s, sites], kind="stable")] for s in range(problem.num_sites)],
        dtype=np.int64,
    ).reshape(problem.num_sites, sites.size)
    return SearchProblem(
        cost=np.ascontiguousarray(problem.cost, dtype=np.float64),
        task_site=np.ascontiguousarray(problem.task_site, dtype=np.int64),
        capable=np.ascontiguousarray(problem.capable),
        site_ptr=site_ptr,
        site_tasks=by_site,
        budget=np.ascontiguousarray(problem.budget, dtype=np.float64),
        penalty=_round_trips(problem),
        neighbours=neighbours,
        depot_distance=np.ascontiguousarray(proximity[0], dtype=np.float64),
        minmax=problem.objective == "minmax",
    )


def _search_params(params: LNSParams) -> SearchParams:
    """Return the tunables as the compiled search reads them, the real ones as floats (a
    ``blink=0`` does not compile the kernels again for an integer; the kernels compute the same
    with either). ``max_string`` is passed as given: the kernels read it as ``float(L_max)``."""
    ruin_weights = np.array(
        [
            params.string_weight, params.random_tasks_weight, params.whole_routes_weight,
            params.merge_weight,
        ],
        dtype=np.float64,
    )  # fmt: skip
    return SearchParams(
        ruin_weights=ruin_weights,
        order_weights=np.array([4.0, 2.0, 1.0]),  # SISR's: random, far first, close first
        mean_removed=float(params.mean_removed),
        max_string=params.max_string,
        blink=float(params.blink),
        sum_weight=float(params.sum_weight),
        budget_weight=float(params.budget_weight),
        two_opt=bool(params.two_opt),
        near=int(params.near),
    )


def _round_trips(problem: ProblemData) -> NDArray[np.float64]:
    """Return, per task, the cheapest depot -> site -> depot of a robot capable of it."""
    sites = problem.task_site
    trips = problem.cost[:, 0, sites] + problem.cost[:, sites, 0]  # [robot, task]
    return np.where(problem.capable, trips, np.inf).min(axis=0).astype(np.float64)


def _state_of(problem: ProblemData, plan: Plan) -> PlanArrays:
    """Return ``plan`` as the compiled search's arrays."""
    robots, sites = problem.num_robots, problem.num_sites
    routes = np.zeros((robots, sites), dtype=np.int64)
    lens = np.zeros(robots, dtype=np.int64)
    count = np.zeros((robots, sites), dtype=np.int64)
    assign = np.asarray(plan.assignment, dtype=np.int64).copy()
    np.add.at(count, (assign, problem.task_site), 1)
    route_cost = np.zeros(robots, dtype=np.float64)
    for k, route in enumerate(plan.routes):
        lens[k] = len(route)
        routes[k, : len(route)] = route
        route_cost[k] = tour_cost(problem.cost[k], route)
    return PlanArrays(routes, lens, assign, count, route_cost)


def _copied(plan: PlanArrays) -> PlanArrays:
    return PlanArrays._make(a.copy() for a in plan)


def _sort_key(problem: ProblemData, route_cost: NDArray[np.float64]) -> tuple[float, ...]:
    """(cost over budgets, objective, sum): the compiled search's order of plans."""
    excess = float(np.clip(route_cost - problem.budget, 0.0, None).sum())
    return (excess, *plan_key(problem.objective, route_cost.tolist()))


def _plan_of(state: PlanArrays) -> Plan:
    routes, lens, assign = state.routes, state.lens, state.assign
    return Plan.of([routes[k, : lens[k]].tolist() for k in range(lens.size)], assign.tolist())


def improve(
    problem: ProblemData,
    plan: Plan,
    rng: np.random.Generator,
    params: LNSParams,
    deadline: float | None = None,
    progress: Progress | None = None,
    stop: threading.Event | None = None,
) -> tuple[Plan, int, bool]:
    """Return a plan no worse than ``plan``, the moves made, and whether ``stop`` cut it short.

    With a ``deadline`` the search runs until it (the temperature falls with the time used);
    without one, for ``params.iterations`` moves, and then the same seed gives the same plan.
    """
    started = time.perf_counter()
    search = _search_problem(problem)
    tunables = _search_params(params)
    seed_numba(int(rng.integers(2**31 - 1)))
    current = _state_of(problem, plan)
    built = _copied(current)
    complete = params.constructions > 0 and construct(search, tunables, params.constructions, built)
    if complete and _sort_key(problem, built.route_cost) < _sort_key(problem, current.route_cost):
        current = built
    state = SearchState(current, _copied(current))
    start_key = plan_key(problem.objective, current.route_cost.tolist())
    legs = max(int(current.lens.sum()) + int((current.lens > 0).sum()), 1)
    mean_leg = max(start_key[1] / legs, 1e-9)
    temperature_start = params.start_temperature * mean_leg
    ratio = params.end_temperature / params.start_temperature
    moves_done = 0
    chunk = 16
    interrupted = False
    while True:
        now = time.perf_counter()
        if deadline is not None:
            span = max(deadline - started, 1e-9)
            fraction = (now - started) / span
            if fraction >= 1.0:
                break
        else:
            left = params.iterations - moves_done
            if left <= 0:
                break
            chunk = min(chunk, left)
            fraction = moves_done / max(params.iterations, 1)
        if stop is not None and stop.is_set():
            interrupted = True
            break
        if deadline is not None:
            chunk = max(1, min(chunk, int(chunk * (deadline - now) / _CHUNK_SECONDS) or 1))
            end_fraction = min(1.0, fraction + _CHUNK_SECONDS / span)
        else:
            end_fraction = (moves_done + chunk) / max(params.iterations, 1)
        tick = time.perf_counter()
        anneal(
            search, tunables, state, chunk,
            temperature_start * ratio**fraction, temperature_start * ratio**end_fraction,
        )  # fmt: skip
        moves_done += chunk
        took = time.perf_counter() - tick
        if deadline is not None:  # aim each chunk at _CHUNK_SECONDS of work
            chunk = max(1, int(chunk * min(4.0, _CHUNK_SECONDS / max(took, 1e-6))))
        else:
            chunk = min(chunk * 2, 256)  # fixed sizes keep the run reproducible
        if progress is not None:
            best_cost = state.best.route_cost.tolist()
            progress(min(end_fraction, 1.0), plan_key(problem.objective, best_cost)[0])
    return _plan_of(state.best), moves_done, interrupted


def solve_ga_lns(
    problem: ProblemData,
    *,
    rng: np.random.Generator,
    time_limit: float | None = None,
    progress: Progress | None = None,
    options: Mapping[str, Any] | None = None,
    stop: threading.Event | None = None,
) -> SolveResult:
    """Return the paper's GA + 2-opt plan improved by ruin-and-recreate search."""
    options = dict(options or {})
    own = [k for k in options if k in LNSParams.__dataclass_fields__]
    lns = LNSParams(**{k: options.pop(k) for k in own})
    started = time.perf_counter()
    ga_limit = None if time_limit is None else time_limit * (1 - lns.seconds_share)
    ga_weight = 1 - lns.seconds_share

    def ga_progress(fraction: float, best: float) -> None:
        if progress is not None:
            progress(ga_weight * fraction, best)

    def lns_progress(fraction: float, best: float) -> None:
        if progress is not None:
            progress(ga_weight + (1 - ga_weight) * fraction, best)

    seeded = solve_ga_paper(
        problem, rng=rng, time_limit=ga_limit, progress=ga_progress, options=options, stop=stop
    )
    interrupted = bool(seeded.stats.get("interrupted", False))
    plan, moves = seeded.plan, 0
    if not interrupted:
        deadline = None if time_limit is None else started + time_limit
        plan, moves, interrupted = improve(
            problem, seeded.plan, rng, lns, deadline, lns_progress, stop
        )
    return SolveResult(
        plan=plan,
        solver="ga-lns",
        params={**seeded.params, **asdict(lns)},
        run_time_s=time.perf_counter() - started,
        stats={**seeded.stats, "lns_iterations": moves, "interrupted": interrupted},
    )
