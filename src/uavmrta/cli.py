"""The ``uavmrta`` command: thin commands over the library, owning the terminal.

Exit status: 0 success; 1 ``check`` found violations; 2 bad input (mission, instance, plan file or
option), with a message naming the item; 3 no plan within the budgets was found; 130 interrupted
(Ctrl-C). ``uavmrta plan`` interrupted once still writes its best plan so far, checked, and exits
130 all the same: the plan is valid but the search did not run its course, and a script that
chains ``plan && simulate`` should not take it for a finished one. Interrupted twice it writes
nothing.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import click
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from uavmrta.errors import InfeasibleError, InputError, PlanError, SolverError

out = Console(highlight=False, soft_wrap=True)
err = Console(stderr=True, highlight=False)

EXIT_VIOLATIONS, EXIT_BAD_INPUT, EXIT_INFEASIBLE = 1, 2, 3
EXIT_FAILED = 1  # a solver failed (its process died) before it had a plan
EXIT_INTERRUPTED = 130
"""128 + SIGINT, the shell's status for a command ended by Ctrl-C."""


def main() -> None:
    """Run the CLI; turn every input error into a one-line message and exit status 2."""
    try:
        cli.main(standalone_mode=False)
    except click.exceptions.Abort:
        err.print("interrupted")
        sys.exit(EXIT_INTERRUPTED)
    except click.UsageError as exc:
        err.print(f"[red]error:[/red] {escape(exc.format_message())}", soft_wrap=True)
        sys.exit(EXIT_BAD_INPUT)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except InputError as exc:
        err.print(f"[red]error:[/red] {escape(str(exc))}", soft_wrap=True)
        sys.exit(EXIT_BAD_INPUT)
    except InfeasibleError as exc:
        err.print(f"[red]infeasible:[/red] {escape(str(exc))}", soft_wrap=True)
        sys.exit(EXIT_INFEASIBLE)
    except SolverError as exc:
        err.print(f"[red]error:[/red] {escape(str(exc))}", soft_wrap=True)
        sys.exit(EXIT_FAILED)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="uavmrta")
def cli() -> None:
    """Plan and fly multi-UAV inspection missions (Chakraa et al.)."""


def _mission_path(mission: str | None) -> Path:
    from uavmrta.mission import example_path

    return Path(mission) if mission else example_path("laugui")


@contextmanager
def _progress(label: str, enabled: bool) -> Iterator[Callable[[float, float], None] | None]:
    """Yield a progress callback drawing a bar on stderr (none when not a terminal/quiet)."""
    if not enabled:
        yield None
        return
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("best {task.fields[best]}"),
        TimeElapsedColumn(),
        console=err,
        transient=True,
    ) as bar:
        task = bar.add_task(label, total=1.0, best="-")

        def update(fraction: float, best: float) -> None:
            bar.update(task, completed=fraction, best=f"{best:g}")

        yield update


