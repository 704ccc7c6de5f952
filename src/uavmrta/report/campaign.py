"""Monte-Carlo campaigns: many flights of the same plans, each in a scenario drawn from a seed.

A campaign flies every plan in ``runs`` scenarios (`sample_scenarios`), drawn from its
`Sampling`: a mean wind of a speed drawn uniformly in a range and a direction drawn uniformly,
flown with its Dryden turbulence (`GustParams.for_mission`, level "wind"); a GPS noise scale
drawn uniformly in a range (times the u-blox M8-like `GpsNoiseParams`); for each robot a
Bernoulli draw of its loss (probability ``loss_prob``) and, if lost, when, as a share of its
predicted flight time drawn uniformly; and the seed of the flight's own random generator
(gusts, GPS noise). Scenario ``k`` of seed ``S`` depends on ``(S, k)`` and the sampling only:
every plan meets the same scenarios, and a longer campaign of the same seed starts with those
of a shorter one (``--resume`` then flies only the new ones).

Each scenario is flown once per re-plan mode (``none``, ``central``, ``decentralised``,
`uavmrta.sim.reallocation`), with its sampled losses and the events file's events, so that the
modes are compared on the same scenarios. A run is identified by `run_id`, a hash of the plan
file's digest, everything its scenario decides (losses included), the events, the mode and the
simulator's step: the same id is the same flight, on any worker or machine, and
``uavmrta simulate PLAN --seed FLIGHT_SEED --wind SPEED FROM --events FILE --replan MODE DIR``
flies it alone (`run_events` gives the events it flies). `fly_batch` is what a Dask task runs:
a few runs of one plan, each turned into a `RunRow`; `write_runs` and `summary` turn the rows
into ``runs.parquet`` and ``summary.json``.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from uavmrta.errors import InputError
from uavmrta.files import write_bytes_atomic
from uavmrta.mission.events import MissionEvent
from uavmrta.sim.reallocation import MESH_LOSS, REPLAN_MODES, Replan

CAMPAIGN_SUMMARY_FORMAT = "uavmrta.campaign-summary"  # CAMPAIGN_OUTPUT.summary_format
"""The ``format`` field of ``summary.json`` (`uavmrta.files.CAMPAIGN_OUTPUT`)."""
TURBULENCE = "wind"
"""The Dryden level flown on each run's wind: intensity from its speed (sigma_w = 0.1 x speed),
what ``uavmrta simulate --wind`` flies by default."""
DT_S = 0.02
"""The simulator's step, s (its default): part of the run id."""
MAX_WIND_M_S = 40.0
"""The strongest mean wind a mission's wind can be (`uavmrta.mission.wind.Wind`)."""
MAX_GPS_NOISE_SCALE = 10.0
"""The largest GPS noise scale: 10 x a u-blox M8 is 25 m CEP, a receiver barely working."""
SEED_LIMIT = 2**31
"""Flight seeds are drawn in [0, SEED_LIMIT): any ``--seed`` of ``uavmrta simulate``."""
LOSS_STREAM = 1
"""The losses are drawn from ``(seed, k, LOSS_STREAM)``, apart from the wind and flight seed, so
that turning ``--loss-prob`` on leaves those of every scenario as they were."""
LOSS_TIME_STEP_S = 0.01
"""A sampled loss time is rounded to this, s, so that the ``runs.parquet`` value written in an
events file is the very time the campaign flew."""
LOSS_ITEM = "--loss-prob"
"""The ``item`` of a sampled loss event, where a flight summary lists its events."""
BATTERY_QUANTILES = (0.01, 0.05, 0.5)
"""The battery-left quantiles the summary gives per robot: 0.01 is the worst 1 %."""
MAKESPAN_QUANTILES = (0.5, 0.95, 0.99)
LOST = "lost"
"""The status of a UAV lost in flight (`ExitStatus.LOST`): it never lands, so its battery
is not a battery at landing."""


@dataclass(frozen=True)
class Sampling:
    """What a campaign's scenarios are drawn from (its options).

    Attributes:
        wind_m_s: the range of the mean wind speed, m/s (uniform).
        gps_noise: the range of the GPS noise scale (uniform), times `GpsNoiseParams`' sigmas.
        loss_prob: the probability that each robot is lost during its flight.
    """

    wind_m_s: tuple[float, float] = (0.0, 0.0)
    gps_noise: tuple[float, float] = (1.0, 1.0)
    loss_prob: float = 0.0


