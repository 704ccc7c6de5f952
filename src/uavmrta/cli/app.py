"""The command group: every sub-command registered, and each failure turned into its exit status.

Exit status (`ExitCode`): 0 success; 1 ``check`` found violations, a solver failed before it
had a plan, or the fleet lost a UAV; 2 bad input (mission, instance, plan file or option), with
a message naming the item; 3 no plan within the budgets was found; 130 interrupted (Ctrl-C).

The first command after installing compiles the numba kernels (numba caches them beside the
modules for later runs) and says so once (`announce_compiling`).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import click
from rich.markup import escape

# The command modules, by module: importing their commands by name (``from uavmrta.cli.plan
# import plan``) would rebind ``uavmrta.cli.plan`` to the command and hide the module.
from uavmrta.cli import (
    calibrate,
    campaign,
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
    campaign.campaign,
):
    cli.add_command(command)


COMPILING = "compiling kernels (first run only; not counted in --time-limit)..."


@contextmanager
def announce_compiling(say: Callable[[str], None]) -> Iterator[None]:
    """Within, say `COMPILING` once when numba first compiles a kernel.

    numba reports a compilation only on a cache miss, a kernel loaded from its cache is not
    one: so the message shows on the first run after installing (tens of seconds of waiting
    otherwise unexplained), and again only if a cache was removed or a kernel changed.
    """
    from numba.core import event

    class FirstCompile(event.Listener):
        said = False

        def on_start(self, _: event.Event) -> None:
            if not self.said:
                self.said = True
                say(COMPILING)

        def on_end(self, _: event.Event) -> None:
            pass

    with event.install_listener("numba:compile", FirstCompile()):
        yield


def run_cli() -> None:
    """Run the CLI; turn every input error into a one-line message and its exit status."""
    try:
        with announce_compiling(lambda line: err.print(line, soft_wrap=True)):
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
    except Exception as exc:
        # Ctrl-C inside an import or a class body reaches us wrapped (ImportError, RuntimeError
        # from __set_name__): still an interruption, not a crash to show as a traceback.
        if not _caused_by_interrupt(exc):
            raise
        err.print("interrupted")
        sys.exit(ExitCode.INTERRUPTED)


def _caused_by_interrupt(exc: BaseException) -> bool:
    seen: set[int] = set()
    cause: BaseException | None = exc
    while cause is not None and id(cause) not in seen:
        if isinstance(cause, KeyboardInterrupt):
            return True
        seen.add(id(cause))
        cause = cause.__cause__ or cause.__context__
    return False
