"""The flight core's compiled loop: every UAV of a core advanced many steps in one call.

`FlightCore.step` runs one step of ``dt`` s as about ten numba kernels glued by Python (the
state machine, the controller, the dynamics, GPS and wind noise, power, battery, logging), and
the glue costs more than the physics below some fifty UAVs. Between two events of the state
machine nothing but the kernels runs, so `advance_steps` runs them all in one compiled loop,
step after step, until one of:

- a UAV's transition is due at the start of the next step (`STOP_TRANSITION`; that step is
  not taken: Python's `FlightCore.step` takes it, transitions and all);
- a battery has run out at the last step (`STOP_DEPLETED`; Python ends that UAV's run);
- every UAV has ended its run (`STOP_ALL_DONE`);
- ``max_steps`` steps are taken (`STOP_BUDGET`: the caller's time limit, its next mission
  event, or the size of the block of random draws).

Each step is the same kernels, in the same order, on the same numbers as `FlightCore.step`
(without `Neighbours`: a fleet core steps in Python), so a flight is the same to the last bit
whichever path runs it (tests/sim/test_flight_loop.py). The random draws are a block of
standard normals taken ahead from the dynamics' one stream (`dynamics.NormalDraws`), laid out
per step as ``[gust (N, 3) | shared GPS bias (3,) | own GPS bias (N, 3) | GPS white (N, 3) |
GPS velocity (N, 3)]``, the order in which `MultirotorDynamics.update` draws them; those not
used go back. Samples (every ``sample_every`` steps) are written to preallocated buffers; the
voltage monitor, which draws from its own generator at the sample rate, then runs on them in
Python.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numba import njit
from numpy.typing import NDArray

from uavmrta.costs.power import _power
from uavmrta.mission.airframe import STANDARD_GRAVITY_M_S2
from uavmrta.sim.avoidance import (
    GOAL_PUSH_M_S,
    PLANAR_GATE,
    _clip_push_kernel,
    _inside_kernel,
    _repulsion_kernel,
    _segment_axes_kernel,
    near_candidates,
)
from uavmrta.sim.battery import _drawn_power
from uavmrta.sim.control import cascade_uav
from uavmrta.sim.dynamics import _step
from uavmrta.sim.mission_state import _setpoints, _transition_due

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Why `advance_steps` returned.
STOP_BUDGET, STOP_TRANSITION, STOP_DEPLETED, STOP_ALL_DONE = 0, 1, 2, 3

_DONE = 5  # `Phase.DONE`
_J_PER_WH = 3600.0


def draws_per_step(n: int) -> int:
    """Return how many standard normals one step of ``n`` UAVs draws (gust, GPS: 12 N + 3)."""
    return 12 * n + 3


def event_due(at_s: float, t: float) -> bool:
    """Return `EventRunner.apply_due`'s test of an event at ``at_s`` s at time ``t`` s."""
    return at_s <= t + 1e-9


def first_step(dt: float, reached: Callable[[float], bool]) -> int:
    """Return the first step count k >= 0 whose start time k * dt (as `FlightCore.t_s`
    computes it) passes the monotone test ``reached``: by bisection on that expression."""
    if reached(0.0):
        return 0
    low, high = 0, 1  # reached(low * dt) is False, reached(high * dt) is True
    while not reached(high * dt):
        low, high = high, 2 * high
    while high - low > 1:
        middle = (low + high) // 2
        if reached(middle * dt):
            high = middle
        else:
            low = middle
    return high


@njit(cache=True)
def any_pair_within(
    position: FloatArray, active: BoolArray, distance_m: float
) -> bool:  # pragma: no cover - compiled
    """Return whether two active UAVs are closer than ``distance_m`` (3-D, ENU m)."""
    d2_max = distance_m * distance_m
    n = position.shape[0]
    for i in range(n):
        if not active[i]:
            continue
        for j in range(i + 1, n):
            if active[j]:
                dx = position[i, 0] - position[j, 0]
                dy = position[i, 1] - position[j, 1]
                dz = position[i, 2] - position[j, 2]
                if dx * dx + dy * dy + dz * dz < d2_max:
                    return True
    return False


@njit(cache=True)
def min_separation(position: FloatArray, landed: BoolArray) -> float:  # pragma: no cover
    """Return the least 3-D distance between two airborne UAVs, m (inf: fewer than two)."""
    # A sweep along east: a pair farther apart in east than the best so far is no closer.
    # The root of the least square is the least root (the rounded root is monotone).
    airborne = np.flatnonzero(~landed)
    order = airborne[np.argsort(position[airborne, 0], kind="mergesort")]
    best = math.inf
    for a in range(order.size):
        i = order[a]
        for b in range(a + 1, order.size):
            j = order[b]
            dx = position[i, 0] - position[j, 0]
            if dx * dx >= best:
                break
            dy = position[i, 1] - position[j, 1]
            dz = position[i, 2] - position[j, 2]
            best = min(best, dx * dx + dy * dy + dz * dz)
    return math.sqrt(best)


