"""Time-limit benchmark (run by hand): does every solver stop within 5% of ``--time-limit``?

    python benchmarks/time_limits.py [--sizes 10,20,50,100] [--limits 1,2,5]
                                     [--solvers ga-paper,ga-lns,milp,ortools,pyvrp,brute-force]
                                     [--commands 3] [--out benchmarks/results/time_limits.md]

What is timed is what the user waits for: the wall time of `uavmrta.planning.planner.solve`
(solver and checker) divided by the limit. Problems come from the solution-quality suite
(``benchmarks/quality.py``, seed 0): per size, the grid mission with MinSum and no budget, and the
Euclidean one with budgets and MinMax (PyVRP, MinSum only, gets the Euclidean one with budgets and
MinSum instead). ``ga-paper`` runs with a million generations, so that the limit, not its fixed
generation count, ends it. ``brute-force`` refuses all of these; it is timed on the largest
Euclidean problem it accepts. Each solver first solves a small problem untimed, so numba's
compilation (cached after the first run on a machine) is not counted. A ratio above 1.05 is an
overshoot beyond the 5% allowed; far below 1, a solver that stopped early (a MILP proving its
optimum, say). The machine's load average is printed: other processes on the two cores make
every solver slower, not only this one. Then the stop latency on the largest problems: how
long each solver takes to return once asked to stop (what the first Ctrl-C does).

Last, the whole command as a user times it (``--commands`` repetitions, warm kernel cache):
the wall time of ``uavmrta plan --time-limit L`` on the bundled example, started as a
subprocess through the ``uavmrta`` console script found on PATH (with this checkout's ``src``
first on PYTHONPATH), against L, with the split the plan records (start-up, solver, reserve);
and the wall time of ``uavmrta run`` (two plans, two plans with the other cost model, two
flights, figures).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from uavmrta.errors import InfeasibleError
from uavmrta.planning.planner import solve
from uavmrta.planning.problem import ProblemData

sys.path.insert(0, str(Path(__file__).parent))
from quality import euclidean, suite  # the solution-quality suite

SOLVERS = ("ga-paper", "ga-lns", "milp", "ortools", "pyvrp", "brute-force")
GA_UNBOUNDED = {"generations": 1_000_000}
ALLOWED = 1.05
STOP_LIMIT = 30.0


def cases(sizes: list[int]) -> list[ProblemData]:
    """Return two problems per size: grid MinSum (no budget), Euclidean with budgets MinMax."""
    chosen = []
    for case in suite(1, sizes, [1.0] * len(sizes)):
        name = case.problem.name
        if name.startswith("grid-") and "budget" not in name and case.problem.objective == "minsum":
            chosen.append(case.problem)
        if name.startswith("euclid-") and "budget" in name and case.problem.objective == "minmax":
            chosen.append(case.problem)
    return chosen


def brute_force_case() -> ProblemData:
    """Return the largest Euclidean problem of the suite's kind that brute force accepts."""
    from uavmrta.planning.solvers.brute_force import MAX_ASSIGNMENTS

    best = None
    for sites in range(3, 9):
        for robots in (2, 3):
            p = euclidean(0, sites, robots, "minsum", mtsp=False)
            count = 1
            for t in range(p.num_tasks):
                count *= int(p.capable[:, t].sum())
            if count <= MAX_ASSIGNMENTS and (best is None or count > best[0]):
                best = (count, p)
    assert best is not None
    return best[1]


def timed(problem: ProblemData, solver: str, limit: float) -> dict[str, object]:
    """Return one measurement: wall time of solve over the limit, and how the solver ended."""
    options = GA_UNBOUNDED if solver == "ga-paper" else None
    started = time.perf_counter()
    try:
        result, report = solve(problem, solver=solver, seed=0, time_limit=limit, options=options)
        assert report.ok
        ended = f"{report.objective_value:.6g}"
        if result.stats.get("status"):
            ended += f" ({result.stats['status']})"
        if result.stats.get("complete") is False:  # brute force stopped by the limit
            ended += f" (tried {result.stats['tried']} of {result.stats['assignments']})"
    except InfeasibleError as exc:
        ended = f"no plan: {exc}"[:60]
    wall = time.perf_counter() - started
    return {"wall_s": wall, "ratio": wall / limit, "ended": ended}


