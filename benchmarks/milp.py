"""MILP benchmark (run by hand): optimality within 1 s on paper-size missions, time-limit overshoot.

    python benchmarks/milp.py [--seeds N] [--seconds 1] [--options '{"formulation": "arcs"}']
                              [--overshoot-seeds 1] [--compare] [--bound-seeds 1]
                              [--bound-seconds 10] [--sections optimality,bounds,overshoot,stop]
                              [--out benchmarks/results/milp.md]

Issue 3's goals for the MILP, measured:

1. The paper-size cases of `benchmarks/quality.py`'s suite (Laugui, and for each seed grid-10-4r
   and euclid-10-4r, both objectives, without and with budgets), each solved with the time
   limit ``--seconds``: status, wall time (the time to the proven optimum when optimal), gap
   to the bound; and the share of cases proven optimal.
2. The overshoot of the time limit (wall time of the whole solve, warm start included, over the
   limit) at 1, 2 and 5 s on random Euclidean cases of 10, 20 and 50 sites (4, 4 and 8 robots,
   both objectives): the goal is at most 1.05.
3. The bound at 50 and 100 sites (issue 18, item 4): the quality suite's cases of that size at
   ``--bound-seconds``, the route-column LP's bound beside HiGHS's, and the plan's gap.
4. How fast a stop request ends a solve: the event set 0.3 s into a 30 s solve of a 30-site
   mission.

Every plan goes through the checker (`uavmrta.planning.planner.solve`). ``--options`` passes
MILP options (e.g. ``{"formulation": "arcs"}``); ``--compare`` adds the share proven optimal
of the arc model with GSECs and of the earlier MTZ model on the same cases.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from uavmrta.planning.checker import check_plan
from uavmrta.planning.planner import solve
from uavmrta.planning.solvers.milp import solve_milp

sys.path.insert(0, str(Path(__file__).parent))
from quality import euclidean, suite  # the quality benchmark's seeded suite

EARLIER = {"formulation": "arcs", "subtours": "mtz", "warm_start_share": 0.2}


def optimality(seeds: int, seconds: float, options: dict[str, object]) -> list[str]:
    """Return the markdown table of the paper-size cases and the share proven optimal."""
    lines = [
        f"## Paper-size cases, time limit {seconds:g} s",
        "",
        "| case | status | wall s | objective | bound | gap | rounds | cuts |",
        "|---|---|---|---|---|---|---|---|",
    ]
    cases = [c for c in suite(seeds, [10], [seconds]) if c.group == "paper"]
    optimal = 0
    walls = []
    for case in cases:
        started = time.perf_counter()
        result, report = solve(case.problem, solver="milp", time_limit=seconds, options=options)
        wall = time.perf_counter() - started
        assert report.ok
        stats = result.stats
        proven = stats["status"] == "optimal" and wall <= seconds
        optimal += proven
        if proven:
            walls.append(wall)
        lines.append(
            f"| {case.name} | {stats['status']} | {wall:.3f} | {report.objective_value:.1f} | "
            f"{_number(stats['objective_bound'], '.1f')} | {_number(stats['gap'], '.2%')} | "
            f"{stats.get('rounds', '-')} | {stats.get('subtour_cuts', '-')} |"
        )
        print(lines[-1], flush=True)
    lines += [
        "",
        f"**Proven optimal within {seconds:g} s: {optimal}/{len(cases)} "
        f"({100 * optimal / len(cases):.0f}%)**; time to optimal: median "
        f"{np.median(walls) if walls else float('nan'):.3f} s, max "
        f"{max(walls) if walls else float('nan'):.3f} s.",
        "",
    ]
    return lines


def bounds(seeds: int, seconds: float, options: dict[str, object]) -> list[str]:
    """Return the markdown table of the bounds at 50 and 100 sites: the route-column LP's
    (column generation, `route_bound`), HiGHS's on the arc model, and the gap of the plan."""
    lines = [
        f"## Bounds at 50 and 100 sites, time limit {seconds:g} s",
        "",
        "The plan is the warm start's (ga-lns) unless the MILP improved it. trivial: the",
        "largest cheapest round trip of a task; route LP: the column generation's Lagrangian",
        "bound (converged: the LP's optimum); bound: the best of it and HiGHS's; gap: (objective",
        "- bound) / objective.",
        "",
        "| case | objective | start | trivial | route LP | route LP status | bound | gap |",
        "|---|---|---|---|---|---|---|---|",
    ]
    from uavmrta.planning.solvers.milp.route_bound import trivial_bound

    gaps: dict[str, list[float]] = {}
    for case in suite(seeds, [50, 100], [seconds, seconds]):
        if case.group == "paper":
            continue
        result, report = solve(case.problem, solver="milp", time_limit=seconds, options=options)
        assert report.ok
        stats = result.stats
        size = str(case.problem.num_sites - 1)
        gaps.setdefault(f"{size} {case.problem.objective}", []).append(stats["gap"] or 1.0)
        lines.append(
            f"| {case.name} | {report.objective_value:.1f} | "
            f"{_number(stats['start_objective'], '.1f')} | {trivial_bound(case.problem):.1f} | "
            f"{_number(stats['route_lp_bound'], '.1f')} | {stats['route_lp']} | "
            f"{_number(stats['objective_bound'], '.1f')} | {_number(stats['gap'], '.2%')} |"
        )
        print(lines[-1], flush=True)
    lines += [""] + [
        f"- {key}: median gap {np.median(values):.2%}, max {max(values):.2%} ({len(values)} cases)"
        for key, values in gaps.items()
    ]
    return [*lines, ""]


