"""The public API's own functions: what composes several layers (plan, then predict the flight).

`uavmrta.plan` is here rather than `uavmrta.planning.planner.plan_mission` because a plan the
user gets carries its calm-air prediction, which the simulation layer (above planning) computes.
"""

from __future__ import annotations

import threading
from typing import Any

from uavmrta.costs.flight import CostModel
from uavmrta.mission.model import Mission
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.planning.planner import plan_mission
from uavmrta.planning.problem import Objective
from uavmrta.planning.solvers import DEFAULT_SOLVER, Progress
from uavmrta.sim.predict import predicted_plan


def plan(
    mission: Mission,
    *,
    objective: Objective | None = None,
    solver: str = DEFAULT_SOLVER,
    seed: int | None = 0,
    time_limit: float | None = None,
    cost_model: CostModel = "flight",
    progress: Progress | None = None,
    stop: threading.Event | None = None,
    **params: Any,
) -> MissionPlan:
    """Return the checked plan of a mission with its calm-air prediction, as ``uavmrta plan``
    writes it: flight costs by default (``cost_model="transit"`` for the paper's model).

    Raises what `uavmrta.planning.planner.plan_mission` raises: `MissionError` for an
    impossible mission, `InfeasibleError` when no plan within every budget is found.
    """
    found = plan_mission(
        mission,
        objective=objective,
        solver=solver,
        seed=seed,
        time_limit=time_limit,
        progress=progress,
        stop=stop,
        cost_model=cost_model,
        **params,
    )
    return predicted_plan(found)
