"""``uavmrta campaign``: fly plans in many sampled scenarios on Dask and report the odds.

Each scenario (wind, GPS noise scale, UAV losses, flight seed: `uavmrta.report.campaign`) is
flown once per ``--replan`` mode, with the ``--events`` file's events, through the simulator's
own `simulate` (the code path of ``uavmrta simulate --events --replan``).

The runs are flown by `uavmrta.report.campaign.fly_batch` tasks on a Dask cluster: an embedded
`distributed.LocalCluster` (one single-threaded worker process per core, on 127.0.0.1, no
dashboard) unless ``--scheduler`` names a running one. Rows are written to ``runs.parquet`` as
batches end (at most every `CHECKPOINT_S`, and on Ctrl-C), so that ``--resume`` goes on where an
interrupted campaign stopped; ``summary.json`` is written last (docs/campaigns.md).
"""

from __future__ import annotations

import math
import os
import re
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from uavmrta.cli.common import err, out, out_folder_option, output_folder
from uavmrta.errors import InputError, SolverError

if TYPE_CHECKING:
    from uavmrta.mission.events import MissionEvent
    from uavmrta.report.campaign import PlanJob, RunRow, Sampling, Scenario
    from uavmrta.sim.reallocation import Replan

CHECKPOINT_S = 5.0
"""The longest a finished run waits before ``runs.parquet`` holds it."""
TASK_RETRIES = 3
"""How many times Dask runs a task again whose worker died (the task is pure: same rows)."""
SCHEDULER_TIMEOUT_S = 20
SCHEDULER_ADDRESS = re.compile(r"^(tcp|tls)://[A-Za-z0-9.\-\[\]:]+:\d{1,5}$")


def _wind_range(_ctx: click.Context, param: click.Parameter, value: str) -> tuple[float, float]:
    from uavmrta.report.campaign import parse_wind_range

    try:
        return parse_wind_range(value)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param=param) from None


def _gps_noise_range(
    _ctx: click.Context, param: click.Parameter, value: str
) -> tuple[float, float]:
    from uavmrta.report.campaign import parse_gps_noise_range

    try:
        return parse_gps_noise_range(value)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param=param) from None


def _finite(_ctx: click.Context, param: click.Parameter, value: float) -> float:
    # click's FloatRange lets NaN through (every comparison with it is false).
    if not math.isfinite(value):
        raise click.BadParameter(f"{value} is not a number in [0, 1]", param=param)
    return value


def _replan_modes(
    _ctx: click.Context, param: click.Parameter, value: tuple[str, ...]
) -> tuple[Replan, ...]:
    """Return the modes given (``none`` if none), each once, in `REPLAN_MODES` order."""
    from uavmrta.sim.reallocation import REPLAN_MODES

    given = [mode for text in value for mode in text.split(",") if mode] or ["none"]
    unknown = [mode for mode in given if mode not in REPLAN_MODES]
    if unknown:
        raise click.BadParameter(
            f"{unknown[0]!r} is not a re-plan mode (modes: {', '.join(REPLAN_MODES)})",
            param=param,
        )
    return tuple(mode for mode in REPLAN_MODES if mode in given)


def _scheduler(_ctx: click.Context, param: click.Parameter, value: str | None) -> str | None:
    if value is not None and not SCHEDULER_ADDRESS.match(value):
        raise click.BadParameter(
            f"{value!r} is not a scheduler address (tcp://HOST:PORT, e.g. tcp://127.0.0.1:8786)",
            param=param,
        )
    return value