@cli.command()
@click.argument("mission", required=False, type=click.Path(dir_okay=False))
@click.option(
    "--instance",
    type=click.Path(dir_okay=False),
    help="Precomputed-cost JSON instead of a mission.",
)
@click.option(
    "--objective", type=click.Choice(["minsum", "minmax"]), help="Override the file's objective."
)
@click.option(
    "--solver",
    default=None,
    help="ga-lns (default), ga-paper (the paper's method), milp (exact, HiGHS), brute-force (tiny "
    "missions), ortools or pyvrp (the peers extra).",
)
@click.option(
    "--seed", type=int, default=0, show_default=True, help="Random seed: same seed, same plan."
)
@click.option(
    "--time-limit",
    type=click.FloatRange(min=0, min_open=True),
    help="Stop the solver after S seconds.",
)
@click.option("--population", type=click.IntRange(min=2), help="GA population tau_p.")
@click.option("--generations", type=click.IntRange(min=0), help="GA generations tau_g.")
@click.option(
    "--out",
    "out_path",
    type=click.Path(dir_okay=False),
    help="Plan file to write [NAME-OBJECTIVE.plan.json].",
)
@click.option("--json", "as_json", is_flag=True, help="Print the plan JSON instead of the summary.")
def plan(
    mission: str | None,
    instance: str | None,
    objective: str | None,
    solver: str | None,
    seed: int,
    time_limit: float | None,
    population: int | None,
    generations: int | None,
    out_path: str | None,
    as_json: bool,
) -> None:
    """Allocate every task of MISSION (default: the bundled Laugui example) and write the plan."""
    from uavmrta.mission import load_mission
    from uavmrta.planning.instance import load_instance
    from uavmrta.planning.interrupt import stop_on_interrupt
    from uavmrta.planning.mission_problem import problem_from_mission
    from uavmrta.planning.plan_file import dumps_plan, plan_document, write_plan
    from uavmrta.planning.planner import solve
    from uavmrta.planning.solvers import DEFAULT_SOLVER, SOLVERS

    solver = solver or DEFAULT_SOLVER
    if solver not in SOLVERS:
        raise click.UsageError(
            f"unknown solver {solver!r}; choose from {', '.join(sorted(SOLVERS))}"
        )
    if mission and instance:
        raise click.UsageError("give a MISSION or --instance FILE, not both")
    options: dict[str, Any] = {}
    if population is not None:
        options["population"] = population
    if generations is not None:
        options["generations"] = generations
    if options and not solver.startswith("ga"):
        raise click.UsageError("--population and --generations apply to the GA solvers only")

    loaded = None
    costs = None
    if instance:
        problem = load_instance(instance)
        if objective:
            problem = problem.with_objective(objective)  # type: ignore[arg-type]
    else:
        loaded = load_mission(_mission_path(mission))
        problem, costs = problem_from_mission(loaded, objective=objective)  # type: ignore[arg-type]

    label = f"{solver} {problem.objective}"
    try:
        with (
            stop_on_interrupt(lambda line: err.print(line, soft_wrap=True)) as stop,
            _progress(label, enabled=not as_json and err.is_terminal) as progress,
        ):
            result, report = solve(
                problem,
                solver=solver,
                seed=seed,
                time_limit=time_limit,
                options=options,
                progress=progress,
                stop=stop,
            )
    except ValueError as exc:  # a solver refusing the problem (brute force on a large one)
        raise click.UsageError(str(exc)) from None
    except KeyboardInterrupt:  # Ctrl-C twice, or once before the solver had any plan
        err.print("aborted: no plan written")
        sys.exit(EXIT_INTERRUPTED)
    except InfeasibleError as exc:
        if not stop.is_set():
            raise
        # Stopped before the search reached the budgets: not a verdict on the mission (exit 3).
        err.print(f"interrupted: no plan within every budget found yet; {escape(str(exc))}")
        sys.exit(EXIT_INTERRUPTED)
    document = plan_document(
        problem, result, report, seed=seed, mission=loaded, costs=costs, instance=instance
    )
    path = Path(out_path or f"{problem.name}-{problem.objective}.plan.json")
    write_plan(document, path)
    if as_json:
        click.echo(dumps_plan(document))
    else:
        _print_summary(document)
        out.print(f"plan written to [bold]{path}[/bold] (checked: every constraint holds)")
    if stop.is_set():
        if result.interrupted:
            note = (
                f"interrupted after {result.run_time_s:.1f} s: "
                "this is the best plan found so far, not the search's end"
            )
        else:  # Ctrl-C once the search had ended (checking its plan), or a deaf solver
            note = (
                f"interrupted, but {solver} had finished its search or cannot stop early: "
                "this is its finished plan"
            )
        (err if as_json else out).print(note)
        sys.exit(EXIT_INTERRUPTED)


