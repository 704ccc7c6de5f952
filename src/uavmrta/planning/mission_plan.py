"""MissionPlan: the plan file (JSON, ``"format": "uavmrta-plan"``, version 1) as a typed value.

It is what every layer above planning reads: the solution (routes and assignment), per robot
the sites in order with the tasks done at each, every leg's cost and Dijkstra cell path, the
route cost and the share of the budget used; how it was found (solver, settings, seed, run
time); and for a mission plan the whole mission, so that the simulator, the fleet and the
exporters need no other file. docs/plan-format.md describes each key.

A file is read once: `MissionPlan.load` parses every field it uses (a malformed one is a
`PlanError` naming it), rebuilds the embedded mission and verifies the plan against it with
the independent checker (`uavmrta.planning.verify`), so no later layer meets a dict or an
unchecked plan.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, NoReturn, cast

from uavmrta.costs import SiteCosts
from uavmrta.costs.flight import COST_MODELS, CostModel
from uavmrta.errors import MissionError, PlanError
from uavmrta.files import replace_non_finite, write_text_atomic
from uavmrta.mission.load import mission_from_document
from uavmrta.mission.model import Cell, Mission
from uavmrta.mission.wind import Wind
from uavmrta.planning.checker import CheckReport
from uavmrta.planning.plan import Plan
from uavmrta.planning.problem import OBJECTIVES, Objective, ProblemData
from uavmrta.planning.solvers.base import SolveResult

FORMAT = "uavmrta-plan"
VERSION = 1


@dataclass(frozen=True)
class Stop:
    """One site a robot visits and the tasks it performs there.

    Attributes:
        site: the site's index (the depot is 0 and is never a stop).
        site_id: the site's id in the mission.
        tasks: indices of the tasks done at this stop.
        measurements: their measurement ids, in the same order.
    """

    site: int
    site_id: str
    tasks: tuple[int, ...]
    measurements: tuple[str, ...]


@dataclass(frozen=True)
class Leg:
    """One leg of a tour, from site ``origin`` to site ``target``.

    Attributes:
        origin, target: site indices (0: the depot).
        cost: c(origin, target, k) in the mission's cost units.
        cells: the Dijkstra path as (x, y) grid cells, both ends included (empty for an
            instance plan, which has no map).
    """

    origin: int
    target: int
    cost: float
    cells: tuple[Cell, ...] = ()


@dataclass(frozen=True)
class RobotPlan:
    """What one robot does: its stops in order, the legs between them and what they cost.

    Attributes:
        id: the robot's id; index: its index k in the mission.
        sites: the ids of the sites it visits, in order.
        stops: per visited site, the tasks done there.
        legs: depot -> first stop -> ... -> depot (empty when it stays at the depot).
        route_cost: the tour's cost; budget: B_k (None: no budget); budget_used: route_cost /
            B_k (None: no budget).
        service_cost: the part of route_cost that is take-off, landing and inspection stops
            (0 under the paper's transit-only costs); the legs' costs are the rest.
    """

    id: str
    index: int
    sites: tuple[str, ...]
    stops: tuple[Stop, ...]
    legs: tuple[Leg, ...]
    route_cost: float
    budget: float | None
    budget_used: float | None
    service_cost: float = 0.0

    @property
    def flies(self) -> bool:
        """Whether the robot leaves the depot."""
        return bool(self.stops)

    @property
    def num_tasks(self) -> int:
        """Return how many tasks the robot performs."""
        return sum(len(stop.tasks) for stop in self.stops)


@dataclass(frozen=True)
class PlannedTask:
    """A task j = (site, measurement) of the plan, by site index and measurement id."""

    site: int
    measurement: str


@dataclass(frozen=True)
class SolverRun:
    """How a plan was found: the solver, every setting it used, its run time and statistics."""

    name: str
    params: Mapping[str, Any]
    run_time_s: float
    stats: Mapping[str, Any]


@dataclass(frozen=True, eq=False)
class MissionPlan:
    """A plan file as a value. Two plans are equal when their files are.

    Attributes:
        name: the mission's (or instance's) name; objective: "minsum" or "minmax" (None: a
            hand-written file that names none; verifying settles it from the mission).
        objective_value: C_1 (sum of route costs) or C_2 (the longest route) as the file
            claims it (None: no claim; verifying sets the recomputed value).
        total_cost, max_cost: both objectives of this plan (None: not claimed, as above).
        solution: the routes (site indices, depot left out) and the assignment of tasks.
        robots: per robot, its stops, legs and costs.
        sites: site ids by index; tasks: every task of the problem, site by site.
        solver: how it was found; seed: the random seed (same seed, same plan).
        mission: the mission planned (None for a precomputed-cost instance plan).
        mission_source, mission_sha256: the file it was planned from and its SHA-256.
        instance: the instance file of an instance plan.
        cost_model: "flight" when take-off, landing and inspections are priced, "transit" for
            the paper's model (`uavmrta.costs.flight`).
        wind: the wind its legs were priced in (None: calm air, `uavmrta.costs.wind`).
        predicted: per robot the calm-air flight time and energy the flight model predicts, and
            the fleet's makespan, as `uavmrta.sim.predict` writes them (None: not predicted).
        checked: whether the independent checker passed this plan (against its mission, or
            the instance it was planned or checked against).
    """

    name: str
    objective: Objective | None
    objective_value: float | None
    total_cost: float | None
    max_cost: float | None
    solution: Plan
    robots: tuple[RobotPlan, ...]
    sites: tuple[str, ...]
    tasks: tuple[PlannedTask, ...]
    solver: SolverRun
    seed: int | None
    mission: Mission | None = None
    mission_source: str | None = None
    mission_sha256: str | None = None
    instance: str | None = None
    cost_model: CostModel = "transit"
    wind: Wind | None = None
    predicted: Mapping[str, Any] | None = None
    checked: bool = False

    @classmethod
    def from_solution(
        cls,
        problem: ProblemData,
        result: SolveResult,
        report: CheckReport,
        *,
        seed: int | None,
        mission: Mission | None = None,
        costs: SiteCosts | None = None,
        instance: str | None = None,
        wind: Wind | None = None,
    ) -> MissionPlan:
        """Return the plan of a solver's result that passed the checker (``report.ok``).

        ``costs`` gives every leg its Dijkstra cell path (a mission plan); without it legs
        carry costs only (an instance plan). ``wind``: the one ``problem`` was priced in.
        """
        if not report.ok:
            raise ValueError("only a plan that passed the checker becomes a MissionPlan")
        costs_of = report.route_costs
        path = (lambda k, a, b: tuple(costs.path(k, a, b))) if costs is not None else None
        return cls(
            name=problem.name,
            objective=problem.objective,
            objective_value=report.objective_value,
            total_cost=float(sum(costs_of)),
            max_cost=float(max(costs_of)),
            solution=result.plan,
            robots=robot_plans(problem, result.plan, costs_of, path),
            sites=tuple(problem.site_ids),
            tasks=tuple(
                PlannedTask(
                    int(problem.task_site[t]),
                    problem.measurement_ids[problem.task_measurement[t]],
                )
                for t in range(problem.num_tasks)
            ),
            solver=SolverRun(  # as JSON gives them back, so a saved plan loads equal
                result.solver,
                _as_json(dict(result.params)),
                result.run_time_s,
                _as_json({k: v for k, v in result.stats.items() if k != "best_by_generation"}),
            ),
            seed=seed,
            mission=mission,
            mission_source=mission.source if mission is not None else None,
            mission_sha256=mission.sha256 if mission is not None else None,
            instance=instance,
            cost_model=problem.cost_model,
            wind=None if wind is None or wind.calm else wind,
            checked=True,
        )

    # --- reading and writing ------------------------------------------------------------------

    @classmethod
    def load(
        cls,
        path: str | Path,
        *,
        mission: Mission | None = None,
        instance: ProblemData | None = None,
        verify: bool = True,
    ) -> MissionPlan:
        """Return the plan a file holds, verified; `PlanError` naming what is wrong.

        The plan is verified against ``instance``, else ``mission``, else the mission it
        embeds: every constraint, claimed cost and cell path (`uavmrta.planning.verify`); a
        violation is a `PlanError` listing them. ``verify=False`` only parses (``uavmrta
        check`` verifies itself, to list the violations rather than fail on them).
        """
        plan = cls.from_document(_read_json(path), source=str(path), mission=mission)
        return (
            plan.verified(source=str(path), mission=mission, instance=instance) if verify else plan
        )

    def verified(
        self,
        *,
        source: str = "<plan>",
        mission: Mission | None = None,
        instance: ProblemData | None = None,
    ) -> MissionPlan:
        """Return this plan, checked, once it passes `verify_plan` against ``instance``, else
        ``mission`` (which it then carries), else its own mission; `PlanError` listing every
        violation. The objective and its value are the recomputed ones."""
        from uavmrta.planning.verify import verify_plan

        verdict = verify_plan(self, source=source, mission=mission, instance=instance)
        if verdict.violations:
            raise PlanError(
                "does not match its mission: " + "; ".join(verdict.violations), location=source
            )
        report = verdict.report
        # Budgets are derived, not claimed: the mission's (it may be another than the one
        # planned for, with other budgets), whatever the file said.
        derived = {r.index: r for r in verdict.expected}
        robots = tuple(
            replace(r, budget=derived[r.index].budget, budget_used=derived[r.index].budget_used)
            for r in self.robots
        )
        return replace(
            self,
            robots=robots,
            objective=verdict.problem.objective,
            objective_value=report.objective_value,
            total_cost=float(sum(report.route_costs)),
            max_cost=float(max(report.route_costs, default=0.0)),
            mission=mission if mission is not None and instance is None else self.mission,
            checked=True,
        )

    def save(self, path: str | Path) -> Path:
        """Write the plan file (UTF-8 JSON) atomically: a reader never sees half a file.

        `InputError` naming the file when it cannot be written."""
        return write_text_atomic(path, self.dumps() + "\n")

    def dumps(self) -> str:
        """Return the plan file's text: indented JSON, arrays of plain values on one line."""
        text = json.dumps(self.to_document(), indent=1, allow_nan=False)
        return _FLAT_ARRAY.sub(
            lambda m: "[" + ", ".join(re.findall(_TOKEN, m.group(1))) + "]", text
        )

    def to_document(self) -> dict[str, Any]:
        """Return the plan file's JSON document (docs/plan-format.md)."""
        document: dict[str, Any] = {
            "format": FORMAT,
            "version": VERSION,
            "name": self.name,
            "objective": self.objective,
            **({"costs": self.cost_model} if self.cost_model != "transit" else {}),
            **({"wind": self.wind.record()} if self.wind is not None else {}),
            "objective_value": self.objective_value,
            "total_cost": self.total_cost,
            "max_cost": self.max_cost,
            "routes": [list(r) for r in self.solution.routes],
            "assignment": list(self.solution.assignment),
            "robots": [_robot_document(r, cells=self.mission is not None) for r in self.robots],
            "sites": list(self.sites),
            "tasks": [{"site": t.site, "measurement": t.measurement} for t in self.tasks],
            "solver": {
                "name": self.solver.name,
                "params": dict(self.solver.params),
                "run_time_s": self.solver.run_time_s,
                "stats": dict(self.solver.stats),
            },
            "seed": self.seed,
            "checked": self.checked,
        }
        if self.mission is not None:
            document["mission"] = self.mission.to_document()
            document["mission_source"] = self.mission_source
            document["mission_sha256"] = self.mission_sha256
            document["mission_digest"] = mission_digest(document["mission"])
        if self.instance is not None:
            document["instance"] = self.instance
        if self.predicted is not None:
            document["predicted"] = _as_json(dict(self.predicted))
        return document

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MissionPlan):
            return NotImplemented
        return self.to_document() == other.to_document()

    __hash__ = None  # type: ignore[assignment]

    @classmethod
    def from_document(
        cls, document: object, *, source: str = "<plan>", mission: Mission | None = None
    ) -> MissionPlan:
        """Return the plan of a parsed JSON document; `PlanError` naming a malformed field.

        Only types, signs and finiteness are checked here: whether an index names a robot or a
        site of the mission, and every constraint, is `uavmrta.planning.verify`'s. With
        ``mission`` given (the plan is checked against it) the embedded one is not read.
        """
        if not isinstance(document, dict):
            raise PlanError("a plan file is a JSON object", location=source)
        if document.get("format", FORMAT) != FORMAT:
            raise PlanError(f"not a plan file (format {document.get('format')!r})", location=source)
        if document.get("version", VERSION) != VERSION:
            raise PlanError(
                f"plan format version {document.get('version')!r} is not {VERSION}",
                location=source,
            )
        read = _Reader(source)
        routes, assignment = document.get("routes"), document.get("assignment")
        if not _int_lists(routes):
            read.fail("routes", "must be a list of lists of site indices")
        if not isinstance(assignment, list) or not all(_is_int(k) for k in assignment):
            read.fail("assignment", "must be a list of robot indices")
        robots_doc = document.get("robots", [])
        if not isinstance(robots_doc, list):
            read.fail("robots", "must be a list of objects")
        robots = tuple(read.robot(f"robots[{k}]", e) for k, e in enumerate(robots_doc))
        tasks_doc = document.get("tasks", [])
        if not isinstance(tasks_doc, list):
            read.fail("tasks", "must be a list of {site, measurement} objects")
        solver_doc = document.get("solver", {})
        if not isinstance(solver_doc, dict):
            read.fail("solver", "must be an object")
        mission_doc = document.get("mission")
        if mission is None and isinstance(mission_doc, dict):
            mission = _embedded_mission(mission_doc, source)  # its faults named first
            _require_digest(document, mission_doc, source)
        objective = document.get("objective")
        if objective is not None and objective not in OBJECTIVES:
            read.fail("objective", f"must be one of {', '.join(OBJECTIVES)}")
        solution = Plan.of(cast(list[list[int]], routes), cast(list[int], assignment))
        claimed = document.get("objective_value")
        cost_model = document.get("costs", "transit")
        if cost_model not in COST_MODELS:
            read.fail("costs", f"must be one of {', '.join(COST_MODELS)}")
        predicted = document.get("predicted")
        return cls(
            name=read.string("name", document.get("name", "plan")),
            objective=cast(Objective | None, objective),
            objective_value=None if claimed is None else read.number("objective_value", claimed),
            total_cost=read.optional_number("total_cost", document.get("total_cost")),
            max_cost=read.optional_number("max_cost", document.get("max_cost")),
            solution=solution,
            robots=robots,
            sites=read.strings("sites", document.get("sites", [])),
            tasks=tuple(read.task(f"tasks[{n}]", t) for n, t in enumerate(tasks_doc)),
            solver=SolverRun(
                name=read.string("solver.name", solver_doc.get("name", "unknown")),
                params=read.mapping("solver.params", solver_doc.get("params", {})),
                run_time_s=read.number("solver.run_time_s", solver_doc.get("run_time_s", 0.0)),
                stats=read.mapping("solver.stats", solver_doc.get("stats", {})),
            ),
            seed=read.optional_int("seed", document.get("seed")),
            mission=mission,
            mission_source=read.optional_string("mission_source", document.get("mission_source")),
            mission_sha256=read.optional_string("mission_sha256", document.get("mission_sha256")),
            instance=read.optional_string("instance", document.get("instance")),
            cost_model=cast(CostModel, cost_model),
            wind=read.wind("wind", document.get("wind")),
            predicted=None if predicted is None else read.prediction("predicted", predicted),
            checked=False,
        )

    @classmethod
    def load_flyable(cls, path: str | Path, action: str = "flown") -> tuple[MissionPlan, Mission]:
        """Return a mission plan and its mission, verified: what ``simulate``, ``fleet``,
        ``export`` and ``supervise`` read. `PlanError` for an instance plan (``only mission
        plans can be {action}``), a malformed file or a plan that breaks its mission."""
        plan = cls.load(path, verify=False)
        mission = plan.require_mission(action, source=str(path))
        if plan.solution.assignment and not plan.robots:
            raise PlanError(
                f"has no per-robot entries (stops and legs): nothing to be {action}",
                item="robots",
                location=str(path),
            )
        return plan.verified(source=str(path)), mission

    # --- what the layers above ask of a plan --------------------------------------------------

    def require_mission(self, action: str, *, source: str = "<plan>") -> Mission:
        """Return the embedded mission; `PlanError` (``only mission plans can be {action}``)
        for an instance plan, which has no map to fly or export."""
        if self.mission is None:
            raise PlanError(
                f"embeds no mission: only mission plans can be {action}",
                item="mission",
                location=source,
            )
        return self.mission

    @property
    def flying_robots(self) -> tuple[RobotPlan, ...]:
        """Return the robots that leave the depot, in robot order."""
        return tuple(r for r in self.robots if r.flies)

    @property
    def interrupted(self) -> bool:
        """Whether the solver was stopped early (Ctrl-C): the plan is its best so far, valid,
        but not the search's end."""
        return bool(self.solver.stats.get("interrupted", False))


