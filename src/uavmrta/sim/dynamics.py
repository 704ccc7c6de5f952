"""Multirotor point-mass dynamics driven by the paper's command vector (Phi, Theta, Psi, A_z).

The paper's UAVs are flown through an autopilot that accepts roll, pitch, yaw and a vertical
acceleration (section "Control Law"); its inner attitude loops are not the paper's subject. So
the model here is the autopilot plus airframe seen from that interface: each angle follows its
command as a first-order lag, the thrust is whatever gives the commanded vertical acceleration
(capped by the motors), its tilt gives the horizontal acceleration, and linear (rotor) plus
quadratic (parasite) drag (`Airframe.drag_n`, the drag the power model charges for) act against
the airspeed in a steady wind with first-order Dryden (Gauss-Markov) gusts.
A GPS-like sensor adds a slowly varying bias and white noise to the measured position; the
controller and the avoidance field see only the measurement, never the true state.

Frames and units: ENU metres (x east, y north, z up above the ground), velocities m/s, angles
rad. Yaw psi is counter-clockwise from east. Body axes are forward-left-up and the rotation is
R = Rz(psi) Ry(theta) Rx(phi): a positive pitch tilts the thrust forward (nose down, the UAV
accelerates forward), a positive roll tilts it to the right (the UAV accelerates to its right).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from uavmrta.mission.airframe import F450_CLASS, STANDARD_GRAVITY_M_S2, Airframe
from uavmrta.mission.geo import wrap_angle
from uavmrta.mission.model import Mission

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_FEET_PER_METRE = 1.0 / 0.3048


@dataclass(frozen=True)
class AttitudeCommand:
    """The paper's command vector V_CMD for N UAVs, each field of shape (N,).

    Attributes:
        roll_rad: commanded roll Phi, rad (positive: accelerate to the right).
        pitch_rad: commanded pitch Theta, rad (positive: accelerate forward).
        yaw_rad: commanded yaw Psi, rad, counter-clockwise from east.
        vertical_accel_m_s2: commanded vertical acceleration A_z, m/s^2, up positive and net of
            gravity (0 holds altitude). The paper's saturation adds the offset g to A_z, i.e.
            its A_z is the total specific thrust; ours is that minus g.
    """

    roll_rad: FloatArray
    pitch_rad: FloatArray
    yaw_rad: FloatArray
    vertical_accel_m_s2: FloatArray

    @classmethod
    def hover(cls, yaw_rad: ArrayLike) -> AttitudeCommand:
        """Return the command that holds attitude level and altitude, at the given yaw."""
        yaw = np.array(yaw_rad, dtype=float, ndmin=1)
        zero = np.zeros_like(yaw)
        return cls(zero, zero.copy(), yaw, zero.copy())


#: Turbulence levels of ``--turbulence``: ``wind`` takes its intensity from the mean wind
#: itself, ``none`` flies the mean wind alone, and the others are MIL-HDBK-1797's low-altitude
#: probabilities of exceedance set by the wind at 20 ft (W20): light 15 kt, moderate 30 kt,
#: severe 45 kt.
TurbulenceLevel = Literal["wind", "none", "light", "moderate", "severe"]
TURBULENCE_LEVELS: tuple[TurbulenceLevel, ...] = ("wind", "none", "light", "moderate", "severe")
_KNOT_M_S = 1852.0 / 3600.0
_LEVEL_W20_M_S = {
    "light": 15.0 * _KNOT_M_S,
    "moderate": 30.0 * _KNOT_M_S,
    "severe": 45.0 * _KNOT_M_S,
}


@dataclass(frozen=True)
class GustParams:
    """Steady wind plus first-order Gauss-Markov gusts, per ENU axis.

    Each gust component is a first-order Gauss-Markov process of standard deviation
    ``sigma_m_s`` and correlation time ``time_constant_s``: the Dryden spectrum of
    MIL-F-8785C / MIL-HDBK-1797 reduced to first order with the same variance and the same
    integral time scale (so the same low-frequency power, what pushes a UAV off its track and
    costs energy), which is what a point-mass model can use (`dryden_low_altitude`). Every UAV
    gets its own independent gust (the UAVs of a mission fly tens of metres apart, comparable
    to the gust length scales).

    Attributes:
        mean_wind_enu_m_s: the steady wind vector the air moves with, m/s (ENU).
        sigma_m_s: gust standard deviation per axis, m/s.
        time_constant_s: gust correlation time per axis, s.
    """

    mean_wind_enu_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sigma_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    time_constant_s: tuple[float, float, float] = (10.0, 10.0, 4.0)

    def __post_init__(self) -> None:
        if min(self.sigma_m_s) < 0.0:
            raise ValueError(f"GustParams.sigma_m_s must be >= 0, got {self.sigma_m_s}")
        if min(self.time_constant_s) <= 0.0:
            raise ValueError(f"GustParams.time_constant_s must be > 0, got {self.time_constant_s}")

    @classmethod
    def steady(
        cls,
        speed_m_s: float,
        from_deg: float,
        *,
        altitude_m: float = 10.0,
        cruise_speed_m_s: float = 5.0,
        turbulence: TurbulenceLevel = "wind",
    ) -> GustParams:
        """Return a mean wind of ``speed_m_s`` blowing from bearing ``from_deg`` (0: from the
        north, 90: from the east) with the Dryden low-altitude turbulence at ``altitude_m``:
        what ``simulate --wind SPEED DIR`` flies (`for_mission` picks the altitude and speed).

        ``turbulence`` sets the intensity (`TURBULENCE_LEVELS`): by default the standard's
        sigma_w = 0.1 W20 with the mean wind taken as W20 (at 10-30 m the wind at 20 ft is
        10-25 % weaker than at the flight level, so this errs on the gusty side). The gusts'
        time scales are L / V at the airspeed V = sqrt(speed^2 + cruise^2), the RMS airspeed
        of a UAV holding its cruise ground speed over all headings in that wind.
        """
        if turbulence not in TURBULENCE_LEVELS:
            raise ValueError(f"turbulence must be one of {TURBULENCE_LEVELS}, got {turbulence!r}")
        intensity = {"wind": speed_m_s, "none": 0.0}.get(turbulence)
        w20 = _LEVEL_W20_M_S[turbulence] if intensity is None else intensity
        gusts = cls.dryden_low_altitude(w20, altitude_m, math.hypot(speed_m_s, cruise_speed_m_s))
        bearing = math.radians(from_deg)
        return cls(
            mean_wind_enu_m_s=(-speed_m_s * math.sin(bearing), -speed_m_s * math.cos(bearing), 0.0),
            sigma_m_s=gusts.sigma_m_s,
            time_constant_s=gusts.time_constant_s,
        )

    @classmethod
    def for_mission(
        cls,
        mission: Mission,
        speed_m_s: float,
        from_deg: float,
        turbulence: TurbulenceLevel = "wind",
    ) -> GustParams:
        """Return `steady` at a mission's lowest flight altitude (the most turbulent: shortest
        length scales, strongest horizontal gusts) and its robots' mean cruise speed."""
        altitudes = [
            r.altitude if r.altitude is not None else mission.georef.flight_altitude
            for r in mission.robots
        ]
        cruise = sum(r.speed for r in mission.robots) / max(len(mission.robots), 1)
        return cls.steady(
            speed_m_s,
            from_deg,
            altitude_m=min(altitudes, default=mission.georef.flight_altitude),
            cruise_speed_m_s=cruise,
            turbulence=turbulence,
        )

    @classmethod
    def dryden_low_altitude(
        cls,
        wind_speed_6m_m_s: float,
        altitude_m: float,
        airspeed_m_s: float = 5.0,
        wind_towards_rad: float = 0.0,
    ) -> GustParams:
        """Return the MIL-F-8785C low-altitude (< 1000 ft) Dryden intensities and time scales.

        ``wind_speed_6m_m_s`` is the mean wind W20 at 20 ft (6.1 m), m/s, also the mean wind
        returned; ``wind_towards_rad`` the direction it blows towards, counter-clockwise from
        east. The standard's formulas, with h in feet: sigma_w = 0.1 W20, sigma_u = sigma_v =
        sigma_w / (0.177 + 0.000823 h)^0.4, L_u = L_v = h / (0.177 + 0.000823 h)^1.2, L_w = h.

        Time constants: the longitudinal spectrum, sigma_u^2 (2 L_u / pi) / (1 + (L_u Omega)^2),
        is exactly a first-order Gauss-Markov process of time constant L_u / V. The vertical one,
        sigma_w^2 (L_w / pi) (1 + 3 (L_w Omega)^2) / (1 + (L_w Omega)^2)^2, has the
        autocorrelation sigma_w^2 (1 - x / (2 L_w)) exp(-x / L_w) and so the integral scale
        L_w / 2: its first-order process has the time constant L_w / (2 V). Both horizontal ENU
        axes take the longitudinal L_u / V: the heading changes from leg to leg and the
        along-track gust is the one that changes ground speed and energy. The standard assumes
        forward flight, so ``airspeed_m_s`` is floored at 1 m/s for hover.
        """
        if wind_speed_6m_m_s < 0.0:
            raise ValueError(f"wind speed must be >= 0 m/s, got {wind_speed_6m_m_s}")
        h_ft = max(altitude_m, 3.0) * _FEET_PER_METRE  # the formulas diverge at the ground
        base = 0.177 + 0.000823 * h_ft
        sigma_w = 0.1 * wind_speed_6m_m_s
        sigma_u = sigma_w / base**0.4
        l_u_m = h_ft / base**1.2 / _FEET_PER_METRE
        l_w_m = h_ft / _FEET_PER_METRE
        v = max(airspeed_m_s, 1.0)
        mean = (
            wind_speed_6m_m_s * math.cos(wind_towards_rad),
            wind_speed_6m_m_s * math.sin(wind_towards_rad),
            0.0,
        )
        return cls(mean, (sigma_u, sigma_u, sigma_w), (l_u_m / v, l_u_m / v, l_w_m / (2.0 * v)))