@dataclass(frozen=True)
class Scenario:
    """What one run flies in, drawn from the campaign seed; the same for every plan.

    Attributes:
        index: the scenario's number in the campaign (0, 1, ...).
        wind_speed_m_s: mean wind at the flight altitude, m/s.
        wind_from_deg: the direction it blows from, degrees (0 = from the north).
        flight_seed: the seed of the flight's random generator (gusts, GPS noise).
        gps_noise_scale: the factor on every sigma of the default GPS noise (1: a u-blox M8).
        losses: ``(robot, share)`` for each robot drawn lost: its index in the mission's robots
            and when, as a share in [0, 1) of its predicted flight time (`run_losses`).
    """

    index: int
    wind_speed_m_s: float
    wind_from_deg: float
    flight_seed: int
    gps_noise_scale: float = 1.0
    losses: tuple[tuple[int, float], ...] = ()


def parse_range(text: str, what: str, limit: float, example: str) -> tuple[float, float]:
    """Return ``LO:HI`` as two finite numbers, 0 <= LO <= HI <= limit; `ValueError` otherwise
    (``what`` and ``example`` say what is meant)."""
    parts = text.split(":")
    if len(parts) != 2:
        raise ValueError(f"{text!r} is not LO:HI (e.g. {example})")
    try:
        low, high = (float(p) for p in parts)
    except ValueError:
        raise ValueError(f"{text!r} is not LO:HI with two numbers (e.g. {example})") from None
    if not (math.isfinite(low) and math.isfinite(high)):
        raise ValueError(f"{text!r}: {what} must be finite")
    if not 0.0 <= low <= high <= limit:
        raise ValueError(f"{text!r}: needs 0 <= LO <= HI <= {limit:g}")
    return low, high


def parse_wind_range(text: str) -> tuple[float, float]:
    """Return ``LO:HI`` as two finite speeds, 0 <= LO <= HI <= 40 m/s; `ValueError` otherwise."""
    return parse_range(text, "speeds", MAX_WIND_M_S, "0:6")


def parse_gps_noise_range(text: str) -> tuple[float, float]:
    """Return ``LO:HI`` as two GPS noise scales, 0 <= LO <= HI <= 10; `ValueError` otherwise."""
    return parse_range(text, "scales", MAX_GPS_NOISE_SCALE, "0.5:2")


def _uniform(rng: np.random.Generator, low: float, high: float) -> float:
    # A fixed value draws nothing, so that the draws after it do not depend on the range.
    return float(rng.uniform(low, high)) if high > low else low


def sample_scenarios(seed: int, runs: int, sampling: Sampling, robots: int = 0) -> list[Scenario]:
    """Return the campaign's ``runs`` scenarios; scenario ``k`` is drawn from ``(seed, k)``
    alone, so that it is the same in a campaign of any length.

    ``robots`` is the most robots a plan's mission has: robot ``n``'s loss draws (whether, then
    when) are the n-th pair of the scenario's loss stream, the same for any count.
    """
    scenarios = []
    for k in range(runs):
        rng = np.random.default_rng([seed, k])
        speed = _uniform(rng, *sampling.wind_m_s)
        from_deg = float(rng.uniform(0.0, 360.0))
        flight_seed = int(rng.integers(SEED_LIMIT))
        gps = _uniform(rng, *sampling.gps_noise)
        losses: tuple[tuple[int, float], ...] = ()
        if sampling.loss_prob > 0.0 and robots > 0:
            draws = np.random.default_rng([seed, k, LOSS_STREAM]).random((robots, 2))
            losses = tuple(
                (n, float(share))
                for n, (lost, share) in enumerate(draws)
                if lost < sampling.loss_prob
            )
        scenarios.append(Scenario(k, speed, from_deg, flight_seed, gps, losses))
    return scenarios


