"""Multirotor dynamics: determinism, ground contact, attitude-to-acceleration signs, wind, GPS."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from uavmrta.mission.airframe import F450_CLASS, STANDARD_GRAVITY_M_S2
from uavmrta.mission.geo import wrap_angle
from uavmrta.sim.dynamics import (
    AttitudeCommand,
    GpsNoiseParams,
    GustParams,
    MultirotorDynamics,
)

DT = 0.02


def _command(n: int, roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0, az: float = 0.0):
    full = np.full
    return AttitudeCommand(full(n, roll), full(n, pitch), full(n, yaw), full(n, az))


def _fly(seed: int, steps: int = 500) -> np.ndarray:
    rng = np.random.default_rng(seed)
    dyn = MultirotorDynamics(
        np.array([[0.0, 0.0, 10.0], [5.0, 0.0, 12.0]]),
        rng,
        wind=GustParams.dryden_low_altitude(6.0, 10.0),
    )
    out = []
    for k in range(steps):
        s = dyn.update(_command(2, roll=0.1 * math.sin(0.01 * k), pitch=0.2, az=0.1), DT)
        out.append(np.concatenate([s.position.ravel(), s.measured_position.ravel()]))
    return np.array(out)


def test_same_seed_gives_the_same_trajectory() -> None:
    a, b = _fly(42), _fly(42)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, _fly(43))


def test_never_below_ground_and_lands_at_rest() -> None:
    rng = np.random.default_rng(0)
    dyn = MultirotorDynamics(
        [[0.0, 0.0, 5.0], [0.0, 10.0, 0.0]], rng, wind=GustParams.dryden_low_altitude(8.0, 5.0)
    )
    for _ in range(600):
        s = dyn.update(_command(2, pitch=0.3, az=-STANDARD_GRAVITY_M_S2), DT)  # free fall
        assert np.all(s.position[:, 2] >= 0.0)
    assert np.all(s.landed)
    assert np.all(s.velocity == 0.0)  # no sliding in the wind once down


def test_pitch_accelerates_forward_and_roll_to_the_right() -> None:
    rng = np.random.default_rng(0)
    yaw = math.radians(90.0)  # facing north
    dyn = MultirotorDynamics(
        [[0.0, 0.0, 20.0]], rng, initial_yaw_rad=yaw, gps=GpsNoiseParams.perfect()
    )
    for _ in range(50):
        s = dyn.update(_command(1, pitch=0.2, yaw=yaw), DT)
    assert s.velocity[0, 1] > 1.0 and abs(s.velocity[0, 0]) < 1e-6  # forward = north
    assert s.position[0, 2] == pytest.approx(20.0, abs=1e-6)  # A_z = 0 holds altitude
    dyn = MultirotorDynamics(
        [[0.0, 0.0, 20.0]], rng, initial_yaw_rad=yaw, gps=GpsNoiseParams.perfect()
    )
    for _ in range(50):
        s = dyn.update(_command(1, roll=0.2, yaw=yaw), DT)
    assert s.velocity[0, 0] > 1.0  # right of north = east


def test_attitude_follows_command_with_first_order_lag() -> None:
    rng = np.random.default_rng(0)
    dyn = MultirotorDynamics([[0.0, 0.0, 20.0]], rng, gps=GpsNoiseParams.perfect())
    tau = F450_CLASS.attitude_time_constant_s
    steps = round(tau / DT)
    for _ in range(steps):
        s = dyn.update(_command(1, pitch=0.2), DT)
    assert s.attitude[0, 1] == pytest.approx(0.2 * (1 - math.exp(-steps * DT / tau)), rel=1e-9)
    for _ in range(200):
        s = dyn.update(_command(1, pitch=2.0), DT)  # beyond the airframe limit
    assert s.attitude[0, 1] == pytest.approx(F450_CLASS.max_tilt_rad, rel=1e-6)


def test_drag_bounds_the_speed_at_constant_tilt() -> None:
    rng = np.random.default_rng(0)
    dyn = MultirotorDynamics([[0.0, 0.0, 20.0]], rng, gps=GpsNoiseParams.perfect())
    for _ in range(3000):
        s = dyn.update(_command(1, pitch=math.radians(25.0)), DT)
    v1 = np.linalg.norm(s.velocity[0])
    for _ in range(100):
        s = dyn.update(_command(1, pitch=math.radians(25.0)), DT)
    assert 5.0 < v1 < 25.0
    assert np.linalg.norm(s.velocity[0]) == pytest.approx(v1, rel=1e-3)  # terminal speed


def test_steady_wind_carries_a_hovering_uav() -> None:
    rng = np.random.default_rng(0)
    wind = GustParams(mean_wind_enu_m_s=(3.0, 0.0, 0.0))
    dyn = MultirotorDynamics([[0.0, 0.0, 20.0]], rng, wind=wind, gps=GpsNoiseParams.perfect())
    for _ in range(3000):
        s = dyn.update(_command(1), DT)
    assert s.velocity[0, 0] == pytest.approx(3.0, rel=1e-3)
    assert np.array_equal(s.wind[0], [3.0, 0.0, 0.0])


def test_gps_noise_is_on_the_measurement_only() -> None:
    rng = np.random.default_rng(3)
    dyn = MultirotorDynamics(np.tile([0.0, 0.0, 20.0], (200, 1)), rng)
    for _ in range(10):
        s = dyn.update(_command(200), DT)
    assert np.allclose(s.position[:, 2], 20.0)  # the true state does not see the noise
    err = s.measured_position - s.position
    # Across UAVs only the unshared part of the bias and the white noise vary.
    params = GpsNoiseParams()
    own = np.asarray(params.bias_sigma_m) * np.sqrt(1.0 - params.shared_bias_fraction)
    assert np.std(err, axis=0) == pytest.approx(np.hypot(own, params.white_sigma_m), rel=0.25)


def test_gust_keeps_its_stationary_sigma() -> None:
    rng = np.random.default_rng(5)
    params = GustParams(sigma_m_s=(1.0, 1.0, 0.5), time_constant_s=(2.0, 2.0, 1.0))
    dyn = MultirotorDynamics(
        np.tile([0.0, 0.0, 20.0], (500, 1)), rng, wind=params, gps=GpsNoiseParams.perfect()
    )
    for _ in range(100):
        s = dyn.update(_command(500), DT)
    assert np.std(s.wind, axis=0) == pytest.approx([1.0, 1.0, 0.5], rel=0.15)


def _reference_step(dyn: MultirotorDynamics, cmd: AttitudeCommand, dt: float) -> None:
    # The numpy form of the compiled step (calm air), on dyn's arrays in place, each UAV with
    # its own airframe's constants.
    def each(name: str) -> np.ndarray:
        return np.array([getattr(af, name) for af in dyn.airframes])

    g, tilt = STANDARD_GRAVITY_M_S2, each("max_tilt_rad")
    alpha = 1.0 - np.exp(-dt / each("attitude_time_constant_s"))
    att = dyn.attitude
    att[:, 0] += alpha * (np.clip(cmd.roll_rad, -tilt, tilt) - att[:, 0])
    att[:, 1] += alpha * (np.clip(cmd.pitch_rad, -tilt, tilt) - att[:, 1])
    rate = each("max_yaw_rate_rad_s") * dt
    att[:, 2] = wrap_angle(
        att[:, 2] + np.clip(alpha * wrap_angle(cmd.yaw_rad - att[:, 2]), -rate, rate)
    )
    cr, sr, cp, sp = np.cos(att[:, 0]), np.sin(att[:, 0]), np.cos(att[:, 1]), np.sin(att[:, 1])
    az_max = each("max_vertical_accel_m_s2")
    az = np.clip(cmd.vertical_accel_m_s2, -g, az_max)
    thrust = np.minimum((g + az) / (cr * cp), g + az_max)
    cy, sy = np.cos(att[:, 2]), np.sin(att[:, 2])
    direction = np.stack([cy * cr * sp + sy * sr, sy * cr * sp - cy * sr, cr * cp], axis=1)
    speed = np.linalg.norm(dyn.velocity, axis=1, keepdims=True)
    per_m = each("quadratic_drag_kg_m") / each("mass_kg")
    drag = -(each("rotor_drag_per_s")[:, None] + per_m[:, None] * speed) * dyn.velocity
    accel = thrust[:, None] * direction + drag
    accel[:, 2] -= g
    on_ground = (dyn.position[:, 2] <= 0.0) & (accel[:, 2] <= 0.0)
    accel[on_ground] = 0.0
    dyn.velocity[on_ground] = 0.0
    dyn.velocity += accel * dt
    dyn.position += dyn.velocity * dt
    below = dyn.position[:, 2] < 0.0
    dyn.position[below, 2] = 0.0
    dyn.velocity[below] = 0.0
    dyn.specific_thrust = np.where((dyn.position[:, 2] <= 0.0) & on_ground, 0.0, thrust)


def test_compiled_step_matches_the_numpy_reference() -> None:
    rng = np.random.default_rng(8)
    start = np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 10.0], [0.0, 5.0, 0.5], [9.0, 9.0, 3.0]])
    # Four airframes: each UAV's own constants reach the compiled step.
    airframes = [
        F450_CLASS,
        replace(F450_CLASS, mass_kg=2.5, frontal_area_drag_m2=0.03),
        replace(F450_CLASS, max_tilt_rad=math.radians(20), attitude_time_constant_s=0.3),
        replace(F450_CLASS, rotor_drag_per_s=0.5, max_vertical_accel_m_s2=4.0),
    ]
    fast, ref = (
        MultirotorDynamics(start, np.random.default_rng(0), airframes, gps=GpsNoiseParams.perfect())
        for _ in range(2)
    )
    for _ in range(500):
        cmd = AttitudeCommand(
            *rng.uniform(-0.7, 0.7, (2, 4)), rng.uniform(-4.0, 4.0, 4), rng.uniform(-12, 6, 4)
        )
        fast.update(cmd, 0.02)
        _reference_step(ref, cmd, 0.02)
        for a, b in (
            (fast.position, ref.position),
            (fast.velocity, ref.velocity),
            (fast.attitude, ref.attitude),
            (fast.specific_thrust, ref.specific_thrust),
        ):
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)
    assert fast.time_s == 500 * 0.02  # a step count, not a running sum