@dataclass(frozen=True)
class GpsNoiseParams:
    """GPS-like position and velocity noise: a Gauss-Markov bias plus white noise.

    Defaults follow a u-blox NEO-M8 receiver (data sheet UBX-15031086: horizontal accuracy
    2.5 m CEP, velocity accuracy 0.05 m/s). 2.5 m CEP is sigma = 2.5 / 1.1774 = 2.1 m per
    horizontal axis for a circular Gaussian; most of it is slowly varying (atmospheric and
    ephemeris errors), so it goes into the bias, with a correlation time of a minute, and a
    small white part. Vertical error is taken as 1.5 x horizontal (VDOP ~ 1.5 HDOP).

    Receivers a few tens of metres apart see mostly the same satellite, ionosphere and
    troposphere errors (the common-mode errors that differential GPS removes, Misra & Enge,
    "Global Positioning System", 2nd ed. 2006, ch. 5), so part of the bias is shared by all
    UAVs of a simulation. That part moves the fleet together and leaves the inter-UAV distances
    of the avoidance field alone; independent biases would overstate how far apart two fixes
    err. The 0.7 shared share of the bias variance is a modelling choice, not a measurement.

    Attributes:
        bias_sigma_m: stationary standard deviation of the bias per ENU axis, m.
        bias_time_constant_s: correlation time of the bias, s.
        white_sigma_m: standard deviation of the per-fix white noise per ENU axis, m.
        velocity_sigma_m_s: standard deviation of the white velocity noise per axis, m/s.
        shared_bias_fraction: share of the bias variance common to all UAVs, in [0, 1].
    """

    bias_sigma_m: tuple[float, float, float] = (2.0, 2.0, 3.0)
    bias_time_constant_s: float = 60.0
    white_sigma_m: tuple[float, float, float] = (0.3, 0.3, 0.45)
    velocity_sigma_m_s: float = 0.05
    shared_bias_fraction: float = 0.7

    def __post_init__(self) -> None:
        if min(*self.bias_sigma_m, *self.white_sigma_m, self.velocity_sigma_m_s) < 0.0:
            raise ValueError("GpsNoiseParams standard deviations must be >= 0")
        if self.bias_time_constant_s <= 0.0:
            raise ValueError("GpsNoiseParams.bias_time_constant_s must be > 0")
        if not 0.0 <= self.shared_bias_fraction <= 1.0:
            raise ValueError("GpsNoiseParams.shared_bias_fraction must be in [0, 1]")

    @classmethod
    def perfect(cls) -> GpsNoiseParams:
        """Return noise-free measurements (for tests and for isolating the controller)."""
        return cls((0.0, 0.0, 0.0), 60.0, (0.0, 0.0, 0.0), 0.0)


