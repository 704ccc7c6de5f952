"""Batch simulator benchmark (run by hand): real-time factor of whole plans at a 50 Hz step.

    python benchmarks/sim.py [--dt 0.02] [--repeat 3] [--seed 0] [--baseline REV]

Three plans: the Laugui example planned MinMax (4 UAVs, the plan `uavmrta plan --objective minmax`
writes) and random missions of 20 robots on an 80 x 80 grid and of 100 robots on a 200 x 200 grid
of 10 m cells (`ring_mission`), planned MinMax with the default solver so that all fly at once.
Each plan is flown with GPS noise in calm air; the real-time factor is simulated time over
wall-clock time, best of ``--repeat`` runs, after a short warm-up run that loads or compiles the
numba kernels; the CPU time of the best run is shown too (the machine is shared: wall time moves
with the load, CPU time much less). Planning is not timed.

``--baseline REV``: also fly each plan with the simulator of git revision REV (its ``src/``
exported to a temporary folder by ``git archive``, run in a subprocess on the same plan file),
so that before and after are measured in one run, one plan after the other.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from uavmrta.mission import example_path, load_mission
from uavmrta.mission.load import build_mission
from uavmrta.mission.model import Mission
from uavmrta.mission.schema import MissionSpec
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.planning.planner import plan_mission
from uavmrta.sim.simulator import simulate


def ring_mission(seed: int, robots: int = 20, size: int = 80) -> MissionSpec:
    """Return a random mission whose MinMax plan flies every robot at once.

    Like `benchmarks/planning.py`'s random missions (10 m cells, random circular obstacles, two
    or three measurements per site out of four) but with the depot in the
    middle of a clear area, one site per robot on a ring around it, and cost factors within 5 %:
    every round trip costs about the same, so MinMax gives each robot its own site and all of
    them fly together (on uniform random sites MinMax leaves half the robots at the depot).
    """
    rng = np.random.default_rng(seed)
    centre = size // 2
    ring = 0.35 * size
    sites: list[dict[str, Any]] = [{"id": "depot", "cell": [centre, centre], "depot": True}]
    cells = {(centre, centre)}
    measurements = ["m1", "m2", "m3", "m4"]
    for n in range(robots):
        angle = 2.0 * np.pi * (n + rng.uniform(-0.2, 0.2)) / robots
        r = ring * rng.uniform(0.97, 1.03)
        cell = (int(centre + r * np.cos(angle)), int(centre + r * np.sin(angle)))
        if cell in cells:
            continue
        cells.add(cell)
        chosen = sorted(rng.choice(4, size=int(rng.integers(2, 4)), replace=False).tolist())
        sites.append(
            {
                "id": f"s{n + 1}",
                "cell": list(cell),
                "measurements": [measurements[q] for q in chosen],
            }
        )
    obstacles = []
    while len(obstacles) < 12:
        x, y, radius = rng.uniform(5, size - 5), rng.uniform(5, size - 5), rng.uniform(1.5, 3.5)
        if all((x - cx) ** 2 + (y - cy) ** 2 > (radius + 3) ** 2 for cx, cy in cells) and (
            (x - centre) ** 2 + (y - centre) ** 2 > (radius + 8) ** 2
        ):
            obstacles.append({"circle": [x, y], "radius": radius, "units": "cells"})
    robot_list = [
        {"id": f"r{k + 1}", "sensors": measurements, "cost_factor": float(rng.uniform(0.95, 1.05))}
        for k in range(robots)
    ]
    return MissionSpec.model_validate(
        {
            "name": f"ring-{robots}-{seed}",
            "map": {
                "size": [size, size],
                "cell_size": 10.0,
                "connectivity": 8,
                "georef": {"latitude": 49.49, "longitude": 0.11},
            },
            "obstacles": obstacles,
            "measurements": [{"id": m} for m in measurements],
            "sites": sites,
            "robots": robot_list,
        }
    )


def minmax_plan(mission: Mission) -> MissionPlan:
    """Return the MinMax plan of a mission, seed 0, default solver."""
    return plan_mission(mission, objective="minmax", seed=0)


def machine() -> str:
    """Return a one-line description of this machine and Python."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numba

    return (
        f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"numpy {np.__version__}, numba {numba.__version__}"
    )


