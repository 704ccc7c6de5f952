"""Prediction benchmark (run by hand): predicted vs simulated per-robot flight time and energy.

    python benchmarks/predictions.py [--missions 40] [--seed 0]

Random missions of `benchmarks/clearance.py` (50 x 50 cells of 10 m, 6-12 obstacle circles,
8-20 sites, 3-6 robots, 4- or 8-connected), each planned MinMax and MinSum with the default
solver and ``--costs`` (default flight, the CLI's), predicted (`uavmrta.sim.predict.predict_flight`) and flown in calm air with the default
GPS noise (seed 0). Per robot it compares the flight time and energy of the prediction and of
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
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from clearance import clearance_mission

from uavmrta.costs.flight import flight_costs
from uavmrta.errors import MissionError
from uavmrta.mission.load import build_mission
from uavmrta.planning.planner import plan_mission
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
    args = parser.parse_args()
    rows: list[str] = [
        "mission,objective,robot,status,predicted_s,flown_s,predicted_wh,flown_wh,wait_s"
    ]
    logging.disable(logging.WARNING)
    err: dict[str, list[float]] = collections.defaultdict(list)
    phase_err: dict[str, list[float]] = collections.defaultdict(list)
    waits: list[float] = []
    bottleneck = [0, 0, 0]  # right, missions, near-ties
    wrong: list[str] = []
    incomplete = 0
    flown, seed = 0, args.seed
    while flown < args.missions:
        spec = clearance_mission(seed)
        seed += 1
        try:
            mission = build_mission(spec)
            plans = {
                o: plan_mission(mission, objective=o, seed=0, cost_model=args.costs)
                for o in ("minmax", "minsum")
            }
            results = {o: simulate(p, seed=0) for o, p in plans.items()}
        except (MissionError, ValueError):
            continue  # a walled-in site, or no room for the take-off pads
        flown += 1
        costs = flight_costs(mission)
        for objective, plan in plans.items():
            result, prediction = results[objective], predict_flight(plan)
            longest: dict[str, tuple[float, float]] = {}
            for robot_id, s in result.summary["robots"].items():
                guess = prediction.robot(robot_id)
                rows.append(
                    f"{spec.name},{objective},{robot_id},{s['status']},{guess.time_s:.2f},"
                    f"{s['flight_time_s']:.2f},{guess.energy_wh:.3f},{s['energy_wh']:.3f},"
                    f"{flown_phases(result, robot_id)['wait'][0]:.2f}"
                )
                if s["status"] != "mission complete":
                    incomplete += 1
                    continue
                pr = prediction.robot(robot_id)
                t_sim, e_sim = s["flight_time_s"], s["energy_wh"]
                err["time"].append(100 * (pr.time_s / t_sim - 1))
                err["energy"].append(100 * (pr.energy_wh / e_sim - 1))
                t_cost, e_cost = cost_estimate(plan, mission, costs, robot_id)
                err["cost time"].append(100 * (t_cost / t_sim - 1))
                err["cost energy"].append(100 * (e_cost / e_sim - 1))
                longest[robot_id] = (pr.time_s, t_sim)
                sim_phases = flown_phases(result, robot_id)
                for kind, (t, e) in pr.phase_totals().items():
                    phase_err[f"{kind} s"].append(t - sim_phases[kind][0])
                    phase_err[f"{kind} Wh"].append(e - sim_phases[kind][1])
                waits.append(sim_phases["wait"][0])
            if objective == "minmax" and len(longest) >= 1:
                predicted = max(longest, key=lambda r: longest[r][0])
                flown_times = sorted((v[1] for v in longest.values()), reverse=True)
                actual = max(longest, key=lambda r: longest[r][1])
                bottleneck[0] += predicted == actual
                bottleneck[1] += 1
                tie = len(flown_times) > 1 and flown_times[1] >= 0.99 * flown_times[0]
                bottleneck[2] += tie
                if predicted != actual:
                    wrong.append(f"{spec.name}{' (near-tie)' if tie else ''}")
        print(f"{spec.name}: done", file=sys.stderr, flush=True)
    if args.details is not None:
        args.details.write_text("\n".join(rows) + "\n")
    n = len(err["time"])
    print(f"{flown} missions x 2 objectives, {n} robots completed ({incomplete} did not)\n")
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
        t, e = np.array(phase_err[f"{kind} s"]), np.array(phase_err[f"{kind} Wh"])
        print(f"| {kind} | {t.mean():+.2f} | {t.std():.2f} | {e.mean():+.3f} | {e.std():.3f} |")
    w = np.array(waits)
    print(f"| wait (not predicted) | {-w.mean():+.2f} | {w.std():.2f} | | |")
    right, total, ties = bottleneck
    print(
        f"\nMinMax bottleneck (robot predicted longest flies longest): {right} / {total} "
        f"missions ({100 * right / max(total, 1):.0f} %); near-ties (top two flown within "
        f"1 %): {ties}; wrong: {', '.join(wrong) or 'none'}"
    )


if __name__ == "__main__":
    main()
