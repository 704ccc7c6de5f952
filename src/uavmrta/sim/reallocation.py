"""Mission events in the batch simulator, and the central re-allocation each one triggers.

`EventRunner` applies the events of an events file (`uavmrta.mission.events`) at their mission
time, between two steps of the `FlightCore`:

- ``lose``: the UAV goes silent and is gone: its motors stop where it is (it falls) and its run
  ends "lost"; its tasks not yet done are pending.
- ``drain``: its battery loses that share of its capacity at once (`Battery.drain`).
- ``add``: a new pending task, with a key after the mission's task indices.
- ``block``: new no-fly cells, for every UAV. A re-plan's cell paths avoid them; a UAV crossing
  one at that moment, or on a leg not re-planned (``--replan none``), flies on as it was.

With ``--replan none`` nothing else happens (today's open loop). With ``central`` each event is
followed by one re-plan of the remaining problem (`uavmrta.planning.remaining`): every UAV still
able to take tasks (climbing, in transit, or at a site, whose tasks it keeps) from where it is,
with what is left of its budget and battery; the pending tasks are all those not done and not
being inspected. Each survivor then flies its new route (`MissionState.replace_route`). A
re-allocation and the tasks left undone, each with its reason, go in the flight summary.

With ``decentralised`` the same remaining problem is shared out instead by the survivors
themselves, in a consensus auction (`uavmrta.planning.cbba`) over a simulated mesh that drops
each message with probability ``mesh_loss`` (seeded): each UAV bids with its own row of the
problem only. The summary's re-allocation then also gives the auction's rounds, its messages
sent and dropped, and whether every UAV ended with the same winners (``agreed``).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from uavmrta.mission.events import MissionEvent
from uavmrta.mission.model import Cell, Grid
from uavmrta.planning.remaining import PendingTask, Survivor, replan_remaining
from uavmrta.sim.endurance import Endurance, StopAhead, check_endurance, climb_left, remaining_path
from uavmrta.sim.mission_state import ExitStatus, Phase
from uavmrta.sim.route import rerouted

if TYPE_CHECKING:
    from uavmrta.planning.mission_plan import MissionPlan
    from uavmrta.sim.simulator import FlightCore

logger = logging.getLogger(__name__)

Replan = Literal["none", "central", "decentralised"]
REPLAN_MODES: tuple[Replan, ...] = ("none", "central", "decentralised")

#: The share of mesh messages the simulated auction drops unless told otherwise: the fleet's
#: design point (issue 15: "works with 10 % packet loss").
MESH_LOSS = 0.1


class EventRunner:
    """The events of one simulated flight and the re-allocations they led to."""

    def __init__(
        self,
        core: FlightCore,
        plan: MissionPlan,
        events: Sequence[MissionEvent],
        replan: Replan,
        seed: int,
        mesh_loss: float = MESH_LOSS,
    ) -> None:
        if replan not in REPLAN_MODES:
            raise ValueError(f"unknown re-plan mode {replan!r}; modes: {', '.join(REPLAN_MODES)}")
        if not 0.0 <= mesh_loss < 1.0:
            raise ValueError(f"mesh loss must be in [0, 1), not {mesh_loss}")
        mission = core.mission
        self.core, self.mission, self.replan, self.seed = core, mission, replan, seed
        self.mesh_loss = mesh_loss
        self.objective = plan.objective or mission.objective
        self.events = sorted(events, key=lambda e: e.at_s)
        self._next = 0
        #: every task by key: site index and measurement id (mission tasks, then added ones)
        self.tasks: dict[int, tuple[int, str]] = {
            t: (task.site, task.measurement) for t, task in enumerate(mission.tasks)
        }
        #: the core's UAV index that has each task in its route (None: nobody)
        self.owner: dict[int, int | None] = dict.fromkeys(self.tasks)
        for i, route in enumerate(core.routes):
            for _, tasks, _ in route.stops:
                for t in tasks:
                    self.owner[t] = i
        self.reasons: dict[int, str] = {}
        self.blocked: list[Cell] = []
        self.grid: Grid = mission.grid
        self.applied: list[dict[str, Any]] = []
        self.reallocations: list[dict[str, Any]] = []
        #: the endurance give-ups (`uavmrta.sim.endurance`) and the task keys given up
        self.give_ups: list[dict[str, Any]] = []
        self.given_up: set[int] = set()
        self._giving_up: set[int] = set()

    def apply_due(self) -> None:
        """Apply every event whose time has come (at or before the core's time)."""
        t = self.core.t_s
        while self._next < len(self.events) and self.events[self._next].at_s <= t + 1e-9:
            event = self.events[self._next]
            self._next += 1
            self._apply(event, t)

    def complete(self, summary: dict[str, Any]) -> None:
        """Add the events, the re-allocations and the tasks left undone, each with its reason,
        to a flight summary (its ``tasks_planned`` then counts the added tasks too)."""
        done = {e.task for e in self.core.state.events}
        summary["tasks_planned"] = len(self.tasks)
        summary["replan"] = self.replan
        summary["events"] = self.applied
        summary["reallocations"] = self.reallocations
        summary["give_ups"] = self.give_ups
        summary["undone"] = [
            {"task": self.task_name(key), "reason": self._why_undone(key)}
            for key in self.tasks
            if key not in done
        ]

    def task_name(self, key: int) -> str:
        """Return a task as the user knows it: ``(a3, m2)``."""
        site, measurement = self.tasks[key]
        return f"({self.mission.sites[site].id}, {measurement})"

    def _uav(self, robot: int | None) -> int | None:
        # The core's index of the UAV of robot ``robot`` (None: it does not fly).
        for i, route in enumerate(self.core.routes):
            if route.robot == robot:
                return i
        return None

    def _apply(self, event: MissionEvent, t: float) -> None:
        core, ms = self.core, self.core.state
        i = self._uav(event.robot)
        what = event.describe(self.mission)
        self.applied.append({"t_s": round(t, 2), "item": event.item, "event": what})
        logger.info("t = %.1f s: %s (%s)", t, what, event.item)
        if event.kind == "lose" and i is not None and ms.status[i] is None:
            ms.end(i, ExitStatus.LOST, t)
        elif event.kind == "drain" and i is not None:
            core.battery.drain(i, event.percent)
        elif event.kind == "add" and event.site is not None and event.measurement is not None:
            key = max(self.tasks) + 1 if self.tasks else 0
            self.tasks[key] = (event.site, event.measurement)
            self.owner[key] = None
            self.reasons[key] = f"added at t = {t:.1f} s and not allocated (--replan none)"
        elif event.kind == "block":
            self.blocked.extend(event.cells)
            mask = self.grid.blocked.copy()
            for x, y in event.cells:
                mask[y, x] = True
            self.grid = dataclasses.replace(self.grid, blocked=mask)
        given_up = self._check_endurance(t)
        if given_up:
            what = f"{what}; {given_up}"
        if self.replan != "none":
            self._reallocate(what, t)
        elif given_up:
            for i in self._giving_up:  # each re-orders what it kept, on its own
                self._reallocate(what, t, only=i)
        self._giving_up = set()

    def _check_endurance(self, t: float) -> str:
        """Run every flying UAV's endurance check (`uavmrta.sim.endurance`): a UAV whose rest
        of route plus return does not fit its battery above the reserve gives up stops; their
        tasks become pending. Return the give-ups in words ('' for none)."""
        core, ms, mission = self.core, self.core.state, self.mission
        words = []
        for i, route in enumerate(core.routes):
            if ms.status[i] is not None or ms.resume_leg(i) is None:
                continue
            check = self._endurance_of(i)
            if not check.given_up:
                continue
            keys = [key for stop in check.given_up for key in stop.tasks]
            self._giving_up.add(i)
            self.given_up.update(keys)
            names = ", ".join(self.task_name(key) for key in keys)
            reason = (
                f"given up by {route.robot_id} at t = {t:.1f} s: its rest of route needed "
                f"{check.needed_wh:.1f} Wh with the margin, {check.available_wh:.1f} Wh above "
                "its reserve"
            )
            for key in keys:
                self.reasons[key] = reason
            self.give_ups.append(
                {"t_s": round(t, 2), "robot": route.robot_id,
                 "tasks": [self.task_name(key) for key in keys],
                 "needed_wh": round(check.needed_wh, 2),
                 "available_wh": round(check.available_wh, 2)}
            )  # fmt: skip
            logger.info("t = %.1f s: %s gives up %s", t, route.robot_id, names)
            words.append(f"{route.robot_id} gives up {names}")
        del mission
        return "; ".join(words)

    def _endurance_of(self, i: int) -> Endurance:
        # UAV i's endurance check, from its position, its route ahead and its battery.
        core, ms, route = self.core, self.core.state, self.core.routes[i]
        robot = self.mission.robots[route.robot]
        position = np.asarray(core.dynamics.measured_position[i], dtype=float)
        xy = position[:2]
        phase, leg = int(ms.phase[i]), int(ms.leg[i])
        grid = self.mission.grid
        altitude = (
            robot.altitude if robot.altitude is not None else self.mission.georef.flight_altitude
        )
        climb = 0.0
        stops: list[StopAhead] = []
        start = xy
        if phase == Phase.TAKEOFF:
            first, climb = 0, climb_left(altitude, float(position[2]))
            start = np.asarray(route.pad, dtype=float)[:2]
        elif phase == Phase.TRANSIT:
            first = leg
        else:  # at a site: the stop it is at, then the rest
            site = route.stops[leg][0]
            centre = np.array(grid.centre_m(self.mission.sites[site].cell))
            stops.append(StopAhead(site, route.stops[leg][1], centre, centre[None, :], True))
            first, start = leg + 1, centre
        for n in range(first, len(route.stops)):
            site, tasks, _ = route.stops[n]
            path = route.legs[n].waypoints
            if n == leg and phase == Phase.TRANSIT:
                path = remaining_path(path, xy)
            centre = np.array(grid.centre_m(self.mission.sites[site].cell))
            stops.append(StopAhead(site, tuple(tasks), centre, path, False))
        home = route.legs[len(route.stops)].waypoints
        if phase == Phase.TRANSIT and leg == len(route.stops):
            home = remaining_path(home, xy)
        return check_endurance(
            robot, stops, home, start, self.core.state.contours, core.params, altitude,
            self._energy_left_wh(i), climb,
        )  # fmt: skip

    def _reallocate(self, trigger: str, t: float, only: int | None = None) -> None:
        """Re-plan the remaining problem once (central, or the survivors' auction) and fly
        the survivors' new routes. ``only``: UAV ``only`` alone re-orders the tasks it holds
        and has not given up, on its own (``--replan none`` after a give-up)."""
        core, ms, mission = self.core, self.core.state, self.mission
        done = {e.task for e in ms.events}
        position = core.dynamics.measured_position
        keeps: dict[int, int] = {}
        starts: dict[int, tuple[np.ndarray, int]] = {}
        survivors: list[Survivor] = []
        committed: set[int] = set()
        for i, route in enumerate(core.routes):
            keep = ms.resume_leg(i) if ms.status[i] is None else None
            if keep is None or (only is not None and i != only):
                continue
            committed.update(t for _, tasks, _ in route.stops[:keep] for t in tasks)
            cell, start_xy, origin = self._start_of(i, position[i])
            keeps[i], starts[i] = keep, (start_xy, origin)
            survivors.append(
                Survivor(route.robot, cell, self._budget_left(i), self._energy_left_wh(i))
            )
        pending = [
            PendingTask(key, site, q)
            for key, (site, q) in self.tasks.items()
            if key not in done
            and key not in committed
            and (only is None or (self.owner.get(key) == only and key not in self.given_up))
        ]
        replan = replan_remaining(
            mission,
            survivors,
            pending,
            objective=self.objective,
            blocked=self.blocked,
            seed=self.seed + len(self.reallocations),
            method="cbba" if self.replan == "decentralised" or only is not None else "ga-lns",
            loss=self.mesh_loss if only is None else 0.0,
        )
        energy = core.battery.energy_used_wh
        new_owner: dict[int, int | None] = {task.key: None for task in pending}
        for i, keep in keeps.items():
            new = replan.routes[core.routes[i].robot]
            for _, tasks, _ in new.stops:
                for key in tasks:
                    new_owner[key] = i
            ms.add_contours(core.new_contours([s[0] for s in new.stops], ms.contours))
            start_xy, origin = starts[i]
            route = rerouted(
                core.routes[i], keep, new.legs, new.stops, grid=self.grid, start_xy=start_xy,
                origin=origin, clearance_m=core.clearance_m,
            )  # fmt: skip
            ms.replace_route(i, route, position[i], t, float(energy[i]))
        moved = []
        if only is not None:  # the tasks it gave up stay with nobody
            new_owner.update(dict.fromkeys(k for k in self.given_up if self.owner.get(k) == only))
        for key, owner in new_owner.items():
            if owner != self.owner.get(key):
                moved.append(
                    {"task": self.task_name(key), "from": self._robot_id(self.owner.get(key)),
                     "to": self._robot_id(owner)}
                )  # fmt: skip
            self.owner[key] = owner
            if owner is not None:
                self.reasons.pop(key, None)
                self.given_up.discard(key)
        for key, reason in replan.undone.items():
            self.reasons[key] = f"no UAV left flying can do it after '{trigger}': {reason}"
        self.reallocations.append(
            {
                "t_s": round(t, 2),
                "trigger": trigger,
                "tasks_moved": moved,
                "undone": [self.task_name(key) for key in replan.undone],
                "replan_s": round(replan.seconds, 3),
                "rounds": None,
                "agreed": None,
                **(replan.consensus or {}),
            }
        )
        logger.info(
            "t = %.1f s: re-plan after %s: %d task(s) moved, %d undone, %.2f s",
            t, trigger, len(moved), len(replan.undone), replan.seconds,
        )  # fmt: skip
        if replan.consensus is not None:
            logger.info(
                "t = %.1f s: auction: %d round(s), %d/%d message(s) dropped, agreed: %s",
                t, replan.consensus["rounds"], replan.consensus["dropped"],
                replan.consensus["messages"], replan.consensus["agreed"],
            )  # fmt: skip

    def _start_of(self, i: int, position: np.ndarray) -> tuple[Cell, np.ndarray, int]:
        # Where UAV i's new route starts: its cell, the point its first leg starts from (ENU
        # m) and the site index that leg counts as its origin.
        ms, route, grid = self.core.state, self.core.routes[i], self.mission.grid
        phase = int(ms.phase[i])
        if phase == Phase.TAKEOFF:
            return _cell_at(grid, route.pad), route.pad, 0
        if phase == Phase.TRANSIT:
            return _cell_at(grid, position[:2]), position[:2].copy(), route.legs[ms.leg[i]].origin
        site = route.stops[ms.leg[i]][0]
        cell = self.mission.sites[site].cell
        return cell, np.array(grid.centre_m(cell)), site

    def _budget_left(self, i: int) -> float:
        # What is left of UAV i's cost budget: its budget less the planned cost of the legs
        # flown, the one under way counted whole (conservative). inf: no cost budget.
        ms, route = self.core.state, self.core.routes[i]
        budget = self.mission.robots[route.robot].budget
        if budget is None:
            return math.inf
        flown = 0 if ms.phase[i] == Phase.TAKEOFF else ms.leg[i] + 1
        return float(budget) - sum(leg.planned_cost for leg in route.legs[:flown])

    def _energy_left_wh(self, i: int) -> float:
        # The energy UAV i may still use: its pack's charge above the landing reserve, and
        # what is left of an energy budget.
        battery, robot = self.core.battery, self.mission.robots[self.core.routes[i].robot]
        reserve = robot.airframe.battery_reserve_fraction * float(battery.capacity_wh[i])
        left = float(battery.remaining_wh[i]) - reserve
        if robot.energy_budget_wh is not None:
            left = min(left, robot.energy_budget_wh - float(battery.energy_used_wh[i]))
        return left

    def _robot_id(self, i: int | None) -> str | None:
        return None if i is None else self.core.routes[i].robot_id

    def _why_undone(self, key: int) -> str:
        # Why a task was not performed, in words.
        if key in self.reasons:
            return self.reasons[key]
        i = self.owner.get(key)
        if i is None:
            return "allocated to no UAV"
        ms, robot = self.core.state, self.core.routes[i].robot_id
        status = ms.status[i]
        if status == ExitStatus.LOST:
            return f"{robot} was lost at t = {ms.end_t[i]:.1f} s"
        return f"{robot}: {status.value if status is not None else 'still flying'}"


def _cell_at(grid: Grid, xy: np.ndarray) -> Cell:
    # The grid cell of a point (ENU m), clipped to the grid.
    x = int(np.clip(math.floor(float(xy[0]) / grid.cell_size), 0, grid.nx - 1))
    y = int(np.clip(math.floor(float(xy[1]) / grid.cell_size), 0, grid.ny - 1))
    return (x, y)