def timed_flights(plan_path: Path, seed: int, dt: float, repeat: int) -> dict[str, float]:
    """Return the best wall and CPU time of ``repeat`` flights of a plan file, and its summary's
    simulated time, tasks and statuses (after a 2 s warm-up flight)."""
    plan, _ = MissionPlan.load_flyable(plan_path)
    logging.disable(logging.WARNING)  # the warm-up's timeouts are expected
    simulate(plan, seed=seed, dt=dt, max_time_s=2.0)
    logging.disable(logging.NOTSET)
    best: tuple[float, float] = (float("inf"), float("inf"))
    summary: dict[str, Any] = {}
    for _ in range(repeat):
        wall, cpu = time.perf_counter(), time.process_time()
        summary = simulate(plan, seed=seed, dt=dt).summary
        best = min(best, (time.perf_counter() - wall, time.process_time() - cpu))
    statuses = sorted({r["status"] for r in summary["robots"].values()})
    return {
        "wall_s": best[0],
        "cpu_s": best[1],
        "simulated_s": summary["simulated_time_s"],
        "uavs": len(summary["robots"]),
        "tasks": f"{summary['tasks_performed']}/{summary['tasks_planned']}",
        "status": ", ".join(statuses),
    }  # type: ignore[dict-item]


def baseline_flights(
    src: Path, plan_path: Path, seed: int, dt: float, repeat: int
) -> dict[str, Any]:
    """Return `timed_flights` of a plan file run with the package in ``src`` (a subprocess)."""
    code = (
        "import json, sys; sys.path.insert(0, sys.argv[1]); sys.path.insert(0, sys.argv[2]);"
        "from sim import timed_flights; from pathlib import Path;"
        "print(json.dumps(timed_flights(Path(sys.argv[3]), int(sys.argv[4]),"
        " float(sys.argv[5]), int(sys.argv[6]))))"
    )
    env = {**os.environ, "PYTHONPATH": str(src)}
    out = subprocess.run(
        [sys.executable, "-c", code, str(src), str(Path(__file__).parent), str(plan_path),
         str(seed), str(dt), str(repeat)],
        env=env, check=True, capture_output=True, text=True,
    )  # fmt: skip
    return dict(json.loads(out.stdout.strip().splitlines()[-1]))


def export_source(rev: str, folder: Path) -> Path:
    """Return the ``src`` folder of git revision ``rev``, exported into ``folder``."""
    root = Path(__file__).resolve().parent.parent
    archive = subprocess.run(
        ["git", "-C", str(root), "archive", rev, "src"], check=True, capture_output=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder / "src"


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--dt", type=float, default=0.02, help="step, s (default 0.02: 50 Hz)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per plan, best is kept")
    parser.add_argument("--seed", type=int, default=0, help="simulation seed")
    parser.add_argument("--baseline", help="git revision to measure too (before)")
    parser.add_argument("--only", help="fly only the plans whose name contains this")
    args = parser.parse_args()
    print(f"# {machine()}")
    print(f"# dt = {args.dt} s, seed {args.seed}, best of {args.repeat}")

    missions = {
        "laugui minmax": lambda: load_mission(example_path()),
        "random ring, 20 robots": lambda: build_mission(ring_mission(0)),
        "random ring, 100 robots": lambda: build_mission(ring_mission(0, robots=100, size=200)),
    }
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        src = export_source(args.baseline, folder) if args.baseline else None
        head = "| plan | UAVs | simulated s | tasks | status |"
        rule = "|---|---|---|---|---|"
        if src is not None:
            head += " before: wall s | before: CPU s | before: RTF |"
            rule += "---|---|---|"
        print(f"\n{head} after: wall s | after: CPU s | after: RTF | after: RTF (CPU) |")
        print(f"{rule}---|---|---|---|")
        for name, make in missions.items():
            if args.only and args.only not in name:
                continue
            plan_path = minmax_plan(make()).save(folder / f"{name.replace(' ', '_')}.json")
            row = timed_flights(plan_path, args.seed, args.dt, args.repeat)
            line = f"| {name} | {row['uavs']} | {row['simulated_s']:.1f} | {row['tasks']} | "
            line += f"{row['status']} |"
            if src is not None:
                before = baseline_flights(src, plan_path, args.seed, args.dt, args.repeat)
                line += (
                    f" {before['wall_s']:.2f} | {before['cpu_s']:.2f} | "
                    f"{before['simulated_s'] / before['wall_s']:.0f}x |"
                )
            sim_s = row["simulated_s"]
            line += (
                f" {row['wall_s']:.3f} | {row['cpu_s']:.3f} | {sim_s / row['wall_s']:.0f}x | "
                f"{sim_s / row['cpu_s']:.0f}x |"
            )
            print(line, flush=True)


if __name__ == "__main__":
    main()
