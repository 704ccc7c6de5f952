"""What a ground station's commands do to a fleet UAV's flight: return to launch, pause, continue.

A fleet UAV flies the batch simulator's `FlightCore`; the commands act on it from outside,
between two steps, through two hooks the core already has:

- **return to launch** re-routes the UAV as a re-allocation does (`sim.route.rerouted` and
  `MissionState.replace_route`): its stops not yet inspected are dropped, and one leg from where
  it is to its pad (a Dijkstra cell path on its map, its no-fly cells included) ends in the
  usual landing. A UAV inspecting a site breaks the inspection off: that stop's tasks are not
  done. The tasks dropped are *abandoned*, reported with the time and the reason; nothing hands
  them to another UAV (the fleet has no in-flight re-allocation between its processes).
- **pause** holds the UAV where it is, at its height, facing its heading, until **continue**:
  `CommandableMissionState` is the core's `MissionState` with a paused row, whose set-point it
  overrides (hover on the held point, no feed-forward) and whose transitions it withholds; an
  inspection's progress along the contour is frozen too. Everything else (avoidance, battery,
  the other UAVs waiting for a site it holds) goes on.

What the UAV does in words (`uavmrta.fleet.packet.FlightMode`) goes in its packets and its
MAVLink HEARTBEAT.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavmrta.costs.dijkstra import map_paths
from uavmrta.mission.model import Cell, Grid
from uavmrta.planning.remaining import nearest_free_cell
from uavmrta.sim.mission_state import MissionState, Phase
from uavmrta.sim.route import rerouted
from uavmrta.sim.simulator import FlightCore

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Abandoned:
    """The tasks a return to launch dropped: task indices, when (mission s) and why."""

    tasks: tuple[int, ...]
    t_s: float
    reason: str


class CommandableMissionState(MissionState):
    """A `MissionState` whose UAVs can be paused: a paused UAV hovers on its held point."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self.paused = np.zeros(self.n, dtype=bool)
        self.pause_point = np.zeros((self.n, 3))
        self.pause_yaw = np.zeros(self.n)

    @classmethod
    def of(cls, core: FlightCore) -> CommandableMissionState:
        """Give ``core`` (not yet stepped) this state in place of its own; return it.

        The new state is built from the same mission, routes (the very list the core holds,
        so a re-route reaches both), tunables, origin, contours and clearance.
        """
        if core.step_count != 0:
            raise ValueError("a flight core's mission state can only be replaced before it flies")
        old = core.state
        state = cls(old.mission, old.routes, old.params, old.origin, old.contours, old.clearance_m)
        core.state = state
        return state

    def pause(self, i: int, position: FloatArray, yaw_rad: float) -> None:
        """Hold UAV i at ``position`` (ENU m, its fix now) facing ``yaw_rad`` until `resume`."""
        self.paused[i] = True
        self.pause_point[i] = position
        self.pause_yaw[i] = yaw_rad

    def resume(self, i: int) -> None:
        """Let UAV i fly its mission on from where it holds."""
        self.paused[i] = False

    def transitions_due(
        self,
        position: FloatArray,
        landed: NDArray[np.bool_],
        due: NDArray[np.bool_],
        crowded: NDArray[np.bool_] | None = None,
    ) -> None:
        """As `MissionState.transitions_due`; a paused UAV moves on to nothing."""
        super().transitions_due(position, landed, due, crowded)
        due[self.paused] = False

    def setpoints(
        self,
        position: FloatArray,
        yaw: FloatArray,
        dt: float,
        target: FloatArray,
        yaw_setpoint: FloatArray,
        feed_forward: FloatArray,
    ) -> None:
        """As `MissionState.setpoints`; a paused UAV's target is its held point, with no
        feed-forward, and its progress along a contour does not move."""
        held = np.flatnonzero(self.paused)
        if held.size == 0:
            super().setpoints(position, yaw, dt, target, yaw_setpoint, feed_forward)
            return
        beta, turned = self.beta[held].copy(), self.turned[held].copy()
        super().setpoints(position, yaw, dt, target, yaw_setpoint, feed_forward)
        self.beta[held], self.turned[held] = beta, turned
        target[held] = self.pause_point[held]
        yaw_setpoint[held] = self.pause_yaw[held]
        feed_forward[held] = 0.0