def robot_plans(
    problem: ProblemData,
    solution: Plan,
    route_costs: Sequence[float],
    path: Callable[[int, int, int], tuple[Cell, ...]] | None = None,
) -> tuple[RobotPlan, ...]:
    """Return every robot's entry of a plan: the stops, legs and costs its solution implies.

    ``path(k, a, b)`` gives leg cells (a mission plan); None leaves legs without cells. The
    writer builds the file with this and the verifier compares a file against it, so what is
    flown (the stops) can only be what was checked (the routes and the assignment).
    """
    robots = []
    for k, route in enumerate(solution.routes):
        stops = []
        for site in route:
            tasks = tuple(t for t in solution.tasks_of(k) if problem.task_site[t] == site)
            stops.append(
                Stop(
                    site,
                    problem.site_ids[site],
                    tasks,
                    tuple(problem.measurement_ids[problem.task_measurement[t]] for t in tasks),
                )
            )
        visits = [0, *route, 0] if route else []
        legs = tuple(
            Leg(a, b, float(problem.transit[k, a, b]), path(k, a, b) if path is not None else ())
            for a, b in itertools.pairwise(visits)
        )
        # One service per stop (a same-site pair of tasks is one stop) and the take-off.
        service = (
            float(problem.service[k, 0] + problem.service[k, list(route)].sum()) if route else 0.0
        )
        budget = float(problem.budget[k])
        finite = math.isfinite(budget)
        robots.append(
            RobotPlan(
                id=problem.robot_ids[k],
                index=k,
                sites=tuple(problem.site_ids[i] for i in route),
                stops=tuple(stops),
                legs=legs,
                route_cost=float(route_costs[k]),
                budget=budget if finite else None,
                budget_used=float(route_costs[k]) / budget if finite else None,
                service_cost=service,
            )
        )
    return tuple(robots)


