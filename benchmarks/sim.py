"""Batch simulator benchmark (run by hand): real-time factor of whole plans at a 50 Hz step.

    python benchmarks/sim.py [--dt 0.02] [--repeat 3] [--seed 0]

Two plans: the Laugui example planned MinMax (4 UAVs, the plan `uavmrta plan --objective minmax`
writes) and a random mission of 20 robots on an 80 x 80 grid of 10 m cells (`ring_mission`),
planned MinMax with the default solver so that all 20 fly at once. Each plan is flown with GPS noise in calm air; the real-time factor is simulated time over
wall-clock time, best of ``--repeat`` runs, after a short warm-up run that loads or compiles the
numba kernels. Planning is not timed.
"""

from __future__ import annotations

import argparse
import logging
import os
import platform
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


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--dt", type=float, default=0.02, help="step, s (default 0.02: 50 Hz)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per plan, best is kept")
    parser.add_argument("--seed", type=int, default=0, help="simulation seed")
    args = parser.parse_args()
    print(f"# {machine()}")
    print(f"# dt = {args.dt} s, seed {args.seed}, best of {args.repeat}")

    plans = {
        "laugui minmax": minmax_plan(load_mission(example_path())),
        "random ring, 20 robots": minmax_plan(build_mission(ring_mission(0))),
    }
    first = next(iter(plans.values()))
    logging.disable(logging.WARNING)  # the warm-up's timeouts are expected
    simulate(first, seed=args.seed, dt=args.dt, max_time_s=2.0)
    logging.disable(logging.NOTSET)

    print("\n| plan | UAVs | simulated s | wall s | real-time factor | tasks | status |")
    print("|---|---|---|---|---|---|---|")
    for name, plan in plans.items():
        walls = []
        for _ in range(args.repeat):
            started = time.perf_counter()
            result = simulate(plan, seed=args.seed, dt=args.dt)
            walls.append(time.perf_counter() - started)
        s = result.summary
        wall = min(walls)
        statuses = sorted({r["status"] for r in s["robots"].values()})
        print(
            f"| {name} | {len(s['robots'])} | {s['simulated_time_s']:.1f} | {wall:.2f} | "
            f"{s['simulated_time_s'] / wall:.0f}x | {s['tasks_performed']}/{s['tasks_planned']} | "
            f"{', '.join(statuses)} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
