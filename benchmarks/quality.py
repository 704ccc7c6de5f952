"""Solution-quality benchmark (run by hand): every solver at equal wall time, against the MILP.

    python benchmarks/quality.py [--seeds N] [--sizes 10,20,50,100] [--seconds 1,2,10,10]
                                 [--out benchmarks/results/quality]

``--tsplib FILE ... [--salesmen 2,3,5,7] --seconds 10`` runs the MinMax mTSP of TSPLIB EUC_2D
files instead (mTSPLib's eil51, berlin52, eil76, rat99; not in the repository: supply them).

``--sizes 300,1000 --seconds 10,10`` runs the large cases (issue 18, item 5): Euclidean, 600
and 2000 tasks, 15 and 20 robots, both objectives, ga-lns against OR-Tools and PyVRP only (see
`LARGE_SITES`).

The seeded suite (issue 3, item 3): the paper-size Laugui mission and random missions of 10
("paper-size"), 20, 50 and 100 sites with about two tasks per site over four measurement types,
4, 8 and 12 robots with two or three sensors and cost factors in [0.8, 1.2]; both objectives;
without budgets and with one budget for every robot (1.1 times the longest route of a quick
MinMax plan, so a plan exists); costs from a 200 x 200 grid with 40 random obstacles (Dijkstra,
8-connected) or Euclidean between random points; and the pure MinMax multiple-TSP (every robot
carries every sensor, one task per site, Euclidean, one cost factor) with 2, 3 and 4 robots on
20, 50 and 100 points: few enough that the answer is not simply the round trip to the farthest
point, which more robots make it (the case was degenerate with 8 and 12).

Every solver gets the same wall time for an instance (``--seconds``, by size); ``ga-paper`` runs
its fixed generations (it is faster than the limit everywhere). Every plan goes through the
checker (`uavmrta.planning.planner.solve`). The MILP's dual bound is the reference: gap =
(objective - bound) / objective, 0 when the MILP proved its optimum. "vs ortools" and "vs pyvrp"
are objective ratios (below 1: better than the peer). Writes ``OUT.csv`` and ``OUT.md``.
"""

from __future__ import annotations

import argparse
import csv
import math
import platform
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uavmrta.errors import InfeasibleError
from uavmrta.mission import example_path, load_mission
from uavmrta.mission.load import build_mission
from uavmrta.planning.mission_problem import problem_from_mission
from uavmrta.planning.planner import solve
from uavmrta.planning.problem import Objective, ProblemData

sys.path.insert(0, str(Path(__file__).parent))
from planning import random_mission  # the planning benchmark's grid missions

SOLVERS = ("ga-paper", "ga-lns", "milp", "ortools", "pyvrp")
MTSP_ROBOTS = {20: 2, 50: 3, 100: 4}
LARGE_SITES = 300
"""From this size the suite holds the Euclidean cases only (a grid mission's budget comes from a
ga-paper plan, minutes at 1000 sites), and the MILP and ga-paper do not run (the arc model
alone would hold 20 million columns at 1000 sites; ga-paper's fixed generations take minutes)."""
LARGE_SOLVERS = ("ga-lns", "ortools", "pyvrp")


@dataclass(frozen=True)
class Case:
    name: str
    group: str
    problem: ProblemData
    seconds: float


def euclidean(seed: int, sites: int, robots: int, objective: Objective, mtsp: bool) -> ProblemData:
    """Return a random Euclidean problem (site 0 the depot), or the pure MinMax mTSP."""
    rng = np.random.default_rng(10_000 + seed)
    xy = rng.uniform(0, 2000, size=(sites + 1, 2))
    distance = np.linalg.norm(xy[:, None] - xy[None, :], axis=2)
    measurements = 1 if mtsp else 4
    if mtsp:
        carries = np.ones((robots, 1), dtype=bool)
        factor = np.ones(robots)
        task_site = np.arange(1, sites + 1)
        task_measurement = np.zeros(sites, dtype=np.int64)
    else:
        carries = np.zeros((robots, measurements), dtype=bool)
        for k in range(robots):
            carries[k, rng.choice(measurements, size=int(rng.integers(2, 4)), replace=False)] = True
            carries[k, k % measurements] = True
        factor = rng.uniform(0.8, 1.2, size=robots)
        task_site = np.repeat(np.arange(1, sites + 1), 2)
        task_measurement = np.concatenate(
            [rng.choice(measurements, size=2, replace=False) for _ in range(sites)]
        )
    return ProblemData.build(
        name=f"{'mtsp' if mtsp else 'euclid'}-{sites}-{robots}r-s{seed}",
        objective=objective,
        cost=distance[None] * factor[:, None, None],
        carries=carries,
        task_site=task_site,
        task_measurement=task_measurement,
        budget=np.full(robots, np.inf),
        site_ids=tuple(f"s{i}" for i in range(sites + 1)),
        robot_ids=tuple(f"r{k}" for k in range(robots)),
        measurement_ids=tuple(f"m{q}" for q in range(measurements)),
    )