def _robot_document(robot: RobotPlan, *, cells: bool) -> dict[str, Any]:
    legs = []
    for leg in robot.legs:
        entry: dict[str, Any] = {"from": leg.origin, "to": leg.target, "cost": leg.cost}
        if cells:
            entry["cells"] = [list(c) for c in leg.cells]
        legs.append(entry)
    return {
        "id": robot.id,
        "index": robot.index,
        "sites": list(robot.sites),
        "stops": [
            {
                "site": s.site,
                "site_id": s.site_id,
                "tasks": list(s.tasks),
                "measurements": list(s.measurements),
            }
            for s in robot.stops
        ],
        "legs": legs,
        "route_cost": robot.route_cost,
        **({"service_cost": robot.service_cost} if robot.service_cost else {}),
        "budget": robot.budget,
        "budget_used": robot.budget_used,
    }


def mission_digest(mission_document: Mapping[str, Any]) -> str:
    """Return ``sha256:`` and the SHA-256 of an embedded mission's canonical JSON (sorted keys,
    no spaces, ASCII): what a plan file carries so that an edit to its mission is noticed."""
    canonical = json.dumps(
        mission_document, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False
    )
    return "sha256:" + hashlib.sha256(canonical.encode("ascii")).hexdigest()


def _require_digest(
    document: Mapping[str, Any], mission_doc: Mapping[str, Any], source: str
) -> None:
    """Refuse an embedded mission that is not the one planned for.

    The plan was verified against the mission it embeds when it was written; a later edit (a
    sensor, a budget, the cell size) could leave every constraint of the plan holding while
    the flight, flown on the edited map, is not the one planned. The digest is a checksum, not a
    signature: it catches edits, not a forger who recomputes it.
    """
    claimed = document.get("mission_digest")
    if claimed is None:
        raise PlanError(
            "missing: a plan that embeds a mission carries its digest (plan files written "
            "before uavmrta checked it: plan again)",
            item="mission_digest",
            location=source,
        )
    try:
        actual = mission_digest(mission_doc)
    except (TypeError, ValueError):  # NaN, or a value JSON cannot hold
        actual = None
    if claimed != actual:
        raise PlanError(
            "the embedded mission was edited after planning: its digest does not match "
            "mission_digest (plan again from the mission file)",
            item="mission",
            location=source,
        )


