"""Mission events: what happens during a flight that the plan did not foresee.

An events file (``uavmrta simulate PLAN --events FILE``) lists, in mission time (s from the
start of the flight), ``lose`` (a UAV goes silent and is gone), ``add`` (an operator adds a task),
``drain`` (a UAV's battery drops by a share of its capacity) and ``block`` (new no-fly cells)::

    events:
      - {at: 55, lose: r2}
      - {at: 50, add: {site: a5, measurement: m2}}
      - {at: 40, drain: {robot: r3, percent: 60}}
      - {at: 30, block: {cells: [[9, 9], [9, 10]]}}

The file is hostile until checked: strict types, every number finite and bounded, sizes capped,
and every id checked against the plan's mission, so a wrong one is an `EventsError` naming the
item (``events[2].lose``) before anything flies. Checking needs only the mission, so it lives in
the mission layer; applying events is the simulator's (`uavmrta.sim.reallocation`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from uavmrta.errors import InputError
from uavmrta.mission.model import Cell, Mission

MAX_EVENTS_FILE_BYTES = 1_000_000
"""An events file is a few lines; a megabyte is far beyond any real one."""
MAX_EVENTS = 1_000
MAX_BLOCK_CELLS = 10_000
MAX_EVENT_TIME_S = 86_400.0
"""A day of mission time: no battery flies longer."""

EventKind = Literal["lose", "add", "drain", "block"]


class EventsError(InputError):
    """An events file is malformed or names something its plan's mission does not have."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)


class _AddSpec(_Strict):
    site: str = Field(min_length=1, max_length=200)
    measurement: str = Field(min_length=1, max_length=200)


class _DrainSpec(_Strict):
    robot: str = Field(min_length=1, max_length=200)
    percent: float = Field(gt=0.0, le=100.0)


class _BlockSpec(_Strict):
    cells: list[Annotated[list[int], Field(min_length=2, max_length=2)]] = Field(
        min_length=1, max_length=MAX_BLOCK_CELLS
    )


class _EventSpec(_Strict):
    at: float = Field(ge=0.0, le=MAX_EVENT_TIME_S)
    lose: str | None = Field(default=None, min_length=1, max_length=200)
    add: _AddSpec | None = None
    drain: _DrainSpec | None = None
    block: _BlockSpec | None = None

    @model_validator(mode="after")
    def _one_kind(self) -> _EventSpec:
        given = [k for k in ("lose", "add", "drain", "block") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                "an event needs exactly one of lose, add, drain, block"
                + (f" (got {', '.join(given)})" if given else "")
            )
        return self


class _EventsSpec(_Strict):
    events: list[_EventSpec] = Field(max_length=MAX_EVENTS)


@dataclass(frozen=True)
class MissionEvent:
    """One checked event, by mission indices.

    Attributes:
        at_s: when, s of mission time.
        kind: ``lose``, ``add``, ``drain`` or ``block``.
        item: where it is written (``events[2]``), for messages and the flight summary.
        robot: the robot index (``lose``, ``drain``).
        site, measurement: the added task's site index and measurement id (``add``).
        percent: the share of the battery's capacity lost (``drain``), %.
        cells: the new no-fly cells (``block``), [x, y] each.
    """

    at_s: float
    kind: EventKind
    item: str
    robot: int | None = None
    site: int | None = None
    measurement: str | None = None
    percent: float = 0.0
    cells: tuple[Cell, ...] = ()

    def describe(self, mission: Mission) -> str:
        """Return the event in words: ``lose r2``, ``add (a5, m2)``, ``drain r3 60 %``."""
        if self.kind == "lose" and self.robot is not None:
            return f"lose {mission.robots[self.robot].id}"
        if self.kind == "drain" and self.robot is not None:
            return f"drain {mission.robots[self.robot].id} {self.percent:g} %"
        if self.kind == "add" and self.site is not None:
            return f"add ({mission.sites[self.site].id}, {self.measurement})"
        return f"block {len(self.cells)} cell{'s' if len(self.cells) != 1 else ''}"


