"""Ctrl-C during a solve: the first asks the solver to finish, the second aborts.

A long search should not be lost to one Ctrl-C: the user who presses it wants the plan found so
far, not a traceback. So, while a solve runs, SIGINT sets the solver's ``stop`` event (the solver
returns its best plan so far, which is then checked and written as usual) and a second SIGINT
raises `KeyboardInterrupt`, for a solver that does not stop soon enough. One place owns this so
that every command that solves behaves the same way.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType

STOPPING = "stopping: finishing with the best plan so far (Ctrl-C again to abort)"


@contextmanager
def stop_on_interrupt(announce: Callable[[str], None]) -> Iterator[threading.Event]:
    """Yield the event that the first Ctrl-C sets; the second Ctrl-C raises KeyboardInterrupt.

    ``announce`` receives the one line telling the user what the first Ctrl-C does. The previous
    SIGINT handler is restored on exit. Signal handlers can only be installed from the main
    thread; elsewhere (a solve started by a library user in a worker thread) the event is yielded
    without a handler and Ctrl-C keeps its usual meaning.
    """
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    aborted = False

    def handler(signum: int, frame: FrameType | None) -> None:
        nonlocal aborted
        if stop.is_set():
            aborted = True
            raise KeyboardInterrupt
        stop.set()
        announce(STOPPING)

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield stop
    finally:
        # None: the previous handler was not installed from Python; the default is the nearest.
        signal.signal(signal.SIGINT, signal.SIG_DFL if previous is None else previous)
    if aborted:
        # The KeyboardInterrupt was raised inside a Python callback of compiled code, which
        # swallowed it (OR-Tools' solution callback does): the abort still holds.
        raise KeyboardInterrupt