def _embedded_mission(document: dict[str, Any], source: str) -> Mission:
    """Return the mission a plan embeds; its faults are named under ``mission.``."""
    try:
        return mission_from_document(document, source=source)
    except MissionError as exc:
        item = f"mission.{exc.item}" if exc.item else "mission"
        raise PlanError(exc.message, item=item, location=exc.location) from None


def _as_json(value: dict[str, Any]) -> dict[str, Any]:
    """Return ``value`` as strict JSON gives it back; a non-finite number (a solver's infinite
    ``budget_weight``, a MILP's missing bound) becomes the string ``"inf"``, ``"-inf"`` or
    ``"nan"``, since JSON has no such numbers and a plan file must parse anywhere."""
    return cast(
        dict[str, Any], json.loads(json.dumps(replace_non_finite(value, str), allow_nan=False))
    )


def _reject_constant(name: str) -> object:
    raise ValueError(f"{name} is not a JSON number (plan files are strict JSON)")


def _read_json(path: str | Path) -> object:
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise PlanError(f"cannot read plan file: {exc}", location=source) from exc
    try:
        return json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise PlanError(f"not valid JSON: {exc.msg}", location=f"{source}:{exc.lineno}") from None
    except ValueError as exc:  # NaN or Infinity; an integer of more digits than Python converts
        reason = "an integer of over 4300 digits" if "integer string" in str(exc) else str(exc)
        raise PlanError(f"not a plan file: {reason}", location=source) from None
    except RecursionError:
        raise PlanError("nested too deeply to be a plan file", location=source) from None