def _print_summary(document: dict[str, Any]) -> None:
    table = Table(title=f"{document['name']} - {document['objective']}", title_justify="left")
    for column in ("robot", "tasks", "sites in order", "cost", "budget used"):
        table.add_column(
            column, justify="right" if column in ("tasks", "cost", "budget used") else "left"
        )
    for robot in document["robots"]:
        used = robot["budget_used"]
        table.add_row(
            robot["id"],
            str(sum(len(s["tasks"]) for s in robot["stops"])),
            " -> ".join(robot["sites"]) or "(stays at the depot)",
            f"{robot['route_cost']:g}",
            "-" if used is None else f"{100 * used:.0f}%",
        )
    out.print(table)
    solver = document["solver"]
    out.print(
        f"objective {document['objective']} = [bold]{document['objective_value']:g}[/bold] "
        f"(total {document['total_cost']:g}, longest {document['max_cost']:g}); "
        f"{solver['name']}, seed {document['seed']}, {solver['run_time_s']:.2f} s"
    )


@cli.command()
@click.argument("files", nargs=-1, required=True, metavar="[MISSION] PLAN")
@click.option("--instance", type=click.Path(dir_okay=False), help="Check against an instance file.")
def check(files: tuple[str, ...], instance: str | None) -> None:
    """Check PLAN against MISSION (or --instance; default: the mission the plan embeds).

    Every constraint and cost is recomputed independently of the solver that wrote the plan.
    """
    from uavmrta.mission import load_mission
    from uavmrta.planning.instance import load_instance
    from uavmrta.planning.plan_file import read_plan
    from uavmrta.planning.verify import verify_plan_file

    if len(files) > 2:
        raise click.UsageError("give at most MISSION and PLAN")
    mission, plan_path = (files[0], files[1]) if len(files) == 2 else (None, files[0])
    plan_file = read_plan(plan_path)
    problem, report, violations = verify_plan_file(
        plan_file,
        source=plan_path,
        mission=load_mission(mission) if mission else None,
        instance=load_instance(instance) if instance else None,
    )
    if violations:
        err.print(
            f"[red]{len(violations)} violation(s)[/red] in {escape(plan_path)}:", soft_wrap=True
        )
        for line in violations:
            err.print(f"  - {escape(line)}", soft_wrap=True)
        sys.exit(EXIT_VIOLATIONS)
    out.print(
        f"{plan_path}: valid; objective {problem.objective} = {report.objective_value:g}, "
        f"route costs {', '.join(f'{c:g}' for c in report.route_costs)}"
    )


@cli.command()
@click.argument("mission", required=False, type=click.Path(dir_okay=False))
def validate(mission: str | None) -> None:
    """Validate MISSION and summarise it: map, sites, tasks, who can do what."""
    from uavmrta.mission import load_mission
    from uavmrta.planning.mission_problem import problem_from_mission

    loaded = load_mission(_mission_path(mission))
    problem, _ = problem_from_mission(loaded)
    grid = loaded.grid
    out.print(
        f"[bold]{loaded.name}[/bold]: {grid.nx} x {grid.ny} cells of {grid.cell_size:g} m, "
        f"{grid.connectivity}-connected, {int(grid.blocked.sum())} obstacle cells; "
        f"{len(loaded.sites) - 1} sites + depot {loaded.sites[0].id}; {problem.num_tasks} tasks; "
        f"{problem.num_robots} robots; objective {loaded.objective}"
    )
    table = Table(title="tasks and the robots that may take them", title_justify="left")
    table.add_column("task")
    table.add_column("capable robots")
    for t in range(problem.num_tasks):
        capable = [problem.robot_ids[k] for k in range(problem.num_robots) if problem.capable[k, t]]
        table.add_row(problem.task_name(t), ", ".join(capable))
    out.print(table)
    for k, robot in enumerate(loaded.robots):
        reach = problem.cost[k, 0]
        far = max(
            (reach[i] for i in range(1, problem.num_sites) if math.isfinite(reach[i])), default=0
        )
        budget = "none" if robot.budget is None else f"{robot.budget:g}"
        out.print(
            f"  {robot.id}: sensors {', '.join(robot.sensors)}; budget {budget}; farthest site {far:g}"
        )
    out.print("valid")