@njit(cache=True)
def count_blocked(
    position: FloatArray, blocked: BoolArray, cell_size: float, count: NDArray[np.int64]
) -> None:  # pragma: no cover - compiled
    """Add 1 to ``count[i]`` for each position i inside a blocked cell or off the grid."""
    ny, nx = blocked.shape
    for i in range(position.shape[0]):
        cx = math.floor(position[i, 0] / cell_size)
        cy = math.floor(position[i, 1] / cell_size)
        if cx < 0 or cx >= nx or cy < 0 or cy >= ny or blocked[int(cy), int(cx)]:
            count[i] += 1


@njit(cache=True)
def advance_steps(
    max_steps: int,
    transitioned: bool,
    step_count: int,
    sample_every: int,
    dt: float,
    vehicle: tuple[
        FloatArray,
        FloatArray,
        FloatArray,
        FloatArray,
        FloatArray,
        BoolArray,
        FloatArray,
        FloatArray,
    ],
    noise: tuple[
        FloatArray,
        FloatArray,
        FloatArray,
        FloatArray,
        FloatArray,
        FloatArray,
        FloatArray,
        FloatArray,
        FloatArray,
        FloatArray,
        FloatArray,
        FloatArray,
        float,
    ],
    control: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray],
    mission: tuple[
        NDArray[np.int64],
        FloatArray,
        FloatArray,
        NDArray[np.complex128],
        FloatArray,
        FloatArray,
        BoolArray,
        BoolArray,
        FloatArray,
        FloatArray,
        FloatArray,
    ],
    tunables: FloatArray,
    world: tuple[FloatArray, BoolArray, float, float, float, float],
    energy: tuple[FloatArray, FloatArray, FloatArray, float, FloatArray, FloatArray],
    counters: tuple[NDArray[np.int64], NDArray[np.int64], FloatArray],
    samples: tuple[NDArray[np.int64], FloatArray, FloatArray, FloatArray, FloatArray],
) -> tuple[int, int, int]:  # pragma: no cover - compiled
    """Advance every UAV up to ``max_steps`` steps of ``dt`` s; return (steps taken, samples
    written, why it stopped: `STOP_BUDGET`, `STOP_TRANSITION`, `STOP_DEPLETED` or
    `STOP_ALL_DONE`).

    ``transitioned``: the first step's transitions have been run (in Python, after this loop
    stopped for them), so its transition test is skipped.

    The arguments are `FlightCore`'s state, updated in place (see `FlightCore._advance_fused`
    for what each tuple holds); ``step_count`` is the number of steps before the first one
    here, and a sample is written after each step whose count is a multiple of
    ``sample_every``.
    """
    position, velocity, attitude, mp, mv, landed, specific_thrust, airframe = vehicle
    (draws, mean_wind, gust, gust_a, gust_c, shared, shared_a, shared_c,
     own, own_a, own_c, white, velocity_sigma) = noise  # fmt: skip
    gains, pos_integral, vel_integral, accel_filtered, prev_velocity = control
    (phase, goal, ref, coefficients, beta, turned, last, has_stop, hold_radius, segment,
     inspection_speed) = mission  # fmt: skip
    obstacles, blocked, cell_size, lat0, lon0, alt0 = world
    power_rows, volts, ohms, efficiency, energy_j, initial_wh = energy
    incursion, fix_incursion, separation = counters
    sample_step, sample_position, sample_velocity, sample_attitude, sample_energy = samples
    altitude_tol, waypoint_acc, safety = tunables[0], tunables[1], tunables[2]
    arrival_tol, descent, repulsive_speed, clearance = (
        tunables[3],
        tunables[4],
        tunables[5],
        tunables[6],
    )
    g = STANDARD_GRAVITY_M_S2
    n = phase.size
    d_bar = np.full(n, safety)
    reach = np.full(n, PLANAR_GATE * safety)  # the field's gate (`avoidance.PLANAR_GATE`)
    v_bar = np.full(n, repulsive_speed)
    off = np.empty(n, dtype=np.bool_)
    active = np.empty(n, dtype=np.bool_)
    crowded = np.empty(n, dtype=np.bool_)
    due = np.empty(n, dtype=np.bool_)
    motors_off = np.empty(n, dtype=np.bool_)
    yaw = np.empty(n)
    target, yaw_sp, feed_forward = np.empty((n, 3)), np.empty(n), np.empty((n, 3))
    offset, push, axes = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 2))
    roll, pitch, az = np.empty(n), np.empty(n), np.empty(n)
    v_pos, v_sp = np.empty((n, 3)), np.empty((n, 3))
    wind, airspeed = np.empty((n, 3)), np.empty((n, 3))
    power, step_j = np.empty(n), np.empty(n)
    written = 0
    for s in range(max_steps):
        # The tests of `FlightCore.step` before its transitions: a due one ends the loop.
        for i in range(n):
            off[i] = phase[i] == _DONE
            active[i] = not (landed[i] or off[i])
            yaw[i] = attitude[i, 2]
            crowded[i] = False
        start, near = near_candidates(mp, active, reach)
        if s > 0 or not transitioned:
            if off.all():
                return s, written, STOP_ALL_DONE
            _inside_kernel(mp, d_bar, start, near, crowded)
            _transition_due(
                phase, mp, landed, goal, ref, coefficients, beta, turned, last, has_stop,
                hold_radius, crowded, altitude_tol, waypoint_acc, safety, arrival_tol, due,
            )  # fmt: skip
            if due.any():
                return s, written, STOP_TRANSITION
        _setpoints(
            phase, mp, yaw, goal, ref, coefficients, beta, turned, descent, inspection_speed,
            dt, target, yaw_sp, feed_forward,
        )  # fmt: skip
        offset[:] = feed_forward
        if obstacles.shape[0] > 0 or near.size > 0:
            axes[:] = 0.0
            push[:] = 0.0
            _segment_axes_kernel(mp, segment, clearance, axes)
            _repulsion_kernel(
                mp, obstacles, lat0, lon0, alt0, d_bar, v_bar, active, target, GOAL_PUSH_M_S,
                axes, start, near, push,
            )  # fmt: skip
            _clip_push_kernel(mp, push, blocked, cell_size, clearance)
            for i in range(n):
                for j in range(3):
                    offset[i, j] = feed_forward[i, j] + push[i, j]
        for i in range(n):
            cascade_uav(
                i, mp, mv, yaw, target, offset, dt, gains[i], pos_integral, vel_integral,
                accel_filtered, prev_velocity, roll, pitch, az, v_pos, v_sp,
            )  # fmt: skip
            if off[i]:
                roll[i] = 0.0
                pitch[i] = 0.0
                az[i] = -g  # motors off

        # `MultirotorDynamics.update`: the gusts, the step, then the GPS fix.
        z = draws[s]
        for i in range(n):
            for j in range(3):
                gust[i, j] = gust_a[i, j] * gust[i, j] + gust_c[i, j] * z[3 * i + j]
                wind[i, j] = mean_wind[i, j] + gust[i, j]
        _step(
            attitude, position, velocity, roll, pitch, yaw_sp, az, wind, dt, airframe,
            specific_thrust, landed,
        )  # fmt: skip
        base = 3 * n
        for j in range(3):
            shared[0, j] = shared_a[0, j] * shared[0, j] + shared_c[0, j] * z[base + j]
        base += 3
        for i in range(n):
            for j in range(3):
                k = 3 * i + j
                own[i, j] = own_a[i, j] * own[i, j] + own_c[i, j] * z[base + k]
                bias = shared[0, j] + own[i, j]
                mp[i, j] = (position[i, j] + bias) + white[j] * z[base + 3 * n + k]
                mv[i, j] = velocity[i, j] + velocity_sigma * z[base + 6 * n + k]

        # Power and battery, then the step's records.
        for i in range(n):
            motors_off[i] = landed[i] or off[i]
            for j in range(3):
                airspeed[i, j] = velocity[i, j] - wind[i, j]
        _power(airspeed, specific_thrust, motors_off, power_rows, power)
        _drawn_power(power, efficiency, volts, ohms, dt, step_j)
        for i in range(n):
            energy_j[i] = energy_j[i] + step_j[i]
        step_count += 1
        if n > 1:
            separation[0] = min(separation[0], min_separation(position, landed))
        count_blocked(position, blocked, cell_size, incursion)
        count_blocked(mp, blocked, cell_size, fix_incursion)
        if step_count % sample_every == 0:
            sample_step[written] = step_count
            sample_position[written] = position
            sample_velocity[written] = velocity
            sample_attitude[written] = attitude
            sample_energy[written] = energy_j
            written += 1
        for i in range(n):
            if phase[i] != _DONE and initial_wh[i] - energy_j[i] / _J_PER_WH <= 0.0:
                return s + 1, written, STOP_DEPLETED
    return max_steps, written, STOP_BUDGET
