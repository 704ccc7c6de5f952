"""Electrical propulsion power of a multirotor: momentum theory with the airframe's own rotors.

The power each UAV draws at its ESC inputs, W, from its velocity through the air v and its
thrust T (`uavmrta.sim.dynamics` gives both):

    P_shaft = kappa P_ideal(V, T)                     induced (Glauert's momentum theory)
            + P_ideal(0, W) (1 / FoM - kappa)         blade profile (the rest of the hover loss)
            + D(|v|) |v|                              drag times airspeed
            + W max(V_z, 0)                           climb
    P       = P_shaft / eta                           motors and ESCs

with P_ideal(V, T) = T^(3/2) / sqrt(2 rho A) (sqrt(1 + V^4 / (4 v0^4)) - V^2 / (2 v0^2))^(1/2),
v0^2 = T / (2 rho A), V the horizontal airspeed, A the total disc area of the rotors and D the
airframe's drag (`Airframe.drag_n`), the same force the dynamics apply. In hover this is exactly
momentum theory over the figure of merit and the drivetrain efficiency, T^(3/2) / sqrt(2 rho A)
/ FoM / eta: 167 W for the default F450-class quad. The battery (`uavmrta.sim.battery`) adds its
internal losses on top.

Where the terms come from:
- induced: the forward-flight form of Zeng, Xu & Zhang ("Energy Minimization for Wireless
  Communication With Rotary-Wing UAV", IEEE Trans. Wireless Commun. 18(4), 2019, eq. 12),
  evaluated at the actual thrust T rather than the weight, so that the hard upward acceleration
  of a take-off, or the extra thrust of a tilted cruise, costs what it does.
- profile: constant. Its forward-flight increase (Zeng's 3 V^2 / U_tip^2) is the rotor's
  in-plane drag, which the dynamics apply as linear rotor drag and the drag term charges.
- drag: parasite power is drag times airspeed, the work done against the air, with the one
  drag model of `uavmrta.mission.airframe`; in wind the airspeed, not the ground speed, counts.
- climb: W V_z while climbing (V_z > 0), the rate of potential energy. Descent recovers
  nothing (no regeneration). Momentum theory (J. G. Leishman, "Principles of Helicopter
  Aerodynamics", 2nd ed., Cambridge 2006, ch. 2) puts the steady-climb increment between
  W V_z / 2 and W V_z (the induced velocity drops as the rotor climbs), so this is the
  conservative end.

Zeng et al.'s own model with their Table I constants (a ~2 kg craft with one 0.4 m rotor) stays
here as `level_flight_power_w`, the published reference, but the simulator does not fly it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from uavmrta.mission.airframe import (
    F450_CLASS,
    SEA_LEVEL_AIR_DENSITY_KG_M3,
    STANDARD_GRAVITY_M_S2,
    Airframe,
)

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RotorPowerParams:
    """Constants of Zeng et al.'s published model; defaults are their Table I (a ~2 kg craft).

    The published reference `level_flight_power_w` evaluates; the simulator flies
    `RotaryWingPower` with the airframe's own constants instead.

    Attributes:
        weight_n: aircraft weight W, N (Table I: 20 N).
        air_density_kg_m3: rho, kg/m^3 (1.225).
        rotor_solidity: s, blade area over disc area (0.05).
        rotor_disc_area_m2: A, m^2 (0.503 = pi R^2 for R = 0.4 m).
        blade_angular_velocity_rad_s: Omega, rad/s (300).
        rotor_radius_m: R, m (0.4).
        profile_drag_coefficient: delta (0.012).
        induced_power_correction: k, incremental correction to induced power (0.1).
        fuselage_drag_ratio: d0 (0.6).
    """

    weight_n: float = 20.0
    air_density_kg_m3: float = SEA_LEVEL_AIR_DENSITY_KG_M3
    rotor_solidity: float = 0.05
    rotor_disc_area_m2: float = 0.503
    blade_angular_velocity_rad_s: float = 300.0
    rotor_radius_m: float = 0.4
    profile_drag_coefficient: float = 0.012
    induced_power_correction: float = 0.1
    fuselage_drag_ratio: float = 0.6

    def __post_init__(self) -> None:
        for name in (
            "weight_n",
            "air_density_kg_m3",
            "rotor_solidity",
            "rotor_disc_area_m2",
            "blade_angular_velocity_rad_s",
            "rotor_radius_m",
        ):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"RotorPowerParams.{name} must be > 0, got {getattr(self, name)}")

    @property
    def blade_profile_power_w(self) -> float:
        """Return P0 = (delta / 8) rho s A Omega^3 R^3, W (79.86 W for Table I)."""
        return (
            self.profile_drag_coefficient
            / 8.0
            * self.air_density_kg_m3
            * self.rotor_solidity
            * self.rotor_disc_area_m2
            * self.tip_speed_m_s**3
        )

    @property
    def induced_power_w(self) -> float:
        """Return Pi = (1 + k) W^(3/2) / sqrt(2 rho A), W (88.63 W for Table I)."""
        return (
            (1.0 + self.induced_power_correction)
            * self.weight_n**1.5
            / math.sqrt(2.0 * self.air_density_kg_m3 * self.rotor_disc_area_m2)
        )

    @property
    def tip_speed_m_s(self) -> float:
        """Return U_tip = Omega R, m/s (120 m/s for Table I)."""
        return self.blade_angular_velocity_rad_s * self.rotor_radius_m

    @property
    def mean_induced_velocity_m_s(self) -> float:
        """Return the hover induced velocity v0 = sqrt(W / (2 rho A)), m/s (4.03 for Table I)."""
        return math.sqrt(self.weight_n / (2.0 * self.air_density_kg_m3 * self.rotor_disc_area_m2))

    @property
    def hover_power_w(self) -> float:
        """Return P(0) = P0 + Pi, W."""
        return self.blade_profile_power_w + self.induced_power_w

    def scaled_to_mass(self, mass_kg: float) -> RotorPowerParams:
        """Return these constants for another take-off mass, same rotor, Omega ~ sqrt(W).

        Then P0 ~ Omega^3 and Pi ~ W^(3/2) both scale as W^(3/2), U_tip as W^(1/2).
        """
        if not mass_kg > 0.0:
            raise ValueError(f"mass must be > 0 kg, got {mass_kg}")
        weight = mass_kg * STANDARD_GRAVITY_M_S2
        omega = self.blade_angular_velocity_rad_s * math.sqrt(weight / self.weight_n)
        return replace(self, weight_n=weight, blade_angular_velocity_rad_s=omega)


#: Zeng, Xu & Zhang 2019, Table I: the ~2 kg (W = 20 N) reference craft.
ZENG2019_TABLE1 = RotorPowerParams()


def level_flight_power_w(
    speed_m_s: ArrayLike, params: RotorPowerParams = ZENG2019_TABLE1, load_factor: ArrayLike = 1.0
) -> FloatArray:
    """Return Zeng et al.'s P(V), W, for horizontal speeds V in m/s (element-wise).

    ``load_factor`` n = T / W scales the induced term as Pi n^(3/2) with v0 sqrt(n); n = 1 is
    the paper's model.
    """
    v = np.asarray(speed_m_s, dtype=float)
    n = np.maximum(np.asarray(load_factor, dtype=float), 0.0)
    p0 = params.blade_profile_power_w
    pi = params.induced_power_w * n**1.5
    v0_sq = params.mean_induced_velocity_m_s**2 * n
    v0_sq = np.maximum(v0_sq, 1e-12)
    profile = p0 * (1.0 + 3.0 * v**2 / params.tip_speed_m_s**2)
    # The difference is positive but cancels to a tiny negative in floats at high speed.
    inner = np.sqrt(1.0 + v**4 / (4.0 * v0_sq**2)) - v**2 / (2.0 * v0_sq)
    induced = pi * np.sqrt(np.maximum(inner, 0.0))
    parasite = (
        0.5
        * params.fuselage_drag_ratio
        * params.air_density_kg_m3
        * params.rotor_solidity
        * params.rotor_disc_area_m2
        * v**3
    )
    return np.asarray(profile + induced + parasite, dtype=float)


def ideal_induced_power_w(
    airspeed_m_s: ArrayLike, thrust_n: ArrayLike, disc_area_m2: float
) -> FloatArray:
    """Return momentum theory's ideal induced power at horizontal airspeed V and thrust T, W.

    T^(3/2) / sqrt(2 rho A) in hover, falling with V as the rotors meet more air (Glauert's
    forward-flight form, as in Zeng et al. 2019, eq. 12).
    """
    v = np.asarray(airspeed_m_s, dtype=float)
    t = np.maximum(np.asarray(thrust_n, dtype=float), 0.0)
    rho_a2 = 2.0 * SEA_LEVEL_AIR_DENSITY_KG_M3 * disc_area_m2
    v0_sq = np.maximum(t / rho_a2, 1e-12)
    # The difference is positive but cancels to a tiny negative in floats at high speed.
    inner = np.sqrt(1.0 + v**4 / (4.0 * v0_sq**2)) - v**2 / (2.0 * v0_sq)
    return np.asarray(t**1.5 / math.sqrt(rho_a2) * np.sqrt(np.maximum(inner, 0.0)), dtype=float)


def profile_power_w(airframe: Airframe) -> float:
    """Return the blade profile power, W: what the figure of merit leaves above kappa P_ideal."""
    ideal = float(ideal_induced_power_w(0.0, airframe.weight_n, airframe.disc_area_m2))
    return ideal * (1.0 / airframe.figure_of_merit - airframe.induced_power_factor)


def drawn_power_w(
    load_w: ArrayLike, nominal_voltage_v: ArrayLike, internal_resistance_ohm: ArrayLike
) -> FloatArray:
    """Return the power a battery gives up, V_oc I, W, to deliver ``load_w`` at its terminals.

    The pack's open-circuit voltage V_oc drives I through its internal resistance R, so
    P = V_oc I - R I^2 and I = (V_oc - sqrt(V_oc^2 - 4 R P)) / (2 R): the load plus its I^2 R.
    A load beyond the pack's maximum, V_oc^2 / (4 R), draws that maximum's current V_oc / 2R;
    a negative load draws nothing. The simulator's battery (`uavmrta.sim.battery`) and the
    flight predictions (`uavmrta.sim.predict`) both charge this.
    """
    p = np.maximum(np.asarray(load_w, dtype=float), 0.0)
    v = np.asarray(nominal_voltage_v, dtype=float)
    r = np.asarray(internal_resistance_ohm, dtype=float)
    lossy = r > 0.0  # per pack: a pack without resistance gives up exactly its load
    safe_r = np.where(lossy, r, 1.0)
    current = (v - np.sqrt(np.maximum(v * v - 4.0 * safe_r * p, 0.0))) / (2.0 * safe_r)
    return np.asarray(np.where(lossy, v * current, p), dtype=float)


def hover_power_w(airframe: Airframe = F450_CLASS) -> float:
    """Return the electrical hover power, W: W^(3/2) / sqrt(2 rho A) / FoM / eta."""
    return float(RotaryWingPower(airframe).update(np.zeros((1, 3)))[0])


class RotaryWingPower:
    """Electrical propulsion power of N UAVs from their airspeed and thrust (the model above).

    Each UAV may fly its own airframe: built from one airframe the model serves any number of
    UAVs, from a sequence it serves that many, the i-th UAV with the i-th airframe.
    """

    def __init__(self, airframe: Airframe | Sequence[Airframe] = F450_CLASS) -> None:
        """Create the model of the airframes' rotors, drag and drivetrain."""
        self.airframes = (airframe,) if isinstance(airframe, Airframe) else tuple(airframe)
        if not self.airframes:
            raise ValueError("RotaryWingPower needs at least one airframe")
        # The kernel's constants, once, one row per airframe: `update` runs every step.
        self._constants = np.array(
            [
                (
                    af.mass_kg,
                    af.disc_area_m2,
                    af.induced_power_factor,
                    profile_power_w(af),
                    af.linear_drag_kg_s,
                    af.quadratic_drag_kg_m,
                    af.weight_n,
                    af.drivetrain_efficiency,
                )
                for af in self.airframes
            ]
        )
        self._broadcast: dict[int, FloatArray] = {}

    def update(
        self,
        velocity: ArrayLike,
        specific_thrust: ArrayLike | None = None,
        landed: ArrayLike | None = None,
    ) -> FloatArray:
        """Return the electrical power each UAV draws at its ESC inputs, W, shape (N,).

        Args:
            velocity: velocity relative to the air (ground velocity minus wind), ENU m/s,
                (N, 3); the horizontal norm is the forward airspeed V, the up component the
                climb rate V_z.
            specific_thrust: thrust per unit mass T / m, m/s^2, (N,) (`FlightState`'s); None
                for g, i.e. thrust = weight.
            landed: (N,) mask of UAVs resting on the ground with motors off: 0 W.
        """
        v, thrust, off = _inputs(velocity, specific_thrust, landed)
        power = np.empty(v.shape[0])
        _power(v, thrust, off, self._rows(v.shape[0]), power)
        return power

    def update_numpy(
        self,
        velocity: ArrayLike,
        specific_thrust: ArrayLike | None = None,
        landed: ArrayLike | None = None,
    ) -> FloatArray:
        """Return `update`'s power, W, computed term by term with numpy and `Airframe.drag_n`.

        The reference the compiled `update` is tested against.
        """
        v, thrust, off = _inputs(velocity, specific_thrust, landed)
        n = v.shape[0]
        airframes = self.airframes * n if len(self.airframes) == 1 else self.airframes
        self._rows(n)  # the same refusal as `update` for a count that fits no airframe
        out = np.empty(n)
        for i, af in enumerate(airframes):
            airspeed = float(np.linalg.norm(v[i]))
            shaft = (
                af.induced_power_factor
                * float(
                    ideal_induced_power_w(
                        math.hypot(v[i, 0], v[i, 1]), thrust[i] * af.mass_kg, af.disc_area_m2
                    )
                )
                + profile_power_w(af)
                + af.drag_n(airspeed) * airspeed
                + af.weight_n * max(v[i, 2], 0.0)
            )
            out[i] = 0.0 if off[i] else shaft / af.drivetrain_efficiency
        return out

    def _rows(self, n: int) -> FloatArray:
        # One row of constants per UAV: the airframes' own, or the one airframe's repeated.
        rows = self._constants
        if rows.shape[0] == n:
            return rows
        if rows.shape[0] != 1:
            raise ValueError(f"{rows.shape[0]} airframes for {n} UAVs")
        if n not in self._broadcast:
            self._broadcast[n] = np.ascontiguousarray(np.repeat(rows, n, axis=0))
        return self._broadcast[n]