@cli.command()
@click.argument("plan_path", metavar="PLAN", type=click.Path(dir_okay=False))
@click.option(
    "--out", "out_dir", type=click.Path(file_okay=False), default="sim-out", show_default=True
)
@click.option(
    "--seed", type=int, default=0, show_default=True, help="Seed of wind gusts and GPS noise."
)
@click.option(
    "--wind",
    nargs=2,
    type=float,
    metavar="SPEED DIR",
    help="Steady wind: speed in m/s, direction it blows from in degrees (0 = from the north).",
)
def simulate(plan_path: str, out_dir: str, seed: int, wind: tuple[float, float] | None) -> None:
    """Fly PLAN (a mission plan file) in the batch simulator and write its logs to --out."""
    from uavmrta.planning.plan_file import read_plan
    from uavmrta.planning.verify import verify_plan_file
    from uavmrta.sim.dynamics import GustParams
    from uavmrta.sim.flight_logs import write_outputs
    from uavmrta.sim.simulator import simulate_plan

    plan_file = read_plan(plan_path)
    if not isinstance(plan_file.document.get("mission"), dict):
        raise PlanError(
            "embeds no mission: only mission plans can be flown", item="mission", location=plan_path
        )
    _, _, violations = verify_plan_file(plan_file, source=plan_path)
    if violations:
        raise PlanError("does not match its mission: " + "; ".join(violations), location=plan_path)
    gusts = None
    if wind is not None:
        speed, bearing = wind[0], math.radians(wind[1])
        gusts = GustParams(
            mean_wind_enu_m_s=(-speed * math.sin(bearing), -speed * math.cos(bearing), 0.0),
            sigma_m_s=(0.1 * speed,) * 3,
            time_constant_s=(2.0,) * 3,
        )
    with err.status("flying the plan..."):
        result = simulate_plan(plan_file.document, seed=seed, wind=gusts)
    written = write_outputs(result, out_dir)
    summary = result.summary
    table = Table(title=f"simulation of {plan_path}", title_justify="left")
    for column in ("robot", "status", "tasks", "flight time s", "energy Wh", "planned cost"):
        table.add_column(column, justify="left" if column in ("robot", "status") else "right")
    for robot, entry in summary["robots"].items():
        table.add_row(
            robot,
            entry["status"],
            str(entry["tasks_performed"]),
            f"{entry['flight_time_s']:.1f}",
            f"{entry['energy_wh']:.2f}",
            f"{entry['planned_cost']:g}",
        )
    out.print(table)
    out.print(
        f"tasks performed {summary['tasks_performed']}/{summary['tasks_planned']}; "
        f"minimum separation {summary['min_separation_m']:.1f} m; logs in {escape(str(Path(out_dir)))} "
        f"({', '.join(sorted(written))})"
    )