@click.command()
@click.argument("plan_paths", metavar="PLAN [PLAN...]", nargs=-1, required=True)
@click.option(
    "--runs", type=click.IntRange(min=1), required=True, help="Runs (scenarios) per plan."
)
@click.option(
    "--wind",
    "wind_m_s",
    default="0:0",
    show_default=True,
    metavar="LO:HI",
    callback=_wind_range,
    help="Mean wind speed range, m/s: each run's speed is uniform in it, its direction uniform "
    "in 0-360 deg, with Dryden turbulence from the speed.",
)
@click.option(
    "--gps-noise",
    "gps_noise",
    default="1:1",
    show_default=True,
    metavar="LO:HI",
    callback=_gps_noise_range,
    help="GPS noise scale range: each run's scale is uniform in it and multiplies every "
    "standard deviation of the simulator's u-blox M8-like GPS noise (0: perfect fixes).",
)
@click.option(
    "--loss-prob",
    type=click.FloatRange(0.0, 1.0),
    default=0.0,
    show_default=True,
    metavar="P",
    callback=_finite,
    help="Probability that each UAV is lost during a run, independently, at a time uniform "
    "over its predicted (calm-air) flight time.",
)
@click.option(
    "--events",
    "events_path",
    type=click.Path(dir_okay=False),
    default=None,
    help="YAML file of mission events (lose, add, drain, block) every run flies, as "
    "uavmrta simulate --events takes.",
)
@click.option(
    "--replan",
    multiple=True,
    metavar="MODE[,MODE...]",
    callback=_replan_modes,
    help="What an event (or a sampled loss) triggers: none, central or decentralised, as in "
    "uavmrta simulate --replan; with several modes (--replan none,central or --replan none "
    "--replan central) every scenario is flown once per mode. "
    "Default: none.",
)
@click.option(
    "--seed",
    type=click.IntRange(min=0),
    default=0,
    show_default=True,
    help="Seed the scenarios are drawn from (scenario k depends on the seed and k only).",
)
@click.option(
    "--scheduler",
    metavar="ADDRESS",
    callback=_scheduler,
    help="A running Dask scheduler (tcp://HOST:PORT) whose workers fly the runs; default: an "
    "embedded cluster on this machine.",
)
@click.option(
    "--workers",
    type=click.IntRange(min=1),
    help="Worker processes of the embedded cluster (default: one per core).",
)
@click.option(
    "--resume",
    is_flag=True,
    help="Keep the runs already in --out's runs.parquet and fly only the others.",
)
@out_folder_option("campaign-out", "campaign results")
def campaign(
    plan_paths: tuple[str, ...],
    runs: int,
    wind_m_s: tuple[float, float],
    gps_noise: tuple[float, float],
    loss_prob: float,
    events_path: str | None,
    replan: tuple[Replan, ...],
    seed: int,
    scheduler: str | None,
    workers: int | None,
    resume: bool,
    out_dir: str,
    overwrite: bool,
) -> None:
    """Fly each PLAN in --runs sampled scenarios (wind, GPS noise, UAV losses, seed), once per
    --replan mode, on Dask; write runs.parquet, summary.json and report.html to --out."""
    from uavmrta.report.campaign import Sampling, run_id, sample_scenarios

    if resume and overwrite:
        raise click.UsageError(
            "--resume keeps the earlier runs, --overwrite removes them: not both"
        )
    if scheduler is not None and workers is not None:
        raise click.UsageError("--workers sizes the embedded cluster: not with --scheduler")
    sampling = Sampling(wind_m_s=wind_m_s, gps_noise=gps_noise, loss_prob=loss_prob)
    jobs, plans = _load_plans(plan_paths, events_path, predict=loss_prob > 0.0)
    robots = max(len(job.robot_ids) for job in jobs)
    scenarios = sample_scenarios(seed, runs, sampling, robots)
    every = [(job, s, mode) for job in jobs for s in scenarios for mode in replan]
    wanted = {run_id(job, s, mode) for job, s, mode in every}
    folder = Path(out_dir)
    done = _earlier_runs(out_dir, wanted, overwrite) if resume else []
    if not resume:
        output_folder(out_dir, _layout(), overwrite)
    skip = {row.run_id for row in done}
    pending = [(job, s, mode) for job, s, mode in every if run_id(job, s, mode) not in skip]
    if skip:
        out.print(f"resuming: {len(skip)} runs already done, {len(pending)} to fly")
    rows = done + _fly_all(pending, folder, done, scheduler, workers)
    _write_results(
        folder,
        jobs,
        plans,
        rows,
        seed=seed,
        runs=runs,
        sampling=sampling,
        replan=replan,
        events_path=events_path,
    )


def _layout() -> Any:
    from uavmrta.files import CAMPAIGN_OUTPUT

    return CAMPAIGN_OUTPUT