class NormalDraws:
    """Standard normal draws of one generator, in its order, with a block drawn ahead.

    Every random draw of the dynamics (gusts, GPS bias and noise) is a standard normal of one
    generator. The compiled flight loop (`sim.flight_loop`) takes a block of them for many
    steps at once and gives back those it did not use; the next draws, by the loop or by a
    step in Python, start with those. So a flight takes the same numbers in the same order
    whichever way its steps run, and stays the same for a seed.
    """

    def __init__(self, rng: np.random.Generator) -> None:
        """Draw from ``rng``."""
        self.rng = rng
        self._ahead: FloatArray = np.zeros(0)

    def standard_normal(self, shape: int | tuple[int, ...]) -> FloatArray:
        """Return the next standard normal draws, in an array of ``shape``."""
        if not self._ahead.size:
            return self.rng.standard_normal(shape)
        return self.take(int(np.prod(shape))).reshape(shape)

    def take(self, count: int) -> FloatArray:
        """Return the next ``count`` draws, (count,)."""
        ahead = self._ahead
        if ahead.size >= count:
            self._ahead = ahead[count:]
            return ahead[:count]
        fresh = self.rng.standard_normal(count - ahead.size)
        self._ahead = np.zeros(0)
        return np.concatenate([ahead, fresh]) if ahead.size else fresh

    def give_back(self, unused: FloatArray) -> None:
        """Put back draws taken but not used (the tail of a `take`), to come next."""
        if unused.size:
            self._ahead = np.concatenate([unused.ravel(), self._ahead])