def return_to_launch(core: FlightCore, i: int) -> Abandoned | None:
    """Send UAV i of ``core`` home now; return the tasks abandoned (None: it cannot return,
    being done, or already landing).

    Climbing: it climbs to its level, flies over its pad and lands. In transit or at a site:
    it turns home from where it is, on the shortest cell path that avoids the obstacle cells
    and the robot's own no-fly cells, as the plan's legs do. A paused UAV is released.
    """
    state = core.state
    phase = int(state.phase[i])
    if phase in (Phase.LAND, Phase.DONE):
        return None
    t = core.t_s
    route = core.routes[i]
    leg = state.leg[i]
    done = {e.task for e in state.events}
    keep = 0 if phase == Phase.TAKEOFF else leg
    abandoned = tuple(k for _, tasks, _ in route.stops[keep:] for k in tasks if k not in done)
    position = core.dynamics.measured_position[i].copy()
    energy_wh = float(core.battery.energy_used_wh[i])
    if isinstance(state, CommandableMissionState):
        state.resume(i)
    if phase == Phase.TAKEOFF:
        start_xy, origin = route.pad, route.legs[0].origin
    else:
        start_xy, origin = position[:2], route.legs[leg].origin
        if phase in (Phase.APPROACH, Phase.INSPECT):
            # The inspection is broken off: its stop goes with the others, and the way home
            # is a transit (`replace_route` turns a UAV in transit onto its new leg).
            if phase == Phase.INSPECT:
                origin = route.stops[leg][0]
                state.mark_t[i], state.mark_wh[i] = t, energy_wh
            state.phase[i] = Phase.TRANSIT
    robot = core.mission.robots[route.robot]
    home = _home_leg(core.mission.grid, robot.no_fly, start_xy, route.pad, robot.cost_factor)
    new = rerouted(
        route, keep, [home], [], grid=core.mission.grid, start_xy=start_xy, origin=origin,
        clearance_m=core.clearance_m,
    )  # fmt: skip
    state.replace_route(i, new, position, t, energy_wh)
    return Abandoned(abandoned, round(t, 2), f"return to launch commanded at t = {t:.1f} s")


def _home_leg(
    grid: Grid,
    no_fly: tuple[Cell, ...],
    start_xy: FloatArray,
    pad_xy: FloatArray,
    cost_factor: float,
) -> tuple[int, float, tuple[Cell, ...]]:
    """Return the leg home (target 0, cost in the plan's unit, cells) from ``start_xy`` to the
    cell of the pad ``pad_xy`` (ENU m): the shortest cell path with ``no_fly`` blocked too."""
    mask = grid.blocked.copy()
    for x, y in no_fly:
        mask[y, x] = True
    start = nearest_free_cell(mask, _cell_at(grid, start_xy))
    pad = nearest_free_cell(mask, _cell_at(grid, pad_xy))
    nodes = np.array([grid.node(pad), grid.node(start)], dtype=np.int64)
    paths = map_paths(mask, grid.connectivity == 8, nodes)
    path = paths.leg(1, 0, grid.nx, nodes)
    if path.size == 0:  # walled in: straight home, as the shortcut of the raw path would
        cells: tuple[Cell, ...] = (start, pad)
        distance = math.dist(start_xy, pad_xy) / grid.cell_size
    else:
        cells = tuple(grid.cell(int(n)) for n in path)
        distance = float(paths.distance[1, 0])
    return 0, distance * cost_factor, cells


def _cell_at(grid: Grid, xy: FloatArray) -> Cell:
    """Return the grid cell of a point (ENU m), clipped to the grid."""
    x = int(np.clip(math.floor(float(xy[0]) / grid.cell_size), 0, grid.nx - 1))
    y = int(np.clip(math.floor(float(xy[1]) / grid.cell_size), 0, grid.ny - 1))
    return (x, y)
