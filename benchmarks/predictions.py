"""Prediction benchmark (run by hand): predicted vs simulated per-robot flight time and energy.

    python benchmarks/predictions.py [--missions 40] [--seed 0] [--workers N] [--details FILE]
                                     [--gps default|exact]

Random missions of `benchmarks/clearance.py` (50 x 50 cells of 10 m, 6-12 obstacle circles,
8-20 sites, 3-6 robots, 4- or 8-connected), each planned MinMax and MinSum with the default
solver and ``--costs`` (default flight, the CLI's), predicted (`uavmrta.sim.predict.predict_flight`) and flown in calm air with the default
GPS noise (seed 0), or with exact GPS (``--gps exact``: what the prediction models, without the
flight-to-flight spread the receiver's error adds). Per robot it compares the flight time and energy of the prediction and of
the planner's cost-based estimate (`FlightCosts.estimate`: transit costs plus one service per
stop and the take-off and landing, converted back with the robot's rates) with the simulated
ones; per phase (take-off, transit, inspection, landing) the mean predicted-minus-flown; and
under MinMax whether the robot predicted longest is the one that flies longest. Robots that
did not complete their mission (timeout) are counted apart.
"""

from __future__ import annotations

import argparse
import collections
import logging
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from clearance import clearance_mission

from uavmrta.costs.flight import flight_costs
from uavmrta.errors import MissionError
from uavmrta.mission.load import build_mission
from uavmrta.planning.planner import plan_mission
from uavmrta.sim.dynamics import GpsNoiseParams
from uavmrta.sim.params import SimulationParams
from uavmrta.sim.predict import PHASE_KINDS, predict_flight
from uavmrta.sim.simulator import simulate


def flown_phases(result: Any, robot_id: str) -> dict[str, list[float]]:
    """Return the simulated (time s, energy Wh) per phase kind of one robot, waits included."""
    out: dict[str, list[float]] = collections.defaultdict(lambda: [0.0, 0.0])
    for leg in result.legs:
        if leg.robot == robot_id:
            out[leg.kind][0] += leg.flight_time_s
            out[leg.kind][1] += leg.energy_wh
    seen = set()
    for e in result.inspections:
        if e.robot == robot_id and (e.site, e.t_s) not in seen:  # one record per task
            seen.add((e.site, e.t_s))
            out["inspect"][0] += e.duration_s
            out["inspect"][1] += e.energy_wh
    return out


def cost_estimate(plan: Any, mission: Any, costs: Any, robot_id: str) -> tuple[float, float]:
    """Return the planner's cost-based (time s, energy Wh) of one robot's tour."""
    entry = next(r for r in plan.robots if r.id == robot_id)
    sites = [leg.target for leg in entry.legs[:-1]]
    transit = sum(leg.cost for leg in entry.legs)
    return costs.estimate(entry.index, transit, sites)


def stats(errors: list[float]) -> str:
    a = np.abs(np.asarray(errors))
    return f"{np.median(a):.2f} | {np.percentile(a, 95):.2f} | {a.max():.2f}"


@dataclass
class MissionOutcome:
    """What one random mission measured, both objectives: per-robot errors and CSV rows."""

    name: str
    rows: list[str] = field(default_factory=list)
    err: dict[str, list[float]] = field(default_factory=lambda: collections.defaultdict(list))
    phase_err: dict[str, list[float]] = field(default_factory=lambda: collections.defaultdict(list))
    waits: list[float] = field(default_factory=list)
    incomplete: int = 0
    bottleneck: tuple[bool, bool] | None = None  # (right, near-tie) under MinMax