class GaussMarkov:
    """A vector of independent first-order Gauss-Markov processes, exactly discretised.

    x_{k+1} = a x_k + sigma sqrt(1 - a^2) w_k with a = exp(-dt / tau) and w_k ~ N(0, 1), so the
    process keeps its stationary standard deviation sigma for any step dt. It starts from its
    stationary distribution.
    """

    def __init__(
        self,
        shape: tuple[int, ...],
        sigma: ArrayLike,
        time_constant_s: ArrayLike,
        rng: np.random.Generator | NormalDraws,
    ) -> None:
        """Create the processes.

        Args:
            shape: shape of the process array, e.g. (N, 3).
            sigma: stationary standard deviation, broadcast to ``shape``, in the process' unit.
            time_constant_s: correlation time tau, s, broadcast to ``shape``.
            rng: the generator all draws come from.
        """
        self._sigma = np.broadcast_to(np.asarray(sigma, dtype=float), shape).copy()
        self._tau = np.broadcast_to(np.asarray(time_constant_s, dtype=float), shape).copy()
        self._rng = rng
        self.value: FloatArray = self._sigma * rng.standard_normal(shape)

    def factors(self, dt: float) -> tuple[FloatArray, FloatArray]:
        """Return (a, c) of the step x_{k+1} = a x_k + c w_k for a step of ``dt`` s: a =
        exp(-dt / tau), c = sigma sqrt(1 - a^2); the compiled flight loop steps with them."""
        a = np.exp(-dt / self._tau)
        return a, self._sigma * np.sqrt(1.0 - a * a)

    def update(self, dt: float) -> FloatArray:
        """Advance by ``dt`` seconds and return the new value (same unit as sigma)."""
        a, c = self.factors(dt)
        noise = self._rng.standard_normal(self.value.shape)
        self.value = a * self.value + c * noise
        return self.value


