"""Mission events in the batch simulator: a lost UAV's tasks, an added task and a drained
battery, flown open-loop (``--replan none``), with one central re-plan per event and with the
survivors' consensus auction (``--replan decentralised``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from helpers import run_cli
from uavmrta.mission import Mission
from uavmrta.mission.events import EventsError, MissionEvent, parse_events
from uavmrta.planning.cbba import round_cap
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.planning.planner import plan_mission
from uavmrta.sim.flight_logs import FlightResult
from uavmrta.sim.reallocation import MESH_LOSS
from uavmrta.sim.simulator import simulate

#: r2's MinMax route (seed 0) takes about 109 s: lost at 55 s, about half way, it has done one
#: of its two tasks.
LOSE_R2 = {"events": [{"at": 55, "lose": "r2"}]}


@pytest.fixture(scope="module")
def plan(laugui: Mission) -> MissionPlan:
    # The CLI's plan: `uavmrta plan --objective minmax` (flight costs).
    return plan_mission(laugui, objective="minmax", seed=0, cost_model="flight")


def _fly(plan: MissionPlan, document: dict[str, Any], replan: str) -> FlightResult:
    assert plan.mission is not None
    events = parse_events(document, plan.mission)
    return simulate(plan, seed=0, events=events, replan=replan)  # type: ignore[arg-type]


def _performed(result: FlightResult) -> set[tuple[str, str]]:
    return {(e.site, e.measurement) for e in result.inspections}


@pytest.fixture(scope="module")
def lost_open_loop(plan: MissionPlan) -> FlightResult:
    return _fly(plan, LOSE_R2, "none")


@pytest.fixture(scope="module")
def lost_central(plan: MissionPlan) -> FlightResult:
    return _fly(plan, LOSE_R2, "central")


def test_a_lost_uav_flown_open_loop_leaves_its_tasks_undone(lost_open_loop: FlightResult) -> None:
    summary = lost_open_loop.summary
    assert summary["robots"]["r2"]["status"] == "lost"
    assert summary["tasks_planned"] == 15
    assert summary["tasks_performed"] < 15
    assert summary["reallocations"] == []
    undone = summary["undone"]
    assert len(undone) == 15 - summary["tasks_performed"]
    assert all(u["reason"].startswith("r2 was lost at t = 55.0 s") for u in undone)


def test_a_lost_uav_s_tasks_are_all_performed_after_a_central_replan(
    lost_central: FlightResult, lost_open_loop: FlightResult
) -> None:
    summary = lost_central.summary
    assert summary["robots"]["r2"]["status"] == "lost"
    assert summary["tasks_performed"] == summary["tasks_planned"] == 15
    assert summary["undone"] == []
    assert len(_performed(lost_central)) == 15  # each task once
    (entry,) = summary["reallocations"]
    assert entry["t_s"] == pytest.approx(55.0)
    assert entry["trigger"] == "lose r2"
    moved = {m["task"]: (m["from"], m["to"]) for m in entry["tasks_moved"]}
    for u in lost_open_loop.summary["undone"]:  # what r2 left now flies on another UAV
        source, target = moved[u["task"]]
        assert source == "r2" and target not in (None, "r2")
    assert entry["replan_s"] >= 0.0
    others = {k: v for k, v in summary["robots"].items() if k != "r2"}
    assert {v["status"] for v in others.values()} == {"mission complete"}


@pytest.fixture(scope="module")
def lost_decentralised(plan: MissionPlan) -> FlightResult:
    return _fly(plan, LOSE_R2, "decentralised")


def test_a_lost_uav_s_tasks_are_all_performed_after_a_decentralised_auction(
    lost_decentralised: FlightResult, lost_central: FlightResult, lost_open_loop: FlightResult
) -> None:
    summary = lost_decentralised.summary
    assert summary["replan"] == "decentralised"
    assert summary["robots"]["r2"]["status"] == "lost"
    assert summary["tasks_performed"] == summary["tasks_planned"] == 15
    assert summary["undone"] == []
    assert len(_performed(lost_decentralised)) == 15  # each task once
    (entry,) = summary["reallocations"]
    assert entry["agreed"] is True
    # The auction, then the transfer and settling rounds, each capped (docs/fleet.md).
    cap = round_cap(15, MESH_LOSS)
    assert 1 <= entry["auction_rounds"] <= cap
    assert 1 <= entry["exchange_rounds"] <= 2 * cap
    assert entry["rounds"] == entry["auction_rounds"] + entry["exchange_rounds"] <= 3 * cap
    assert 0 <= entry["dropped"] <= entry["messages"]
    moved = {m["task"]: (m["from"], m["to"]) for m in entry["tasks_moved"]}
    for u in lost_open_loop.summary["undone"]:
        source, target = moved[u["task"]]
        assert source == "r2" and target not in (None, "r2")
    # The central re-plan records no auction.
    (central,) = lost_central.summary["reallocations"]
    assert central["rounds"] is None and central["agreed"] is None


def test_the_decentralised_flight_is_the_same_for_a_seed(
    plan: MissionPlan, lost_decentralised: FlightResult
) -> None:
    again = _fly(plan, LOSE_R2, "decentralised")

    def settled(result: FlightResult) -> list[dict[str, Any]]:  # wall-clock time left out
        return [{**e, "replan_s": None} for e in result.summary["reallocations"]]

    assert settled(again) == settled(lost_decentralised)
    assert again.summary["tasks_performed"] == lost_decentralised.summary["tasks_performed"]


def test_simulate_replans_decentralised_from_the_cli(
    plan: MissionPlan,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    plan_file = plan.save(tmp_path / "plan.json")
    events = tmp_path / "events.yaml"
    events.write_text("events: [{at: 55, lose: r2}]\n")
    code, out, err = run_cli(
        monkeypatch, capsys, "simulate", str(plan_file), "--events", str(events),
        "--replan", "decentralised", "--mesh-loss", "0.3", "--out", str(tmp_path / "sim"),
    )  # fmt: skip
    assert code == 0, err
    assert "agreed: True" in out
    assert "tasks performed 15/15" in out


def test_a_task_added_in_flight_is_performed_with_central_replan(plan: MissionPlan) -> None:
    add = {"events": [{"at": 50, "add": {"site": "a5", "measurement": "m2"}}]}
    open_loop = _fly(plan, add, "none")
    assert open_loop.summary["tasks_planned"] == 16
    assert open_loop.summary["tasks_performed"] == 15
    assert "not allocated" in open_loop.summary["undone"][0]["reason"]
    central = _fly(plan, add, "central")
    assert central.summary["tasks_performed"] == central.summary["tasks_planned"] == 16
    assert [e.task for e in central.inspections if (e.site, e.measurement) == ("a5", "m2")] == [15]


def test_a_drained_uav_hands_over_what_it_can_no_longer_fly(plan: MissionPlan) -> None:
    # r3 flies the longest MinMax route; 75 % of its pack gone at 30 s leaves it no energy
    # above the landing reserve for its remaining stops.
    drain = {"events": [{"at": 30, "drain": {"robot": "r3", "percent": 75}}]}
    central = _fly(plan, drain, "central")
    summary = central.summary
    (entry,) = summary["reallocations"]
    assert any(m["from"] == "r3" for m in entry["tasks_moved"])
    performed = summary["tasks_performed"] + len(summary["undone"])
    assert performed == summary["tasks_planned"] == 15
    assert summary["robots"]["r3"]["status"] == "mission complete"
    for u in summary["undone"]:  # a task none can do is named with its reason
        assert "no UAV left flying can do it" in u["reason"]


def _mission(plan: MissionPlan) -> Mission:
    assert plan.mission is not None
    return plan.mission


@pytest.mark.parametrize(
    ("document", "item", "words"),
    [
        ({"events": [{"at": 5, "lose": "r9"}]}, "events[0].lose", "unknown robot 'r9'"),
        (
            {"events": [{"at": 5, "add": {"site": "zz", "measurement": "m1"}}]},
            "events[0].add.site",
            "unknown site",
        ),
        (
            {"events": [{"at": 5, "add": {"site": "a2", "measurement": "m7"}}]},
            "events[0].add.measurement",
            "unknown measurement",
        ),
        (
            {"events": [{"at": 5, "block": {"cells": [[1, 1], [40, 2]]}}]},
            "events[0].block.cells[1]",
            "off the 17 x 19 grid",
        ),
        ({"events": [{"at": -1, "lose": "r1"}]}, "events[0].at", "greater than or equal"),
        (
            {"events": [{"at": 5, "drain": {"robot": "r1", "percent": 150}}]},
            "events[0].drain.percent",
            "less than or equal",
        ),
        ({"events": [{"at": 5}]}, "events[0]", "exactly one of"),
        ({"events": [{"at": 5, "lose": "r1", "when": 3}]}, "events[0].when", "Extra"),
        ({"events": [{"at": "5", "lose": "r1"}]}, "events[0].at", "valid number"),
        (
            {"events": [{"at": 5, "block": {"cells": [[1]]}}]},
            "events[0].block.cells[0]",
            "at least",
        ),
    ],
)
def test_a_bad_event_is_refused_naming_its_item(
    plan: MissionPlan, document: dict[str, Any], item: str, words: str
) -> None:
    with pytest.raises(EventsError) as raised:
        parse_events(document, _mission(plan))
    assert raised.value.item == item
    assert words in raised.value.message


def test_events_are_kept_in_time_order(plan: MissionPlan) -> None:
    events = parse_events(
        {"events": [{"at": 9, "lose": "r1"}, {"at": 2, "block": {"cells": [[5, 5]]}}]},
        _mission(plan),
    )
    assert [e.kind for e in events] == ["block", "lose"]
    assert events[0] == MissionEvent(2.0, "block", "events[1]", cells=((5, 5),))


def test_simulate_refuses_a_bad_events_file_with_exit_2(
    plan: MissionPlan,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    plan_path = plan.save(tmp_path / "p.plan.json")
    events = tmp_path / "events.yaml"
    events.write_text("events:\n  - {at: 10, lose: r7}\n", encoding="utf-8")
    code, _, err = run_cli(
        monkeypatch, capsys, "simulate", str(plan_path), "--events", str(events),
        "--out", str(tmp_path / "sim"),
    )  # fmt: skip
    assert code == 2
    assert "events[0].lose" in err and "unknown robot 'r7'" in err
    assert "Traceback" not in err
    assert not (tmp_path / "sim").exists()
