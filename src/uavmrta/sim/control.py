"""The paper's cascaded controller: position loop -> velocity set-point -> attitude command.

Section "Control Law" of the paper: an outer loop turns the position error toward the target
point M into a velocity set-point, saturated at V-bar once the error exceeds D-bar (beyond it the
UAV flies at the fixed maximum speed); an inner loop turns the velocity error into pitch, roll
and vertical acceleration, saturated at Theta-bar, Phi-bar and A_z-bar. Each loop's argument is
"sum over j = 1..3 of k_j epsilon_j": we read the three epsilon_j as the error, its integral and
its derivative, i.e. a PID inside the saturation function f. Yaw faces the site centre C while
inspecting (the paper aligns yaw with the Fourier-descriptor bearing beta; facing C from the
contour point at bearing beta is yaw = beta + pi), see `facing_yaw`.

Frames. The paper writes the position error in a frame turned toward M (its e_px, e_py, e_pz).
With equal x and y gains, a PID is the same vector in any horizontal frame, so the outer loop
works in ENU and saturates the horizontal set-point by its norm (the paper's per-axis f would let
the speed reach sqrt(2) V-bar on a diagonal). The inner loop's outputs are body angles, so its
error is turned into the heading frame (forward, left) before the per-axis saturation, as in the
paper: pitch answers the forward error, roll the lateral one.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from uavmrta.mission.airframe import DEFAULT_CLIMB_SPEED_M_S
from uavmrta.sim.dynamics import AttitudeCommand

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def saturation(
    x: ArrayLike, out_max: float, in_threshold: float, offset: float = 0.0
) -> FloatArray:
    """Return the paper's f(x, out_max, in_threshold, offset), element-wise.

    Our reading of f: proportional inside the threshold, constant beyond it, shifted by the
    offset, i.e. offset + out_max * x / in_threshold when |x| <= in_threshold and
    offset + sign(x) * out_max otherwise. The paper calls f(sum_j kv_xj eps_xj, Theta-bar,
    V-bar_x, 0) for pitch, so out_max is the output's limit (Theta-bar) reached when the input
    passes in_threshold (V-bar_x), and the offset is what the output is at zero input (g for the
    vertical channel: hover thrust; 0 for ours, whose A_z is net of gravity).
    """
    if in_threshold <= 0.0:
        raise ValueError(f"in_threshold must be > 0, got {in_threshold}")
    return offset + out_max * np.clip(np.asarray(x, dtype=float) / in_threshold, -1.0, 1.0)


def saturation_norm(vectors: ArrayLike, out_max: float, in_threshold: float) -> FloatArray:
    """Return `saturation` applied to the norm of vectors along the last axis, keeping direction.

    Inside the threshold the output is ``vectors * out_max / in_threshold``; beyond it, a vector
    of norm ``out_max`` in the same direction.
    """
    if in_threshold <= 0.0:
        raise ValueError(f"in_threshold must be > 0, got {in_threshold}")
    v = np.asarray(vectors, dtype=float)
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    scale = np.minimum(1.0, in_threshold / np.maximum(norm, 1e-12))
    return v * scale * (out_max / in_threshold)


def facing_yaw(position: ArrayLike, point: ArrayLike) -> FloatArray:
    """Return the yaw, rad counter-clockwise from east, that faces ``point`` from ``position``.

    Both are ENU metres, shape (N, 3) or (N, 2) (or broadcastable); only east and north count.
    """
    p = np.asarray(position, dtype=float)
    c = np.asarray(point, dtype=float)
    return np.asarray(np.arctan2(c[..., 1] - p[..., 1], c[..., 0] - p[..., 0]), dtype=float)


@dataclass(frozen=True)
class PidTerms:
    """The three gains k_1, k_2, k_3 of one axis: on the error, its integral, its derivative.

    Units follow the loop: the sum is in the unit of the saturation's input threshold (m for the
    position loop, m/s for the velocity loop), so kp is dimensionless, ki in 1/s and kd in s.
    """

    kp: float
    ki: float = 0.0
    kd: float = 0.0

    def __post_init__(self) -> None:
        if min(self.kp, self.ki, self.kd) < 0.0:
            raise ValueError(f"PID gains must be >= 0, got {self}")


@dataclass(frozen=True)
class ControllerGains:
    """Gains and limits of the cascaded controller, SI units.

    Defaults fly the `uavmrta.mission.airframe.F450_CLASS` airframe at a 5 m/s cruise with a 25 deg
    tilt limit (they are checked by tests/sim/test_control.py). Effective loop gains: the outer
    loop's is kp * V-bar / D-bar = 1 1/s; the inner loop's is kp * Theta-bar / V-bar_err * g
    = 4.3 1/s, which with the airframe's 0.15 s attitude lag gives a damping ratio ~0.6; the
    vertical loop's is kp * A_z-bar / V-bar_err,z = 4 1/s.

    Attributes:
        position_xy, position_z: PID of the outer loop (kp_x1..3 = kp_y1..3, and kp_z1..3).
        max_speed_xy_m_s: V-bar_x = V-bar_y, the cruise speed reached beyond D-bar, m/s; 5 m/s
            is PX4's MPC_XY_CRUISE default.
        saturation_distance_xy_m: D-bar_x = D-bar_y, m: position error (PID sum) beyond which
            the set-point is the full V-bar.
        max_speed_z_m_s: V-bar_z, m/s; 2 m/s is below PX4's MPC_Z_VEL_MAX_UP default of 3 m/s.
        saturation_distance_z_m: D-bar_z, m.
        velocity_xy, velocity_z: PID of the inner loop (kv_x1..3 = kv_y1..3, and kv_z1..3).
        velocity_error_xy_m_s: the inner loop's input threshold, m/s: the velocity error (PID
            sum) at which the tilt reaches its limit. The paper writes V-bar_x for it too; it
            is kept apart so that the cruise speed can change without retuning the inner loop.
        velocity_error_z_m_s: the same for the vertical channel, m/s.
        max_pitch_rad, max_roll_rad: Theta-bar and Phi-bar, rad; 25 deg stays inside the
            airframe's 30 deg limit.
        max_vertical_accel_m_s2: A_z-bar, m/s^2; 4 m/s^2 is PX4's MPC_ACC_UP_MAX default.
        derivative_filter_s: time constant of the low-pass on the measured acceleration used by
            the inner loop's derivative term, s (GPS velocity is noisy).
        integral_limit_fraction: anti-windup clamp: the integral term alone never exceeds this
            fraction of its loop's input threshold.
    """

    position_xy: PidTerms = field(default_factory=lambda: PidTerms(1.0, 0.02, 0.0))
    position_z: PidTerms = field(default_factory=lambda: PidTerms(1.0, 0.05, 0.0))
    max_speed_xy_m_s: float = 5.0
    saturation_distance_xy_m: float = 5.0
    max_speed_z_m_s: float = DEFAULT_CLIMB_SPEED_M_S
    saturation_distance_z_m: float = 2.0
    velocity_xy: PidTerms = field(default_factory=lambda: PidTerms(1.0, 0.3, 0.02))
    velocity_z: PidTerms = field(default_factory=lambda: PidTerms(1.0, 0.5, 0.0))
    velocity_error_xy_m_s: float = 1.0
    velocity_error_z_m_s: float = 1.0
    max_pitch_rad: float = math.radians(25.0)
    max_roll_rad: float = math.radians(25.0)
    max_vertical_accel_m_s2: float = 4.0
    derivative_filter_s: float = 0.1
    integral_limit_fraction: float = 0.5

    def __post_init__(self) -> None:
        for name in (
            "max_speed_xy_m_s",
            "saturation_distance_xy_m",
            "max_speed_z_m_s",
            "saturation_distance_z_m",
            "velocity_error_xy_m_s",
            "velocity_error_z_m_s",
            "max_pitch_rad",
            "max_roll_rad",
            "max_vertical_accel_m_s2",
            "derivative_filter_s",
            "integral_limit_fraction",
        ):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"ControllerGains.{name} must be > 0, got {getattr(self, name)}")

    def at_cruise_speed(self, speed_m_s: float) -> ControllerGains:
        """Return these gains with V-bar_xy set to a robot's cruise speed (the inner loop,
        tuned on the velocity error, needs no change)."""
        return dataclasses.replace(self, max_speed_xy_m_s=speed_m_s)


@dataclass(frozen=True)
class ControlOutput:
    """What the controller gives for N UAVs after one step.

    Attributes:
        command: the attitude command V_CMD (Phi, Theta, Psi, A_z) for the dynamics.
        position_loop_velocity: the outer loop's velocity set-point V, ENU m/s, (N, 3), before
            the additive term; |horizontal| <= V-bar_xy, |vertical| <= V-bar_z.
        velocity_setpoint: what the inner loop tracked: V plus the additive term (avoidance),
            limited to the same V-bar_xy and V-bar_z, ENU m/s, (N, 3).
    """

    command: AttitudeCommand
    position_loop_velocity: FloatArray
    velocity_setpoint: FloatArray


class CascadedController:
    """The paper's cascaded position/velocity controller for N UAVs, with anti-windup."""

    def __init__(self, n: int, gains: ControllerGains | None = None) -> None:
        """Create the controller for ``n`` UAVs with zeroed integrators."""
        self.n = n
        self.gains = gains if gains is not None else ControllerGains()
        self._pos_integral = np.zeros((n, 3))
        self._vel_integral = np.zeros((n, 3))
        self._accel_filtered = np.zeros((n, 3))
        self._prev_velocity: FloatArray | None = None
        self._packed = (self.gains, _pack(self.gains))

    def reset(self, mask: ArrayLike | None = None) -> None:
        """Zero the integrators (all UAVs, or those where ``mask`` is True), e.g. on a new target.

        Keeping the position integral across a jump of the target would carry the old error's
        history into the new leg.
        """
        m = slice(None) if mask is None else np.asarray(mask, dtype=bool)
        self._pos_integral[m] = 0.0
        self._vel_integral[m] = 0.0

    def packed_gains(self) -> FloatArray:
        """Return the gains as the flat array the compiled loops read (`cascade_uav`)."""
        if self._packed[0] is not self.gains:
            self._packed = (self.gains, _pack(self.gains))
        return self._packed[1]

    def loop_state(
        self, velocity: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Return the arrays the controller keeps from step to step, (N, 3) each: position
        and velocity integrals, filtered acceleration, previous velocity (set to the measured
        ``velocity``, m/s, before the first step), for a compiled loop to update in place."""
        if self._prev_velocity is None:
            self._prev_velocity = np.array(velocity, dtype=float).reshape(self.n, 3)
        return self._pos_integral, self._vel_integral, self._accel_filtered, self._prev_velocity

    def update(
        self,
        position: ArrayLike,
        velocity: ArrayLike,
        yaw_rad: ArrayLike,
        target: ArrayLike,
        dt: float,
        *,
        yaw_setpoint_rad: ArrayLike | None = None,
        velocity_offset: ArrayLike | None = None,
    ) -> ControlOutput:
        """Return the attitude command that drives each UAV toward its target point.

        Args:
            position: measured positions, ENU m, (N, 3).
            velocity: measured velocities, ENU m/s, (N, 3).
            yaw_rad: current yaw, rad counter-clockwise from east, (N,).
            target: target points M (e.g. a contour point from `FourierContour.point_at`),
                ENU m, (N, 3).
            dt: time since the previous call, s.
            yaw_setpoint_rad: commanded yaw Psi, rad, (N,); None holds the current yaw. To face
                the site centre C while inspecting pass ``facing_yaw(position, C)``.
            velocity_offset: additive velocity set-point term, ENU m/s, (N, 3), e.g. the
                avoidance repulsion; None for none.

        Returns:
            The command and the velocity set-points, see `ControlOutput`.
        """
        if dt <= 0.0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        n = self.n
        p = np.asarray(position, dtype=float).reshape(n, 3)
        v = np.asarray(velocity, dtype=float).reshape(n, 3)
        yaw = np.broadcast_to(np.asarray(yaw_rad, dtype=float), (n,))
        yaw_cmd = (
            yaw.copy()
            if yaw_setpoint_rad is None
            else np.broadcast_to(np.asarray(yaw_setpoint_rad, dtype=float), (n,)).copy()
        )
        offset = (
            np.zeros((n, 3))
            if velocity_offset is None
            else np.broadcast_to(np.asarray(velocity_offset, dtype=float), (n, 3))
        )
        if self._prev_velocity is None:
            self._prev_velocity = v.copy()
        if self._packed[0] is not self.gains:
            self._packed = (self.gains, _pack(self.gains))
        roll, pitch, az = np.empty(n), np.empty(n), np.empty(n)
        v_pos, v_sp = np.empty((n, 3)), np.empty((n, 3))
        _cascade(
            p,
            v,
            yaw,
            np.asarray(target, dtype=float).reshape(n, 3),
            offset,
            dt,
            self._packed[1],
            self._pos_integral,
            self._vel_integral,
            self._accel_filtered,
            self._prev_velocity,
            roll,
            pitch,
            az,
            v_pos,
            v_sp,
        )
        return ControlOutput(AttitudeCommand(roll, pitch, yaw_cmd, az), v_pos, v_sp)

    def _update_numpy(
        self,
        position: ArrayLike,
        velocity: ArrayLike,
        yaw_rad: ArrayLike,
        target: ArrayLike,
        dt: float,
        *,
        yaw_setpoint_rad: ArrayLike | None = None,
        velocity_offset: ArrayLike | None = None,
    ) -> ControlOutput:
        """Return `update`'s output computed with numpy: the readable reference of `_cascade`."""
        k = self.gains
        p = np.asarray(position, dtype=float)
        v = np.asarray(velocity, dtype=float)
        yaw = np.broadcast_to(np.asarray(yaw_rad, dtype=float), (self.n,))

        # Outer loop: V = f(sum_j kp_j eps_pj, V-bar, D-bar, 0); the derivative of the error
        # toward a fixed target is -velocity (no kick when the target jumps).
        e_p = np.asarray(target, dtype=float) - p
        u_p = self._pid_sum(e_p, self._pos_integral, -v, k.position_xy, k.position_z)
        v_pos = np.empty((self.n, 3))
        v_pos[:, :2] = saturation_norm(u_p[:, :2], k.max_speed_xy_m_s, k.saturation_distance_xy_m)
        v_pos[:, 2] = saturation(u_p[:, 2], k.max_speed_z_m_s, k.saturation_distance_z_m)
        self._integrate(
            self._pos_integral,
            e_p,
            u_p,
            dt,
            k.position_xy,
            k.position_z,
            k.saturation_distance_xy_m,
            k.saturation_distance_z_m,
            horizontal_norm=True,
        )

        v_sp = v_pos if velocity_offset is None else v_pos + np.asarray(velocity_offset, float)
        v_sp = v_sp.copy()
        v_sp[:, :2] = saturation_norm(v_sp[:, :2], k.max_speed_xy_m_s, k.max_speed_xy_m_s)
        v_sp[:, 2] = np.clip(v_sp[:, 2], -k.max_speed_z_m_s, k.max_speed_z_m_s)

        # Inner loop: angles = f(sum_j kv_j eps_vj, Theta-bar | Phi-bar, V-bar_err, 0), on the
        # error turned into the heading frame; derivative on the filtered measured acceleration.
        if self._prev_velocity is None:
            self._prev_velocity = v.copy()
        a_raw = (v - self._prev_velocity) / dt
        self._prev_velocity = v.copy()
        self._accel_filtered += (1.0 - math.exp(-dt / k.derivative_filter_s)) * (
            a_raw - self._accel_filtered
        )
        e_v = v_sp - v
        u_v = self._pid_sum(
            e_v, self._vel_integral, -self._accel_filtered, k.velocity_xy, k.velocity_z
        )
        cy, sy = np.cos(yaw), np.sin(yaw)
        u_fwd = cy * u_v[:, 0] + sy * u_v[:, 1]
        u_left = -sy * u_v[:, 0] + cy * u_v[:, 1]
        pitch = saturation(u_fwd, k.max_pitch_rad, k.velocity_error_xy_m_s)
        # A positive roll accelerates to the right, so a leftward error needs a negative roll.
        roll = -saturation(u_left, k.max_roll_rad, k.velocity_error_xy_m_s)
        az = saturation(u_v[:, 2], k.max_vertical_accel_m_s2, k.velocity_error_z_m_s)
        u_heading = np.stack([u_fwd, u_left, u_v[:, 2]], axis=1)
        self._integrate(
            self._vel_integral,
            e_v,
            u_heading,
            dt,
            k.velocity_xy,
            k.velocity_z,
            k.velocity_error_xy_m_s,
            k.velocity_error_z_m_s,
            horizontal_norm=False,
        )

        yaw_cmd = (
            yaw.copy()
            if yaw_setpoint_rad is None
            else np.broadcast_to(np.asarray(yaw_setpoint_rad, dtype=float), (self.n,)).copy()
        )
        command = AttitudeCommand(roll, pitch, yaw_cmd, az)
        return ControlOutput(command, v_pos, v_sp)

    @staticmethod
    def _pid_sum(
        error: FloatArray,
        integral: FloatArray,
        error_rate: FloatArray,
        xy: PidTerms,
        z: PidTerms,
    ) -> FloatArray:
        gains = np.array([[xy.kp, xy.ki, xy.kd], [xy.kp, xy.ki, xy.kd], [z.kp, z.ki, z.kd]])
        return np.asarray(
            gains[:, 0] * error + gains[:, 1] * integral + gains[:, 2] * error_rate, dtype=float
        )

    def _integrate(
        self,
        integral: FloatArray,
        error: FloatArray,
        u: FloatArray,
        dt: float,
        xy: PidTerms,
        z: PidTerms,
        threshold_xy: float,
        threshold_z: float,
        *,
        horizontal_norm: bool,
    ) -> None:
        # Conditional integration: a saturated channel stops integrating (its output cannot grow
        # anyway), and the integral term is clamped to a fraction of the threshold, so that
        # leaving saturation does not overshoot by the integral's stored history.
        if horizontal_norm:
            sat_xy = np.linalg.norm(u[:, :2], axis=1) >= threshold_xy
        else:
            sat_xy = np.max(np.abs(u[:, :2]), axis=1) >= threshold_xy
        sat_z = np.abs(u[:, 2]) >= threshold_z
        integral[~sat_xy, :2] += error[~sat_xy, :2] * dt
        integral[~sat_z, 2] += error[~sat_z, 2] * dt
        frac = self.gains.integral_limit_fraction
        if xy.ki > 0.0:
            np.clip(
                integral[:, :2],
                -frac * threshold_xy / xy.ki,
                frac * threshold_xy / xy.ki,
                out=integral[:, :2],
            )
        if z.ki > 0.0:
            np.clip(
                integral[:, 2],
                -frac * threshold_z / z.ki,
                frac * threshold_z / z.ki,
                out=integral[:, 2],
            )


def _pack(k: ControllerGains) -> FloatArray:
    """Return the gains as the flat array `_cascade` reads (the order of its unpacking)."""
    return np.array(
        [
            k.position_xy.kp, k.position_xy.ki, k.position_xy.kd,
            k.position_z.kp, k.position_z.ki, k.position_z.kd,
            k.velocity_xy.kp, k.velocity_xy.ki, k.velocity_xy.kd,
            k.velocity_z.kp, k.velocity_z.ki, k.velocity_z.kd,
            k.max_speed_xy_m_s, k.saturation_distance_xy_m,
            k.max_speed_z_m_s, k.saturation_distance_z_m,
            k.velocity_error_xy_m_s, k.velocity_error_z_m_s,
            k.max_pitch_rad, k.max_roll_rad, k.max_vertical_accel_m_s2,
            k.derivative_filter_s, k.integral_limit_fraction,
        ],
        dtype=float,
    )  # fmt: skip


@njit(cache=True)
def _clip1(x: float) -> float:  # pragma: no cover - compiled
    return min(max(x, -1.0), 1.0)


@njit(cache=True)
def _clamp_integral(
    integral: FloatArray, i: int, ki_xy: float, ki_z: float, thr_xy: float, thr_z: float, f: float
) -> None:  # pragma: no cover - compiled
    if ki_xy > 0.0:
        lim = f * thr_xy / ki_xy
        integral[i, 0] = min(max(integral[i, 0], -lim), lim)
        integral[i, 1] = min(max(integral[i, 1], -lim), lim)
    if ki_z > 0.0:
        lim = f * thr_z / ki_z
        integral[i, 2] = min(max(integral[i, 2], -lim), lim)


@njit(cache=True)
def _cascade(
    p: FloatArray,
    v: FloatArray,
    yaw: FloatArray,
    target: FloatArray,
    offset: FloatArray,
    dt: float,
    k: FloatArray,
    pos_integral: FloatArray,
    vel_integral: FloatArray,
    accel_filtered: FloatArray,
    prev_velocity: FloatArray,
    roll: FloatArray,
    pitch: FloatArray,
    az: FloatArray,
    v_pos: FloatArray,
    v_sp: FloatArray,
) -> None:  # pragma: no cover - compiled
    # `CascadedController.update` for each UAV; the integrators and filters are updated in
    # place. Its docstring and `_integrate`'s comments say why each step is there.
    for i in range(p.shape[0]):
        cascade_uav(
            i, p, v, yaw, target, offset, dt, k, pos_integral, vel_integral, accel_filtered,
            prev_velocity, roll, pitch, az, v_pos, v_sp,
        )  # fmt: skip


@njit(cache=True)
def cascade_uav(
    i: int,
    p: FloatArray,
    v: FloatArray,
    yaw: FloatArray,
    target: FloatArray,
    offset: FloatArray,
    dt: float,
    k: FloatArray,
    pos_integral: FloatArray,
    vel_integral: FloatArray,
    accel_filtered: FloatArray,
    prev_velocity: FloatArray,
    roll: FloatArray,
    pitch: FloatArray,
    az: FloatArray,
    v_pos: FloatArray,
    v_sp: FloatArray,
) -> None:  # pragma: no cover - compiled
    """`_cascade` for UAV i (row i of every array) with the packed gains ``k`` (`_pack`):
    the compiled flight loop (`sim.flight_loop`) runs it with each UAV's own gains."""
    pkp_xy, pki_xy, pkd_xy, pkp_z, pki_z, pkd_z = k[0], k[1], k[2], k[3], k[4], k[5]
    vkp_xy, vki_xy, vkd_xy, vkp_z, vki_z, vkd_z = k[6], k[7], k[8], k[9], k[10], k[11]
    vmax_xy, dsat_xy, vmax_z, dsat_z = k[12], k[13], k[14], k[15]
    verr_xy, verr_z, max_pitch, max_roll, max_az = k[16], k[17], k[18], k[19], k[20]
    filt = 1.0 - math.exp(-dt / k[21])
    frac = k[22]
    # Outer loop: V = f(sum_j kp_j eps_pj, V-bar, D-bar, 0), derivative = -velocity.
    e0, e1, e2 = target[i, 0] - p[i, 0], target[i, 1] - p[i, 1], target[i, 2] - p[i, 2]
    u0 = pkp_xy * e0 + pki_xy * pos_integral[i, 0] + pkd_xy * -v[i, 0]
    u1 = pkp_xy * e1 + pki_xy * pos_integral[i, 1] + pkd_xy * -v[i, 1]
    u2 = pkp_z * e2 + pki_z * pos_integral[i, 2] + pkd_z * -v[i, 2]
    norm = math.sqrt(u0 * u0 + u1 * u1)
    scale = min(1.0, dsat_xy / max(norm, 1e-12)) * (vmax_xy / dsat_xy)
    v_pos[i, 0], v_pos[i, 1] = u0 * scale, u1 * scale
    v_pos[i, 2] = vmax_z * _clip1(u2 / dsat_z)
    if norm < dsat_xy:
        pos_integral[i, 0] += e0 * dt
        pos_integral[i, 1] += e1 * dt
    if abs(u2) < dsat_z:
        pos_integral[i, 2] += e2 * dt
    _clamp_integral(pos_integral, i, pki_xy, pki_z, dsat_xy, dsat_z, frac)

    s0, s1 = v_pos[i, 0] + offset[i, 0], v_pos[i, 1] + offset[i, 1]
    s2 = v_pos[i, 2] + offset[i, 2]
    norm = math.sqrt(s0 * s0 + s1 * s1)
    scale = min(1.0, vmax_xy / max(norm, 1e-12))
    v_sp[i, 0], v_sp[i, 1] = s0 * scale, s1 * scale
    v_sp[i, 2] = min(max(s2, -vmax_z), vmax_z)

    # Inner loop on the error in the heading frame; derivative on the filtered acceleration.
    for j in range(3):
        a_raw = (v[i, j] - prev_velocity[i, j]) / dt
        prev_velocity[i, j] = v[i, j]
        accel_filtered[i, j] += filt * (a_raw - accel_filtered[i, j])
    e0, e1, e2 = v_sp[i, 0] - v[i, 0], v_sp[i, 1] - v[i, 1], v_sp[i, 2] - v[i, 2]
    u0 = vkp_xy * e0 + vki_xy * vel_integral[i, 0] + vkd_xy * -accel_filtered[i, 0]
    u1 = vkp_xy * e1 + vki_xy * vel_integral[i, 1] + vkd_xy * -accel_filtered[i, 1]
    u2 = vkp_z * e2 + vki_z * vel_integral[i, 2] + vkd_z * -accel_filtered[i, 2]
    cy, sy = math.cos(yaw[i]), math.sin(yaw[i])
    u_fwd = cy * u0 + sy * u1
    u_left = -sy * u0 + cy * u1
    pitch[i] = max_pitch * _clip1(u_fwd / verr_xy)
    roll[i] = -(max_roll * _clip1(u_left / verr_xy))
    az[i] = max_az * _clip1(u2 / verr_z)
    if max(abs(u_fwd), abs(u_left)) < verr_xy:
        vel_integral[i, 0] += e0 * dt
        vel_integral[i, 1] += e1 * dt
    if abs(u2) < verr_z:
        vel_integral[i, 2] += e2 * dt
    _clamp_integral(vel_integral, i, vki_xy, vki_z, verr_xy, verr_z, frac)
