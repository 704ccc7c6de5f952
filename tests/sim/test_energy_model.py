"""Analytic checks of the energy model: each would catch a model of another aircraft.

The expected values are computed here from first principles and the airframe's documented
constants (not from `uavmrta.costs.power`), so a wrong disc area, a missing efficiency, a drag the
power model does not charge, or shaft power counted as battery energy, all fail.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavmrta.costs.power import RotaryWingPower, hover_power_w, ideal_induced_power_w
from uavmrta.mission.airframe import (
    F450_CLASS,
    SEA_LEVEL_AIR_DENSITY_KG_M3,
    STANDARD_GRAVITY_M_S2,
)
from uavmrta.sim.battery import Battery
from uavmrta.sim.control import CascadedController
from uavmrta.sim.dynamics import AttitudeCommand, GpsNoiseParams, GustParams, MultirotorDynamics

G = STANDARD_GRAVITY_M_S2
RHO = SEA_LEVEL_AIR_DENSITY_KG_M3
AF = F450_CLASS
DT = 0.02
#: Four 10-inch (0.254 m) props: 4 pi (0.127 m)^2 = 0.2027 m^2 of disc.
DISC_AREA_M2 = 4 * math.pi * 0.127**2
#: 3S pack: 11.1 V nominal, 3 x 5 mOhm.
PACK_V, PACK_R = 11.1, 0.015


def _momentum_theory_hover_w() -> float:
    """Electrical hover power: T^1.5 / sqrt(2 rho A) / FoM / eta, T = m g."""
    thrust = AF.mass_kg * G
    ideal = thrust**1.5 / math.sqrt(2.0 * RHO * DISC_AREA_M2)
    return ideal / AF.figure_of_merit / AF.drivetrain_efficiency


def _pack_power_w(load_w: float) -> float:
    """Power the pack gives up for a terminal load: V I with V I - R I^2 = load."""
    current = (PACK_V - math.sqrt(PACK_V**2 - 4.0 * PACK_R * load_w)) / (2.0 * PACK_R)
    return PACK_V * current


def _battery() -> Battery:
    return Battery(
        1,
        AF.battery_capacity_wh,
        nominal_voltage_v=AF.battery_nominal_voltage_v,
        internal_resistance_ohm=AF.battery_internal_resistance_ohm,
    )


def _level_flight_power_w(airspeed_m_s: float) -> float:
    """Electrical power in steady level flight at an airspeed: thrust trimmed against drag."""
    drag = AF.linear_drag_kg_s * airspeed_m_s + AF.quadratic_drag_kg_m * airspeed_m_s**2
    specific_thrust = math.hypot(G, drag / AF.mass_kg)
    return float(RotaryWingPower().update([[airspeed_m_s, 0.0, 0.0]], [specific_thrust])[0])


def test_hover_power_is_momentum_theory_over_figure_of_merit_and_drivetrain() -> None:
    assert AF.disc_area_m2 == pytest.approx(DISC_AREA_M2, rel=1e-12)
    expected = _momentum_theory_hover_w()
    assert hover_power_w() == pytest.approx(expected, rel=1e-9)
    # 14.7 N on 0.203 m^2: 80.1 W ideal, / 0.6 / 0.8 = 166.8 W. Zeng et al.'s 0.503 m^2 rotor
    # scaled to 1.5 kg gave 106 W of shaft power.
    assert hover_power_w() == pytest.approx(166.8, abs=0.1)


def test_sixty_seconds_of_hover_draws_that_power_plus_the_pack_losses() -> None:
    dyn = MultirotorDynamics(
        [[0.0, 0.0, 10.0]], np.random.default_rng(0), gps=GpsNoiseParams.perfect()
    )
    power, battery = RotaryWingPower(), _battery()
    hover = AttitudeCommand.hover([0.0])
    for _ in range(round(60.0 / DT)):
        s = dyn.update(hover, DT)
        battery.update(power.update(s.velocity - s.wind, s.specific_thrust, s.landed), DT)
    assert s.position[0, 2] == pytest.approx(10.0, abs=1e-9)  # it did hover
    load_wh = _momentum_theory_hover_w() * 60.0 / 3600.0
    expected_wh = _pack_power_w(_momentum_theory_hover_w()) * 60.0 / 3600.0
    assert battery.energy_used_wh[0] == pytest.approx(expected_wh, rel=1e-6)
    # I^2 R of 15.3 A through 15 mOhm: 2.1 % above the load, 2.84 Wh rather than 2.78 Wh.
    assert 1.015 * load_wh < battery.energy_used_wh[0] < 1.03 * load_wh


def test_terminal_speed_at_the_tilt_limit_balances_thrust_and_drag() -> None:
    # Level flight at the tilt limit: the thrust's horizontal part m g tan(theta) equals the
    # drag m k_r V + 0.5 rho S_FP V^2; solve the quadratic for V.
    a, b = AF.quadratic_drag_kg_m, AF.linear_drag_kg_s
    push = AF.mass_kg * G * math.tan(AF.max_tilt_rad)
    expected = (-b + math.sqrt(b * b + 4.0 * a * push)) / (2.0 * a)
    assert 12.0 < expected < 20.0  # 14.0 m/s: an F450 on 30 deg of tilt
    dyn = MultirotorDynamics(
        [[0.0, 0.0, 50.0]], np.random.default_rng(0), gps=GpsNoiseParams.perfect()
    )
    command = AttitudeCommand(np.zeros(1), np.full(1, 2.0), np.zeros(1), np.zeros(1))
    for _ in range(round(60.0 / DT)):
        s = dyn.update(command, DT)
    speed = float(np.linalg.norm(s.velocity[0]))
    assert speed == pytest.approx(expected, rel=1e-3)
    # The power model charges exactly the work the thrust does against that drag.
    shaft = RotaryWingPower().update(s.velocity, s.specific_thrust)[0] * AF.drivetrain_efficiency
    induced = AF.induced_power_factor * ideal_induced_power_w(
        speed, s.specific_thrust[0] * AF.mass_kg, AF.disc_area_m2
    )
    profile = hover_power_w() * AF.drivetrain_efficiency - AF.induced_power_factor * float(
        ideal_induced_power_w(0.0, AF.weight_n, AF.disc_area_m2)
    )
    assert shaft - induced - profile == pytest.approx(push * speed, rel=1e-3)


def test_energy_per_metre_rises_with_headwind() -> None:
    ground_speed = 5.0  # the default cruise
    headwinds = np.arange(0.0, 8.01, 0.5)
    battery = _battery()
    per_metre = [
        float(battery.drawn_power_w(_level_flight_power_w(ground_speed + w))) / ground_speed
        for w in headwinds
    ]
    assert np.all(np.diff(per_metre) > 0.0)
    # A 6 m/s headwind costs a quarter more per metre (the old model had it 3-10 % cheaper).
    assert per_metre[12] / per_metre[0] == pytest.approx(1.25, abs=0.03)


def _flown_energy_per_metre_wh(headwind_m_s: float) -> float:
    """Fly east at the default 5 m/s cruise into a steady headwind; return the battery energy
    per metre between x = 50 m and x = 250 m, Wh/m (take-off and braking left out)."""
    wind = GustParams(mean_wind_enu_m_s=(-headwind_m_s, 0.0, 0.0))
    dyn = MultirotorDynamics(
        [[0.0, 0.0, 20.0]], np.random.default_rng(0), wind=wind, gps=GpsNoiseParams.perfect()
    )
    ctl, power, battery = CascadedController(1), RotaryWingPower(), _battery()
    target = np.array([[300.0, 0.0, 20.0]])
    s, gates = dyn.state(), {}
    while len(gates) < 2:
        c = ctl.update(s.measured_position, s.measured_velocity, s.attitude[:, 2], target, DT)
        s = dyn.update(c.command, DT)
        battery.update(power.update(s.velocity - s.wind, s.specific_thrust, s.landed), DT)
        for gate in (50.0, 250.0):
            if s.position[0, 0] >= gate and gate not in gates:
                gates[gate] = float(battery.energy_used_wh[0])
        assert s.time_s < 300.0
    return (gates[250.0] - gates[50.0]) / 200.0


def test_flown_energy_per_metre_rises_with_headwind() -> None:
    # The same check as above, flown by the controller through the dynamics: the drag the
    # dynamics apply is the drag the battery pays for. (The earlier model flew the bundled
    # MinSum plan on 3-10 % less energy in a 6 m/s wind than in calm air.)
    per_metre = [_flown_energy_per_metre_wh(w) for w in (0.0, 2.0, 4.0, 6.0, 8.0)]
    assert np.all(np.diff(per_metre) > 0.0)
    assert per_metre[3] > 1.15 * per_metre[0]


def test_power_at_ten_metres_per_second_against_hover_is_in_the_published_range() -> None:
    # Small quadrotors cruise near hover power: the 3DR Solo draws 0.8x its hover current in
    # level cruise (ArduPilot forum, "Feedback needed: your power consumption in hover, climb,
    # cruise, descent", 2018), and the helicopter-theory models fitted to flights (Liu et al.
    # 2017, IRIS+; Zeng et al. 2019) keep 10 m/s within about +-20 % of hover. Tested: 0.8-1.25.
    ratio = _level_flight_power_w(10.0) / hover_power_w()
    assert 0.8 <= ratio <= 1.25
    assert ratio == pytest.approx(1.16, abs=0.01)


def test_hover_endurance_on_the_default_pack_with_a_reserve_is_realistic() -> None:
    # Land with 20 % left (the usual LiPo guidance, and near ArduPilot's and PX4's low-battery
    # failsafes): F450 builds of 1.4-1.6 kg on 3S 5000 mAh report 12-18 min of hover.
    usable_wh = 0.8 * AF.battery_capacity_wh
    drawn = float(_battery().drawn_power_w(hover_power_w()))
    minutes = usable_wh / drawn * 60.0
    assert 12.0 <= minutes <= 18.0
    assert minutes == pytest.approx(15.6, abs=0.1)