def tsplib_problem(path: Path, salesmen: int) -> ProblemData:
    """Return the MinMax mTSP of a TSPLIB EUC_2D file (mTSPLib's convention: node 1 the depot,
    distances rounded to the nearest integer, every salesman the same); SystemExit naming the
    file and the problem when it cannot be read."""
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise SystemExit(f"{path}: cannot read the TSPLIB file ({exc.strerror})") from exc
    header: dict[str, str] = {}
    coords: list[tuple[float, float]] = []
    section = False
    for number, line in enumerate(lines, start=1):
        text = line.strip()
        if not text or text == "EOF":
            continue
        if text.startswith("NODE_COORD_SECTION"):
            section = True
        elif section:
            fields = text.split()
            try:
                coords.append((float(fields[1]), float(fields[2])))
            except (IndexError, ValueError):
                raise SystemExit(f"{path}:{number}: not a coordinate line: {text!r}") from None
        elif ":" in text:
            key, value = text.split(":", 1)
            header[key.strip().upper()] = value.strip()
    if header.get("EDGE_WEIGHT_TYPE", "EUC_2D") != "EUC_2D":
        raise SystemExit(f"{path}: EDGE_WEIGHT_TYPE {header['EDGE_WEIGHT_TYPE']}, not EUC_2D")
    if len(coords) < 3:
        raise SystemExit(f"{path}: {len(coords)} nodes in NODE_COORD_SECTION, at least 3 needed")
    xy = np.array(coords)
    distance = np.floor(np.linalg.norm(xy[:, None] - xy[None], axis=2) + 0.5)  # TSPLIB's nint
    sites = len(coords) - 1
    return ProblemData.build(
        name=f"{header.get('NAME', path.stem)}-m{salesmen}",
        objective="minmax",
        cost=np.repeat(distance[None], salesmen, axis=0),
        carries=np.ones((salesmen, 1), dtype=bool),
        task_site=np.arange(1, sites + 1),
        task_measurement=np.zeros(sites, dtype=np.int64),
        budget=np.full(salesmen, np.inf),
        site_ids=tuple(f"n{i + 1}" for i in range(sites + 1)),
        robot_ids=tuple(f"r{k}" for k in range(salesmen)),
        measurement_ids=("visit",),
    )


def tsplib_cases(paths: list[str], salesmen: list[int], seconds: float) -> list[Case]:
    """Return the MinMax mTSP cases of user-supplied TSPLIB files (mTSPLib: eil51, berlin52,
    eil76, rat99 with 2, 3, 5 and 7 salesmen); the files are not in the repository."""
    return [
        Case(f"{problem.name}-minmax", "mtsplib", problem, seconds)
        for path in paths
        for m in salesmen
        for problem in [tsplib_problem(Path(path), m)]
    ]


def with_budget(problem: ProblemData) -> ProblemData:
    """Return the problem with a budget for every robot: 1.1 x a quick MinMax plan's longest."""
    _, report = solve(problem.with_objective("minmax"), solver="ga-paper")
    budget = np.full(problem.num_robots, 1.1 * report.objective_value)
    return problem.replaced(name=problem.name + "-budget", budget=budget)


