"""Monte-Carlo campaigns: many flights of the same plans, each in a scenario drawn from a seed.

A campaign flies every plan in ``runs`` scenarios (`sample_scenarios`): a mean wind of a speed
drawn uniformly in a range and a direction drawn uniformly, flown with its Dryden turbulence
(`GustParams.for_mission`, level "wind"), and the seed of the flight's own random generator
(gusts, GPS noise). Scenario ``k`` of seed ``S`` depends on ``(S, k)`` and the wind range only:
every plan meets the same scenarios, and a longer campaign of the same seed starts with those
of a shorter one (``--resume`` then flies only the new ones).

A run is identified by `run_id`, a hash of the plan file's digest, its scenario and the
simulator's step: the same id is the same flight, on any worker or machine, and
``uavmrta simulate PLAN --seed FLIGHT_SEED --wind SPEED DIR`` flies it alone. `fly_batch` is what
a Dask task runs: a few runs of one plan, each turned into a `RunRow`; `runs_table` and
`summary` turn the rows into ``runs.parquet`` and ``summary.json``.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from uavmrta.errors import InputError
from uavmrta.files import write_bytes_atomic

CAMPAIGN_SUMMARY_FORMAT = "uavmrta.campaign-summary"  # CAMPAIGN_OUTPUT.summary_format
"""The ``format`` field of ``summary.json`` (`uavmrta.files.CAMPAIGN_OUTPUT`)."""
TURBULENCE = "wind"
"""The Dryden level flown on each run's wind: intensity from its speed (sigma_w = 0.1 x speed),
what ``uavmrta simulate --wind`` flies by default."""
DT_S = 0.02
"""The simulator's step, s (its default): part of the run id."""
MAX_WIND_M_S = 40.0
"""The strongest mean wind a mission's wind can be (`uavmrta.mission.wind.Wind`)."""
SEED_LIMIT = 2**31
"""Flight seeds are drawn in [0, SEED_LIMIT): any ``--seed`` of ``uavmrta simulate``."""
BATTERY_QUANTILES = (0.01, 0.05, 0.5)
"""The battery-left quantiles the summary gives per robot: 0.01 is the worst 1 %."""
MAKESPAN_QUANTILES = (0.5, 0.95, 0.99)


@dataclass(frozen=True)
class Scenario:
    """What one run flies in, drawn from the campaign seed.

    Attributes:
        index: the scenario's number in the campaign (0, 1, ...).
        wind_speed_m_s: mean wind at the flight altitude, m/s.
        wind_from_deg: the direction it blows from, degrees (0 = from the north).
        flight_seed: the seed of the flight's random generator (gusts, GPS noise).
    """

    index: int
    wind_speed_m_s: float
    wind_from_deg: float
    flight_seed: int


def parse_wind_range(text: str) -> tuple[float, float]:
    """Return ``LO:HI`` as two finite speeds, 0 <= LO <= HI <= 40 m/s; `ValueError` otherwise."""
    parts = text.split(":")
    if len(parts) != 2:
        raise ValueError(f"{text!r} is not LO:HI (e.g. 0:6)")
    try:
        low, high = (float(p) for p in parts)
    except ValueError:
        raise ValueError(f"{text!r} is not LO:HI with two numbers (e.g. 0:6)") from None
    if not (math.isfinite(low) and math.isfinite(high)):
        raise ValueError(f"{text!r}: speeds must be finite")
    if not 0.0 <= low <= high <= MAX_WIND_M_S:
        raise ValueError(f"{text!r}: needs 0 <= LO <= HI <= {MAX_WIND_M_S:g} m/s")
    return low, high


def sample_scenarios(seed: int, runs: int, wind_m_s: tuple[float, float]) -> list[Scenario]:
    """Return the campaign's ``runs`` scenarios; scenario ``k`` is drawn from ``(seed, k)``
    alone, so that it is the same in a campaign of any length."""
    low, high = wind_m_s
    scenarios = []
    for k in range(runs):
        rng = np.random.default_rng([seed, k])
        speed = float(rng.uniform(low, high)) if high > low else low
        scenarios.append(
            Scenario(k, speed, float(rng.uniform(0.0, 360.0)), int(rng.integers(SEED_LIMIT)))
        )
    return scenarios