def _load_plans(
    paths: Sequence[str], events_path: str | None, *, predict: bool
) -> tuple[list[PlanJob], list[Any]]:
    """Return each plan as the workers get it, and as loaded and verified here (exit 2 for a
    bad one, or an events file that does not fit it, before any worker starts); the same file
    twice is refused. ``predict``: work out each robot's predicted flight time (the span its
    sampled loss is drawn over)."""
    from uavmrta.planning.mission_plan import MissionPlan
    from uavmrta.report.campaign import PlanJob, plan_digest

    events_sha256 = None
    if events_path is not None:
        try:
            events_sha256 = plan_digest(Path(events_path).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(
                f"cannot read the events file: {exc}", item="--events", location=events_path
            ) from None
    jobs, plans = [], []
    seen: dict[str, str] = {}
    for path in paths:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"cannot read the plan: {exc}", location=path) from None
        plan, _ = MissionPlan.load_flyable(path, "flown")
        digest = plan_digest(text)
        if digest in seen:
            raise InputError(
                f"is the same plan as {seen[digest]}: give each plan once", location=path
            )
        seen[digest] = path
        mission = plan.require_mission("flown")
        jobs.append(
            PlanJob(
                label=f"{plan.name} ({Path(path).name})",
                text=text,
                digest=digest,
                robot_ids=tuple(robot.id for robot in mission.robots),
                predicted_s=_predicted_flight_s(plan, mission) if predict else (),
                events=_events(events_path, mission),
                events_sha256=events_sha256,
            )
        )
        plans.append(plan)
    return jobs, plans


def _events(path: str | None, mission: Any) -> tuple[MissionEvent, ...]:
    """Return the events file's events checked against ``mission`` (exit 2 naming --events)."""
    from uavmrta.mission.events import EventsError, load_events

    if path is None:
        return ()
    try:
        return load_events(path, mission)
    except EventsError as exc:
        raise InputError(str(exc), item="--events") from None


def _predicted_flight_s(plan: Any, mission: Any) -> tuple[float | None, ...]:
    """Return each mission robot's predicted flight time, s (None: it does not fly)."""
    from uavmrta.report.campaign import DT_S
    from uavmrta.sim.predict import predict_flight

    flying = {r.robot_id: r.time_s for r in predict_flight(plan, dt=DT_S).robots}
    return tuple(flying.get(robot.id) for robot in mission.robots)


def _earlier_runs(out_dir: str, wanted: set[str], overwrite: bool) -> list[RunRow]:
    """``--resume``: return the rows in ``out_dir``'s runs.parquet (none if there is none),
    its summary removed (the folder is incomplete again until this campaign ends).

    A table holding runs that are not this campaign's (other plans, winds or seed) is refused
    rather than mixed in or dropped.
    """
    from uavmrta.files import remove_file
    from uavmrta.report.campaign import read_runs

    layout, folder = _layout(), Path(out_dir)
    table = folder / "runs.parquet"
    if not table.is_file():
        output_folder(out_dir, layout, overwrite)
        return []
    if layout.summary_kind(folder) == "foreign":
        raise InputError(
            f"its {layout.summary} is another command's: nothing resumed", location=out_dir
        )
    rows = read_runs(table)
    foreign = [row.run_id for row in rows if row.run_id not in wanted]
    if foreign:
        raise InputError(
            f"holds {len(foreign)} runs that are not this campaign's (other plans, --wind, "
            "--gps-noise, --loss-prob, --events, --replan or --seed): resume with the same "
            "options, or choose another folder",
            location=str(table),
        )
    remove_file(folder / str(layout.summary))
    return rows


