"""What every solver gives back, and the contract a solver function meets."""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from uavmrta.planning.plan import Plan
from uavmrta.planning.problem import ProblemData

Progress = Callable[[float, float], None]
"""Called as ``progress(fraction_done, best_objective_so_far)``."""


@dataclass(frozen=True)
class SolveResult:
    """A solver's plan with how it was found. ``plan`` has not yet been checked."""

    plan: Plan
    solver: str
    params: Mapping[str, Any]
    run_time_s: float
    stats: Mapping[str, Any] = field(default_factory=dict)

    @property
    def interrupted(self) -> bool:
        """Whether the solver stopped early on ``stop`` (the plan is its best so far).

        Read from ``stats`` so that a solver not yet aware of ``stop`` counts as not interrupted.
        """
        return bool(self.stats.get("interrupted", False))


class Solver(Protocol):
    """A solver: deterministic for a given generator, stopping by ``time_limit`` seconds.

    ``stop`` is set when the user asks to finish early (the first Ctrl-C): the solver then
    returns its best plan so far as soon as it can, with ``stats["interrupted"] = True``. A
    solver that has no plan yet when asked to stop raises `KeyboardInterrupt`.
    """

    def __call__(
        self,
        problem: ProblemData,
        *,
        rng: np.random.Generator,
        time_limit: float | None = None,
        progress: Progress | None = None,
        options: Mapping[str, Any] | None = None,
        stop: threading.Event | None = None,
    ) -> SolveResult: ...