def plan_digest(text: str) -> str:
    """Return the SHA-256 of a plan file's text (UTF-8): which plan a run flew."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def run_id(digest: str, scenario: Scenario) -> str:
    """Return the id of the run of the plan of ``digest`` in ``scenario``: 16 hex digits of a
    hash of everything that decides the flight (not the scenario's index, nor the campaign)."""
    key = {
        "plan_sha256": digest,
        "wind_speed_m_s": scenario.wind_speed_m_s,
        "wind_from_deg": scenario.wind_from_deg,
        "turbulence": TURBULENCE,
        "flight_seed": scenario.flight_seed,
        "dt_s": DT_S,
    }
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class RunRow:
    """One run's outcome: a row of ``runs.parquet``; per-robot lists in the plan's robot order.

    ``error`` is the exception a run raised (the other outcomes are then empty), so that one
    bad scenario does not stop a campaign of thousands; it counts as a failure.
    """

    run_id: str
    plan: str
    plan_sha256: str
    scenario: int
    wind_speed_m_s: float
    wind_from_deg: float
    turbulence: str
    flight_seed: int
    tasks_performed: int
    tasks_planned: int
    success: bool
    makespan_s: float | None
    min_separation_m: float | None
    robots: list[str]
    statuses: list[str]
    energy_wh: list[float]
    battery_percent: list[float]
    flight_time_s: list[float]
    error: str | None


@dataclass(frozen=True)
class PlanJob:
    """A plan as the workers get it: its file's text (no path: a worker may be elsewhere)."""

    label: str
    text: str
    digest: str


def reserve_percent(plan: Any) -> dict[str, float]:
    """Return each flying robot's landing reserve, % of its battery (its airframe's)."""
    mission = plan.require_mission("flown")
    by_id = {r.id: r for r in mission.robots}
    return {r.id: 100.0 * by_id[r.id].airframe.battery_reserve_fraction for r in plan.flying_robots}


@lru_cache(maxsize=8)
def _plan(text: str, label: str) -> Any:
    # Parsed and verified once per worker process and plan, not once per run.
    from uavmrta.planning.mission_plan import MissionPlan

    return MissionPlan.from_document(json.loads(text), source=label).verified(source=label)


def fly_batch(job: PlanJob, scenarios: Sequence[Scenario]) -> list[RunRow]:
    """Fly ``job``'s plan in each scenario; return one row per run (the unit of a Dask task).

    Pure: same arguments, same rows, so that a task retried after its worker died gives what
    the lost one would have.
    """
    plan = _plan(job.text, job.label)
    return [_fly(plan, job, scenario) for scenario in scenarios]


def _fly(plan: Any, job: PlanJob, scenario: Scenario) -> RunRow:
    from uavmrta.sim.simulator import simulate

    common = {
        "run_id": run_id(job.digest, scenario),
        "plan": plan.name,
        "plan_sha256": job.digest,
        "scenario": scenario.index,
        "wind_speed_m_s": scenario.wind_speed_m_s,
        "wind_from_deg": scenario.wind_from_deg,
        "turbulence": TURBULENCE,
        "flight_seed": scenario.flight_seed,
    }
    try:
        flight = simulate(
            plan,
            seed=scenario.flight_seed,
            dt=DT_S,
            wind=(scenario.wind_speed_m_s, scenario.wind_from_deg),
        )
    except Exception as exc:  # recorded in its row: one bad scenario must not end a campaign
        return RunRow(
            **common,
            tasks_performed=0,
            tasks_planned=0,
            success=False,
            makespan_s=None,
            min_separation_m=None,
            robots=[],
            statuses=[],
            energy_wh=[],
            battery_percent=[],
            flight_time_s=[],
            error=f"{type(exc).__name__}: {exc}",
        )
    robots = flight.robots
    times = [r.flight_time_s for r in robots.values()]
    return RunRow(
        **common,
        tasks_performed=flight.tasks_performed,
        tasks_planned=flight.tasks_planned,
        success=flight.tasks_performed == flight.tasks_planned,
        makespan_s=max(times, default=0.0),
        min_separation_m=flight.min_separation_m,
        robots=list(robots),
        statuses=[r.status for r in robots.values()],
        energy_wh=[r.energy_wh for r in robots.values()],
        battery_percent=[r.battery_percent for r in robots.values()],
        flight_time_s=times,
        error=None,
    )


def batches(pending: Sequence[Scenario], workers: int, largest: int = 64) -> list[list[Scenario]]:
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
            ("wind_speed_m_s", pa.float64()),
            ("wind_from_deg", pa.float64()),
            ("turbulence", pa.string()),
            ("flight_seed", pa.int64()),
            ("tasks_performed", pa.int64()),
            ("tasks_planned", pa.int64()),
            ("success", pa.bool_()),
            ("makespan_s", pa.float64()),
            ("min_separation_m", pa.float64()),
            ("robots", texts),
            ("statuses", texts),
            ("energy_wh", floats),
            ("battery_percent", floats),
            ("flight_time_s", floats),
            ("error", pa.string()),
        ]
    )


def write_runs(path: Path, rows: Iterable[RunRow]) -> Path:
    """Write ``rows`` as a Parquet file atomically, in a fixed order (plan digest, scenario):
    the same rows give the same table whichever worker flew which run."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    ordered = sorted(rows, key=lambda r: (r.plan_sha256, r.scenario, r.run_id))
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


def plan_summary(
    job: PlanJob, rows: Sequence[RunRow], reserve_percent: dict[str, float]
) -> dict[str, Any]:
    """Return one plan's numbers: success rate, makespan and battery-left quantiles."""
    flown = [r for r in rows if r.error is None]
    battery: dict[str, list[float]] = {robot: [] for robot in reserve_percent}
    for row in flown:
        for robot, left in zip(row.robots, row.battery_percent, strict=True):
            battery.setdefault(robot, []).append(left)
    return {
        "plan": job.label,
        "plan_sha256": job.digest,
        "runs": len(rows),
        "errors": len(rows) - len(flown),
        "success_rate": sum(r.success for r in rows) / len(rows) if rows else None,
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


def summary(
    plans: Sequence[tuple[PlanJob, Sequence[RunRow], dict[str, float]]],
    *,
    seed: int,
    runs: int,
    wind_m_s: tuple[float, float],
    version: str,
) -> dict[str, Any]:
    """Return ``summary.json``: the campaign's options and each plan's `plan_summary`."""
    every = [row for _, rows, _ in plans for row in rows]
    return {
        "format": CAMPAIGN_SUMMARY_FORMAT,
        "version": version,
        "seed": seed,
        "runs_per_plan": runs,
        "run_count": len(every),
        "wind_m_s": list(wind_m_s),
        "turbulence": TURBULENCE,
        "dt_s": DT_S,
        "success_rate": sum(r.success for r in every) / len(every) if every else None,
        "plans": [plan_summary(job, rows, reserve) for job, rows, reserve in plans],
    }
