"""Exact search by enumeration for tiny problems (``--solver brute-force``).

It tries every assignment of tasks to capable robots and, for each robot, every order of its
sites; it is the reference the tests hold the GA to, and refuses problems where that enumeration
would not finish in seconds.
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from collections.abc import Mapping
from functools import cache
from typing import Any

import numpy as np

from uavmrta.errors import InfeasibleError
from uavmrta.planning.plan import Plan, plan_key, tour_cost
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers.base import Progress, SolveResult

MAX_ASSIGNMENTS = 200_000
MAX_SITES = 8


def solve_brute_force(
    problem: ProblemData,
    *,
    rng: np.random.Generator,
    time_limit: float | None = None,
    progress: Progress | None = None,
    options: Mapping[str, Any] | None = None,
    stop: threading.Event | None = None,
) -> SolveResult:
    """Return an optimal plan (budgets respected) by enumeration; ValueError if too large.

    With ``time_limit`` or ``stop``, the best plan of the assignments tried so far, its stats
    saying ``complete: false`` (no longer a proof of optimality).
    """
    del rng, options  # exact and deterministic: nothing to tune
    started = time.perf_counter()
    deadline = None if time_limit is None else started + time_limit
    choices = [np.flatnonzero(problem.capable[:, t]).tolist() for t in range(problem.num_tasks)]
    count = math.prod(len(c) for c in choices)
    distinct_sites = len(set(problem.task_site.tolist()))
    if count > MAX_ASSIGNMENTS or distinct_sites > MAX_SITES:
        raise ValueError(
            f"brute force would try {count} assignments over {distinct_sites} sites; "
            f"it takes at most {MAX_ASSIGNMENTS} and {MAX_SITES} sites"
        )

    @cache
    def best_tour(robot: int, sites: frozenset[int]) -> tuple[float, tuple[int, ...]]:
        options_ = (
            (tour_cost(problem.cost[robot], order), order)
            for order in itertools.permutations(sorted(sites))
        )
        return min(options_, default=(0.0, ()))

    best: tuple[tuple[float, float], Plan] | None = None
    least_over: tuple[float, int] | None = None  # (excess, robot) of the least-violating plan
    interrupted = timed_out = False
    for n, assignment in enumerate(itertools.product(*choices)):
        if n > 0:
            # Every assignment: pricing a new (robot, site set) can enumerate 40,320 tours
            # (0.2-0.4 s), and a look at the clock and the event costs ~100 ns.
            if stop is not None and stop.is_set():
                interrupted = True
                break
            if deadline is not None and time.perf_counter() >= deadline:
                timed_out = True
                break
        sites: list[set[int]] = [set() for _ in range(problem.num_robots)]
        for t, k in enumerate(assignment):
            sites[k].add(int(problem.task_site[t]))
        tours = [best_tour(k, frozenset(s)) for k, s in enumerate(sites)]
        costs = [c for c, _ in tours]
        excess = [c - b for c, b in zip(costs, problem.budget, strict=True)]
        if max(excess) > 0:
            worst = int(np.argmax(excess))
            if least_over is None or excess[worst] < least_over[0]:
                least_over = (excess[worst], worst)
            continue
        key = plan_key(problem.objective, costs)
        if best is None or key < best[0]:
            best = (key, Plan.of([route for _, route in tours], assignment))
        if progress is not None and n % 1000 == 0:
            progress(n / count, best[0][0])
    if best is None and interrupted:
        raise KeyboardInterrupt
    if best is None and timed_out:
        raise InfeasibleError(
            f"brute force found no plan within every budget in {time_limit:g} s "
            f"({n} of {count} assignments tried)"
        )
    if best is None:
        assert least_over is not None
        raise InfeasibleError(
            f"no plan within every budget exists (brute force tried all {count}); the closest "
            f"exceeds robot {problem.robot_ids[least_over[1]]}'s budget by {least_over[0]:g}"
        )
    complete = not (interrupted or timed_out)
    return SolveResult(
        best[1],
        "brute-force",
        {},
        time.perf_counter() - started,
        {
            "assignments": count,
            "tried": count if complete else n,
            "complete": complete,
            "interrupted": interrupted,
        },
    )