def overshoot(seeds: int, options: dict[str, object]) -> list[str]:
    """Return the markdown table of wall time / time limit on 10, 20 and 50 sites."""
    lines = [
        "## Time-limit overshoot (wall time of the whole solve / limit; goal <= 1.05)",
        "",
        "| sites | robots | limit s | cases | optimal | max wall/limit | mean wall/limit |",
        "|---|---|---|---|---|---|---|",
    ]
    worst = 0.0
    for sites, robots in ((10, 4), (20, 4), (50, 8)):
        for limit in (1.0, 2.0, 5.0):
            ratios, proven = [], 0
            for seed in range(seeds):
                for objective in ("minsum", "minmax"):
                    problem = euclidean(seed, sites, robots, objective, mtsp=False)
                    started = time.perf_counter()
                    result, report = solve(
                        problem, solver="milp", time_limit=limit, options=options
                    )
                    ratios.append((time.perf_counter() - started) / limit)
                    assert report.ok
                    proven += result.stats["status"] == "optimal"
            worst = max(worst, max(ratios))
            lines.append(
                f"| {sites} | {robots} | {limit:g} | {len(ratios)} | {proven} | "
                f"{max(ratios):.3f} | {np.mean(ratios):.3f} |"
            )
            print(lines[-1], flush=True)
    lines += ["", f"**Largest overshoot: {worst:.3f} x the limit.**", ""]
    return lines


def stop_latency(options: dict[str, object]) -> list[str]:
    """Return how long a solve runs on once its stop event is set 0.3 s in."""
    problem = euclidean(0, 30, 6, "minsum", mtsp=False)
    stop = threading.Event()
    timer = threading.Timer(0.3, stop.set)
    started = time.perf_counter()
    timer.start()
    result = solve_milp(
        problem, rng=np.random.default_rng(0), time_limit=30.0, options=options, stop=stop
    )
    wall = time.perf_counter() - started
    ok = check_plan(problem, result.plan).ok
    line = (
        f"Stop set 0.3 s into a 30 s solve (30 sites, 60 tasks, 6 robots): returned after "
        f"{wall:.3f} s, interrupted={result.stats['interrupted']}, plan valid: {ok}."
    )
    print(line, flush=True)
    return ["## Stop request", "", line, ""]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--seconds", type=float, default=1.0)
    parser.add_argument("--overshoot-seeds", type=int, default=1)
    parser.add_argument("--options", default="{}")
    parser.add_argument(
        "--compare",
        action="store_true",
        help="also the share optimal of the arc model (GSECs) and of the earlier MTZ model",
    )
    parser.add_argument("--bound-seeds", type=int, default=1)
    parser.add_argument("--bound-seconds", type=float, default=10.0)
    parser.add_argument(
        "--sections",
        default="optimality,bounds,overshoot,stop",
        help="which parts to run (a comma list of optimality, bounds, overshoot, stop)",
    )
    parser.add_argument("--out", default="benchmarks/results/milp.md")
    args = parser.parse_args()
    options = json.loads(args.options)
    from uavmrta.mission import example_path, load_mission
    from uavmrta.planning.mission_problem import problem_from_mission

    warm, _ = problem_from_mission(load_mission(example_path("laugui")))
    for solver in ("ga-paper", "ga-lns", "milp"):
        solve(warm, solver=solver)  # compile the numba kernels, load HiGHS, outside timings
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False
    ).stdout.strip()
    lines = [
        "# MILP benchmark",
        "",
        f"Command: `python benchmarks/milp.py {' '.join(sys.argv[1:])}` at commit {commit}, "
        f"{time.strftime('%Y-%m-%d')}.",
        f"Machine: {platform.machine()}, {_cores()} cores (other processes may run on the "
        f"other core), Python {platform.python_version()}, {platform.platform()}.",
        "Wall times include the warm start and the model building. Every plan passed the checker.",
        "",
    ]
    sections = set(args.sections.split(","))
    if "optimality" in sections:
        lines += optimality(args.seeds, args.seconds, options)
    if args.compare and "optimality" in sections:
        lines += ["## The arc model on the same cases (summary lines)", ""]
        for label, other in (
            ("arcs with GSECs", {"formulation": "arcs"}),
            ("arcs with MTZ, warm start 20% (the earlier model)", EARLIER),
        ):
            lines += [f"{label}: " + optimality(args.seeds, args.seconds, other)[-2], ""]
    if "bounds" in sections:
        lines += bounds(args.bound_seeds, args.bound_seconds, options)
    if "overshoot" in sections:
        lines += overshoot(args.overshoot_seeds, options)
    if "stop" in sections:
        lines += stop_latency(options)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines))
    print(out.read_text())


def _cores() -> int:
    import os

    return os.cpu_count() or 1


def _number(value: float | None, spec: str) -> str:
    """Return ``value`` formatted, or "-" where the MILP has none (no bound: no gap either)."""
    return "-" if value is None else format(value, spec)


if __name__ == "__main__":
    main()
