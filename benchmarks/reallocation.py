"""In-flight re-allocation benchmark (run by hand): issue 15's done-when, in the batch simulator.

    python benchmarks/reallocation.py [--seeds 100] [--runs 500] [--workers 2] [--part all]

Parts (``--part``, several with commas):

- ``scenarios``: the Laugui example's MinMax plan (`uavmrta plan --objective minmax`, flight
  costs, seed 0), each UAV lost at 20, 50 and 80 % of its route, two UAVs lost at 50 %, a task
  added at 50 s; flown with ``--replan central`` and ``decentralised`` (10 % mesh loss): tasks
  performed, makespan.
- ``ratio``: the same plan, ``--seeds`` seeds; seed s loses a random UAV at a random time
  (uniform over 5-95 % of its route), flown both ways with sim seed s: decentralised makespan
  over central (mean, worst), every task performed.
- ``random``: ``--runs`` random missions (`random_mission`: 40 x 40 cells of 10 m, 10-30
  sites, 3-8 robots, MinMax plan), each with one random UAV lost at a random time,
  flown decentralised: the share of runs in which every task some survivor can still do (not
  reported undone by the re-plan) is performed, and whether every undone task is named.
- ``consensus``: the ratio part's first seeds flown decentralised at 0, 10 and 30 % loss:
  rounds, agreement, no task inspected twice, no battery below its reserve.

Makespan: the last UAV's end of flight (its ``flight_time_s``; all take off at t = 0).
"""

from __future__ import annotations

import argparse
import logging
import os
import platform
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from uavmrta.errors import InfeasibleError, MissionError
from uavmrta.mission import example_path, load_mission
from uavmrta.mission.events import MissionEvent, parse_events
from uavmrta.mission.load import build_mission
from uavmrta.mission.schema import MissionSpec
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.planning.planner import plan_mission
from uavmrta.planning.remaining import REPLAN_OPTIONS
from uavmrta.sim.predict import predict_flight
from uavmrta.sim.simulator import simulate

_PLAN: MissionPlan | None = None
_DURATION: dict[str, float] = {}


@dataclass(frozen=True)
class Flown:
    """What one simulated flight with events gave."""

    label: str
    replan: str
    performed: int
    planned: int
    makespan_s: float
    doable_done: bool  # every task not reported undone was performed
    undone_named: bool  # every task not performed is in the summary's undone list, with reason
    twice: int  # tasks inspected more than once
    below_reserve: int  # UAVs that ended below their battery reserve or depleted
    impossible: tuple[str, ...]  # tasks the re-plans reported no survivor can do, named
    rounds: tuple[int, ...]
    agreed: tuple[bool, ...]
    transfers: int


def laugui_plan() -> MissionPlan:
    """Return the Laugui example's MinMax plan (as `uavmrta plan --objective minmax`)."""
    return plan_mission(load_mission(example_path("laugui")), objective="minmax", seed=0,
                        cost_model="flight")  # fmt: skip


def route_durations(plan: MissionPlan) -> dict[str, float]:
    """Return each UAV's flight time on the plan flown without events (sim seed 0)."""
    result = simulate(plan, seed=0)
    return {robot: flown.flight_time_s for robot, flown in result.robots.items()}


def fly(plan: MissionPlan, label: str, document: dict[str, Any], replan: str, seed: int,
        loss: float = 0.1) -> Flown:  # fmt: skip
    """Fly ``plan`` with the events of ``document`` and summarise the outcome."""
    assert plan.mission is not None
    events: tuple[MissionEvent, ...] = tuple(parse_events(document, plan.mission))
    result = simulate(plan, seed=seed, events=events, replan=replan, mesh_loss=loss)  # type: ignore[arg-type]
    summary = result.summary
    per_task = Counter(e.task for e in result.inspections)
    undone = summary["undone"]
    unreported = [u for u in undone if not u["reason"] or not u["task"]]
    reported_undoable = {name for entry in summary["reallocations"] for name in entry["undone"]}
    doable_missed = [u for u in undone if u["task"] not in reported_undoable]
    reserve = {r.id: 100.0 * r.airframe.battery_reserve_fraction for r in plan.mission.robots}
    below = sum(
        1
        for robot, flown in summary["robots"].items()
        if flown["status"] == "battery depleted"
        or (flown["status"] != "lost" and flown["battery_percent"] < reserve[robot] - 1e-6)
    )
    reallocations = summary["reallocations"]
    return Flown(
        label, replan, summary["tasks_performed"], summary["tasks_planned"],
        max(f["flight_time_s"] for f in summary["robots"].values()),
        not doable_missed, not unreported,
        sum(1 for n in per_task.values() if n > 1), below, tuple(sorted(reported_undoable)),
        tuple(r["rounds"] for r in reallocations if r.get("rounds") is not None),
        tuple(bool(r["agreed"]) for r in reallocations if r.get("agreed") is not None),
        sum(r.get("transfers") or 0 for r in reallocations),
    )  # fmt: skip


