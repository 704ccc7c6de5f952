"""Memory before the shortest-path step: estimated up front, refused with a message if it cannot fit.

The search (`uavmrta.costs.dijkstra`) holds, for the map it searches, the map, its free mask,
components and move masks with their temporaries (12 bytes per cell), and per search thread
the scratch arrays that thread's searches share (distances, predecessors, target marks, three
buckets, the touched list: 29 bytes per cell; the buckets are allocated whole but only their
first pages are touched on open maps), plus about 64 MB for the compiled kernel and its threads.
It keeps per distinct map the site x site distances and leg bounds (24 bytes per pair of sites)
and one leg per pair of sites at one byte per move; the robot x site x site cost matrix lives in
up to three float64 copies. So memory grows as cells + sites^2 x leg length, not sites x cells:
a 2000 x 2000 map with 200 sites needs about 0.45 GB on two threads, where Dijkstra over the
whole grid with predecessor trees (`scipy.sparse.csgraph`) needed about 10 GB.

A leg's length is not known before the search; the estimate takes nx + ny moves per leg (the
longest shortest path of an open map, 4-connected), about twice the mean on the benchmark's
maps. A maze whose legs wind longer than that can exceed the estimate by its legs' excess.

The limit is the least of what the machine will give: available memory (``MemAvailable``), a
cgroup memory limit (containers, CI runners), and the address-space and data-size limits
(``ulimit -v``, ``ulimit -d``) less what the process already holds.
"""

from __future__ import annotations

import os
import resource
from dataclasses import dataclass
from pathlib import Path

#: Bytes per cell of the map being searched, shared by its searches (see the module docstring).
MAP_BYTES_PER_CELL = 12
#: Scratch bytes per cell and search thread.
THREAD_BYTES_PER_CELL = 29
#: The compiled kernel, numba's runtime and the threads' stacks (measured: about 50 MB).
KERNEL_BYTES = 64_000_000
#: Bytes per ordered pair of sites kept per map: the distance and the leg's start and end.
PAIR_BYTES = 24
#: float64 copies of the robot x site x site cost matrix alive at once.
COST_COPIES = 3


@dataclass(frozen=True)
class MemoryLimit:
    """Bytes the process may still allocate, and what sets that limit, in words."""

    available: int
    source: str


def shortest_path_bytes(
    nx: int, ny: int, sites: int, maps: int, robots: int, threads: int = 1
) -> int:
    """Return the estimated peak bytes of `site_costs` for these sizes and search threads."""
    legs = sites * (sites - 1) // 2
    return (
        KERNEL_BYTES
        + (MAP_BYTES_PER_CELL + THREAD_BYTES_PER_CELL * threads) * nx * ny
        + maps * (PAIR_BYTES * sites * sites + legs * (nx + ny))
        + COST_COPIES * 8 * robots * sites * sites
    )


def memory_limit() -> MemoryLimit | None:
    """Return the tightest memory limit of this process, or None when none can be read."""
    limits = [
        *_meminfo(),
        *_cgroup_v2(),
        *_cgroup_v1(),
        *_rlimit(resource.RLIMIT_AS, "VmSize", "address-space limit (ulimit -v)"),
        *_rlimit(resource.RLIMIT_DATA, "VmData", "data-size limit (ulimit -d)"),
    ]
    if not limits:
        return _sysconf()
    return min(limits, key=lambda limit: limit.available)


def format_bytes(n: float) -> str:
    """Return ``n`` bytes for a person: ``13.1 GB``, ``850 MB``."""
    if n >= 1e9:
        return f"{n / 1e9:.1f} GB"
    return f"{n / 1e6:.0f} MB"


def _read(path: Path) -> str | None:
    try:
        return path.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError):
        return None


def _meminfo() -> list[MemoryLimit]:
    text = _read(Path("/proc/meminfo"))
    for line in (text or "").splitlines():
        name, _, value = line.partition(":")
        if name == "MemAvailable" and value.split()[1:] == ["kB"]:
            return [MemoryLimit(int(value.split()[0]) * 1024, "available memory (MemAvailable)")]
    return []


def _own_cgroup(controller: str) -> str | None:
    """Return this process's cgroup path for ``controller`` ("": the v2 unified hierarchy)."""
    # /proc/self/cgroup lines are "id:controllers:path"; v2's is "0::path".
    for line in (_read(Path("/proc/self/cgroup")) or "").splitlines():
        parts = line.split(":", 2)
        if (
            len(parts) == 3
            and controller in parts[1].split(",")
            and (controller or parts[0] == "0")
        ):
            return parts[2]
    return None


def _limit_less_usage(
    folder: Path, limit_file: str, usage_file: str, source: str
) -> list[MemoryLimit]:
    limit, usage = _read(folder / limit_file), _read(folder / usage_file)
    if limit is None or usage is None or not limit.strip().isdigit() or not usage.strip().isdigit():
        return []  # "max": no limit
    bytes_limit = int(limit)
    if bytes_limit >= 2**60:  # cgroup v1's "unlimited"
        return []
    return [MemoryLimit(max(0, bytes_limit - int(usage)), source)]


def _cgroup_v2() -> list[MemoryLimit]:
    path = _own_cgroup("")
    if path is None:
        return []
    found: list[MemoryLimit] = []
    for folder in {Path("/sys/fs/cgroup") / path.lstrip("/"), Path("/sys/fs/cgroup")}:
        found += _limit_less_usage(folder, "memory.max", "memory.current", "cgroup memory limit")
    return found


def _cgroup_v1() -> list[MemoryLimit]:
    path = _own_cgroup("memory")
    if path is None:
        return []
    root = Path("/sys/fs/cgroup/memory")
    found: list[MemoryLimit] = []
    for folder in {root / path.lstrip("/"), root}:
        found += _limit_less_usage(
            folder, "memory.limit_in_bytes", "memory.usage_in_bytes", "cgroup memory limit"
        )
    return found


def _rlimit(which: int, status_field: str, source: str) -> list[MemoryLimit]:
    soft, _ = resource.getrlimit(which)
    if soft == resource.RLIM_INFINITY or soft < 0:
        return []
    used = 0
    for line in (_read(Path("/proc/self/status")) or "").splitlines():
        name, _, value = line.partition(":")
        if name == status_field and value.split()[1:] == ["kB"]:
            used = int(value.split()[0]) * 1024
    return [MemoryLimit(max(0, soft - used), source)]


def _sysconf() -> MemoryLimit | None:
    try:
        pages, size = os.sysconf("SC_AVPHYS_PAGES"), os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None
    return MemoryLimit(pages * size, "available memory") if pages > 0 and size > 0 else None