_TOKEN = r'(?:"[^",\\\n]*"|[-\w.+]+)'
_FLAT_ARRAY = re.compile(rf"\[\s*({_TOKEN}(?:\s*,\s*{_TOKEN})*)\s*\]")


class _Reader:
    """Typed reads of a plan document's fields; each failure is a `PlanError` naming the item."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, item: str, message: str) -> NoReturn:
        raise PlanError(message, item=item, location=self.source)

    def number(self, item: str, value: object) -> float:
        if not _is_number(value):
            self.fail(item, "must be a number")
        return float(cast(float, value))

    def optional_number(self, item: str, value: object) -> float | None:
        return None if value is None else self.number(item, value)

    def index(self, item: str, value: object, what: str) -> int:
        if not _is_index(value):
            self.fail(item, f"must be a {what} index")
        return cast(int, value)

    def optional_int(self, item: str, value: object) -> int | None:
        if value is not None and not _is_int(value):
            self.fail(item, "must be an integer or null")
        return cast(int | None, value)

    def string(self, item: str, value: object) -> str:
        if not isinstance(value, str):
            self.fail(item, "must be a string")
        return cast(str, value)

    def optional_string(self, item: str, value: object) -> str | None:
        return None if value is None else self.string(item, value)

    def strings(self, item: str, value: object) -> tuple[str, ...]:
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            self.fail(item, "must be a list of strings")
        return tuple(cast(list[str], value))

    def mapping(self, item: str, value: object) -> Mapping[str, Any]:
        if not isinstance(value, dict):
            self.fail(item, "must be an object")
        return dict(value)  # the plan's own, not the caller's document

    def task(self, item: str, value: object) -> PlannedTask:
        if not isinstance(value, dict):
            self.fail(item, "must be a {site, measurement} object")
        entry = cast(dict[str, Any], value)
        return PlannedTask(
            self.index(f"{item}.site", entry.get("site"), "site"),
            self.string(f"{item}.measurement", entry.get("measurement")),
        )

    def robot(self, item: str, value: object) -> RobotPlan:
        if not isinstance(value, dict):
            self.fail(item, "must be an object")
        entry = cast(dict[str, Any], value)
        index = self.index(f"{item}.index", entry.get("index"), "robot")
        legs_doc = entry.get("legs", [])
        if not isinstance(legs_doc, list):
            self.fail(f"{item}.legs", "must be a list of legs")
        stops_doc = entry.get("stops", [])
        if not isinstance(stops_doc, list):
            self.fail(f"{item}.stops", "must be a list of stops")
        legs = tuple(self.leg(f"{item}.legs[{n}]", leg) for n, leg in enumerate(legs_doc))
        service = self.number(f"{item}.service_cost", entry.get("service_cost", 0.0))
        return RobotPlan(
            id=self.string(f"{item}.id", entry.get("id", f"r{index}")),
            index=index,
            sites=self.strings(f"{item}.sites", entry.get("sites", [])),
            stops=tuple(self.stop(f"{item}.stops[{n}]", s) for n, s in enumerate(stops_doc)),
            legs=legs,
            route_cost=self.number(
                f"{item}.route_cost",
                entry.get("route_cost", sum(leg.cost for leg in legs) + service),
            ),
            budget=self.optional_number(f"{item}.budget", entry.get("budget")),
            budget_used=self.optional_number(f"{item}.budget_used", entry.get("budget_used")),
            service_cost=service,
        )

    def prediction(self, item: str, value: object) -> Mapping[str, Any]:
        """Return a plan's ``predicted`` block: per robot id its time_s and energy_wh, and the
        makespan_s, every number finite and >= 0."""
        entry = self.mapping(item, value)
        robots = self.mapping(f"{item}.robots", entry.get("robots", {}))
        checked: dict[str, Any] = {"robots": {}}
        for robot, numbers in robots.items():
            where = f"{item}.robots.{robot}"
            numbers = self.mapping(where, numbers)
            checked["robots"][robot] = {
                key: self.non_negative(f"{where}.{key}", numbers.get(key))
                for key in ("time_s", "energy_wh")
            }
        checked["makespan_s"] = self.non_negative(f"{item}.makespan_s", entry.get("makespan_s"))
        return checked

    def wind(self, item: str, value: object) -> Wind | None:
        try:
            return None if value is None else Wind.from_record(value)
        except ValueError as exc:
            self.fail(item, str(exc))

    def non_negative(self, item: str, value: object) -> float:
        number = self.number(item, value)
        if number < 0:
            self.fail(item, "must be >= 0")
        return number

    def leg(self, item: str, value: object) -> Leg:
        if not isinstance(value, dict) or not (
            _is_index(value.get("from"))
            and _is_index(value.get("to"))
            and _is_number(value.get("cost"))
        ):
            self.fail(item, "must be an object with site indices 'from', 'to' and a number 'cost'")
        entry = cast(dict[str, Any], value)
        cells = entry.get("cells", [])
        if not isinstance(cells, list) or not all(
            isinstance(c, list) and len(c) == 2 and all(_is_int(v) for v in c) for c in cells
        ):
            self.fail(f"{item}.cells", "must be a list of [x, y] cells")
        return Leg(
            entry["from"], entry["to"], float(entry["cost"]), tuple((c[0], c[1]) for c in cells)
        )

    def stop(self, item: str, value: object) -> Stop:
        if not isinstance(value, dict):
            self.fail(item, "must be an object with 'site', 'tasks' and 'measurements'")
        entry = cast(dict[str, Any], value)
        site = self.index(f"{item}.site", entry.get("site"), "site")
        tasks = entry.get("tasks", [])
        if not isinstance(tasks, list) or not all(_is_index(t) for t in tasks):
            self.fail(f"{item}.tasks", "must be a list of task indices")
        measurements = self.strings(f"{item}.measurements", entry.get("measurements", []))
        if len(measurements) != len(tasks):
            self.fail(f"{item}.measurements", "must name one measurement per task")
        return Stop(
            site,
            self.string(f"{item}.site_id", entry.get("site_id", str(site))),
            tuple(tasks),
            measurements,
        )


def _is_index(value: object) -> bool:
    return _is_int(value) and cast(int, value) >= 0


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: object) -> bool:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # an integer literal too large for a float
        return False


def _int_lists(value: object) -> bool:
    return isinstance(value, list) and all(
        isinstance(r, list) and all(_is_int(i) for i in r) for r in value
    )
