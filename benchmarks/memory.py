"""Time and memory of the shortest-path step, and the estimate `site_costs` refuses by.

Each case runs in a fresh process (peak RSS is a high-water mark): build a random mission of the
planning benchmark's kind, measure the peak RSS growth of `site_costs`, and print it beside
`uavmrta.costs.memory.shortest_path_bytes`. The estimate must never be below the measurement
(else a mission could pass the check and still run out of memory) and should not be far above it
(else missions that fit would be refused).

    python benchmarks/memory.py            # the default cases, a few minutes
    python benchmarks/memory.py 1000:50:4  # size:sites:robots
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
from pathlib import Path

CASES = (
    "300:40:4",
    "500:50:4",
    "1000:50:4",
    "1000:100:4",
    "2000:2:4",
    "300:200:20",
    "2000:200:20",
    "1000:500:20",
)

_CHILD = """
import json, resource, sys, time
sys.path.insert(0, {bench!r})
from planning import random_mission
from uavmrta.costs import site_costs
from uavmrta.costs.dijkstra import search_threads
from uavmrta.costs.memory import shortest_path_bytes
from uavmrta.mission.load import build_mission
size, sites, robots = {size}, {sites}, {robots}
mission = build_mission(random_mission(0, sites, sites * 2, robots, size=size))
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
started = time.perf_counter()
cpu = time.process_time()
costs = site_costs(mission)
seconds = time.perf_counter() - started
cpu = time.process_time() - cpu
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - before
maps = len(set(costs.robot_map.tolist()))
threads = search_threads()
estimate = shortest_path_bytes(size, size, len(mission.sites), maps, len(mission.robots), threads)
print(json.dumps({{"maps": maps, "peak": peak, "estimate": estimate, "seconds": seconds, "cpu": cpu, "threads": threads}}))
"""


def measure(size: int, sites: int, robots: int) -> dict[str, float]:
    """Return the peak RSS growth, the estimate (bytes) and the time of one case."""
    code = _CHILD.format(bench=str(Path(__file__).parent), size=size, sites=sites, robots=robots)
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=3600
    )
    return dict(json.loads(done.stdout.strip().splitlines()[-1]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cases", nargs="*", default=list(CASES), help="size:sites:robots")
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {platform.system()}, Python {platform.python_version()}")
    print(
        "| map | sites | robots | maps | threads | peak RSS MB | estimate MB | estimate / peak "
        "| wall s | CPU s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for case in args.cases:
        size, sites, robots = (int(x) for x in case.split(":"))
        m = measure(size, sites, robots)
        print(
            f"| {size} x {size} | {sites} | {robots} | {m['maps']:.0f} | {m['threads']:.0f} | "
            f"{m['peak'] / 1e6:.0f} | {m['estimate'] / 1e6:.0f} | {m['estimate'] / m['peak']:.2f} "
            f"| {m['seconds']:.1f} | {m['cpu']:.1f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
