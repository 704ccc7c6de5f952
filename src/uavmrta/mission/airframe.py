"""Vehicle constants: a 1-2 kg, 450-mm-class quadrotor, each constant with its source.

The paper flies Squadrone Systems quadrotors whose physical constants are not published, so the
simulator uses a documented stand-in of the same class (a DJI Flame Wheel F450-type frame with
four 10-inch propellers and a 3S 5000 mAh battery) rather than invented numbers. The drag here is
the one drag of the simulator: the dynamics apply it (`uavmrta.sim.dynamics`) and the power model
charges drag times airspeed for it (`uavmrta.costs.power`), so the two cannot disagree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Standard acceleration of gravity, m/s^2 (3rd CGPM, 1901; exact by definition).
STANDARD_GRAVITY_M_S2 = 9.80665

#: Sea-level air density of the ISA, kg/m^3 (ISO 2533:1975); also Zeng et al. 2019, Table I.
SEA_LEVEL_AIR_DENSITY_KG_M3 = 1.225

#: Ohmic (1 kHz) internal resistance of one 5 Ah LiPo cell, Ohm: makers of 5 Ah 20-30C packs
#: quote 2-5 mOhm per cell; 5 mOhm is the pessimistic end. The pack's losses in `Battery` and
#: the voltage sag of `VoltageMonitor` both use it.
LIPO_CELL_R0_OHM = 0.005

#: Nominal voltage of one LiPo cell, V (the 3.7 V every LiPo pack's rating is quoted at).
LIPO_CELL_NOMINAL_V = 3.7

#: Default speed along a site's contour while inspecting, m/s: slow enough for a gas sensor's
#: response time at the 4.5 m contour clearance, and the speed the paper's flights inspect at.
DEFAULT_INSPECTION_SPEED_M_S = 2.0

#: Default climb rate of the take-off, m/s: the controller's V-bar_z (below PX4's
#: MPC_Z_VEL_MAX_UP default of 3 m/s).
DEFAULT_CLIMB_SPEED_M_S = 2.0

#: Default landing descent rate, m/s (PX4's MPC_LAND_SPEED default is 0.7 m/s, ArduPilot's
#: LAND_SPEED 0.5 m/s for the last metres; 1 m/s over the whole descent).
DEFAULT_DESCENT_SPEED_M_S = 1.0


def lipo_cells(nominal_voltage_v: float) -> int:
    """Return the LiPo cells in series of a pack: its nominal voltage over 3.7 V, rounded."""
    return max(1, round(nominal_voltage_v / LIPO_CELL_NOMINAL_V))


@dataclass(frozen=True)
class Airframe:
    """Physical constants of one multirotor, SI units throughout.

    Attributes:
        mass_kg: take-off mass m, kg. 1.5 kg lies inside the DJI Flame Wheel F450 spec sheet's
            take-off weight range "800 g - 1600 g".
        frontal_area_drag_m2: equivalent flat-plate area S_FP of the body, m^2, so that the
            parasite drag is 0.5 rho S_FP |v| v. 0.015 m^2: the F450's frontal area seen edge-on
            (centre plates, 3S pack, flight controller and the arms' edges, about 0.0125 m^2)
            times the drag coefficient of a bluff body, about 1.2 (S. F. Hoerner,
            "Fluid-Dynamic Drag", 1965, ch. 3: 1.05-1.2 for plates and boxes across the flow).
        rotor_drag_per_s: mass-normalised linear rotor drag (blade flapping / induced drag) k_r,
            1/s, so that the force is -m k_r v_air (the rotor-drag model of Faessler, Franchi &
            Scaramuzza, RA-L 3(2), 2018). 0.32 1/s is RotorPy's identified AscTec Hummingbird
            rotor (k_d = 1.19e-4 kg/rad and k_eta = 5.57e-6 N s^2 per 8-inch rotor, force
            k_d Omega v) scaled to a 10-inch rotor: k_d ~ R^3 (in-plane force ~ rho A Omega R,
            J. G. Leishman, "Principles of Helicopter Aerodynamics", 2nd ed., 2006, ch. 5) and
            k_eta ~ R^4, at this airframe's hover rotor speed sqrt(m g / (4 k_eta)) = 520 rad/s:
            4 * 2.32e-4 * 520 / 1.5 kg = 0.32 1/s.
        rotor_count: number of rotors (a quadrotor: 4).
        rotor_diameter_m: propeller diameter, m. 0.254 m: the 10-inch props (DJI 1045) of the
            F450 kit; the induced power uses the total disc area of the rotors.
        figure_of_merit: hover figure of merit of one rotor, ideal (momentum-theory) power over
            shaft power. 0.6: static tests of 9-11 inch small-UAV propellers reach 0.5-0.65
            (J. B. Brandt & M. S. Selig, "Propeller Performance Data at Low Reynolds Numbers",
            AIAA 2011-1255; UIUC Propeller Data Site); Leishman ch. 2 defines it.
        induced_power_factor: kappa, induced power over its momentum-theory ideal. 1.1: Zeng,
            Xu & Zhang (IEEE TWC 18(4), 2019, Table I) use k = 0.1, i.e. kappa = 1 + k; Leishman
            ch. 2 gives 1.1-1.2 for real rotors. The rest of the hover loss the figure of merit
            implies is the blade profile power.
        drivetrain_efficiency: shaft power over electrical power drawn at the ESC inputs. 0.8:
            a brushless outrunner at hover load (about 0.85, the 80-88 % peak of makers' data
            sheets) times its ESC (about 0.95); Quan Quan, "Introduction to Multicopter Design
            and Control", Springer 2017, ch. 4 models the same two stages.
        max_tilt_rad: largest roll or pitch the autopilot accepts, rad. 30 deg is ArduPilot's
            ANGLE_MAX default (3000 cdeg); the paper's controller asks for less (Theta-bar).
        max_vertical_accel_m_s2: largest net upward acceleration A_z above hover, m/s^2. A
            thrust-to-weight ratio of 2 is the usual design rule for multirotors (Quan Quan,
            "Introduction to Multicopter Design and Control", Springer 2017, ch. 3), i.e. one g
            of margin; the controller's A_z-bar is far below it.
        attitude_time_constant_s: first-order time constant tau of the attitude response to an
            angle command, s. 0.15 s is ArduPilot's ATC_INPUT_TC default ("attitude control
            input time constant", 0.15 s for a "medium" response).
        max_yaw_rate_rad_s: largest yaw rate in automatic flight, rad/s. 45 deg/s is PX4's
            MPC_YAWRAUTO_MAX default.
        battery_capacity_wh: nominal energy of the pack, Wh. A 3S LiPo of 5000 mAh at 11.1 V
            nominal gives 55.5 Wh, the usual pack of an F450 build.
        battery_nominal_voltage_v: the pack's nominal (open-circuit) voltage, V: 3 cells of
            `LIPO_CELL_NOMINAL_V`. The capacity in Wh is charge times this voltage, so the energy
            the pack gives up is counted at it.
        battery_internal_resistance_ohm: the pack's ohmic resistance, Ohm: 3 cells of
            `LIPO_CELL_R0_OHM` in series; the I^2 R it dissipates is drawn from the pack too.
        battery_reserve_fraction: share of the capacity a plan must leave in the pack at
            landing, 0 <= f < 1. 0.2: PX4 warns of a low battery at 15 % (BAT_LOW_THR default
            0.15; BAT_CRIT_THR 0.07, BAT_EMERGEN_THR 0.05, PX4 ``battery_params.c``) and notes
            there that a lithium pack can be discharged only to about 10 % before its voltage
            drops off; landing with 20 % keeps a plan 5 points above that warning, the margin
            for the charge estimate's error (`uavmrta.sim.battery.VoltageMonitor`). Budgets in
            energy are checked against `usable_energy_wh`.
    """

    mass_kg: float = 1.5
    frontal_area_drag_m2: float = 0.015
    rotor_drag_per_s: float = 0.32
    rotor_count: int = 4
    rotor_diameter_m: float = 0.254
    figure_of_merit: float = 0.6
    induced_power_factor: float = 1.1
    drivetrain_efficiency: float = 0.8
    max_tilt_rad: float = math.radians(30.0)
    max_vertical_accel_m_s2: float = STANDARD_GRAVITY_M_S2
    attitude_time_constant_s: float = 0.15
    max_yaw_rate_rad_s: float = math.radians(45.0)
    battery_capacity_wh: float = 3 * LIPO_CELL_NOMINAL_V * 5.0
    battery_nominal_voltage_v: float = 3 * LIPO_CELL_NOMINAL_V
    battery_internal_resistance_ohm: float = 3 * LIPO_CELL_R0_OHM
    battery_reserve_fraction: float = 0.2

    def __post_init__(self) -> None:
        for name in (
            "mass_kg",
            "max_tilt_rad",
            "max_vertical_accel_m_s2",
            "attitude_time_constant_s",
            "max_yaw_rate_rad_s",
            "battery_capacity_wh",
            "rotor_count",
            "rotor_diameter_m",
            "figure_of_merit",
            "induced_power_factor",
            "drivetrain_efficiency",
            "battery_nominal_voltage_v",
        ):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"Airframe.{name} must be > 0, got {getattr(self, name)}")
        if self.frontal_area_drag_m2 < 0.0 or self.rotor_drag_per_s < 0.0:
            raise ValueError("Airframe drag coefficients must be >= 0")
        if self.battery_internal_resistance_ohm < 0.0:
            raise ValueError("Airframe.battery_internal_resistance_ohm must be >= 0")
        if self.drivetrain_efficiency > 1.0:
            raise ValueError(
                f"Airframe.drivetrain_efficiency must be <= 1, got {self.drivetrain_efficiency}"
            )
        # The hover loss 1 / FoM - 1 must cover the induced excess kappa - 1 (profile power >= 0).
        if (
            not self.induced_power_factor * self.figure_of_merit <= 1.0
            or self.induced_power_factor < 1.0
        ):
            raise ValueError(
                "Airframe needs 1 <= induced_power_factor <= 1 / figure_of_merit, got "
                f"{self.induced_power_factor} and {self.figure_of_merit}"
            )
        if self.max_tilt_rad >= math.pi / 2.0:
            raise ValueError(f"Airframe.max_tilt_rad must be < pi/2, got {self.max_tilt_rad}")
        if not 0.0 <= self.battery_reserve_fraction < 1.0:
            raise ValueError(
                "Airframe.battery_reserve_fraction must be in [0, 1), got "
                f"{self.battery_reserve_fraction}"
            )
        # Full thrust must at least hold the height at the tilt limit, W / cos(tilt), or the
        # autopilot's own envelope (and every cruise near it) sinks.
        needed = self.weight_n / math.cos(self.max_tilt_rad)
        if self.max_thrust_n < needed * (1.0 - 1e-12):
            raise ValueError(
                f"the rotors' {self.max_thrust_n:.3g} N cannot hold the {self.mass_kg:g} kg "
                f"airframe level at its {math.degrees(self.max_tilt_rad):.3g} deg tilt limit "
                f"(needs {needed:.3g} N)"
            )

    @property
    def weight_n(self) -> float:
        """Return the weight W = m g, N."""
        return self.mass_kg * STANDARD_GRAVITY_M_S2

    @property
    def quadratic_drag_kg_m(self) -> float:
        """Return the parasite-drag coefficient 0.5 rho S_FP, kg/m (force = -c |v| v)."""
        return 0.5 * SEA_LEVEL_AIR_DENSITY_KG_M3 * self.frontal_area_drag_m2

    @property
    def linear_drag_kg_s(self) -> float:
        """Return the rotor-drag coefficient m k_r, kg/s (force = -m k_r v)."""
        return self.mass_kg * self.rotor_drag_per_s

    def drag_n(self, airspeed_m_s: float) -> float:
        """Return the drag force magnitude at an airspeed, N: m k_r V + 0.5 rho S_FP V^2.

        The dynamics apply this force against the airspeed; the power model charges
        ``drag_n(V) * V`` for it.
        """
        v = abs(airspeed_m_s)
        return self.linear_drag_kg_s * v + self.quadratic_drag_kg_m * v * v

    @property
    def max_thrust_n(self) -> float:
        """Return the rotors' full thrust, N: m (g + max_vertical_accel_m_s2)."""
        return self.mass_kg * (STANDARD_GRAVITY_M_S2 + self.max_vertical_accel_m_s2)

    @property
    def usable_energy_wh(self) -> float:
        """Return the energy a plan may use, Wh: the capacity less the landing reserve."""
        return self.battery_capacity_wh * (1.0 - self.battery_reserve_fraction)

    @property
    def battery_cells(self) -> int:
        """Return the pack's LiPo cells in series (`lipo_cells` of its nominal voltage)."""
        return lipo_cells(self.battery_nominal_voltage_v)

    @property
    def disc_area_m2(self) -> float:
        """Return the total disc area of the rotors, m^2 (0.203 m^2 for four 10-inch props)."""
        return self.rotor_count * math.pi * (0.5 * self.rotor_diameter_m) ** 2


#: The default airframe class of the simulator.
F450_CLASS = Airframe()
