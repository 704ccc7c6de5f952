"""ProblemData: the allocation problem as immutable numpy arrays, validated once.

Whatever the source (a mission file through Dijkstra, or a precomputed-cost instance), every
solver, the checker and the plan writer read only this. Site 0 is the depot a_1.

Notation (the paper's): ``cost[k, i, j]`` = c(i, j, k); ``carries[k, q]`` = p_{k,q};
``task_site[t]``, ``task_measurement[t]`` describe task j_t = (i, q); ``budget[k]`` = B_k (inf
when the robot has none). ``capable[k, t]`` is what a solver may assign: robot k carries the
sensor of task t, reaches its site, and can fly depot -> site -> depot within its budget.

Service (``--costs flight``): ``service[k, i]`` is what one stop of robot k at site i costs (one
turn of its contour, whatever tasks it does there), ``service[k, 0]`` its take-off and landing,
in the robot's cost unit (`uavmrta.costs.flight`). Every solver reads the one matrix ``cost``,
so the service is folded into it: ``cost[k, i, j] = transit[k, i, j] + (service[k, i] +
service[k, j]) / 2`` for i != j, and 0 on the diagonal. A tour passes through each of its stops
and the depot on exactly two arcs, so its ``cost`` is its transit, plus its take-off and
landing, plus one service per stop; two tasks done in one stop (consecutive, same site) share
it, as the simulator flies them. Each visit has one arc in and one out, so this holds for
asymmetric transit too (an in-flight re-plan's start node); symmetric transit stays symmetric,
and the triangle inequality survives. The MILP's objective over the arcs equals transit plus a
service term on the visits, exactly (one arc in and one out at every visited node), its LP
relaxation included.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from uavmrta.costs.flight import CostModel, FlightCosts

Objective = Literal["minsum", "minmax"]
OBJECTIVES: tuple[Objective, ...] = ("minsum", "minmax")


@dataclass(frozen=True, eq=False)
class ProblemData:
    """An MRTA instance; construct with `ProblemData.build`, which checks every array."""

    name: str
    objective: Objective
    cost: NDArray[np.float64]
    transit: NDArray[np.float64]
    service: NDArray[np.float64]
    carries: NDArray[np.bool_]
    task_site: NDArray[np.int64]
    task_measurement: NDArray[np.int64]
    budget: NDArray[np.float64]
    capable: NDArray[np.bool_]
    site_ids: tuple[str, ...]
    robot_ids: tuple[str, ...]
    measurement_ids: tuple[str, ...]
    flight: FlightCosts | None = None

    @property
    def cost_model(self) -> CostModel:
        """Return "flight" when the service is priced (`uavmrta.costs.flight`), else "transit"."""
        return "transit" if self.flight is None else "flight"

    @property
    def num_robots(self) -> int:
        """R."""
        return int(self.cost.shape[0])

    @property
    def num_sites(self) -> int:
        """A, the depot included."""
        return int(self.cost.shape[1])

    @property
    def num_tasks(self) -> int:
        """T."""
        return int(self.task_site.shape[0])

    def task_name(self, t: int) -> str:
        """Return a task as the user knows it: ``(a3, m2)``."""
        return f"({self.site_ids[self.task_site[t]]}, {self.measurement_ids[self.task_measurement[t]]})"

    def with_objective(self, objective: Objective) -> ProblemData:
        """Return the same problem under another objective."""
        return self.replaced(objective=objective)

    def replaced(self, **changes: Any) -> ProblemData:
        """Return a copy with some inputs of `build` changed (``budget=...``, ``name=...``),
        validated again; ``capable`` is derived, so it cannot be given."""
        inputs = {
            name: getattr(self, name)
            for name in (
                "name", "objective", "carries", "task_site", "task_measurement",
                "budget", "site_ids", "robot_ids", "measurement_ids", "flight",
            )
        }  # fmt: skip
        inputs["cost"] = self.transit
        unknown = set(changes) - set(inputs)
        if unknown:
            raise TypeError(f"not an input of ProblemData.build: {', '.join(sorted(unknown))}")
        return ProblemData.build(**{**inputs, **changes})

    @staticmethod
    def build(
        *,
        name: str,
        objective: Objective,
        cost: NDArray[np.float64],
        carries: NDArray[np.bool_],
        task_site: NDArray[np.int64],
        task_measurement: NDArray[np.int64],
        budget: NDArray[np.float64],
        site_ids: tuple[str, ...],
        robot_ids: tuple[str, ...],
        measurement_ids: tuple[str, ...],
        flight: FlightCosts | None = None,
    ) -> ProblemData:
        """Return validated problem data; raise ValueError on any inconsistency.

        ``cost`` is the transit c(i, i', k); with ``flight`` the service of each stop, priced
        for ``objective``, is folded into the solvers' ``cost`` (see the module docstring).

        Callers that read user files check first and raise their own errors naming the item;
        the checks here guard the invariants every solver relies on.
        """
        cost = np.array(cost, dtype=np.float64, order="C")
        carries = np.array(carries, dtype=bool, order="C")
        task_site = np.array(task_site, dtype=np.int64, order="C")
        task_measurement = np.array(task_measurement, dtype=np.int64, order="C")
        budget = np.array(budget, dtype=np.float64, order="C")
        num_robots, num_sites = cost.shape[0], cost.shape[1]
        if objective not in OBJECTIVES:
            raise ValueError(f"unknown objective {objective!r}")
        if cost.ndim != 3 or cost.shape[2] != num_sites or num_robots == 0:
            raise ValueError(f"cost must be R x A x A with R >= 1, not {cost.shape}")
        if np.isnan(cost).any() or (cost < 0).any():
            raise ValueError("costs must be non-negative numbers (inf: unreachable)")
        if carries.shape != (num_robots, len(measurement_ids)):
            raise ValueError("carries must be R x M")
        if task_site.shape != task_measurement.shape or task_site.ndim != 1:
            raise ValueError("task_site and task_measurement must be two vectors of length T")
        if ((task_site < 1) | (task_site >= num_sites)).any():
            raise ValueError("task sites must be sites 1 .. A-1 (site 0 is the depot)")
        if ((task_measurement < 0) | (task_measurement >= len(measurement_ids))).any():
            raise ValueError("task measurement index out of range")
        if budget.shape != (num_robots,) or (budget <= 0).any() or np.isnan(budget).any():
            raise ValueError("budget must hold one positive value (or inf) per robot")
        if len(site_ids) != num_sites or len(robot_ids) != num_robots:
            raise ValueError("site_ids and robot_ids must name every site and robot")
        transit = cost
        service = np.zeros((num_robots, num_sites))
        if flight is not None:
            service = np.array(flight.service_cost(objective), dtype=np.float64, order="C")
            if service.shape != (num_robots, num_sites) or not np.isfinite(service).all():
                raise ValueError("the flight service must be R x A finite costs")
            if (service < 0).any():
                raise ValueError("the flight service costs must be >= 0")
            cost = transit + 0.5 * (service[:, :, None] + service[:, None, :])
            cost[:, np.arange(num_sites), np.arange(num_sites)] = np.diagonal(
                transit, axis1=1, axis2=2
            )
        round_trip = cost[:, 0, task_site] + cost[:, task_site, 0]
        capable = (
            carries[:, task_measurement]
            & np.isfinite(round_trip)
            & (round_trip <= budget[:, None] * (1 + 1e-9))
        )
        # C order and read-only everywhere: the compiled kernels are then compiled once for
        # one array type, whatever the problem came from.
        for array in (
            cost,
            transit,
            service,
            carries,
            task_site,
            task_measurement,
            budget,
            capable,
        ):
            array.setflags(write=False)
        return ProblemData(
            name=name,
            objective=objective,
            cost=cost,
            transit=transit,
            service=service,
            carries=carries,
            task_site=task_site,
            task_measurement=task_measurement,
            budget=budget,
            capable=capable,
            site_ids=tuple(site_ids),
            robot_ids=tuple(robot_ids),
            measurement_ids=tuple(measurement_ids),
            flight=flight,
        )

    def impossible_tasks(self) -> list[int]:
        """Return the tasks no robot may take (sensor, reachability or budget)."""
        return [int(t) for t in np.flatnonzero(~self.capable.any(axis=0))]

    def why_no_robot(self, t: int) -> str:
        """Return why no robot may take task t, naming each robot that carries its sensor."""
        q = int(self.task_measurement[t])
        i = int(self.task_site[t])
        carriers = np.flatnonzero(self.carries[:, q])
        if carriers.size == 0:
            return f"no robot carries a sensor for {self.measurement_ids[q]}"
        reasons = []
        for k in carriers:
            trip = self.cost[k, 0, i] + self.cost[k, i, 0]
            if not np.isfinite(trip):
                reasons.append(f"{self.robot_ids[k]} cannot reach {self.site_ids[i]}")
            else:
                what = "the round trip" if self.flight is None else "the round trip and its stop"
                reasons.append(
                    f"{self.robot_ids[k]} needs {trip:g} for {what}, budget {self.budget[k]:g}"
                )
        return "; ".join(reasons)
