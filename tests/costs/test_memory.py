"""The memory estimate of the shortest-path step: close to what it allocates, and a mission that
would not fit is refused before any search, naming the estimate and the limit."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys
import textwrap
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from helpers import run_cli
from uavmrta.costs import memory, site_costs
from uavmrta.costs.dijkstra import search_threads
from uavmrta.costs.memory import MemoryLimit, format_bytes, memory_limit, shortest_path_bytes
from uavmrta.errors import MissionError
from uavmrta.mission import parse_mission

#: The module (``uavmrta.costs.site_costs`` names the function the package re-exports).
SITE_COSTS_MODULE = importlib.import_module("uavmrta.costs.site_costs")


def _mission_document(size: int, sites: int, robots: int = 2) -> dict[str, object]:
    """An open ``size`` x ``size`` map with ``sites`` random sites; robot r1 alone has a no-fly
    cell, so there are two distinct maps."""
    rng = np.random.default_rng(0)
    cells = rng.choice(size * size, size=sites, replace=False)
    return {
        "version": 1,
        "name": f"open-{size}",
        "map": {
            "size": [size, size],
            "cell_size": 1.0,
            "connectivity": 8,
            "georef": {"latitude": 49.0, "longitude": 0.1},
        },
        "measurements": [{"id": "m1"}],
        "sites": [
            {
                "id": f"s{n}",
                "cell": [int(c % size), int(c // size)],
                **({"depot": True} if n == 0 else {"measurements": ["m1"]}),
            }
            for n, c in enumerate(cells)
        ],
        "robots": [
            {"id": f"r{k}", "sensors": ["m1"], **({"no_fly": [[0, 1]]} if k == 1 else {})}
            for k in range(robots)
        ],
    }


def test_the_estimate_covers_what_site_costs_allocates_within_a_third():
    # Two robots with different no-fly cells: two maps, so two predecessor trees are kept.
    mission = parse_mission(json.dumps(_mission_document(300, 40)), source="open.json")
    site_costs(mission)  # loads the compiled kernel, whose memory the estimate counts apart
    tracemalloc.start()
    try:
        costs = site_costs(mission)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert len(costs.paths) == 2
    # tracemalloc sees numpy's allocations, not the compiled kernel's memory
    estimate = shortest_path_bytes(300, 300, 40, 2, 2, search_threads()) - memory.KERNEL_BYTES
    assert peak <= estimate <= 1.33 * peak, (peak, estimate)


def test_the_issue_case_needs_a_quarter_gigabyte_not_eleven():
    # 2000 x 2000 cells, 200 sites: scratch per cell and legs per pair of sites, no longer 12
    # bytes per site and cell (9.6 GB).
    assert 0.15e9 < shortest_path_bytes(2000, 2000, 200, 1, 20) < 0.4e9


def test_a_mission_over_the_limit_is_refused_naming_estimate_and_limit(monkeypatch):
    mission = parse_mission(json.dumps(_mission_document(300, 40)), source="open.json")
    monkeypatch.setattr(
        SITE_COSTS_MODULE, "memory_limit", lambda: MemoryLimit(50_000_000, "test limit")
    )
    with pytest.raises(MissionError) as caught:
        site_costs(mission)
    message = str(caught.value)
    assert message.startswith("open.json: map: the shortest paths need about ")
    assert "40 sites over 90,000 cells, 2 distinct no-fly maps" in message
    assert "the 50 MB of the test limit" in message and "larger cell_size" in message


def test_the_tightest_limit_is_taken(monkeypatch):
    monkeypatch.setattr(memory, "_meminfo", lambda: [MemoryLimit(8 * 2**30, "memory")])
    monkeypatch.setattr(memory, "_cgroup_v2", lambda: [MemoryLimit(2 * 2**30, "cgroup")])
    monkeypatch.setattr(memory, "_cgroup_v1", lambda: [])
    assert memory_limit() == MemoryLimit(2 * 2**30, "cgroup")


def test_cgroup_files_limit_less_usage_and_unlimited(tmp_path: Path):
    (tmp_path / "memory.max").write_text("4294967296\n")
    (tmp_path / "memory.current").write_text("1073741824\n")
    found = memory._limit_less_usage(tmp_path, "memory.max", "memory.current", "cgroup")
    assert found == [MemoryLimit(3 * 2**30, "cgroup")]
    (tmp_path / "memory.max").write_text("max\n")
    assert memory._limit_less_usage(tmp_path, "memory.max", "memory.current", "cgroup") == []


_UNDER_ULIMIT = textwrap.dedent(
    """
    import resource, sys
    from pathlib import Path
    status = Path("/proc/self/status").read_text().splitlines()
    size = next(int(line.split()[1]) * 1024 for line in status if line.startswith("VmSize:"))
    # what the process holds now, plus 4 GB: under half of what the shortest paths would take
    limit = size + 2 * 2**31
    resource.setrlimit(resource.RLIMIT_AS, (limit, resource.getrlimit(resource.RLIMIT_AS)[1]))
    sys.argv = ["uavmrta", *sys.argv[1:]]
    from uavmrta.cli import main
    main()
    """
)


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc (Linux)")
def test_plan_under_ulimit_v_is_refused_at_once_not_after_minutes(tmp_path: Path):
    # The largest map the schema allows with 1000 sites and two distinct maps: each map keeps
    # about 4 GB of legs (half a million of them, up to 8192 moves each).
    path = tmp_path / "big.json"
    path.write_text(json.dumps(_mission_document(4096, 1000, robots=20)))
    done = subprocess.run(
        [sys.executable, "-c", _UNDER_ULIMIT, "plan", str(path), "--out", str(tmp_path / "p.json")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    need = format_bytes(shortest_path_bytes(4096, 4096, 1000, 2, 20, search_threads()))
    assert f"big.json: map: the shortest paths need about {need} (1000 sites" in done.stderr
    assert "address-space limit (ulimit -v)" in done.stderr
    assert not (tmp_path / "p.json").exists()


def test_cli_reports_the_refusal_in_one_line(monkeypatch, capsys, tmp_path: Path):
    path = tmp_path / "open.json"
    path.write_text(json.dumps(_mission_document(300, 40)))
    monkeypatch.setattr(
        SITE_COSTS_MODULE, "memory_limit", lambda: MemoryLimit(50_000_000, "test limit")
    )
    code, _, err = run_cli(
        monkeypatch, capsys, "plan", str(path), "--out", str(tmp_path / "p.json")
    )
    assert code == 2
    assert "shortest paths need about" in err and len(err.strip().splitlines()) == 1