def _init(plan: MissionPlan | None, durations: dict[str, float]) -> None:
    global _PLAN, _DURATION
    logging.disable(logging.WARNING)
    _PLAN, _DURATION = plan, durations


def _lose_at(robot: str, at_s: float) -> dict[str, Any]:
    return {"events": [{"at": round(at_s, 2), "lose": robot}]}


def scenario_runs(durations: dict[str, float]) -> list[tuple[str, dict[str, Any]]]:
    """Return the fixed scenarios: (label, events document)."""
    runs = []
    for robot, duration in durations.items():
        for share in (0.2, 0.5, 0.8):
            runs.append((f"{robot} lost at {share:.0%}", _lose_at(robot, share * duration)))
    # r1 and r2: the survivors r3 and r4 still carry every sensor (r4 alone carries m4, r2 and
    # r3 alone m2, so other pairs leave tasks that nobody can do, reported as such).
    two = {"events": [{"at": round(0.5 * durations[r], 2), "lose": r} for r in ("r1", "r2")]}
    runs.append(("r1 and r2 lost at 50 %", two))
    runs.append(("(a5, m2) added at 50 s", {"events": [{"at": 50, "add": {"site": "a5",
                                                                           "measurement": "m2"}}]}))  # fmt: skip
    return runs


def scenario_task(args: tuple[str, dict[str, Any], str]) -> Flown:
    label, document, replan = args
    assert _PLAN is not None
    return fly(_PLAN, label, document, replan, seed=0)


def ratio_task(args: tuple[int, str, float]) -> Flown:
    """Seed s: a random UAV lost at a random share (5-95 %) of its route, sim seed s."""
    seed, replan, loss = args
    assert _PLAN is not None
    rng = np.random.default_rng(seed)
    robots = sorted(_DURATION)
    robot = robots[int(rng.integers(len(robots)))]
    at = float(rng.uniform(0.05, 0.95)) * _DURATION[robot]
    return fly(_PLAN, f"seed {seed}: {robot} at {at:.1f} s", _lose_at(robot, at), replan, seed,
               loss)  # fmt: skip