def fly_mission(seed: int, cost_model: str, gps: str = "default") -> MissionOutcome | None:
    """Plan, predict and fly one random mission under both objectives (None: not flyable)."""
    logging.disable(logging.WARNING)
    spec = clearance_mission(seed)
    try:
        mission = build_mission(spec)
        plans = {
            o: plan_mission(mission, objective=o, seed=0, cost_model=cost_model)  # type: ignore[arg-type]
            for o in ("minmax", "minsum")
        }
        params = SimulationParams(gps=GpsNoiseParams.perfect()) if gps == "exact" else None
        results = {o: simulate(p, seed=0, params=params) for o, p in plans.items()}
    except (MissionError, ValueError):
        return None  # a walled-in site, or no room for the take-off pads
    outcome = MissionOutcome(spec.name)
    costs = flight_costs(mission)
    for objective, plan in plans.items():
        result, prediction = results[objective], predict_flight(plan)
        longest: dict[str, tuple[float, float]] = {}
        for robot_id, s in result.summary["robots"].items():
            pr = prediction.robot(robot_id)
            sim_phases = flown_phases(result, robot_id)
            outcome.rows.append(
                f"{spec.name},{objective},{robot_id},{s['status']},{pr.time_s:.2f},"
                f"{s['flight_time_s']:.2f},{pr.energy_wh:.3f},{s['energy_wh']:.3f},"
                f"{sim_phases['wait'][0]:.2f}"
            )
            if s["status"] != "mission complete":
                outcome.incomplete += 1
                continue
            t_sim, e_sim = s["flight_time_s"], s["energy_wh"]
            outcome.err["time"].append(100 * (pr.time_s / t_sim - 1))
            outcome.err["energy"].append(100 * (pr.energy_wh / e_sim - 1))
            t_cost, e_cost = cost_estimate(plan, mission, costs, robot_id)
            outcome.err["cost time"].append(100 * (t_cost / t_sim - 1))
            outcome.err["cost energy"].append(100 * (e_cost / e_sim - 1))
            longest[robot_id] = (pr.time_s, t_sim)
            for kind, (t, e) in pr.phase_totals().items():
                outcome.phase_err[f"{kind} s"].append(t - sim_phases[kind][0])
                outcome.phase_err[f"{kind} Wh"].append(e - sim_phases[kind][1])
            outcome.waits.append(sim_phases["wait"][0])
        if objective == "minmax" and longest:
            predicted = max(longest, key=lambda r: longest[r][0])
            actual = max(longest, key=lambda r: longest[r][1])
            flown_times = sorted((v[1] for v in longest.values()), reverse=True)
            tie = len(flown_times) > 1 and flown_times[1] >= 0.99 * flown_times[0]
            outcome.bottleneck = (predicted == actual, tie)
    return outcome


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--missions", type=int, default=40, help="random missions flown")
    parser.add_argument("--seed", type=int, default=0, help="first mission seed")
    parser.add_argument(
        "--costs", choices=("flight", "transit"), default="flight", help="the planner's cost model"
    )
    parser.add_argument(
        "--details", type=Path, help="also write one CSV row per robot and flight to this file"
    )
    parser.add_argument(
        "--workers", type=int, default=os.cpu_count() or 1, help="missions flown at once"
    )
    parser.add_argument(
        "--gps", choices=("default", "exact"), default="default", help="the GPS flown with"
    )
    args = parser.parse_args()
    outcomes: list[MissionOutcome] = []
    # Seeds in order; a seed whose mission cannot be flown is skipped, as one process would.
    with ProcessPoolExecutor(args.workers) as pool:
        seed = args.seed
        while len(outcomes) < args.missions:
            batch = range(seed, seed + max(args.workers, args.missions - len(outcomes)))
            seed = batch.stop
            runs = pool.map(fly_mission, batch, [args.costs] * len(batch), [args.gps] * len(batch))
            for outcome in runs:
                if outcome is not None and len(outcomes) < args.missions:
                    outcomes.append(outcome)
                    print(f"{outcome.name}: done", file=sys.stderr, flush=True)
    report(outcomes, args.details)


def report(outcomes: list[MissionOutcome], details: Path | None) -> None:
    """Print the tables of the missions flown; write the per-robot rows to ``details``."""
    if details is not None:
        header = "mission,objective,robot,status,predicted_s,flown_s,predicted_wh,flown_wh,wait_s"
        details.write_text("\n".join([header, *(r for o in outcomes for r in o.rows)]) + "\n")
    err = {
        k: [v for o in outcomes for v in o.err[k]]
        for k in ("time", "energy", "cost time", "cost energy")
    }
    incomplete = sum(o.incomplete for o in outcomes)
    n = len(err["time"])
    print(f"{len(outcomes)} missions x 2 objectives, {n} robots completed ({incomplete} did not)\n")
    print("| estimate | quantity | median abs % | 95th pct abs % | worst abs % | mean % |")
    print("|---|---|---|---|---|---|")
    for name, key in (
        ("prediction", "time"),
        ("prediction", "energy"),
        ("planner costs", "cost time"),
        ("planner costs", "cost energy"),
    ):
        quantity = key.split()[-1]
        print(f"| {name} | {quantity} | {stats(err[key])} | {np.mean(err[key]):+.2f} |")
    print("\n| phase | mean predicted - flown, s | sd, s | mean, Wh | sd, Wh |")
    print("|---|---|---|---|---|")
    for kind in PHASE_KINDS:
        t = np.array([v for o in outcomes for v in o.phase_err[f"{kind} s"]])
        e = np.array([v for o in outcomes for v in o.phase_err[f"{kind} Wh"]])
        print(f"| {kind} | {t.mean():+.2f} | {t.std():.2f} | {e.mean():+.3f} | {e.std():.3f} |")
    w = np.array([v for o in outcomes for v in o.waits])
    print(f"| (flown waits: mean {w.mean():.2f} s, sd {w.std():.2f} s) | | | | |")
    judged = [(o.name, o.bottleneck) for o in outcomes if o.bottleneck is not None]
    right = sum(b[0] for _, b in judged)
    ties = sum(b[1] for _, b in judged)
    wrong = [f"{name}{' (near-tie)' if b[1] else ''}" for name, b in judged if not b[0]]
    print(
        f"\nMinMax bottleneck (robot predicted longest flies longest): {right} / {len(judged)} "
        f"missions ({100 * right / max(len(judged), 1):.0f} %); near-ties (top two flown within "
        f"1 %): {ties}; wrong: {', '.join(wrong) or 'none'}"
    )


if __name__ == "__main__":
    main()