def _inputs(
    velocity: ArrayLike, specific_thrust: ArrayLike | None, landed: ArrayLike | None
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    v = np.asarray(velocity, dtype=float).reshape(-1, 3)
    n = v.shape[0]
    thrust = (
        np.full(n, STANDARD_GRAVITY_M_S2)
        if specific_thrust is None
        else _per_uav(specific_thrust, n, np.float64)
    )
    off = np.zeros(n, dtype=bool) if landed is None else _per_uav(landed, n, np.bool_)
    return v, thrust, off


def _per_uav(x: ArrayLike, n: int, dtype: type) -> NDArray[Any]:
    # The simulator's arrays pass as they are (this runs every step); others are broadcast.
    if isinstance(x, np.ndarray) and x.shape == (n,) and x.dtype == dtype:
        return x
    return np.broadcast_to(np.asarray(x, dtype=dtype), (n,))


@njit(cache=True)
def _power(
    v: FloatArray,
    specific_thrust: FloatArray,
    landed: NDArray[np.bool_],
    constants: FloatArray,
    out: FloatArray,
) -> None:  # pragma: no cover - compiled
    # `RotaryWingPower.update_numpy` per UAV (see the module docstring); ``constants[i]`` holds
    # UAV i's mass, disc area, kappa, profile power, linear and quadratic drag, weight and
    # drivetrain efficiency (`RotaryWingPower.__init__`).
    for i in range(v.shape[0]):
        if landed[i]:
            out[i] = 0.0
            continue
        c = constants[i]
        mass, kappa, profile, weight, efficiency = c[0], c[2], c[3], c[6], c[7]
        rho_a2 = 2.0 * SEA_LEVEL_AIR_DENSITY_KG_M3 * c[1]
        vh = math.hypot(v[i, 0], v[i, 1])
        speed = math.sqrt(vh * vh + v[i, 2] * v[i, 2])
        t = max(specific_thrust[i] * mass, 0.0)
        v0_sq = max(t / rho_a2, 1e-12)
        inner = math.sqrt(1.0 + vh**4 / (4.0 * v0_sq**2)) - vh**2 / (2.0 * v0_sq)
        induced = t**1.5 / math.sqrt(rho_a2) * math.sqrt(max(inner, 0.0))
        drag = (c[4] + c[5] * speed) * speed
        out[i] = (
            kappa * induced + profile + drag * speed + weight * max(v[i, 2], 0.0)
        ) / efficiency
