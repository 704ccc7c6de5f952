"""The paper's genetic algorithm with 2-opt post-processing (``--solver ga-paper``).

Defaults follow the authors' published implementation (Chakraa et al. 2023): crossover 0.8,
mutation 0.2, tau_p = 150 individuals over tau_g = 80 generations, or 300 and 150 when there are
more than 3 robots and more than 20 tasks; truncation selection keeping the best half of the
parents and the best half of the children (so the best plan is never lost: elitism); a crossover
that recombines the task order and swaps robots only between corresponding genes of one
measurement type. Infeasible chromosomes (over a budget B_k) stay in the population but rank after
every feasible one, by their total budget excess.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavmrta.planning.plan import Plan, tour_cost
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers.base import Progress, SolveResult
from uavmrta.planning.solvers.chromosome import breed, decode, evaluate, pick_capable
from uavmrta.planning.solvers.two_opt import two_opt

POLISHED = 20
"""How many of the final population's best chromosomes get 2-opt before the best is chosen."""


@dataclass(frozen=True)
class GAParams:
    """Tunables of the GA; ``None`` sizes mean the paper's rule for the instance size."""

    crossover_rate: float = 0.8
    mutation_rate: float = 0.2
    population: int | None = None
    generations: int | None = None
    two_opt: bool = True
    distinct: bool = True
    """Rank clones after distinct chromosomes (a deviation from the authors' code, which keeps
    them: without it the population collapses onto one plan within a few generations)."""

    def __post_init__(self) -> None:
        if not 0 <= self.crossover_rate <= 1 or not 0 <= self.mutation_rate <= 1:
            raise ValueError("crossover_rate and mutation_rate are probabilities in [0, 1]")
        if self.population is not None and self.population < 2:
            raise ValueError("population must be at least 2")
        if self.generations is not None and self.generations < 0:
            raise ValueError("generations must be non-negative")

    def sizes(self, problem: ProblemData) -> tuple[int, int]:
        """Return (tau_p, tau_g) for a problem: the paper's 150/80, or 300/150 on larger ones."""
        large = problem.num_robots > 3 and problem.num_tasks > 20
        population = self.population or (300 if large else 150)
        generations = self.generations if self.generations is not None else (150 if large else 80)
        return population + population % 2, generations

    @staticmethod
    def from_mapping(values: Mapping[str, Any]) -> GAParams:
        """Return params from a mapping, refusing unknown keys."""
        known = {f.name for f in fields(GAParams)}
        unknown = set(values) - known
        if unknown:
            raise ValueError(f"unknown GA parameters: {', '.join(sorted(unknown))}")
        return GAParams(**values)


