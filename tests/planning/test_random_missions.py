"""Random grid missions through the whole pipeline: file model, Dijkstra, GA, both checkers."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from uavmrta.errors import MissionError
from uavmrta.mission.load import build_mission
from uavmrta.mission.schema import MissionSpec
from uavmrta.planning.checker import check_cell_paths
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.planning.mission_problem import problem_from_mission
from uavmrta.planning.planner import solve


def random_mission(seed: int, size: int, sites: int, robots: int, connectivity: int) -> MissionSpec:
    rng = np.random.default_rng(seed)
    blocked = rng.random((size, size)) < 0.2
    free = np.flatnonzero(~blocked.ravel())
    cells = rng.choice(free, size=min(sites, free.size), replace=False)
    rows = "\n".join("".join("#" if b else "." for b in row) for row in blocked[::-1])
    site_list = [{"id": "d", "cell": [int(cells[0] % size), int(cells[0] // size)], "depot": True}]
    for n, c in enumerate(cells[1:]):
        kinds = sorted(rng.choice(3, size=int(rng.integers(1, 3)), replace=False).tolist())
        site_list.append(
            {
                "id": f"s{n}",
                "cell": [int(c % size), int(c // size)],
                "measurements": [f"m{q}" for q in kinds],
            }
        )
    robot_list = [
        {
            "id": f"r{k}",
            "sensors": sorted({f"m{k % 3}", f"m{int(rng.integers(3))}"}),
            "cost_factor": float(rng.uniform(0.5, 2.0)),
            "no_fly": [
                [int(f % size), int(f // size)] for f in rng.choice(free, size=2) if f != cells[0]
            ],
        }
        for k in range(robots)
    ]
    return MissionSpec.model_validate(
        {
            "name": f"random-{seed}",
            "map": {
                "cell_size": 5.0,
                "connectivity": connectivity,
                "rows": rows,
                "georef": {"latitude": 45.0, "longitude": 5.0},
            },
            "measurements": [{"id": f"m{q}"} for q in range(3)],
            "sites": site_list,
            "robots": robot_list,
        }
    )


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 100_000),
    size=st.integers(4, 14),
    sites=st.integers(2, 8),
    robots=st.integers(1, 4),
    connectivity=st.sampled_from([4, 8]),
    objective=st.sampled_from(["minsum", "minmax"]),
)
def test_random_missions_give_plans_that_pass_both_checkers(
    seed, size, sites, robots, connectivity, objective
):
    mission = build_mission(random_mission(seed, size, sites, robots, connectivity))
    try:
        problem, costs = problem_from_mission(mission, objective=objective)
    except MissionError as exc:
        assert "no robot can perform task" in str(exc)  # walled-in site or missing sensor
        assume(False)
    result, report = solve(
        problem, seed=seed, options={"population": 20, "generations": 10, "iterations": 30}
    )
    assert report.ok
    plan = MissionPlan.from_solution(
        problem, result, report, seed=seed, mission=mission, costs=costs
    )
    assert check_cell_paths(mission, plan) == ()