class GustWind:
    """Wind seen by N UAVs: a steady vector plus independent Gauss-Markov gusts."""

    def __init__(self, n: int, params: GustParams, rng: np.random.Generator | NormalDraws) -> None:
        """Create the wind for ``n`` UAVs; ``rng`` drives the gusts."""
        self._mean = np.broadcast_to(np.asarray(params.mean_wind_enu_m_s, dtype=float), (n, 3))
        self._gust = GaussMarkov((n, 3), params.sigma_m_s, params.time_constant_s, rng)

    @property
    def velocity(self) -> FloatArray:
        """Return the current wind velocity, ENU m/s, shape (N, 3)."""
        return np.asarray(self._mean + self._gust.value)

    def update(self, dt: float) -> FloatArray:
        """Advance by ``dt`` s and return the wind velocity, ENU m/s, shape (N, 3)."""
        self._gust.update(dt)
        return self.velocity


class GpsSensor:
    """GPS-like measurement of N UAVs' positions and velocities."""

    def __init__(
        self,
        n: int,
        params: GpsNoiseParams,
        rng: np.random.Generator | NormalDraws,
        shared_rng: np.random.Generator | NormalDraws | None = None,
    ) -> None:
        """Create the sensor for ``n`` UAVs; ``rng`` drives the noise.

        ``shared_rng`` (None: ``rng``) drives the bias shared by all UAVs: processes that
        each simulate some UAVs of one fleet give it the same seed, so that they see one sky.
        """
        self._params = params
        self._rng = rng
        sigma = np.asarray(params.bias_sigma_m, dtype=float)
        f = params.shared_bias_fraction
        tau = params.bias_time_constant_s
        shared = rng if shared_rng is None else shared_rng
        self._shared_bias = GaussMarkov((1, 3), sigma * np.sqrt(f), tau, shared)
        self._own_bias = GaussMarkov((n, 3), sigma * np.sqrt(1.0 - f), tau, rng)
        self._white = np.asarray(params.white_sigma_m, dtype=float)

    def update(
        self, position: FloatArray, velocity: FloatArray, dt: float
    ) -> tuple[FloatArray, FloatArray]:
        """Return (measured position, m; measured velocity, m/s), ENU, each of shape (N, 3).

        Args:
            position: true positions, ENU m, shape (N, 3).
            velocity: true velocities, ENU m/s, shape (N, 3).
            dt: time since the previous fix, s (advances the bias).
        """
        bias = self._shared_bias.update(dt) + self._own_bias.update(dt)
        shape = position.shape
        measured_p = position + bias + self._white * self._rng.standard_normal(shape)
        measured_v = velocity + self._params.velocity_sigma_m_s * self._rng.standard_normal(shape)
        return measured_p, measured_v


