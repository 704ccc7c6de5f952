"""uavmrta: plan and fly multi-UAV inspection missions.

The public API (docs/api.md)::

    import uavmrta

    mission = uavmrta.load_mission(uavmrta.example_path("laugui"))
    plan = uavmrta.plan(mission, objective="minmax", seed=1, time_limit=2)
    flight = uavmrta.simulate(plan, seed=1)

Layers, lowest first: ``errors`` -> ``files`` (atomic writes) -> ``mission`` (file model) -> ``costs`` (Dijkstra per robot)
-> ``planning`` (problem data, plans, checker, solvers) -> ``sim`` (flight) -> ``fleet`` ->
``supervise``, ``report``, ``export`` -> ``cli``. A layer never imports a higher one. The names
below are loaded on first use, so that ``import uavmrta`` (and every process of a fleet, which
imports some submodule) stays cheap.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:
    from uavmrta.api import plan
    from uavmrta.errors import (
        InfeasibleError,
        InputError,
        MissionError,
        PlanError,
        SolverError,
    )
    from uavmrta.mission.load import example_path, load_mission
    from uavmrta.mission.model import Mission
    from uavmrta.planning.mission_plan import MissionPlan
    from uavmrta.planning.solvers import DEFAULT_SOLVER, SOLVERS
    from uavmrta.sim.dynamics import GustParams
    from uavmrta.sim.flight_logs import FlightResult
    from uavmrta.sim.simulator import simulate

_PUBLIC: dict[str, tuple[str, str]] = {
    "load_mission": ("uavmrta.mission.load", "load_mission"),
    "example_path": ("uavmrta.mission.load", "example_path"),
    "Mission": ("uavmrta.mission.model", "Mission"),
    "plan": ("uavmrta.api", "plan"),
    "MissionPlan": ("uavmrta.planning.mission_plan", "MissionPlan"),
    "SOLVERS": ("uavmrta.planning.solvers", "SOLVERS"),
    "DEFAULT_SOLVER": ("uavmrta.planning.solvers", "DEFAULT_SOLVER"),
    "simulate": ("uavmrta.sim.simulator", "simulate"),
    "FlightResult": ("uavmrta.sim.flight_logs", "FlightResult"),
    "GustParams": ("uavmrta.sim.dynamics", "GustParams"),
    "InputError": ("uavmrta.errors", "InputError"),
    "MissionError": ("uavmrta.errors", "MissionError"),
    "PlanError": ("uavmrta.errors", "PlanError"),
    "InfeasibleError": ("uavmrta.errors", "InfeasibleError"),
    "SolverError": ("uavmrta.errors", "SolverError"),
}

__all__ = [  # spelled out for linters and type checkers; the same names as _PUBLIC
    "DEFAULT_SOLVER",
    "SOLVERS",
    "FlightResult",
    "GustParams",
    "InfeasibleError",
    "InputError",
    "Mission",
    "MissionError",
    "MissionPlan",
    "PlanError",
    "SolverError",
    "__version__",
    "example_path",
    "load_mission",
    "plan",
    "simulate",
]


def __getattr__(name: str) -> Any:
    """Load a public name from the module that defines it, on first use."""
    try:
        module, attribute = _PUBLIC[name]
    except KeyError:
        raise AttributeError(f"module 'uavmrta' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), attribute)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))