def plan_digest(text: str) -> str:
    """Return the SHA-256 of a plan file's text (UTF-8): which plan a run flew."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class PlanJob:
    """A plan as the workers get it: its file's text (no path: a worker may be elsewhere), and
    what a run of it needs from the main process, worked out once.

    Attributes:
        label: how the report names it.
        text, digest: the plan file's text and its SHA-256.
        robot_ids: its mission's robot ids, in mission order.
        predicted_s: each of those robots' predicted (calm-air) flight time, s; None for one
            that does not fly. Empty when no loss is sampled (nothing needs it).
        events: the events file's events, checked against this plan's mission.
        events_sha256: the events file's SHA-256 (None: no events file).
    """

    label: str
    text: str
    digest: str
    robot_ids: tuple[str, ...] = ()
    predicted_s: tuple[float | None, ...] = ()
    events: tuple[MissionEvent, ...] = ()
    events_sha256: str | None = None


def run_losses(job: PlanJob, scenario: Scenario) -> list[tuple[str, float]]:
    """Return the scenario's losses in ``job``'s plan: (robot id, mission time s), in time
    order; a robot that does not fly in it is not lost."""
    losses = []
    for n, share in scenario.losses:
        if n < len(job.predicted_s) and (flight_s := job.predicted_s[n]) is not None:
            at = round(share * flight_s / LOSS_TIME_STEP_S) * LOSS_TIME_STEP_S
            losses.append((job.robot_ids[n], round(at, 2)))
    return sorted(losses, key=lambda loss: loss[1])


def run_events(job: PlanJob, scenario: Scenario) -> tuple[MissionEvent, ...]:
    """Return the events a run flies: the events file's and the scenario's losses, in time
    order (the file's first at equal times)."""
    index = {robot: n for n, robot in enumerate(job.robot_ids)}
    lost = [
        MissionEvent(at, "lose", LOSS_ITEM, robot=index[robot])
        for robot, at in run_losses(job, scenario)
    ]
    return tuple(sorted((*job.events, *lost), key=lambda e: e.at_s))


def run_id(job: PlanJob, scenario: Scenario, replan: Replan = "none") -> str:
    """Return the id of the run of ``job``'s plan in ``scenario`` with re-plan mode ``replan``:
    16 hex digits of a hash of everything that decides the flight (not the scenario's index,
    nor the campaign)."""
    key = {
        "plan_sha256": job.digest,
        "wind_speed_m_s": scenario.wind_speed_m_s,
        "wind_from_deg": scenario.wind_from_deg,
        "turbulence": TURBULENCE,
        "flight_seed": scenario.flight_seed,
        "gps_noise_scale": scenario.gps_noise_scale,
        "losses": run_losses(job, scenario),
        "events_sha256": job.events_sha256,
        "replan": replan,
        "mesh_loss": MESH_LOSS,
        "dt_s": DT_S,
    }
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class RunRow:
    """One run's outcome: a row of ``runs.parquet``; per-robot lists in the plan's robot order.

    ``loss_robots`` and ``loss_at_s`` are the scenario's sampled losses (robot, mission time s);
    ``lost_robots`` the UAVs whose run ended lost (sampled or scripted). ``error`` is the
    exception a run raised (the other outcomes are then empty), so that one bad scenario does
    not stop a campaign of thousands; it counts as a failure.
    """

    run_id: str
    plan: str
    plan_sha256: str
    scenario: int
    replan: str
    wind_speed_m_s: float
    wind_from_deg: float
    turbulence: str
    flight_seed: int
    gps_noise_scale: float
    loss_robots: list[str]
    loss_at_s: list[float]
    events_sha256: str | None
    tasks_performed: int
    tasks_planned: int
    success: bool
    makespan_s: float | None
    min_separation_m: float | None
    lost_robots: list[str]
    reallocations: int
    tasks_moved: int
    robots: list[str]
    statuses: list[str]
    energy_wh: list[float]
    battery_percent: list[float]
    flight_time_s: list[float]
    error: str | None


def reserve_percent(plan: Any) -> dict[str, float]:
    """Return each flying robot's landing reserve, % of its battery (its airframe's)."""
    mission = plan.require_mission("flown")
    by_id = {r.id: r for r in mission.robots}
    return {r.id: 100.0 * by_id[r.id].airframe.battery_reserve_fraction for r in plan.flying_robots}


def scaled_gps_noise(scale: float) -> Any:
    """Return the default GPS noise (`GpsNoiseParams`, a u-blox M8) with every standard
    deviation times ``scale``; its correlation time and shared share as they are."""
    from uavmrta.sim.dynamics import GpsNoiseParams

    gps = GpsNoiseParams()
    bias_e, bias_n, bias_u = gps.bias_sigma_m
    white_e, white_n, white_u = gps.white_sigma_m
    return replace(
        gps,
        bias_sigma_m=(scale * bias_e, scale * bias_n, scale * bias_u),
        white_sigma_m=(scale * white_e, scale * white_n, scale * white_u),
        velocity_sigma_m_s=scale * gps.velocity_sigma_m_s,
    )


@lru_cache(maxsize=8)
def _plan(text: str, label: str) -> Any:
    # Parsed and verified once per worker process and plan, not once per run.
    from uavmrta.planning.mission_plan import MissionPlan

    return MissionPlan.from_document(json.loads(text), source=label).verified(source=label)


def fly_batch(job: PlanJob, runs: Sequence[tuple[Scenario, Replan]]) -> list[RunRow]:
    """Fly ``job``'s plan in each (scenario, re-plan mode); return one row per run (the unit of
    a Dask task).

    Pure: same arguments, same rows, so that a task retried after its worker died gives what
    the lost one would have. A scenario without events is flown once for all its modes: with
    nothing to re-plan on, every mode flies the same flight.
    """
    plan = _plan(job.text, job.label)
    calm: dict[int, Any] = {}  # scenario index -> flight, for the runs without events
    rows = []
    for scenario, replan in runs:
        events = run_events(job, scenario)
        if events or scenario.index not in calm:
            flight = _flight(plan, scenario, events, replan)
            if not events:
                calm[scenario.index] = flight
        else:
            flight = calm[scenario.index]
        rows.append(_row(plan, job, scenario, replan, flight))
    return rows


def _flight(plan: Any, scenario: Scenario, events: Sequence[MissionEvent], replan: Replan) -> Any:
    # The flight, or the exception it raised (recorded in its row: one bad scenario must not
    # end a campaign).
    from uavmrta.sim.params import SimulationParams
    from uavmrta.sim.simulator import simulate

    params = (
        None
        if scenario.gps_noise_scale == 1.0
        else SimulationParams(gps=scaled_gps_noise(scenario.gps_noise_scale))
    )
    try:
        return simulate(
            plan,
            seed=scenario.flight_seed,
            dt=DT_S,
            wind=(scenario.wind_speed_m_s, scenario.wind_from_deg),
            params=params,
            events=events,
            replan=replan if events else "none",
        )
    except Exception as exc:
        return exc


def _row(plan: Any, job: PlanJob, scenario: Scenario, replan: Replan, flight: Any) -> RunRow:
    losses = run_losses(job, scenario)
    common: dict[str, Any] = {
        "run_id": run_id(job, scenario, replan),
        "plan": plan.name,
        "plan_sha256": job.digest,
        "scenario": scenario.index,
        "replan": replan,
        "wind_speed_m_s": scenario.wind_speed_m_s,
        "wind_from_deg": scenario.wind_from_deg,
        "turbulence": TURBULENCE,
        "flight_seed": scenario.flight_seed,
        "gps_noise_scale": scenario.gps_noise_scale,
        "loss_robots": [robot for robot, _ in losses],
        "loss_at_s": [at for _, at in losses],
        "events_sha256": job.events_sha256,
    }
    if isinstance(flight, Exception):
        return RunRow(
            **common,
            tasks_performed=0,
            tasks_planned=0,
            success=False,
            makespan_s=None,
            min_separation_m=None,
            lost_robots=[],
            reallocations=0,
            tasks_moved=0,
            robots=[],
            statuses=[],
            energy_wh=[],
            battery_percent=[],
            flight_time_s=[],
            error=f"{type(flight).__name__}: {flight}",
        )
    robots = flight.robots
    times = [r.flight_time_s for r in robots.values()]
    reallocations = flight.summary.get("reallocations", [])
    return RunRow(
        **common,
        tasks_performed=flight.tasks_performed,
        tasks_planned=flight.tasks_planned,
        success=flight.tasks_performed == flight.tasks_planned,
        makespan_s=max(times, default=0.0),
        min_separation_m=flight.min_separation_m,
        lost_robots=[robot for robot, r in robots.items() if r.status == LOST],
        reallocations=len(reallocations),
        tasks_moved=sum(len(entry["tasks_moved"]) for entry in reallocations),
        robots=list(robots),
        statuses=[r.status for r in robots.values()],
        energy_wh=[r.energy_wh for r in robots.values()],
        battery_percent=[r.battery_percent for r in robots.values()],
        flight_time_s=times,
        error=None,
    )


def batches(pending: Sequence[Any], workers: int, largest: int = 64) -> list[list[Any]]:
    """Split ``pending`` into batches: about four per worker (so that a slow worker or a retried
    task does not hold the end), never more than ``largest`` runs, never empty."""
    if not pending:
        return []
    size = max(1, min(largest, math.ceil(len(pending) / (4 * max(1, workers)))))
    return [list(pending[i : i + size]) for i in range(0, len(pending), size)]


# --- runs.parquet --------------------------------------------------------------------------


def _schema() -> Any:
    import pyarrow as pa

    floats, texts = pa.list_(pa.float64()), pa.list_(pa.string())
    return pa.schema(
        [
            ("run_id", pa.string()),
            ("plan", pa.string()),
            ("plan_sha256", pa.string()),
            ("scenario", pa.int64()),
            ("replan", pa.string()),
            ("wind_speed_m_s", pa.float64()),
            ("wind_from_deg", pa.float64()),
            ("turbulence", pa.string()),
            ("flight_seed", pa.int64()),
            ("gps_noise_scale", pa.float64()),
            ("loss_robots", texts),
            ("loss_at_s", floats),
            ("events_sha256", pa.string()),
            ("tasks_performed", pa.int64()),
            ("tasks_planned", pa.int64()),
            ("success", pa.bool_()),
            ("makespan_s", pa.float64()),
            ("min_separation_m", pa.float64()),
            ("lost_robots", texts),
            ("reallocations", pa.int64()),
            ("tasks_moved", pa.int64()),
            ("robots", texts),
            ("statuses", texts),
            ("energy_wh", floats),
            ("battery_percent", floats),
            ("flight_time_s", floats),
            ("error", pa.string()),
        ]
    )


def _mode_order(mode: str) -> int:
    return REPLAN_MODES.index(mode) if mode in REPLAN_MODES else len(REPLAN_MODES)


def write_runs(path: Path, rows: Iterable[RunRow]) -> Path:
    """Write ``rows`` as a Parquet file atomically, in a fixed order (plan digest, scenario,
    mode): the same rows give the same table whichever worker flew which run."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    ordered = sorted(
        rows, key=lambda r: (r.plan_sha256, r.scenario, _mode_order(r.replan), r.run_id)
    )
    table = pa.Table.from_pylist([asdict(r) for r in ordered], schema=_schema())
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return write_bytes_atomic(path, sink.getvalue().to_pybytes())


def read_runs(path: Path) -> list[RunRow]:
    """Return the rows of a ``runs.parquet`` this module wrote; `InputError` naming the file
    if it is not one (unreadable, another schema)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise InputError(f"cannot read the earlier runs: {exc}", location=str(path)) from None
    expected = _schema()
    if not table.schema.equals(expected):
        raise InputError(
            "is not a runs table of this version (its columns differ): give --overwrite "
            "instead of --resume to start again",
            location=str(path),
        )
    return [RunRow(**row) for row in table.to_pylist()]


# --- summary.json --------------------------------------------------------------------------


def _names(levels: Sequence[float]) -> list[str]:
    return [f"p{round(100 * q):02d}" for q in levels]


def _quantiles(values: Sequence[float], levels: Sequence[float]) -> dict[str, float | None]:
    if not values:
        empty: dict[str, float | None] = dict.fromkeys((*_names(levels), "min", "max"))
        return empty
    array = np.asarray(values, dtype=float)
    out: dict[str, float | None] = {
        name: float(np.quantile(array, q)) for name, q in zip(_names(levels), levels, strict=True)
    }
    return out | {"min": float(array.min()), "max": float(array.max())}


def _rate(rows: Sequence[RunRow]) -> float | None:
    return sum(r.success for r in rows) / len(rows) if rows else None


def landed_battery(rows: Iterable[RunRow]) -> dict[str, list[float]]:
    """Return per robot the battery left at landing (%) over ``rows``: a UAV lost in flight
    did not land, and a run that raised flew nothing."""
    battery: dict[str, list[float]] = {}
    for row in rows:
        for robot, status, left in zip(row.robots, row.statuses, row.battery_percent, strict=True):
            if status != LOST:
                battery.setdefault(robot, []).append(left)
    return battery


def plan_summary(
    job: PlanJob, replan: str, rows: Sequence[RunRow], reserve_percent: dict[str, float]
) -> dict[str, Any]:
    """Return one plan's numbers in one re-plan mode: success rate (over every run, and over
    the runs that lost a UAV), re-allocations, makespan and battery-left quantiles."""
    flown = [r for r in rows if r.error is None]
    with_loss = [r for r in rows if r.lost_robots]
    battery: dict[str, list[float]] = {robot: [] for robot in reserve_percent}
    battery |= landed_battery(flown)
    return {
        "plan": job.label,
        "plan_sha256": job.digest,
        "replan": replan,
        "runs": len(rows),
        "errors": len(rows) - len(flown),
        "success_rate": _rate(rows),
        "runs_with_loss": len(with_loss),
        "success_rate_with_loss": _rate(with_loss),
        "reallocations": sum(r.reallocations for r in rows),
        "tasks_moved": sum(r.tasks_moved for r in rows),
        "makespan_s": _quantiles(
            [r.makespan_s for r in flown if r.makespan_s is not None], MAKESPAN_QUANTILES
        ),
        "battery_percent_at_landing": {
            robot: {
                "reserve_percent": reserve_percent.get(robot),
                "below_reserve_rate": (
                    sum(v < reserve_percent[robot] for v in values) / len(values)
                    if values and robot in reserve_percent
                    else None
                ),
                **_quantiles(values, BATTERY_QUANTILES),
            }
            for robot, values in battery.items()
        },
    }


def paired_with_none(rows: Sequence[RunRow], none: Sequence[RunRow]) -> dict[str, int]:
    """Return, over the scenarios flown both ways, how many succeed with this mode only
    (``rescued``), with ``none`` only (``spoiled``), or alike (``same``)."""
    without = {r.scenario: r.success for r in none}
    pairs = [(r.success, without[r.scenario]) for r in rows if r.scenario in without]
    return {
        "rescued": sum(mine and not theirs for mine, theirs in pairs),
        "spoiled": sum(theirs and not mine for mine, theirs in pairs),
        "same": sum(mine == theirs for mine, theirs in pairs),
    }


Group = tuple[PlanJob, str, Sequence[RunRow], dict[str, float]]
"""One plan in one re-plan mode: the plan, the mode, its rows, its robots' reserves (%)."""


def summary(
    groups: Sequence[Group],
    *,
    seed: int,
    runs: int,
    sampling: Sampling,
    replan: Sequence[str],
    events: str | None,
    version: str,
) -> dict[str, Any]:
    """Return ``summary.json``: the campaign's options, the numbers of each re-plan mode over
    every plan (``by_replan``) and each plan's `plan_summary` per mode (``plans``)."""
    every = [row for _, _, rows, _ in groups for row in rows]
    entries = []
    for job, mode, rows, reserve in groups:
        entry = plan_summary(job, mode, rows, reserve)
        none = [rs for j, m, rs, _ in groups if j is job and m == "none"]
        if mode != "none" and none:
            entry["vs_none"] = paired_with_none(rows, none[0])
        entries.append(entry)
    by_replan = {}
    for mode in replan:
        mine = [row for _, m, rows, _ in groups if m == mode for row in rows]
        flown = [r.makespan_s for r in mine if r.error is None and r.makespan_s is not None]
        by_replan[mode] = {
            "runs": len(mine),
            "success_rate": _rate(mine),
            "runs_with_loss": sum(bool(r.lost_robots) for r in mine),
            "success_rate_with_loss": _rate([r for r in mine if r.lost_robots]),
            "makespan_s": _quantiles(flown, MAKESPAN_QUANTILES),
        }
    return {
        "format": CAMPAIGN_SUMMARY_FORMAT,
        "version": version,
        "seed": seed,
        "runs_per_plan": runs,
        "run_count": len(every),
        "wind_m_s": list(sampling.wind_m_s),
        "turbulence": TURBULENCE,
        "gps_noise": list(sampling.gps_noise),
        "loss_prob": sampling.loss_prob,
        "events": events,
        "events_sha256": next((j.events_sha256 for j, _, _, _ in groups), None),
        "replan": list(replan),
        "mesh_loss": MESH_LOSS,
        "dt_s": DT_S,
        "success_rate": _rate(every),
        "by_replan": by_replan,
        "plans": entries,
    }
