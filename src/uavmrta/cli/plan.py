"""``uavmrta plan``: allocate every task of a mission (or an instance) and write the checked plan.

``--time-limit`` is the whole command's wall time, counted from the process's start: the
solver gets what start-up, the costs and kernel loading left, less a reserve for predicting and
writing the plan (`_reserve_s`); the plan's solver stats record the split.

Interrupted once (Ctrl-C), it still writes its best plan so far, checked, and exits 130 all the
same: the plan is valid but the search did not run its course, and a script that chains ``plan
&& simulate`` should not take it for a finished one. Interrupted twice it writes nothing.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click
from rich.markup import escape
from rich.table import Table

from uavmrta.cli import command_started
from uavmrta.cli.common import ExitCode, costs_option, err, mission_path, out, solver_progress
from uavmrta.cli.wind import check_wind, wind_option
from uavmrta.errors import InfeasibleError, InputError

if TYPE_CHECKING:
    from uavmrta.mission.wind import Wind
    from uavmrta.planning.mission_plan import MissionPlan


@click.command()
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
    help="Finish within S seconds of wall time, start-up and writing included (the solver "
    "gets what is left; at least 0.1 s).",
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
@costs_option()
@wind_option(
    "legs are priced in it; refuses (exit 3) a plan that must fly a leg the airframe cannot "
    "fly at cruise speed, warns above 80 %."
)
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
    cost_model: str,
    wind: Wind | None,
) -> None:
    """Allocate every task of MISSION (default: the bundled Laugui example) and write the plan."""
    started = command_started()
    from uavmrta.mission import load_mission
    from uavmrta.planning.instance import load_instance
    from uavmrta.planning.interrupt import stop_on_interrupt
    from uavmrta.planning.mission_problem import problem_from_mission
    from uavmrta.planning.planner import plan_problem
    from uavmrta.planning.solvers import DEFAULT_SOLVER, SOLVERS

    solver = solver or DEFAULT_SOLVER
    if solver not in SOLVERS:
        raise click.UsageError(
            f"unknown solver {solver!r}; choose from {', '.join(sorted(SOLVERS))}"
        )
    if mission and instance:
        raise click.UsageError("give a MISSION or --instance FILE, not both")
    if instance and wind:
        raise click.UsageError("--wind needs a MISSION: an instance has no map to fly")
    params: dict[str, Any] = {}
    if population is not None:
        params["population"] = population
    if generations is not None:
        params["generations"] = generations
    if params and not solver.startswith("ga"):
        raise click.UsageError("--population and --generations apply to the GA solvers only")

    loaded = None
    costs = None
    if instance:
        problem = load_instance(instance)
        if cost_model == "flight" and _given("cost_model"):
            raise click.UsageError(
                "--costs flight needs a mission (airframes, contours); an instance holds "
                "transit costs only"
            )
        if objective:
            problem = problem.with_objective(objective)  # type: ignore[arg-type]
    else:
        loaded = load_mission(mission_path(mission))
        wind = wind or loaded.wind
        problem, costs = problem_from_mission(
            loaded,
            objective=objective,  # type: ignore[arg-type]
            cost_model=cost_model,  # type: ignore[arg-type]
            wind=wind,
        )

    # Refused before solving: a search of minutes should not end in an unwritable path.
    path = Path(out_path) if out_path else Path(_file_name(problem.name, problem.objective))
    if not path.parent.is_dir():
        raise InputError("cannot write: no such folder", location=str(path))
    label = f"{solver} {problem.objective}"
    try:
        with (
            stop_on_interrupt(lambda line: err.print(line, soft_wrap=True)) as stop,
            solver_progress(label, enabled=not as_json and err.is_terminal) as progress,
        ):
            result = plan_problem(
                problem,
                solver=solver,
                seed=seed,
                time_limit=time_limit,
                progress=progress,
                stop=stop,
                mission=loaded,
                costs=costs,
                instance=instance,
                wind=wind,
                started=started,
                reserve_s=_reserve_s(problem.num_tasks, mission=loaded is not None),
                **params,
            )
    except ValueError as exc:  # a solver refusing the problem (brute force on a large one)
        raise click.UsageError(str(exc)) from None
    except KeyboardInterrupt:  # Ctrl-C twice, or once before the solver had any plan
        err.print("aborted: no plan written")
        sys.exit(ExitCode.INTERRUPTED)
    except InfeasibleError as exc:
        if not stop.is_set():
            from uavmrta.planning.plan import Plan

            if loaded is not None and costs is not None and isinstance(exc.best, Plan):
                # Over a budget for the penalty of a leg the wind forbids: say which leg.
                check_wind(loaded, costs, wind, exc.best.routes)
            raise
        # Stopped before the search reached the budgets: not a verdict on the mission (exit 3).
        err.print(f"interrupted: no plan within every budget found yet; {escape(str(exc))}")
        sys.exit(ExitCode.INTERRUPTED)
    if loaded is not None and costs is not None:
        check_wind(loaded, costs, wind, result.solution.routes)
        from uavmrta.sim.predict import predicted_plan

        result = predicted_plan(result)
    result.save(path)
    if as_json:
        click.echo(result.dumps())
    else:
        print_plan(result)
        out.print(f"plan written to [bold]{path}[/bold] (checked: every constraint holds)")
    if stop.is_set():
        if result.interrupted:
            note = (
                f"interrupted after {result.solver.run_time_s:.1f} s: "
                "this is the best plan found so far, not the search's end"
            )
        else:  # Ctrl-C once the search had ended (checking its plan), or a deaf solver
            note = (
                f"interrupted, but {solver} had finished its search or cannot stop early: "
                "this is its finished plan"
            )
        (err if as_json else out).print(note)
        sys.exit(ExitCode.INTERRUPTED)


#: Kept from the time limit for what follows the solver, measured on the project machine: for
#: the bundled example (9 tasks) checking, predicting the flight and writing took 0.08 s and
#: leaving the process 0.04 s; an instance plan is not predicted.
_RESERVE_BASE_S = {True: 0.15, False: 0.06}
#: Per task (the prediction flies every leg, the checker and the file grow with the tasks).
_RESERVE_PER_TASK_S = 0.0005


def _reserve_s(num_tasks: int, *, mission: bool) -> float:
    """Return the seconds kept from ``--time-limit`` for the work after the solver."""
    return round(_RESERVE_BASE_S[mission] + _RESERVE_PER_TASK_S * num_tasks, 4)


def _given(name: str) -> bool:
    """Whether the option ``name`` was given on the command line (not its default)."""
    source = click.get_current_context().get_parameter_source(name)
    return source is click.core.ParameterSource.COMMANDLINE


def _file_name(name: str, objective: str) -> str:
    """Return the default plan file name, ``NAME-OBJECTIVE.plan.json``, from a mission name
    made safe for a file name (a name such as ``../x`` must not write outside the folder)."""
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "-", name).lstrip(".-") or "plan"
    return f"{safe}-{objective}.plan.json"


def print_plan(plan: MissionPlan) -> None:
    """Print a plan's table of robots (tasks, sites in order, cost, budget used) and its
    objective."""
    flight = plan.cost_model == "flight"
    table = Table(
        title=f"{plan.name} - {plan.objective}, {plan.cost_model} costs", title_justify="left"
    )
    columns = ["robot", "tasks", "sites in order", "cost"]
    columns += ["of it\nservice"] if flight else []
    predicted = plan.predicted["robots"] if plan.predicted is not None else None
    columns += ["predicted\ntime s", "predicted\nWh"] if predicted is not None else []
    columns += ["budget\nused"]
    for column in columns:
        table.add_column(
            column, justify="left" if column in ("robot", "sites in order") else "right"
        )
    for robot in plan.robots:
        used = robot.budget_used
        row = [
            robot.id,
            str(robot.num_tasks),
            " -> ".join(robot.sites) or "(stays at the depot)",
            f"{robot.route_cost:.5g}",
        ]
        row += [f"{robot.service_cost:.4g}"] if flight else []
        if predicted is not None:
            guess = predicted.get(robot.id)
            row += [f"{guess['time_s']:.0f}", f"{guess['energy_wh']:.2f}"] if guess else ["-", "-"]
        row += ["-" if used is None else f"{100 * used:.0f}%"]
        table.add_row(*row)
    out.print(table)
    out.print(
        f"objective {plan.objective} = [bold]{plan.objective_value:.6g}[/bold] "
        f"(total {plan.total_cost:.6g}, longest {plan.max_cost:.6g}); "
        f"{plan.solver.name}, seed {plan.seed}, {plan.solver.run_time_s:.2f} s"
    )
    if plan.predicted is not None:
        total = sum(r["energy_wh"] for r in plan.predicted["robots"].values())
        out.print(
            f"predicted in calm air: makespan [bold]{plan.predicted['makespan_s']:.0f} s[/bold], "
            f"energy {total:.2f} Wh in all (the simulator's models, no waits or avoidance)"
        )
    if flight:
        out.print(
            "service: take-off, landing and one contour turn per stop, as the transit that "
            + (
                "uses the same energy (MinSum)"
                if plan.objective == "minsum"
                else "takes the same time (MinMax)"
            )
        )
