"""The ``uavmrta`` command: one module per sub-command, each a thin layer over the library.

It sits above every other package, so a command may start the supervision page beside a fleet
without either library knowing of the other. The group and its exit statuses are in `app`;
this module is only the entry point, kept free of imports so that a Ctrl-C while the command
is still loading can be answered cleanly (`main`), and so that it can note when the process
started (`command_started`): ``plan --time-limit`` counts the whole command, start-up included.
"""

from __future__ import annotations

import atexit
import gc
import os
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

#: Exit status of an interrupted command (`ExitCode.INTERRUPTED`, without importing it).
_INTERRUPTED = 130

#: A process older than this when `main` first runs was not started for this command (a
#: caller running `main` in a long-lived process): the command's start is then `main`'s call.
#: Interpreter and launcher start-up take 0.1-0.4 s on the project machine.
_MAX_START_UP_S = 10.0

_started: float | None = None
"""The `time.monotonic` reading at which the running command started, once `main` has run."""


def main() -> None:
    """Run the ``uavmrta`` command (the console script's entry point)."""
    global _started
    # Only the process's first command started with the process; a later call (tests call
    # `main` in-process) starts now.
    _started = process_started() if _started is None else time.monotonic()
    atexit.unregister(_leave_quickly)  # once, however many commands run
    atexit.register(_leave_quickly)
    with _exit_on_interrupt():
        from uavmrta.cli.app import run_cli
    run_cli()


def _leave_quickly() -> None:
    """At exit, spare the collector its last pass over every loaded module and kernel (about
    0.15 s of the command's wall time on the project machine): nothing is left to collect."""
    gc.freeze()


def command_started() -> float:
    """Return the `time.monotonic` reading at which this command started: the process's start
    under `main` (the console script, ``python -m uavmrta``), else now (a command invoked in
    a running process, as tests do with click's runner)."""
    return time.monotonic() if _started is None else _started


def process_started(now: float | None = None) -> float:
    """Return the `time.monotonic` reading at which this process started, interpreter start-up
    and any launcher that exec'd it (a pyenv shim) included, as the user's clock counts it.

    Read from Linux's ``/proc/self/stat`` (in clock ticks since boot); elsewhere, or for a
    process older than `_MAX_START_UP_S`, ``now``.
    """
    now = time.monotonic() if now is None else now
    try:
        with open("/proc/self/stat", "rb") as stat:
            fields = stat.read().rsplit(b")", 1)[1].split()
        started_ticks = int(fields[19])  # field 22, "starttime"; fields[0] is field 3
        age = time.clock_gettime(time.CLOCK_BOOTTIME) - started_ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, AttributeError):
        return now
    return now - age if 0.0 <= age <= _MAX_START_UP_S else now


@contextmanager
def _exit_on_interrupt() -> Iterator[None]:
    """While the command's modules load, Ctrl-C ends the process at once with status 130.

    Nothing is open or written yet, so there is nothing to clean up; a KeyboardInterrupt
    raised inside an import would instead surface as a traceback of numpy's or rich's
    internals (or, inside a class body, as a RuntimeError). A SIGINT ignored by the parent
    (a background job) stays ignored; outside the main thread nothing changes.
    """
    previous = signal.getsignal(signal.SIGINT)
    if previous is signal.SIG_IGN or threading.current_thread() is not threading.main_thread():
        yield
        return

    def leave(signum: int, frame: Any) -> None:
        os.write(2, b"interrupted\n")
        os._exit(_INTERRUPTED)

    signal.signal(signal.SIGINT, leave)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def __getattr__(name: str) -> Any:
    # ``from uavmrta.cli import cli`` (the click group) and ``ExitCode`` still work, loaded
    # on first use.
    if name in ("cli", "ExitCode", "run_cli"):
        from uavmrta.cli import app

        return getattr(app, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["ExitCode", "cli", "command_started", "main", "process_started", "run_cli"]