def stop_latency(problem: ProblemData, solver: str, after: float = 1.0) -> dict[str, object]:
    """Return how long ``solve`` takes to return once ``stop`` is set ``after`` s into it.

    The time limit is ``STOP_LIMIT`` s, so a solver that ignores the stop shows as such.
    """
    options = GA_UNBOUNDED if solver == "ga-paper" else None
    stop = threading.Event()
    timer = threading.Timer(after, stop.set)
    started = time.perf_counter()
    timer.start()
    try:
        result, _ = solve(
            problem, solver=solver, seed=0, time_limit=STOP_LIMIT, options=options, stop=stop
        )
        ended = "interrupted" if result.interrupted else "ran to its end"
    except KeyboardInterrupt:
        ended = "no plan yet (KeyboardInterrupt)"
    except InfeasibleError as exc:
        ended = f"no plan: {exc}"[:60]
    finally:
        timer.cancel()
    return {"latency_s": time.perf_counter() - started - after, "ended": ended}


def warm_up(solvers: list[str]) -> None:
    """Solve a small problem with every solver once, so that compilation is not timed."""
    small = euclidean(1, 4, 2, "minsum", mtsp=False)
    for solver in solvers:
        options = {"generations": 5} if solver == "ga-paper" else None
        with contextlib.suppress(InfeasibleError):
            solve(small, solver=solver, seed=0, time_limit=0.5, options=options)


def command(args: list[str], folder: Path) -> float:
    """Return the wall time of ``uavmrta ARGS`` run in ``folder``, as a subprocess."""
    program = shutil.which("uavmrta") or sys.executable
    argv = [program, *args] if program != sys.executable else [program, "-m", "uavmrta", *args]
    src = str(Path(__file__).resolve().parent.parent / "src")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([src, os.environ.get("PYTHONPATH", "")])}
    started = time.perf_counter()
    subprocess.run(argv, cwd=folder, env=env, check=True, capture_output=True)
    return time.perf_counter() - started


def whole_commands(limits: list[float], repeat: int) -> list[dict[str, object]]:
    """Return, per limit, the wall times of ``plan --time-limit`` (and the split the last
    plan recorded), then the wall times of ``run``; the first of each is run untimed so that
    the kernel cache is warm."""
    rows: list[dict[str, object]] = []
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        command(["plan", "--time-limit", "0.5", "--out", "warm.json"], folder)
        for limit in limits:
            walls = [
                command(["plan", "--time-limit", f"{limit:g}", "--out", "p.json"], folder)
                for _ in range(repeat)
            ]
            stats = json.loads((folder / "p.json").read_text())["solver"]["stats"]
            rows.append(
                {
                    "command": f"plan --time-limit {limit:g}",
                    "limit": limit,
                    "walls": walls,
                    "stats": stats,
                }
            )
            print(
                f"plan --time-limit {limit:g}: {', '.join(f'{w:.2f}' for w in walls)} s", flush=True
            )
        run_args = ["run", "--out", "run", "--overwrite"]
        command(run_args, folder)
        walls = [command(run_args, folder) for _ in range(repeat)]
        rows.append({"command": "run", "limit": None, "walls": walls, "stats": {}})
        print(f"run: {', '.join(f'{w:.2f}' for w in walls)} s", flush=True)
    return rows


