"""Search-throughput benchmark (run by hand): ga-lns moves per second at 100 to 1000 sites.

    python benchmarks/lns_throughput.py [--sizes 100,300,1000] [--robots 15] [--moves 2000]
                                        [--seconds 10] [--out benchmarks/results/lns_throughput.md]

Random Euclidean MinSum problems of the quality suite (`quality.euclidean`: two tasks per site
over four measurement types, robots with two or three sensors, cost factors in [0.8, 1.2]).
For each size: the start plan is the search's own construction, then ``anneal`` makes
``--moves`` moves (after a warm-up), timed; then the same moves again phase by phase (copy +
ruin; + recreate; + polish; + pricing and acceptance, which is the whole move), the phases'
times the differences. Last, ``solve(..., solver="ga-lns", time_limit=--seconds)`` at 300 sites
(and PyVRP at the same limit when it is installed): the objective at equal wall time.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

from uavmrta.planning.plan import Plan
from uavmrta.planning.planner import solve
from uavmrta.planning.solvers import ruin_recreate as rr
from uavmrta.planning.solvers.lns import (
    LNSParams,
    _copied,
    _search_params,
    _search_problem,
    _state_of,
)

sys.path.insert(0, str(Path(__file__).parent))
from quality import euclidean  # the quality suite's random Euclidean problems


@njit
def phase_run(problem, params, current, trial, moves, stage):  # type: ignore[no-untyped-def]
    """Make ``moves`` ruin moves from ``current`` (never accepted), stopping each after phase
    ``stage``: 0 ruin (strings or random tasks as `anneal` draws them), 1 recreate, 2 polish,
    3 pricing. The kernels are the search's own."""
    robots = current.lens.shape[0]
    removed = np.empty(current.assign.shape[0], dtype=np.int64)
    changed = np.zeros(robots, dtype=np.bool_)
    total = 0.0
    for _ in range(moves):
        rr._copy_plan(current, trial)
        changed[:] = False
        if np.random.random() < 0.75:
            n = rr._ruin_strings(
                problem, trial, params.mean_removed, params.max_string, changed, removed
            )
        else:
            n = rr._ruin_random_tasks(problem, trial, params.mean_removed, changed, removed)
        for k in range(robots):
            if changed[k]:
                trial.route_cost[k] = rr._route_cost(
                    problem.cost[k], trial.routes[k], trial.lens[k]
                )
        if stage >= 1:
            order = rr._insertion_order(problem, params.order_weights, removed, n)
            rr._recreate(
                problem, trial, order, problem.capable, params.blink, params.budget_weight, changed
            )
        if stage >= 2:
            rr._polish_changed(problem, trial, changed, params.near, current)
        if stage >= 3:
            key = rr._key(problem, trial)
            total += rr._value(key, problem.minmax, params.sum_weight, params.budget_weight)
    return total


def start_state(problem, params):  # type: ignore[no-untyped-def]
    """Return the search's arrays for the construction's best plan."""
    search = _search_problem(problem)
    tunables = _search_params(params)
    rr.seed_numba(0)
    empty = Plan.of([[] for _ in range(problem.num_robots)], [0] * problem.num_tasks)
    plan = _state_of(problem, empty)
    assert rr.construct(search, tunables, 1, plan)
    return search, tunables, plan


def moves_per_second(search, tunables, plan, moves: int) -> float:  # type: ignore[no-untyped-def]
    state = rr.SearchState(_copied(plan), _copied(plan))
    rr.seed_numba(1)
    rr.anneal(search, tunables, state, 20, 1.0, 1.0)  # warm-up
    started = time.perf_counter()
    rr.anneal(search, tunables, state, moves, 1.0, 0.5)
    return moves / (time.perf_counter() - started)


def phases(search, tunables, plan, moves: int) -> dict[str, float]:  # type: ignore[no-untyped-def]
    """Seconds per move of each phase, from `phase_run` cut at each stage."""
    out = {}
    previous = 0.0
    for stage, name in enumerate(("copy+ruin", "recreate", "polish", "price+accept")):
        current = _copied(plan)
        trial = _copied(plan)
        rr.seed_numba(1)
        phase_run(search, tunables, current, trial, 5, stage)
        started = time.perf_counter()
        rr.seed_numba(1)
        phase_run(search, tunables, current, trial, moves, stage)
        took = (time.perf_counter() - started) / moves
        out[name] = took - previous
        previous = took
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="100,300,1000")
    parser.add_argument("--robots", type=int, default=15)
    parser.add_argument("--moves", type=int, default=2000)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--equal-time-sizes", default="300")
    parser.add_argument("--seeds", type=int, default=1)
    args = parser.parse_args()
    params = LNSParams()
    load = os.getloadavg()
    print(
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
        f"load average at start {load[0]:.2f}, {load[1]:.2f}, {load[2]:.2f}."
    )
    print(
        "\n| sites | tasks | robots | polish | moves/s | "
        + " | ".join(f"{n} us/move" for n in ("copy+ruin", "recreate", "polish", "price+accept"))
        + " |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for size in (int(s) for s in args.sizes.split(",")):
        problem = euclidean(0, size, args.robots, "minsum", mtsp=False)
        for near in (0, params.near):  # 0: the full polish, as before granular polish
            search, tunables, plan = start_state(problem, LNSParams(near=near))
            rate = moves_per_second(search, tunables, plan, args.moves)
            split = phases(search, tunables, plan, args.moves)
            print(
                f"| {size} | {problem.num_tasks} | {args.robots} | "
                f"{'full' if near == 0 else f'granular {near}'} | {rate:,.0f} | "
                + " | ".join(f"{1e6 * v:.1f}" for v in split.values())
                + " |",
                flush=True,
            )
    print("\n| sites | seed | solver | seconds | objective | moves |")
    print("|---|---|---|---|---|---|")
    for size in (int(s) for s in args.equal_time_sizes.split(",") if s):
        for seed in range(args.seeds):
            problem = euclidean(seed, size, args.robots, "minsum", mtsp=False)
            runs = (("ga-lns", {"near": 0}), ("ga-lns", {}), ("pyvrp", {}))
            for solver, options in runs:
                try:
                    result, report = solve(
                        problem, solver=solver, seed=0, time_limit=args.seconds, options=options
                    )
                except Exception as exc:
                    print(f"| {size} | {seed} | {solver} | - | {type(exc).__name__} | - |")
                    continue
                assert report.ok
                moves = result.stats.get("lns_iterations", "-")
                name = f"{solver} near=0" if options else solver
                print(
                    f"| {size} | {seed} | {name} | {args.seconds:g} | "
                    f"{report.objective_value:.1f} | {moves} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
