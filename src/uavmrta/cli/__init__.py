"""The ``uavmrta`` command: one module per sub-command, each a thin layer over the library.

It sits above every other package, so a command may start the supervision page beside a fleet
without either library knowing of the other.

Exit status (`ExitCode`): 0 success; 1 ``check`` found violations, a solver failed before it
had a plan, or the fleet lost a UAV; 2 bad input (mission, instance, plan file or option), with
a message naming the item; 3 no plan within the budgets was found; 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import sys

import click
from rich.markup import escape

# The command modules, by module: importing their commands by name (``from uavmrta.cli.plan
# import plan``) would rebind ``uavmrta.cli.plan`` to the command and hide the module.
from uavmrta.cli import (
    calibrate,
    check,
    export,
    fleet,
    plan,
    run,
    schema,
    simulate,
    supervise,
    validate,
)
from uavmrta.cli.common import ExitCode, err
from uavmrta.errors import InfeasibleError, InputError, SolverError


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="uavmrta")
def cli() -> None:
    """Plan and fly multi-UAV inspection missions (Chakraa et al.)."""


for command in (
    plan.plan,
    check.check,
    validate.validate,
    simulate.simulate,
    run.run,
    calibrate.calibrate,
    schema.schema,
    export.export,
    supervise.supervise,
    fleet.fleet,
):
    cli.add_command(command)


def main() -> None:
    """Run the CLI; turn every input error into a one-line message and its exit status."""
    try:
        cli.main(standalone_mode=False)
    except click.exceptions.Abort:
        err.print("interrupted")
        sys.exit(ExitCode.INTERRUPTED)
    except click.UsageError as exc:
        err.print(f"[red]error:[/red] {escape(exc.format_message())}", soft_wrap=True)
        sys.exit(ExitCode.BAD_INPUT)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except InputError as exc:
        err.print(f"[red]error:[/red] {escape(str(exc))}", soft_wrap=True)
        sys.exit(ExitCode.BAD_INPUT)
    except InfeasibleError as exc:
        err.print(f"[red]infeasible:[/red] {escape(str(exc))}", soft_wrap=True)
        sys.exit(ExitCode.INFEASIBLE)
    except SolverError as exc:
        err.print(f"[red]error:[/red] {escape(str(exc))}", soft_wrap=True)
        sys.exit(ExitCode.FAILURE)


__all__ = ["ExitCode", "cli", "main"]