@dataclass(frozen=True)
class NoiseProcesses:
    """The random processes of a `MultirotorDynamics`, as its compiled loop steps them.

    Attributes:
        mean_wind: the steady wind, ENU m/s, (N, 3).
        gust: the gusts, m/s, (N, 3).
        shared_bias, own_bias: the GPS bias common to all UAVs, (1, 3), and each UAV's, (N, 3), m.
        white_sigma_m: the GPS white position noise per ENU axis, m, (3,).
        velocity_sigma_m_s: the GPS white velocity noise, m/s.
    """

    mean_wind: FloatArray
    gust: GaussMarkov
    shared_bias: GaussMarkov
    own_bias: GaussMarkov
    white_sigma_m: FloatArray
    velocity_sigma_m_s: float


@dataclass(frozen=True)
class FlightState:
    """A snapshot of N UAVs after a step; arrays are copies the caller may keep.

    Attributes:
        time_s: simulated time since the start, s.
        position: true position, ENU m, (N, 3); z >= 0 is the height above the ground.
        velocity: true velocity, ENU m/s, (N, 3).
        attitude: true (roll, pitch, yaw), rad, (N, 3).
        measured_position: GPS-like position, ENU m, (N, 3).
        measured_velocity: GPS-like velocity, ENU m/s, (N, 3).
        wind: wind velocity at each UAV, ENU m/s, (N, 3).
        specific_thrust: thrust per unit mass, m/s^2, (N,); g in hover (for the power model).
        landed: whether each UAV rests on the ground, (N,).
    """

    time_s: float
    position: FloatArray
    velocity: FloatArray
    attitude: FloatArray
    measured_position: FloatArray
    measured_velocity: FloatArray
    wind: FloatArray
    specific_thrust: FloatArray
    landed: BoolArray


