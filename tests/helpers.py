"""Helpers the tests import (``from helpers import random_problem, run_cli``).

Kept out of conftest.py: a test module importing ``conftest`` gets whichever conftest.py of the
tree comes first on the path, not necessarily this folder's.
"""

from __future__ import annotations

import sys
import textwrap

import numpy as np
import pytest

from uavmrta.mission import Mission, parse_mission
from uavmrta.planning.problem import ProblemData


def random_problem(
    seed: int,
    *,
    sites: int,
    tasks: int,
    robots: int,
    measurements: int = 3,
    objective: str = "minsum",
    budget_slack: float | None = None,
) -> ProblemData:
    """Return a random Euclidean problem where every task has at least one capable robot."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 100, size=(sites, 2))
    carries = rng.random((robots, measurements)) < 0.5
    for q in range(measurements):
        if not carries[:, q].any():
            carries[rng.integers(robots), q] = True
    pairs = [(i, q) for i in range(1, sites) for q in range(measurements)]
    chosen = rng.choice(len(pairs), size=min(tasks, len(pairs)), replace=False)
    task_site = np.array([pairs[c][0] for c in sorted(chosen)])
    task_measurement = np.array([pairs[c][1] for c in sorted(chosen)])
    distance = np.linalg.norm(xy[:, None] - xy[None, :], axis=2)
    factor = rng.uniform(0.8, 1.2, size=robots)
    cost = distance[None] * factor[:, None, None]
    budget = np.full(robots, np.inf)
    if budget_slack is not None:
        budget = (2 * distance[0].max() * factor) * budget_slack
    return ProblemData.build(
        name=f"random-{seed}",
        objective=objective,  # type: ignore[arg-type]
        cost=cost,
        carries=carries,
        task_site=task_site,
        task_measurement=task_measurement,
        budget=budget,
        site_ids=tuple(f"s{i}" for i in range(sites)),
        robot_ids=tuple(f"r{k}" for k in range(robots)),
        measurement_ids=tuple(f"m{q}" for q in range(measurements)),
    )


def run_cli(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], *args: str
) -> tuple[int, str, str]:
    """Run ``uavmrta ARGS`` in-process; return (exit status, stdout, stderr)."""
    from uavmrta.cli import main

    monkeypatch.setattr(sys, "argv", ["uavmrta", *args])
    code = 0
    try:
        main()
    except SystemExit as exc:
        code = int(exc.code or 0)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


TINY = """
version: 1
name: tiny
map:
  cell_size: 10
  connectivity: {connectivity}
  georef: {{latitude: 49.0, longitude: 0.1}}
  rows: |
{rows}
measurements:
  - {{id: m1}}
  - {{id: m2}}
sites:
{sites}
robots:
{robots}
"""


def tiny_mission(
    rows: str,
    sites: list[str],
    robots: list[str],
    connectivity: int = 4,
    extra: str = "",
) -> Mission:
    """Return a mission from a text grid, site lines and robot lines (YAML flow mappings)."""
    text = (
        TINY.format(
            connectivity=connectivity,
            rows=textwrap.indent(textwrap.dedent(rows).strip("\n"), "    "),
            sites="\n".join(f"  - {s}" for s in sites),
            robots="\n".join(f"  - {r}" for r in robots),
        )
        + extra
    )
    return parse_mission(text, source="tiny.yaml")