def command_lines(rows: list[dict[str, object]], repeat: int) -> list[str]:
    """Return the Markdown table of `whole_commands`."""
    lines = [
        "",
        f"Whole commands (subprocess through `{shutil.which('uavmrta') or 'python -m uavmrta'}`, "
        f"warm kernel cache, bundled example, {repeat} runs each): wall time against the limit; "
        "the split is the last plan's solver stats.",
        "",
        "| command | wall s (median) | wall s (max) | max / limit | start-up s | solver s | "
        "reserve s |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        walls = list(row["walls"])  # type: ignore[call-overload]
        limit = row["limit"]
        stats: dict[str, float] = row["stats"]  # type: ignore[assignment]
        ratio = "-" if limit is None else f"{max(walls) / float(limit):.3f}"  # type: ignore[arg-type]
        split = [
            f"{stats[k]:.3f}" if k in stats else "-"
            for k in ("startup_s", "solver_time_s", "reserve_s")
        ]
        lines.append(
            f"| `{row['command']}` | {statistics.median(walls):.2f} | {max(walls):.2f} | "
            f"{ratio} | " + " | ".join(split) + " |"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="10,20,50,100")
    parser.add_argument("--limits", default="1,2,5")
    parser.add_argument("--solvers", default=",".join(SOLVERS))
    parser.add_argument("--commands", type=int, default=3, help="runs of each whole command")
    parser.add_argument("--out", default="benchmarks/results/time_limits.md")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    limits = [float(s) for s in args.limits.split(",")]
    solvers = args.solvers.split(",")
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False
    ).stdout.strip()
    dirty = subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=no"],
        capture_output=True,
        text=True,
        check=False,
    ).stdout.split()[1::2]  # the paths of "M path" lines
    load_before = os.getloadavg()
    warm_up(solvers)
    problems = cases(sizes)
    rows: list[dict[str, object]] = []
    for solver in solvers:
        if solver == "brute-force":
            chosen = [brute_force_case()]
        elif solver == "pyvrp":  # MinSum only: the Euclidean budgeted case with MinSum
            chosen = [p.with_objective("minsum") for p in problems]
        else:
            chosen = problems
        for problem in chosen:
            for limit in limits:
                row = {
                    "solver": solver,
                    "problem": problem.name,
                    "objective": problem.objective,
                    "tasks": problem.num_tasks,
                    "limit": limit,
                }
                row.update(timed(problem, solver, limit))
                rows.append(row)
                print(
                    f"{solver:11} {problem.name:28} {problem.objective} {limit:g} s: "
                    f"{row['wall_s']:.3f} s = {row['ratio']:.3f} x  {row['ended']}",
                    flush=True,
                )
    latencies = []
    largest = max(sizes)
    for solver in solvers:
        if solver == "brute-force":
            chosen = [brute_force_case()]
        else:
            chosen = [p for p in problems if p.num_sites - 1 == largest]
            if solver == "pyvrp":
                chosen = [p.with_objective("minsum") for p in chosen]
        for problem in chosen:
            row = {"solver": solver, "problem": problem.name, "objective": problem.objective}
            row.update(stop_latency(problem, solver))
            latencies.append(row)
            print(
                f"{solver:11} {problem.name:28} stop latency {row['latency_s']:.3f} s "
                f"{row['ended']}",
                flush=True,
            )
    commands = whole_commands(limits, args.commands) if args.commands > 0 else []
    load_after = os.getloadavg()
    lines = [
        "# Time-limit benchmark",
        "",
        f"Command: `python benchmarks/time_limits.py {' '.join(sys.argv[1:])}` at commit {commit}"
        + (f" (uncommitted changes in: {', '.join(dirty)})" if dirty else "")
        + ".",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, {platform.platform()}; load average (1, 5, 15 min) "
        f"{', '.join(f'{x:.2f}' for x in load_before)} before, "
        f"{', '.join(f'{x:.2f}' for x in load_after)} after.",
        "",
        "Wall time of `planner.solve` (solver and checker) over the time limit; the worst of "
        f"the problems of a size. Above {ALLOWED:g}: overshoot beyond 5%.",
        "",
        "| solver | tasks | " + " | ".join(f"{x:g} s" for x in limits) + " |",
        "|---|---|" + "---|" * len(limits),
    ]
    by_key: dict[tuple[str, int], dict[float, float]] = {}
    for row in rows:
        key = (str(row["solver"]), int(row["tasks"]))  # type: ignore[call-overload]
        cell = by_key.setdefault(key, {})
        limit, ratio = float(row["limit"]), float(row["ratio"])  # type: ignore[arg-type]
        cell[limit] = max(cell.get(limit, 0.0), ratio)
    for (solver, tasks), cell in by_key.items():
        values = [
            f"**{cell[x]:.3f}**" if cell.get(x, 0.0) > ALLOWED else f"{cell.get(x, 0.0):.3f}"
            for x in limits
        ]
        lines.append(f"| {solver} | {tasks} | " + " | ".join(values) + " |")
    lines += [
        "",
        f"Stop latency: the seconds from setting ``stop`` (1 s into a solve with a "
        f"{STOP_LIMIT:g} s limit, as the first Ctrl-C does) to `planner.solve` returning:",
        "",
        "| solver | problem | objective | latency s | ended |",
        "|---|---|---|---|---|",
    ]
    for row in latencies:
        lines.append(
            f"| {row['solver']} | {row['problem']} | {row['objective']} | "
            f"{row['latency_s']:.3f} | {row['ended']} |"
        )
    if commands:
        lines += command_lines(commands, args.commands)
    lines += [
        "",
        "Every measurement:",
        "",
        "| solver | problem | objective | limit s | wall s | ratio | objective value (status) |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['solver']} | {row['problem']} | {row['objective']} | {row['limit']:g} | "
            f"{row['wall_s']:.3f} | {row['ratio']:.3f} | {row['ended']} |"
        )
    text = "\n".join(lines) + "\n"
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
