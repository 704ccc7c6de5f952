"""The fleet's vehicles ticked in turn in one process over an in-process bus: the same code as
the UAV processes, without multicast, processes or a wall clock."""

from __future__ import annotations

import csv
import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fleet_support import KEY, WALL, layered
from fleet_support import minmax_plan as solved_minmax_plan

from uavmrta.cli.fleet import packets_line
from uavmrta.fleet.mesh import DROP_REASONS
from uavmrta.fleet.runner import packet_totals
from uavmrta.fleet.transport import LocalBus
from uavmrta.fleet.vehicle import Vehicle, VehicleConfig
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.sim.mission_state import ExitStatus
from uavmrta.sim.simulator import simulate


@pytest.fixture(scope="module")
def minmax_plan() -> MissionPlan:
    return solved_minmax_plan()


@pytest.fixture(scope="module")
def lockstep(minmax_plan: MissionPlan, tmp_path_factory: pytest.TempPathFactory) -> Any:
    out = tmp_path_factory.mktemp("lockstep")
    bus = LocalBus()
    ids = [r.id for r in minmax_plan.flying_robots]

    def clock() -> float:  # the bus's wall clock: the mission time of the one ahead
        return WALL + max(v.core.t_s for v in vehicles)

    vehicles = [
        Vehicle(
            VehicleConfig(plan=minmax_plan, robot_id=k, group_id="g", key=KEY, out_dir=str(out)),
            bus.endpoint(),
            clock,
        )
        for k in ids
    ]
    min_sep = math.inf
    while any(v.flying for v in vehicles):
        for v in vehicles:
            if v.flying:
                v.tick(v.core.t_s)  # wall clock = mission time
        up = [v.core.dynamics.position[0] for v in vehicles if not v.core.dynamics.landed[0]]
        for a, b in itertools.combinations(up, 2):
            min_sep = min(min_sep, float(np.linalg.norm(a - b)))
    return [v.finish() for v in vehicles], min_sep, out


def test_lockstep_fleet_flies_the_plan(lockstep: Any) -> None:
    robots, min_sep, _ = lockstep
    assert all(r["status"] == ExitStatus.MISSION_COMPLETE.value for r in robots)
    assert sum(r["tasks_performed"] for r in robots) == sum(r["tasks_planned"] for r in robots)
    assert min_sep >= 5.0
    for r in robots:
        assert r["packets"]["joined"] == 3  # hears the three others
        assert not any(r["packets"].get(k) for k in DROP_REASONS)  # every packet authentic
        # Every packet looped back but the last one or two, sent once it no longer listens.
        assert r["packets_sent"] - 2 <= r["packets"]["own"] < r["packets_sent"]


def test_the_summary_sums_the_packet_counts(lockstep: Any) -> None:
    robots, _, _ = lockstep
    accepted = sum(r["packets"]["accepted"] for r in robots)
    totals = packet_totals([*robots, {"status": "lost"}])  # a lost UAV counts nothing
    assert totals == {"accepted": accepted, "dropped": dict.fromkeys(DROP_REASONS, 0)}
    assert packets_line(totals) == (
        f"packets accepted {accepted}; dropped: malformed 0, unauthenticated 0, foreign 0, "
        "duplicate 0, stale 0"
    )


def test_one_site_at_a_time_across_vehicles(lockstep: Any) -> None:
    _, _, out = lockstep
    spans: dict[str, list[tuple[float, float]]] = {}
    for path in Path(out).glob("*/inspections.csv"):
        for row in csv.DictReader(path.open()):
            t, d = float(row["t_s"]), float(row["duration_s"])
            spans.setdefault(row["site"], []).append((t - d, t))
    for site, s in spans.items():
        s = sorted(set(s))
        for (_, end), (start, _) in itertools.pairwise(s):
            assert start >= end - 1e-9, f"two UAVs inspect {site} at once"


def test_lockstep_costs_match_the_batch_simulator(lockstep: Any, minmax_plan: MissionPlan) -> None:
    # The batch simulator flying the fleet's altitude layers (set in the mission it is given).
    batch = simulate(layered(minmax_plan), seed=0).summary["robots"]
    robots, _, _ = lockstep
    by_id = dict(zip(batch, robots, strict=True))
    for k, r in by_id.items():
        assert r["energy_wh"] == pytest.approx(batch[k]["energy_wh"], rel=0.15)
        assert r["flight_time_s"] == pytest.approx(batch[k]["flight_time_s"], rel=0.15)