def load_events(path: str | Path, mission: Mission) -> tuple[MissionEvent, ...]:
    """Return the events of a file, checked against ``mission``, in time order (file order
    for equal times); `EventsError` naming the item otherwise."""
    source = str(path)
    try:
        with open(path, "rb") as handle:
            raw = handle.read(MAX_EVENTS_FILE_BYTES + 1)
    except OSError as exc:
        raise EventsError(f"cannot read the events file: {exc.strerror}", location=source) from None
    if len(raw) > MAX_EVENTS_FILE_BYTES:
        raise EventsError(
            f"the events file is larger than {MAX_EVENTS_FILE_BYTES:,} bytes", location=source
        )
    try:
        data = yaml.safe_load(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise EventsError("the events file is not UTF-8 text", location=source) from None
    except yaml.YAMLError as exc:
        reason = " ".join(str(exc).split())
        raise EventsError(f"malformed YAML: {reason}", location=source) from None
    except RecursionError:
        raise EventsError("malformed YAML: nested too deeply", location=source) from None
    return parse_events(data, mission, source=source)


def parse_events(
    data: Any, mission: Mission, *, source: str = "<events>"
) -> tuple[MissionEvent, ...]:
    """Return the events of a parsed document, checked against ``mission`` (`load_events`)."""
    if not isinstance(data, dict):
        raise EventsError("an events file must be a mapping with an 'events' list", location=source)
    try:
        spec = _EventsSpec.model_validate(data)
    except ValidationError as exc:
        error = exc.errors()[0]
        item = ".".join(f"[{p}]" if isinstance(p, int) else str(p) for p in error["loc"]).replace(
            ".[", "["
        )
        raise EventsError(error["msg"], item=item or "events", location=source) from None
    events = [_resolved(e, n, mission, source) for n, e in enumerate(spec.events)]
    return tuple(sorted(events, key=lambda e: e.at_s))


def _resolved(spec: _EventSpec, n: int, mission: Mission, source: str) -> MissionEvent:
    item = f"events[{n}]"

    def robot(robot_id: str, where: str) -> int:
        for k, r in enumerate(mission.robots):
            if r.id == robot_id:
                return k
        known = ", ".join(r.id for r in mission.robots)
        raise EventsError(
            f"unknown robot {robot_id!r} (robots: {known})", item=where, location=source
        )

    if spec.lose is not None:
        return MissionEvent(spec.at, "lose", item, robot=robot(spec.lose, f"{item}.lose"))
    if spec.drain is not None:
        k = robot(spec.drain.robot, f"{item}.drain.robot")
        return MissionEvent(spec.at, "drain", item, robot=k, percent=spec.drain.percent)
    if spec.add is not None:
        try:
            site = mission.site_index(spec.add.site)
        except KeyError:
            raise EventsError(
                f"unknown site {spec.add.site!r}", item=f"{item}.add.site", location=source
            ) from None
        if mission.sites[site].is_depot:
            raise EventsError("the depot takes no task", item=f"{item}.add.site", location=source)
        measurements = [m.id for m in mission.measurements]
        if spec.add.measurement not in measurements:
            raise EventsError(
                f"unknown measurement {spec.add.measurement!r} (measurements: "
                f"{', '.join(measurements)})",
                item=f"{item}.add.measurement",
                location=source,
            )
        return MissionEvent(spec.at, "add", item, site=site, measurement=spec.add.measurement)
    assert spec.block is not None  # `_EventSpec._one_kind`
    grid = mission.grid
    cells = [(x, y) for x, y in spec.block.cells]
    for c, cell in enumerate(cells):
        if not grid.contains(cell):
            raise EventsError(
                f"cell [{cell[0]}, {cell[1]}] is off the {grid.nx} x {grid.ny} grid",
                item=f"{item}.block.cells[{c}]",
                location=source,
            )
        if cell == mission.sites[0].cell:
            raise EventsError(
                "the depot's cell cannot be blocked: the UAVs land there",
                item=f"{item}.block.cells[{c}]",
                location=source,
            )
    return MissionEvent(spec.at, "block", item, cells=tuple(dict.fromkeys(cells)))