@cli.command()
@click.argument("mission", required=False, type=click.Path(dir_okay=False))
@click.option(
    "--out", "out_dir", type=click.Path(file_okay=False), default="uavmrta-run", show_default=True
)
@click.option(
    "--seed", type=int, default=0, show_default=True, help="Seed of the planner and the flights."
)
def run(mission: str | None, out_dir: str, seed: int) -> None:
    """Plan MISSION (default: the bundled example) with MinSum and MinMax, fly both plans, and
    report whether planned cost predicts energy (MinSum) and flight time (MinMax)."""
    from uavmrta.mission import load_mission
    from uavmrta.report.experiment import run_experiments

    loaded = load_mission(_mission_path(mission))
    with err.status("starting...") as status:
        summary = run_experiments(
            loaded, out_dir, seed=seed, stage=lambda name: status.update(f"{name}...")
        )
    table = Table(title=f"{loaded.name}: planned cost against flight", title_justify="left")
    for column in ("experiment", "robot", "sequence", "cost", "energy Wh", "time s", "r"):
        table.add_column(
            column, justify="left" if column in ("experiment", "robot", "sequence") else "right"
        )
    for objective, quantity in (("minsum", "energy_vs_cost"), ("minmax", "time_vs_cost")):
        numbers = summary["experiments"][objective]
        for robot, entry in numbers["robots"].items():
            table.add_row(
                objective,
                robot,
                " ".join(entry["sites"]),
                f"{entry['planned_cost']:g}",
                f"{entry['energy_wh']:.2f}",
                f"{entry['flight_time_s']:.1f}",
                f"{entry[quantity]['r']:.4f}",
            )
    out.print(table)
    out.print(
        f"energy against cost (MinSum) r = [bold]{summary['energy_cost_r']:.4f}[/bold]; "
        f"time against cost (MinMax) r = [bold]{summary['time_cost_r']:.4f}[/bold]; "
        f"minimum separation {summary['min_separation_m']:.1f} m"
    )
    for text, ok in summary["checks"].items():
        out.print(f"  {'[green]ok[/green]' if ok else '[red]no[/red]'}  {escape(text)}")
    out.print(f"report: [bold]{escape(str(Path(out_dir) / 'report.html'))}[/bold]")


@cli.command()
@click.argument("logs", nargs=-1, required=True, type=click.Path(exists=True))
@click.option(
    "--percent",
    "percents",
    type=click.FloatRange(0, 100, min_open=True),
    multiple=True,
    help="Battery shares to turn into cost budgets [50, 80].",
)
def calibrate(logs: tuple[str, ...], percents: tuple[float, ...]) -> None:
    """Fit Wh and seconds per cost unit from simulation outputs (LOGS: folders written by
    `simulate` or `run`), and say what a budget in battery percent is in cost units."""
    from uavmrta.report.calibration import calibrate as fit
    from uavmrta.sim.flight_logs import read_flight_logs

    folders: list[Path] = []
    for entry in logs:
        found = sorted(
            p.parent for p in Path(entry).rglob("summary.json") if (p.parent / "legs.csv").exists()
        )
        if not found:
            raise PlanError(
                "holds no simulation output (legs.csv and summary.json)", location=entry
            )
        folders += found
    results = fit([read_flight_logs(folder) for folder in folders])
    percents = percents or (50.0, 80.0)
    table = Table(
        title=f"cost units against flight, from {len(folders)} simulation(s)", title_justify="left"
    )
    for column in (
        "robot",
        "legs",
        "Wh / cost",
        "s / cost",
        "r energy",
        "r time",
        "take-off+landing Wh",
        "inspection Wh",
        "battery Wh",
        *(f"B_k for {p:g}%" for p in percents),
    ):
        table.add_column(column, justify="left" if column == "robot" else "right")
    for c in results:
        table.add_row(
            c.robot,
            str(c.legs),
            f"{c.wh_per_cost:.4f}",
            f"{c.s_per_cost:.3f}",
            f"{c.energy_r:.4f}",
            f"{c.time_r:.4f}",
            f"{c.takeoff_landing_wh:.3f}",
            f"{c.inspection_wh:.3f}",
            f"{c.capacity_wh:.1f}",
            *(f"{c.budget_for(p):.0f}" for p in percents),
        )
    out.print(table)
    out.print(
        "B_k: cost units of transit that spend that share of the battery after take-off and "
        "landing; each site inspection takes the 'inspection Wh' on top (divide by Wh / cost "
        "for its cost-unit equivalent)."
    )


@cli.command()
def schema() -> None:
    """Print the JSON Schema of the mission file."""
    from uavmrta.mission.schema import mission_json_schema

    click.echo(json.dumps(mission_json_schema(), indent=1))


from uavmrta.export.cli import export  # noqa: E402
from uavmrta.fleet.cli import fleet  # noqa: E402
from uavmrta.supervise.cli import supervise  # noqa: E402

cli.add_command(export)
cli.add_command(supervise)
cli.add_command(fleet)


if __name__ == "__main__":
    main()