class MultirotorDynamics:
    """Point-mass dynamics of N multirotors under attitude/vertical-acceleration commands."""

    def __init__(
        self,
        initial_position: ArrayLike,
        rng: np.random.Generator,
        airframe: Airframe | Sequence[Airframe] = F450_CLASS,
        *,
        initial_yaw_rad: ArrayLike = 0.0,
        wind: GustParams | None = None,
        gps: GpsNoiseParams | None = None,
        gps_shared_rng: np.random.Generator | None = None,
    ) -> None:
        """Create N UAVs at rest.

        Args:
            initial_position: start positions, ENU m, shape (N, 3); z < 0 is clamped to 0.
            rng: the generator of every random draw (gusts, GPS noise); same seed, same run.
            airframe: vehicle constants (mass, drag, limits): one airframe for the N UAVs, or
                a sequence of N, the i-th UAV's.
            initial_yaw_rad: start yaw, rad, scalar or (N,).
            wind: steady wind and gusts; None for calm air.
            gps: measurement noise; None for the u-blox M8-like defaults of `GpsNoiseParams`.
            gps_shared_rng: the generator of the GPS bias common to all UAVs (None: ``rng``),
                see `GpsSensor`.
        """
        p = np.array(initial_position, dtype=float, ndmin=2)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"initial_position must have shape (N, 3), got {p.shape}")
        n = p.shape[0]
        p[:, 2] = np.maximum(p[:, 2], 0.0)
        self.airframes = (airframe,) * n if isinstance(airframe, Airframe) else tuple(airframe)
        if len(self.airframes) != n:
            raise ValueError(f"{len(self.airframes)} airframes for {n} UAVs")
        self._constants = _airframe_constants(self.airframes)
        self.n = n
        self.time_s = 0.0
        self._time_base_s, self._step_dt, self._steps = 0.0, 0.0, 0
        self.position: FloatArray = p
        self.velocity: FloatArray = np.zeros((n, 3))
        self.attitude: FloatArray = np.zeros((n, 3))
        self.attitude[:, 2] = wrap_angle(np.broadcast_to(np.asarray(initial_yaw_rad, float), (n,)))
        self.specific_thrust: FloatArray = np.full(n, STANDARD_GRAVITY_M_S2)
        self.landed: BoolArray = p[:, 2] <= 0.0
        self.draws = NormalDraws(rng)
        self._wind = GustWind(n, wind if wind is not None else GustParams(), self.draws)
        self._gps = GpsSensor(
            n, gps if gps is not None else GpsNoiseParams(), self.draws, gps_shared_rng
        )
        self.measured_position, self.measured_velocity = self._gps.update(
            self.position, self.velocity, 0.0
        )

    def update(self, command: AttitudeCommand, dt: float) -> FlightState:
        """Advance every UAV by one fixed step and return the new state.

        Args:
            command: the paper's (Phi, Theta, Psi, A_z) for each UAV: roll, pitch and yaw in
                rad, A_z in m/s^2 net of gravity (see `AttitudeCommand`). Roll and pitch are
                clipped to the airframe's max tilt, A_z to [-g, max vertical acceleration].
            dt: step, s. Semi-implicit Euler: velocity first, then position with the new
                velocity; 0.01-0.05 s is accurate for the 0.15 s attitude lag.

        Returns:
            The state after the step (true and measured), see `FlightState`.
        """
        if dt <= 0.0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        wind = self._wind.update(dt)
        # New arrays each step: callers may hold the previous ones.
        self.specific_thrust = np.empty(self.n)
        self.landed = np.empty(self.n, dtype=bool)
        _step(
            self.attitude,
            self.position,
            self.velocity,
            _per_uav(command.roll_rad, self.n),
            _per_uav(command.pitch_rad, self.n),
            _per_uav(command.yaw_rad, self.n),
            _per_uav(command.vertical_accel_m_s2, self.n),
            np.ascontiguousarray(wind),
            dt,
            self._constants,
            self.specific_thrust,
            self.landed,
        )

        self.advance_clock(1, dt)
        self.measured_position, self.measured_velocity = self._gps.update(
            self.position, self.velocity, dt
        )
        return self.state()

    @property
    def airframe_constants(self) -> FloatArray:
        """Return the step kernel's airframe constants, a row per UAV (`_airframe_constants`)."""
        return self._constants

    def advance_clock(self, steps: int, dt: float) -> None:
        """Move ``time_s`` on by ``steps`` steps of ``dt`` s (the compiled loop's steps too)."""
        # Time from a step count, not a running sum, so that 0.02 s steps give t = k * 0.02.
        if dt != self._step_dt:
            self._time_base_s, self._step_dt, self._steps = self.time_s, dt, 0
        self._steps += steps
        self.time_s = self._time_base_s + self._steps * dt

    def noise_processes(self) -> NoiseProcesses | None:
        """Return the wind and GPS processes for the compiled flight loop, None when their
        draws do not all come from ``draws`` (a GPS bias shared with other cores)."""
        wind, gps = self._wind, self._gps
        shared = gps._shared_bias
        if shared._rng is not self.draws:
            return None
        return NoiseProcesses(
            wind._mean,
            wind._gust,
            shared,
            gps._own_bias,
            gps._white,
            gps._params.velocity_sigma_m_s,
        )

    def state(self) -> FlightState:
        """Return a snapshot (copies) of the current state."""
        return FlightState(
            time_s=self.time_s,
            position=self.position.copy(),
            velocity=self.velocity.copy(),
            attitude=self.attitude.copy(),
            measured_position=self.measured_position.copy(),
            measured_velocity=self.measured_velocity.copy(),
            wind=self._wind.velocity.copy(),
            specific_thrust=self.specific_thrust.copy(),
            landed=self.landed.copy(),
        )


def _airframe_constants(airframes: Sequence[Airframe]) -> FloatArray:
    """Return the step kernel's constants, one row per UAV: attitude time constant, max tilt,
    max yaw rate, max vertical acceleration, rotor drag k_r and quadratic drag over mass."""
    return np.array(
        [
            (
                af.attitude_time_constant_s,
                af.max_tilt_rad,
                af.max_yaw_rate_rad_s,
                af.max_vertical_accel_m_s2,
                af.rotor_drag_per_s,
                af.quadratic_drag_kg_m / af.mass_kg,
            )
            for af in airframes
        ]
    ).reshape(-1, 6)