def suite(seeds: int, sizes: list[int], seconds: list[float]) -> list[Case]:
    """Return the seeded suite."""
    cases: list[Case] = []
    laugui = load_mission(example_path("laugui"))
    for objective in ("minsum", "minmax"):
        problem, _ = problem_from_mission(laugui, objective=objective)
        cases.append(Case(f"laugui-{objective}", "paper", problem, seconds[0]))
    robots_of = {10: 4, 20: 4, 50: 8, 100: 12, 300: 15, 1000: 20}
    for size, limit in zip(sizes, seconds, strict=True):
        group = "paper" if size <= 10 else f"{size}"
        robots = robots_of.get(size, 8)
        if size >= LARGE_SITES:
            for seed in range(seeds):
                for objective in ("minsum", "minmax"):
                    q = euclidean(seed, size, robots, objective, mtsp=False)  # type: ignore[arg-type]
                    cases.append(Case(f"{q.name}-{objective}", group, q, limit))
            continue
        for seed in range(seeds):
            grid_mission = build_mission(random_mission(seed, size + 1, 2 * size, robots))
            grid, _ = problem_from_mission(grid_mission, objective="minsum")
            grid = grid.replaced(name=f"grid-{size}-{robots}r-s{seed}")
            for base in (grid, euclidean(seed, size, robots, "minsum", mtsp=False)):
                for budgeted in (False, True):
                    p = with_budget(base) if budgeted else base
                    for objective in ("minsum", "minmax"):
                        q = p.with_objective(objective)  # type: ignore[arg-type]
                        cases.append(Case(f"{q.name}-{objective}", group, q, limit))
            if size >= 20:
                salesmen = MTSP_ROBOTS.get(size, max(2, size // 25))
                mtsp = euclidean(seed, size, salesmen, "minmax", mtsp=True)
                cases.append(Case(f"{mtsp.name}-minmax", "mtsp", mtsp, limit))
    return cases


class TimeToBest:
    """A progress callback noting when the best value a solver reports last improved.

    The solvers report their best after each generation or chunk of moves (the peers and the
    MILP only at the end), so this is the time to the best plan within that granularity.
    """

    def __init__(self, started: float) -> None:
        self.started = started
        self.best = math.inf
        self.seconds: float | str = ""

    def __call__(self, _fraction: float, value: float) -> None:
        if value < self.best - 1e-9 * max(1.0, abs(value)):
            self.best = value
            self.seconds = round(time.perf_counter() - self.started, 3)


def run_case(case: Case, solvers: list[str]) -> list[dict[str, object]]:
    """Return one row per solver for the case, every plan checked."""
    rows = []
    for solver in solvers:
        if solver == "pyvrp" and case.problem.objective == "minmax":
            continue
        if case.problem.num_sites - 1 >= LARGE_SITES and solver not in LARGE_SOLVERS:
            continue
        limit = None if solver in ("ga-paper",) else case.seconds
        started = time.perf_counter()
        row: dict[str, object] = {
            "case": case.name,
            "group": case.group,
            "objective": case.problem.objective,
            "sites": case.problem.num_sites - 1,
            "tasks": case.problem.num_tasks,
            "robots": case.problem.num_robots,
            "seconds": case.seconds,
            "solver": solver,
        }
        watch = TimeToBest(started)
        try:
            result, report = solve(
                case.problem, solver=solver, seed=0, time_limit=limit, progress=watch
            )
            assert report.ok
            row["to_best_s"] = watch.seconds
            row["value"] = report.objective_value
            row["status"] = result.stats.get("status", "")
            row["bound"] = result.stats.get("objective_bound", "")
        except InfeasibleError as exc:
            row["value"] = math.nan
            row["status"] = f"no plan: {exc}"[:80]
        row["wall_s"] = round(time.perf_counter() - started, 3)
        rows.append(row)
        print(f"{case.name} {solver} {row['value']} {row['wall_s']}s", flush=True)
    return rows


def markdown(rows: list[dict[str, object]], solvers: list[str], header: str) -> str:
    """Return the table by case and a summary by group."""
    by_case: dict[str, dict[str, dict[str, object]]] = {}
    for row in rows:
        by_case.setdefault(str(row["case"]), {})[str(row["solver"])] = row
    lines = [
        header,
        "",
        "| case | s | "
        + " | ".join(solvers)
        + " | MILP status | MILP s | best bound | ga-lns gap | ga-lns to best (s) | ga-lns/ortools"
        " | ga-lns/pyvrp |",
        "|" + "---|" * (len(solvers) + 9),
    ]
    summary: dict[str, dict[str, list[float]]] = {}
    for name, cells in by_case.items():
        value = {s: float(cells[s]["value"]) if s in cells else math.nan for s in solvers}  # type: ignore[arg-type]
        milp = cells.get("milp", {})
        bound = milp.get("bound", "")
        bound_f = float(bound) if bound not in ("", None) else math.nan  # type: ignore[arg-type]
        best = value.get("ga-lns", math.nan)
        gap = (best - bound_f) / best if best > 0 and math.isfinite(bound_f) else math.nan
        r_or = best / value["ortools"] if value.get("ortools", 0) > 0 else math.nan
        r_pv = best / value["pyvrp"] if value.get("pyvrp", 0) > 0 else math.nan
        group = f"{next(iter(cells.values()))['group']} {next(iter(cells.values()))['objective']}"
        s = summary.setdefault(group, {"gap": [], "or": [], "pv": [], "opt": []})
        s["gap"].append(gap)
        s["or"].append(r_or)
        s["pv"].append(r_pv)
        s["opt"].append(1.0 if milp.get("status") == "optimal" else 0.0)
        fmt = lambda v: "-" if not math.isfinite(v) else f"{v:.1f}"  # noqa: E731
        ratio = lambda v: "-" if not math.isfinite(v) else f"{v:.3f}"  # noqa: E731
        lines.append(
            f"| {name} | {next(iter(cells.values()))['seconds']} | "
            + " | ".join(fmt(value[s_]) for s_ in solvers)
            + f" | {milp.get('status', '-')} | {milp.get('wall_s', '-')} | {fmt(bound_f)} | "
            + ("-" if not math.isfinite(gap) else f"{100 * gap:.1f}%")
            + f" | {cells.get('ga-lns', {}).get('to_best_s', '-')}"
            + f" | {ratio(r_or)} | {ratio(r_pv)} |"
        )
    lines += [
        "",
        "Summary by group (means over cases; ratios below 1: ga-lns better):",
        "",
        "| group | cases | MILP optimal | ga-lns gap to bound | ga-lns/ortools | ga-lns/pyvrp |",
        "|---|---|---|---|---|---|",
    ]
    for group, s in summary.items():

        def mean(values: list[float]) -> str:
            finite = [v for v in values if math.isfinite(v)]
            return f"{np.mean(finite):.3f}" if finite else "-"

        lines.append(
            f"| {group} | {len(s['gap'])} | {int(sum(s['opt']))}/{len(s['opt'])} | "
            f"{mean(s['gap'])} | {mean(s['or'])} | {mean(s['pv'])} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--sizes", default="10,20,50,100")
    parser.add_argument("--seconds", default="1,2,10,10")
    parser.add_argument("--solvers", default=",".join(SOLVERS))
    parser.add_argument(
        "--tsplib",
        nargs="*",
        default=[],
        help="TSPLIB EUC_2D files (e.g. mTSPLib's eil51.tsp): their MinMax mTSP cases only",
    )
    parser.add_argument("--salesmen", default="2,3,5,7")
    parser.add_argument("--out", default="benchmarks/results/quality")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    seconds = [float(s) for s in args.seconds.split(",")]
    solvers = args.solvers.split(",")
    warm, _ = problem_from_mission(load_mission(example_path("laugui")))
    for solver in ("ga-paper", "ga-lns"):
        solve(warm, solver=solver)  # compile the numba kernels outside the timings
    if args.tsplib:
        salesmen = [int(m) for m in args.salesmen.split(",")]
        cases = tsplib_cases(args.tsplib, salesmen, seconds[0])
    else:
        cases = suite(args.seeds, sizes, seconds)
    rows: list[dict[str, object]] = []
    for case in cases:
        rows += run_case(case, solvers)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fields = [
        "case",
        "group",
        "objective",
        "sites",
        "tasks",
        "robots",
        "seconds",
        "solver",
        "value",
        "status",
        "bound",
        "wall_s",
        "to_best_s",
    ]
    with out.with_suffix(".csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False
    ).stdout.strip()
    header = (
        "# Solution-quality benchmark\n\n"
        f"Command: `python benchmarks/quality.py {' '.join(sys.argv[1:])}` at commit {commit}.\n"
        f"Machine: {platform.machine()}, {_cores()} cores, Python {platform.python_version()}, "
        f"{platform.platform()}.\nObjective values; every plan passed the checker. Column s: "
        "the wall time every time-limited solver got (ga-paper runs its fixed generations)."
    )
    out.with_suffix(".md").write_text(markdown(rows, solvers, header))
    print(out.with_suffix(".md").read_text())


def _cores() -> int:
    import os

    return os.cpu_count() or 1


if __name__ == "__main__":
    main()