def random_mission(seed: int, sites: int, tasks: int, robots: int, size: int = 40) -> MissionSpec:
    """Return a random grid mission (10 m cells, ``size`` x ``size``, 8 random circular
    obstacles, two or three measurements per site out of four, each robot two or three
    sensors): `benchmarks/planning.py`'s generator on a map small enough to fly hundreds of
    times (its 40 obstacles wall a small map in)."""
    rng = np.random.default_rng([seed, 40])
    obstacles = [
        {"circle": [float(x), float(y)], "radius": float(r), "units": "cells"}
        for x, y, r in zip(
            rng.uniform(5, size - 5, 8), rng.uniform(5, size - 5, 8), rng.uniform(1, 3, 8),
            strict=True,
        )
    ]  # fmt: skip
    blocked = np.zeros((size, size), dtype=bool)
    ys, xs = np.mgrid[0:size, 0:size]
    for o in obstacles:
        blocked |= (xs - o["circle"][0]) ** 2 + (ys - o["circle"][1]) ** 2 <= (o["radius"] + 1) ** 2
    free = np.flatnonzero(~blocked.ravel())
    cells = rng.choice(free, size=sites, replace=False)
    measurements = ["m1", "m2", "m3", "m4"]
    per_site = np.full(sites - 1, tasks // (sites - 1))
    per_site[: tasks - per_site.sum()] += 1
    depot = {"id": "depot", "cell": [int(cells[0] % size), int(cells[0] // size)], "depot": True}
    site_list: list[dict[str, Any]] = [depot]
    for n, count in enumerate(per_site):
        chosen = sorted(rng.choice(4, size=int(min(count, 4)), replace=False).tolist())
        c = cells[n + 1]
        site_list.append(
            {"id": f"s{n + 1}", "cell": [int(c % size), int(c // size)],
             "measurements": [measurements[q] for q in chosen]}
        )  # fmt: skip
    robot_list = []
    for k in range(robots):
        sensors = sorted(rng.choice(4, size=int(rng.integers(2, 4)), replace=False).tolist())
        if k < 4:
            sensors = sorted({*sensors, k})  # every measurement type has a carrier
        robot_list.append(
            {"id": f"r{k + 1}", "sensors": [measurements[q] for q in sensors],
             "cost_factor": float(rng.uniform(0.8, 1.2))}
        )  # fmt: skip
    return MissionSpec.model_validate(
        {
            "name": f"random-{sites}-{seed}",
            "map": {"size": [size, size], "cell_size": 10.0, "connectivity": 8,
                    "georef": {"latitude": 49.49, "longitude": 0.11}},
            "obstacles": obstacles,
            "measurements": [{"id": m} for m in measurements],
            "sites": site_list,
            "robots": robot_list,
        }
    )  # fmt: skip


def random_task(seed: int) -> Flown | None:
    """One random mission, MinMax plan (ga-lns at the in-flight re-plan's work bound, to save
    time), one random UAV lost at a random share (5-95 %) of its predicted flight time (None:
    the mission was not flyable as generated)."""
    rng = np.random.default_rng([seed, 15])
    sites, robots = int(rng.integers(10, 31)), int(rng.integers(3, 9))
    tasks = int(rng.integers(sites - 1, 2 * (sites - 1) + 1))
    try:
        mission = build_mission(random_mission(seed, sites, tasks, robots))
        plan = plan_mission(
            mission, objective="minmax", seed=0, cost_model="flight", **REPLAN_OPTIONS
        )
        predicted = predict_flight(plan)
    except (MissionError, InfeasibleError, ValueError):
        return None  # a walled-in site, no room for the pads
    flying = sorted(
        route.robot_id for route in predicted.robots if route.time_s > 0.0 and len(route.phases) > 2
    )
    if not flying:
        return None
    robot = flying[int(rng.integers(len(flying)))]
    at = float(rng.uniform(0.05, 0.95)) * predicted.robot(robot).time_s
    label = f"{mission.name} ({sites} sites, {robots} robots) {robot} at {at:.1f} s"
    return fly(plan, label, _lose_at(robot, at), "decentralised", seed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--runs", type=int, default=500)
    parser.add_argument("--consensus-seeds", type=int, default=30)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--part", default="all")
    args = parser.parse_args()
    parts = (
        {"scenarios", "ratio", "random", "consensus"}
        if args.part == "all"
        else set(args.part.split(","))
    )
    logging.disable(logging.WARNING)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"{args.workers} workers (shared with other jobs)")  # fmt: skip
    started = time.perf_counter()
    if parts & {"scenarios", "ratio", "consensus"}:
        plan = laugui_plan()
        durations = route_durations(plan)
        print("Laugui MinMax plan, flight times without events:",
              ", ".join(f"{r} {d:.1f} s" for r, d in durations.items()))  # fmt: skip
        with ProcessPoolExecutor(
            args.workers, initializer=_init, initargs=(plan, durations)
        ) as pool:
            if "scenarios" in parts:
                jobs = [(label, doc, mode) for label, doc in scenario_runs(durations)
                        for mode in ("central", "decentralised")]  # fmt: skip
                print(
                    "\n| scenario | replan | tasks | no survivor can do | makespan s | rounds "
                    "| agreed |"
                )
                print("| --- | --- | --- | --- | --- | --- | --- |")
                for f in pool.map(scenario_task, jobs):
                    print(f"| {f.label} | {f.replan} | {f.performed}/{f.planned} "
                          f"| {' '.join(f.impossible) or '-'} | {f.makespan_s:.1f} "
                          f"| {','.join(map(str, f.rounds)) or '-'} "
                          f"| {','.join(map(str, f.agreed)) or '-'} |")  # fmt: skip
            if "ratio" in parts:
                t0 = time.perf_counter()
                jobs_r = [(s, mode, 0.1) for s in range(args.seeds)
                          for mode in ("central", "decentralised")]  # fmt: skip
                flown = list(pool.map(ratio_task, jobs_r))
                central, dec = flown[0::2], flown[1::2]
                ratios = np.array(
                    [d.makespan_s / c.makespan_s for c, d in zip(central, dec, strict=True)]
                )
                worst = int(np.argmax(ratios))
                print(f"\nratio over {args.seeds} seeds (10 % loss): decentralised / central makespan "
                      f"mean {ratios.mean():.3f}, median {np.median(ratios):.3f}, worst "
                      f"{ratios.max():.3f} ({dec[worst].label}), best {ratios.min():.3f}; "
                      f"share <= 1.10: {np.mean(ratios <= 1.10):.0%}")  # fmt: skip
                for name, runs in (("central", central), ("decentralised", dec)):
                    print(f"  {name}: all tasks in {sum(f.performed == f.planned for f in runs)}/"
                          f"{len(runs)}, every doable task in {sum(f.doable_done for f in runs)}/"
                          f"{len(runs)}; task twice {sum(f.twice for f in runs)}; below reserve "
                          f"{sum(f.below_reserve for f in runs)}; agreed "
                          f"{sum(all(f.agreed) for f in runs)}")  # fmt: skip
                print(f"  transfers per re-plan: mean {np.mean([d.transfers for d in dec]):.2f}; "
                      f"({time.perf_counter() - t0:.0f} s)")  # fmt: skip
            if "consensus" in parts:
                t0 = time.perf_counter()
                print("\n| loss | runs | rounds min | mean | max | agreed | task twice | below reserve "
                      "| every doable task |")  # fmt: skip
                print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
                for loss in (0.0, 0.1, 0.3):
                    if loss == 0.1 and "ratio" in parts:
                        runs = dec  # the ratio part's decentralised runs are at 10 %
                    else:
                        seeds = range(args.consensus_seeds)
                        runs = list(
                            pool.map(ratio_task, [(s, "decentralised", loss) for s in seeds])
                        )
                    rounds = [r for f in runs for r in f.rounds]
                    print(f"| {loss:.0%} | {len(runs)} | {min(rounds)} | {np.mean(rounds):.1f} | "
                          f"{max(rounds)} | {sum(all(f.agreed) for f in runs)}/{len(runs)} | "
                          f"{sum(f.twice for f in runs)} | {sum(f.below_reserve for f in runs)} | "
                          f"{sum(f.doable_done for f in runs)}/{len(runs)} |")  # fmt: skip
                print(f"({time.perf_counter() - t0:.0f} s)")
    if "random" in parts:
        t0 = time.perf_counter()
        results: list[Flown] = []
        with ProcessPoolExecutor(args.workers, initializer=_init, initargs=(None, {})) as pool:
            for n, f in enumerate(pool.map(random_task, range(args.runs))):
                if f is None:
                    continue
                results.append(f)
                ok = sum(r.doable_done for r in results)
                print(f"  run {n}: {f.label}: {f.performed}/{f.planned} tasks, doable all done "
                      f"{f.doable_done}, undone named {f.undone_named}, no survivor can do "
                      f"{' '.join(f.impossible) or '-'}, rounds {f.rounds}, agreed {f.agreed}; "
                      f"so far {ok}/{len(results)} ({time.perf_counter() - t0:.0f} s)",
                      flush=True)  # fmt: skip
        ok = sum(f.doable_done for f in results)
        print(f"\nrandom missions: {len(results)} flown of {args.runs} generated; every doable "
              f"task performed in {ok}/{len(results)} ({ok / max(1, len(results)):.1%}); undone "
              f"tasks named with a reason in {sum(f.undone_named for f in results)}/"
              f"{len(results)}; tasks undone in all: "
              f"{sum(f.planned - f.performed for f in results)}; task twice "
              f"{sum(f.twice for f in results)}; below reserve "
              f"{sum(f.below_reserve for f in results)}; agreed "
              f"{sum(all(f.agreed) for f in results)}/{len(results)} "
              f"({time.perf_counter() - t0:.0f} s)")  # fmt: skip
    print(f"\ntotal {time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