def _per_uav(x: ArrayLike, n: int) -> FloatArray:
    a = np.asarray(x, dtype=float)
    return a if a.shape == (n,) else np.broadcast_to(a, (n,))


@njit(cache=True)
def _wrap(a: float) -> float:  # pragma: no cover - compiled
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def _step(
    att: FloatArray,
    pos: FloatArray,
    vel: FloatArray,
    roll_cmd: FloatArray,
    pitch_cmd: FloatArray,
    yaw_cmd: FloatArray,
    az_cmd: FloatArray,
    wind: FloatArray,
    dt: float,
    constants: FloatArray,
    specific_thrust: FloatArray,
    landed: BoolArray,
) -> None:  # pragma: no cover - compiled
    # `MultirotorDynamics.update`'s step for each UAV, in place; its comments say why.
    # ``constants[i]``: UAV i's airframe, as `_airframe_constants` lays it out.
    g = STANDARD_GRAVITY_M_S2
    for i in range(pos.shape[0]):
        alpha = 1.0 - math.exp(-dt / constants[i, 0])
        tilt = constants[i, 1]
        max_yaw_step = constants[i, 2] * dt
        max_vertical_accel_m_s2 = constants[i, 3]
        rotor_drag_per_s, quadratic_drag_per_m = constants[i, 4], constants[i, 5]
        # Attitude: exact first-order lag toward the (clipped) command; yaw also rate-limited.
        att[i, 0] += alpha * (min(max(roll_cmd[i], -tilt), tilt) - att[i, 0])
        att[i, 1] += alpha * (min(max(pitch_cmd[i], -tilt), tilt) - att[i, 1])
        yaw_step = min(max(alpha * _wrap(yaw_cmd[i] - att[i, 2]), -max_yaw_step), max_yaw_step)
        att[i, 2] = _wrap(att[i, 2] + yaw_step)

        # Thrust: the autopilot tilts and scales it so that its vertical part gives g + A_z,
        # within the motors' limit (thrust-to-weight of the airframe).
        cr, sr = math.cos(att[i, 0]), math.sin(att[i, 0])
        cp, sp = math.cos(att[i, 1]), math.sin(att[i, 1])
        az = min(max(az_cmd[i], -g), max_vertical_accel_m_s2)
        thrust = min((g + az) / (cr * cp), g + max_vertical_accel_m_s2)
        b_fwd, b_left, b_up = cr * sp, -sr, cr * cp
        cy, sy = math.cos(att[i, 2]), math.sin(att[i, 2])
        direction = (cy * b_fwd - sy * b_left, sy * b_fwd + cy * b_left, b_up)

        ax, ay, az_ = vel[i, 0] - wind[i, 0], vel[i, 1] - wind[i, 1], vel[i, 2] - wind[i, 2]
        speed_air = math.sqrt(ax * ax + ay * ay + az_ * az_)
        k = rotor_drag_per_s + quadratic_drag_per_m * speed_air
        accel = (
            thrust * direction[0] - k * ax,
            thrust * direction[1] - k * ay,
            thrust * direction[2] - k * az_ - g,
        )
        # Ground contact: a UAV on the ground that is not pushed up stays put (no sliding in
        # the wind); one that would sink through the ground stops on it.
        on_ground = pos[i, 2] <= 0.0 and accel[2] <= 0.0
        for j in range(3):
            if on_ground:
                vel[i, j] = 0.0
            else:
                vel[i, j] += accel[j] * dt
            pos[i, j] += vel[i, j] * dt
        if pos[i, 2] < 0.0:
            pos[i, 2] = 0.0
            vel[i, 0] = vel[i, 1] = vel[i, 2] = 0.0
        landed[i] = pos[i, 2] <= 0.0
        specific_thrust[i] = 0.0 if landed[i] and on_ground else thrust