@contextmanager
def _client(scheduler: str | None, workers: int | None) -> Iterator[tuple[Any, int]]:
    """Yield a Dask client and the number of workers to batch for."""
    import logging

    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT_S}s")
        except (OSError, TimeoutError) as exc:
            raise InputError(
                f"cannot reach the Dask scheduler: {exc}", item="--scheduler"
            ) from None
        with client:
            yield client, max(1, len(client.scheduler_info().get("workers", {})))
        return
    count = workers or os.cpu_count() or 1
    with (
        LocalCluster(
            n_workers=count,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=logging.ERROR,
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client, count


def _fly_all(
    pending: Sequence[tuple[PlanJob, Scenario, Replan]],
    folder: Path,
    done: list[RunRow],
    scheduler: str | None,
    workers: int | None,
) -> list[RunRow]:
    """Fly the pending runs on Dask; return their rows, checkpointed to runs.parquet."""
    # fly_batch goes to the workers by name: they import it from their installed package.
    from uavmrta.report.campaign import batches, fly_batch, write_runs

    if not pending:
        return []
    flown: list[RunRow] = []
    with _client(scheduler, workers) as (client, count), _progress(len(pending)) as advance:
        from distributed import as_completed

        # A scenario's modes side by side: a batch flies a scenario without events once.
        futures = [
            client.submit(fly_batch, job, batch, retries=TASK_RETRIES)
            for job in dict.fromkeys(j for j, _, _ in pending)
            for batch in batches([(s, m) for j, s, m in pending if j is job], count)
        ]
        last = time.monotonic()
        try:
            for future in as_completed(futures):
                try:
                    rows = future.result()
                except Exception as exc:
                    raise SolverError(
                        f"a campaign task failed on the cluster ({type(exc).__name__}: {exc}); "
                        "the runs done are in runs.parquet: --resume goes on"
                    ) from None
                flown.extend(rows)
                advance(len(rows))
                if time.monotonic() - last >= CHECKPOINT_S:
                    write_runs(folder / "runs.parquet", done + flown)
                    last = time.monotonic()
        finally:  # Ctrl-C or a lost task: what is done stays done
            write_runs(folder / "runs.parquet", done + flown)
    return flown


@contextmanager
def _progress(total: int) -> Iterator[Any]:
    """Yield ``advance(n)``: a bar of runs flown on stderr (nothing when not a terminal)."""
    if not err.is_terminal:
        yield lambda _n: None
        return
    with Progress(
        TextColumn("flying"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=err,
        transient=True,
    ) as bar:
        task = bar.add_task("runs", total=total)
        yield lambda n: bar.update(task, advance=n)


def _write_results(
    folder: Path,
    jobs: Sequence[PlanJob],
    plans: Sequence[Any],
    rows: Sequence[RunRow],
    *,
    seed: int,
    runs: int,
    sampling: Sampling,
    replan: Sequence[Replan],
    events_path: str | None,
) -> None:
    """Write runs.parquet, the figures, report.html and, last, summary.json; say where."""
    from uavmrta import __version__
    from uavmrta.files import write_json_atomic
    from uavmrta.report.campaign import reserve_percent, summary, write_runs
    from uavmrta.report.campaign_page import write_campaign_report, write_figures

    write_runs(folder / "runs.parquet", rows)
    groups = []
    for job, plan in zip(jobs, plans, strict=True):
        for mode in replan:
            mine = sorted(
                (r for r in rows if r.plan_sha256 == job.digest and r.replan == mode),
                key=lambda r: r.scenario,
            )
            groups.append((job, mode, mine, reserve_percent(plan)))
    numbers = summary(
        groups,
        seed=seed,
        runs=runs,
        sampling=sampling,
        replan=replan,
        events=None if events_path is None else Path(events_path).name,
        version=__version__,
    )
    several = len(replan) > 1
    figures = write_figures(
        folder / "figures", [(j.label, m, rs, res) for j, m, rs, res in groups], sampling.wind_m_s
    )
    write_campaign_report(folder / "report.html", numbers, figures)
    write_json_atomic(folder / "summary.json", numbers)
    for entry in numbers["plans"]:
        rate = entry["success_rate"]
        out.print(
            f"{escape(entry['plan'])}"
            + (f" (--replan {entry['replan']})" if several else "")
            + f": {entry['runs']} runs, every task performed in "
            f"{'-' if rate is None else f'{100 * rate:.1f} %'}"
            + (f" ({entry['errors']} runs failed to fly)" if entry["errors"] else "")
        )
    out.print(f"results in {escape(str(folder))} (runs.parquet, summary.json, report.html)")