def initial_population(
    problem: ProblemData, size: int, rng: np.random.Generator
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Return ``size`` random chromosomes: a random task order, each task to a capable robot."""
    tasks = problem.num_tasks
    orders = np.argsort(rng.random((size, tasks)), axis=1).astype(np.int64)
    robots = np.empty((size, tasks), dtype=np.int64)
    picks = rng.random((size, tasks))
    capable = np.ascontiguousarray(problem.capable)
    for n in range(size):
        for p in range(tasks):
            robots[n, p] = pick_capable(capable[:, orders[n, p]], picks[n, p])
    return orders, robots


def rank(fitness: NDArray[np.float64], distinct: bool = True) -> NDArray[np.int64]:
    """Return indices best first: least budget excess, then objective, then sum of costs.

    With ``distinct``, a chromosome whose fitness equals the one ranked just before it (almost
    always a clone) goes after every distinct one, so that truncation does not fill the
    population with copies of one plan.
    """
    order = np.lexsort((fitness[:, 2], fitness[:, 1], fitness[:, 0])).astype(np.int64)
    if not distinct:
        return order
    ranked = fitness[order]
    clone = np.zeros(order.shape[0], dtype=bool)
    clone[1:] = (ranked[1:] == ranked[:-1]).all(axis=1)
    return np.concatenate([order[~clone], order[clone]])


def solve_ga_paper(
    problem: ProblemData,
    *,
    rng: np.random.Generator,
    time_limit: float | None = None,
    progress: Progress | None = None,
    options: Mapping[str, Any] | None = None,
    stop: threading.Event | None = None,
) -> SolveResult:
    """Return the best plan of the paper's GA, then 2-opt on each of its routes."""
    params = GAParams.from_mapping(options or {})
    started = time.perf_counter()
    population, generations = params.sizes(problem)
    minmax = problem.objective == "minmax"
    cost = np.ascontiguousarray(problem.cost)
    budget = np.ascontiguousarray(problem.budget)
    task_site = np.ascontiguousarray(problem.task_site)
    task_measurement = np.ascontiguousarray(problem.task_measurement)
    capable = np.ascontiguousarray(problem.capable)
    tasks = problem.num_tasks

    orders, robots = initial_population(problem, population, rng)
    fitness = evaluate(orders, robots, task_site, cost, budget, minmax)
    best = rank(fitness, params.distinct)
    orders, robots, fitness = orders[best], robots[best], fitness[best]
    child_orders = np.empty_like(orders)
    child_robots = np.empty_like(robots)
    half = population // 2
    history = [float(fitness[0, 1])]
    done = 0
    deadline = None if time_limit is None else started + time_limit
    # The loop must not start a generation it cannot finish, nor leave 2-opt no time: it stops
    # when what is left is under the longest generation so far plus a reserve for the polish
    # (measured as the polish of the initial best, an upper bound: a random plan improves more).
    polish_reserve = 0.0
    if deadline is not None and params.two_opt:
        polish_reserve = _time_one_polish(problem, orders[0], robots[0])
    longest = 0.0
    interrupted = False
    for generation in range(generations):
        if stop is not None and stop.is_set():
            interrupted = True
            break
        now = time.perf_counter()
        if deadline is not None and now + longest + polish_reserve >= deadline:
            break
        mates = rng.permutation(population).reshape(half, 2).astype(np.int64)
        breed(
            orders,
            robots,
            mates,
            rng.random((half, 3)),
            rng.random((half, tasks)),
            rng.random((population, 7)),
            task_measurement,
            capable,
            params.crossover_rate,
            params.mutation_rate,
            child_orders,
            child_robots,
        )
        child_fitness = evaluate(child_orders, child_robots, task_site, cost, budget, minmax)
        children = rank(child_fitness, params.distinct)[:half]
        # Truncation: the best half of the parents (already sorted) and the best half of the
        # children, merged and sorted again.
        orders = np.concatenate([orders[:half], child_orders[children]])
        robots = np.concatenate([robots[:half], child_robots[children]])
        fitness = np.concatenate([fitness[:half], child_fitness[children]])
        order = rank(fitness, params.distinct)
        orders, robots, fitness = orders[order], robots[order], fitness[order]
        history.append(float(fitness[0, 1]))
        done = generation + 1
        longest = max(longest, time.perf_counter() - now)
        if progress is not None:
            progress(done / max(generations, 1), float(fitness[0, 1]))

    # Asked to stop: the best chromosome alone gets 2-opt, which takes milliseconds.
    polished = 1 if interrupted else POLISHED
    plan = _polish(problem, orders[:polished], robots[:polished], params.two_opt, deadline, stop)
    interrupted = interrupted or (stop is not None and stop.is_set())  # during the polish
    return SolveResult(
        plan=plan,
        solver="ga-paper",
        params={**asdict(params), "population": population, "generations": generations},
        run_time_s=time.perf_counter() - started,
        stats={
            "generations_run": done,
            "evaluations": population * (1 + done),
            "best_by_generation": history,
            "interrupted": interrupted,
        },
    )


def _time_one_polish(
    problem: ProblemData, order: NDArray[np.int64], robot: NDArray[np.int64]
) -> float:
    """Return the seconds that 2-opt of one chromosome's routes takes."""
    started = time.perf_counter()
    _polish(problem, order[None], robot[None], True)
    return time.perf_counter() - started


def _polish(
    problem: ProblemData,
    orders: NDArray[np.int64],
    robots: NDArray[np.int64],
    use_two_opt: bool,
    deadline: float | None = None,
    stop: threading.Event | None = None,
) -> Plan:
    """Return the best of the given chromosomes once each route has had 2-opt.

    The first (best-ranked) is always polished; the others only while time is left before
    ``deadline`` and no stop was asked, so that the polish cannot overrun a time limit by more
    than one chromosome's 2-opt.
    """
    best: tuple[tuple[float, float, float], Plan] | None = None
    for n, (order, robot) in enumerate(zip(orders, robots, strict=True)):
        if n > 0 and (
            (deadline is not None and time.perf_counter() >= deadline)
            or (stop is not None and stop.is_set())
        ):
            break
        routes, assignment = decode(order, robot, problem.task_site, problem.num_robots)
        if use_two_opt:
            routes = [two_opt(route, problem.cost[k]) for k, route in enumerate(routes)]
        costs = [tour_cost(problem.cost[k], route) for k, route in enumerate(routes)]
        excess = sum(max(0.0, c - b) for c, b in zip(costs, problem.budget, strict=True))
        value = max(costs) if problem.objective == "minmax" else sum(costs)
        key = (excess, value, sum(costs))
        if best is None or key < best[0]:
            best = (key, Plan.of(routes, assignment))
    assert best is not None
    return best[1]
