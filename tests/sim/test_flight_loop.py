"""The compiled flight loop against the step-by-step flight: the same flight, to the last bit.

`simulate` flies through `FlightCore.advance` (`sim.flight_loop`); the reference is the same
`simulate` with `advance` replaced by as many `FlightCore.step` calls, today's Python path. The
two must agree exactly (summary, legs, inspections, every sample), with GPS noise, gusts and
turbulence, obstacles, many UAVs, mission events and a battery running out.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np
import pytest

from uavmrta.mission import Mission
from uavmrta.mission.events import parse_events
from uavmrta.mission.load import build_mission
from uavmrta.mission.schema import MissionSpec
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.planning.planner import plan_mission
from uavmrta.sim.avoidance import near_candidates
from uavmrta.sim.dynamics import NormalDraws
from uavmrta.sim.flight_logs import FlightResult
from uavmrta.sim.flight_loop import min_separation
from uavmrta.sim.simulator import FlightCore, simulate


def _step_by_step(self: FlightCore, max_steps: int) -> int:
    taken = 0
    while taken < max_steps and not self.all_done:
        self.step()
        taken += 1
    return taken


def _both(monkeypatch: pytest.MonkeyPatch, plan: MissionPlan, **kwargs: Any) -> tuple[
    FlightResult, FlightResult
]:  # fmt: skip
    fused = simulate(plan, **kwargs)
    with monkeypatch.context() as patch:
        patch.setattr(FlightCore, "advance", _step_by_step)
        reference = simulate(plan, **kwargs)
    return fused, reference


def _timeless(summary: dict[str, Any]) -> dict[str, Any]:
    # The summary less the wall time a re-plan took (``replan_s``), the one thing that varies.
    out = dict(summary)
    if "reallocations" in out:
        out["reallocations"] = [
            {k: v for k, v in entry.items() if k != "replan_s"} for entry in out["reallocations"]
        ]
    return out


def _assert_same_flight(fused: FlightResult, reference: FlightResult) -> None:
    assert _timeless(fused.summary) == _timeless(reference.summary)
    assert fused.legs == reference.legs
    assert fused.inspections == reference.inspections
    assert fused.timeseries.keys() == reference.timeseries.keys()
    for robot, series in reference.timeseries.items():
        for f in fields(series):
            np.testing.assert_array_equal(
                getattr(fused.timeseries[robot], f.name), getattr(series, f.name), err_msg=robot
            )


@pytest.fixture(scope="module")
def minmax(laugui: Mission) -> MissionPlan:
    return plan_mission(laugui, objective="minmax", seed=0)


@pytest.fixture(scope="module")
def minsum(laugui: Mission) -> MissionPlan:
    return plan_mission(laugui, objective="minsum", seed=0)


def _random_mission(seed: int, robots: int = 6, size: int = 30) -> Mission:
    # Sites scattered around a central depot, random circular obstacles clear of them: every
    # robot flies at once (MinMax), and routes pass between obstacles.
    rng = np.random.default_rng(seed)
    centre = size // 2
    cells = {(centre, centre)}
    sites: list[dict[str, Any]] = [{"id": "depot", "cell": [centre, centre], "depot": True}]
    while len(sites) <= robots:
        cell = (int(rng.integers(2, size - 2)), int(rng.integers(2, size - 2)))
        if min(abs(cell[0] - x) + abs(cell[1] - y) for x, y in cells) < 4:
            continue
        cells.add(cell)
        sites.append({"id": f"s{len(sites)}", "cell": list(cell), "measurements": ["m1"]})
    obstacles: list[dict[str, Any]] = []
    while len(obstacles) < 5:
        x, y, radius = rng.uniform(3, size - 3), rng.uniform(3, size - 3), rng.uniform(0.8, 1.6)
        if all((x - cx) ** 2 + (y - cy) ** 2 > (radius + 3) ** 2 for cx, cy in cells):
            obstacles.append({"circle": [x, y], "radius": radius, "units": "cells"})
    spec = {
        "name": f"random-{seed}",
        "map": {
            "size": [size, size],
            "cell_size": 10.0,
            "connectivity": 8,
            "georef": {"latitude": 49.49, "longitude": 0.11},
        },
        "obstacles": obstacles,
        "measurements": [{"id": "m1"}],
        "sites": sites,
        # Three cruise speeds: three controllers, whose states the loop gathers and scatters.
        "robots": [
            {"id": f"r{k + 1}", "sensors": ["m1"], "speed": (4.0, 5.0, 6.0)[k % 3]}
            for k in range(robots)
        ],
    }
    return build_mission(MissionSpec.model_validate(spec))


@pytest.mark.parametrize(
    ("plan_name", "kwargs"),
    [
        ("minmax", {"seed": 0}),
        ("minsum", {"seed": 3, "wind": (5.0, 45.0)}),
    ],
)
def test_the_compiled_loop_flies_the_laugui_plans_as_step_by_step(
    monkeypatch: pytest.MonkeyPatch,
    plan_name: str,
    kwargs: dict[str, Any],
    request: pytest.FixtureRequest,
) -> None:
    plan: MissionPlan = request.getfixturevalue(plan_name)
    fused, reference = _both(monkeypatch, plan, **kwargs)
    assert fused.summary["tasks_performed"] == fused.summary["tasks_planned"]
    _assert_same_flight(fused, reference)


def test_the_compiled_loop_flies_a_random_plan_with_obstacles_as_step_by_step(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    mission = _random_mission(2)
    plan = plan_mission(mission, objective="minmax", seed=0)
    assert len(plan.flying_robots) >= 4
    fused, reference = _both(monkeypatch, plan, seed=2, wind=(3.0, 200.0), max_time_s=90.0)
    _assert_same_flight(fused, reference)


@pytest.mark.parametrize(
    ("document", "replan"),
    [
        # 100 % of r3's pack gone at 40 s: its battery runs out in flight.
        ({"events": [{"at": 40, "drain": {"robot": "r3", "percent": 100}}]}, "none"),
        ({"events": [{"at": 55, "lose": "r2"}]}, "central"),
    ],
)
def test_the_compiled_loop_applies_mission_events_as_step_by_step(
    monkeypatch: pytest.MonkeyPatch, minmax: MissionPlan, document: dict[str, Any], replan: str
) -> None:
    assert minmax.mission is not None
    events = parse_events(document, minmax.mission)
    fused, reference = _both(monkeypatch, minmax, seed=0, events=events, replan=replan)
    if replan == "none":
        assert fused.summary["robots"]["r3"]["status"] == "battery depleted"
    _assert_same_flight(fused, reference)


def test_normal_draws_taken_ahead_and_given_back_keep_the_generator_s_order() -> None:
    draws = NormalDraws(np.random.default_rng(5))
    block = draws.take(40)
    draws.give_back(block[15:])
    got = np.concatenate([block[:15], draws.standard_normal((3, 4)).ravel(), draws.take(30)])
    np.testing.assert_array_equal(got, np.random.default_rng(5).standard_normal(57))


def test_near_candidates_are_the_pairs_within_reach_in_index_order() -> None:
    rng = np.random.default_rng(0)
    p = rng.uniform(0.0, 60.0, size=(80, 3))
    active = rng.random(80) < 0.8
    reach = rng.uniform(3.0, 9.0, size=80)
    start, near = near_candidates(p, active, reach)
    d = np.linalg.norm(p[:, None] - p[None, :], axis=2)
    for i in range(80):
        expected = [
            j for j in range(80) if active[i] and active[j] and j != i and d[i, j] < reach[j]
        ]
        assert near[start[i] : start[i + 1]].tolist() == expected


def test_the_least_separation_is_that_of_every_airborne_pair() -> None:
    rng = np.random.default_rng(1)
    p = rng.uniform(0.0, 200.0, size=(60, 3))
    landed = rng.random(60) < 0.3
    airborne = np.flatnonzero(~landed)
    d = np.linalg.norm(p[airborne, None] - p[None, airborne], axis=2)
    expected = d[np.triu_indices(airborne.size, 1)].min()
    assert min_separation(p, landed) == pytest.approx(expected, rel=1e-12)
    assert min_separation(p, np.ones(60, dtype=bool)) == np.inf
