"""Rotary-wing power (Zeng, Xu & Zhang 2019 and the airframe model) and the battery counter."""

from __future__ import annotations

import numpy as np
import pytest

from uavmrta.costs.power import (
    ZENG2019_TABLE1,
    RotaryWingPower,
    level_flight_power_w,
)
from uavmrta.mission.airframe import F450_CLASS, STANDARD_GRAVITY_M_S2
from uavmrta.sim.battery import Battery

G = STANDARD_GRAVITY_M_S2


def test_table1_constants_and_hover_power() -> None:
    p = ZENG2019_TABLE1
    assert p.blade_profile_power_w == pytest.approx(79.86, abs=0.01)
    assert p.induced_power_w == pytest.approx(88.63, abs=0.01)
    assert p.tip_speed_m_s == pytest.approx(120.0)
    assert p.mean_induced_velocity_m_s == pytest.approx(4.03, abs=0.005)
    assert level_flight_power_w(0.0) == pytest.approx(168.5, abs=0.1)


def test_power_is_lowest_at_a_moderate_speed() -> None:
    v = np.linspace(0.0, 30.0, 601)
    p = level_flight_power_w(v)
    v_min = v[np.argmin(p)]
    assert 8.0 < v_min < 13.0  # Zeng et al. report ~10 m/s for max endurance
    assert p.min() < 0.8 * p[0]
    assert p[-1] > p[0]  # parasite power dominates at high speed


def test_mass_scaling_follows_w_to_the_three_halves() -> None:
    light = ZENG2019_TABLE1.scaled_to_mass(1.0)
    ratio = (1.0 * G / 20.0) ** 1.5
    assert light.hover_power_w == pytest.approx(ZENG2019_TABLE1.hover_power_w * ratio)
    assert light.mean_induced_velocity_m_s < ZENG2019_TABLE1.mean_induced_velocity_m_s


def test_climb_and_take_off_cost_more_than_hover() -> None:
    model = RotaryWingPower()
    af = F450_CLASS
    hover = model.update([[0.0, 0.0, 0.0]])[0]
    climb = model.update([[0.0, 0.0, 2.0]])[0]
    take_off = model.update([[0.0, 0.0, 2.0]], specific_thrust=[G + 4.0])[0]
    descent = model.update([[0.0, 0.0, -2.0]])[0]
    drag = af.drag_n(2.0) * 2.0
    # + W V_z and the drag of the vertical airspeed, through the drivetrain.
    assert climb == pytest.approx(hover + (af.weight_n * 2.0 + drag) / af.drivetrain_efficiency)
    assert take_off > climb > hover
    assert descent == pytest.approx(hover + drag / af.drivetrain_efficiency)  # none recovered
    assert model.update([[0.0, 0.0, 0.0]], landed=[True])[0] == 0.0


def test_battery_energy_is_monotone_and_soc_falls_faster_at_take_off() -> None:
    model = RotaryWingPower()
    battery = Battery(1, capacity_wh=50.0)
    dt = 0.1
    used = [0.0]
    soc = [100.0]
    # 5 s of take-off at 2 m/s with extra thrust, then 5 s hover, then a descent.
    phases = [([0, 0, 2.0], G + 4.0)] * 50 + [([0, 0, 0.0], G)] * 50 + [([0, 0, -1.0], G)] * 50
    for v, thrust in phases:
        step = battery.update(model.update([v], [thrust]), dt)
        assert step[0] >= 0.0
        used.append(float(battery.energy_used_j[0]))
        soc.append(float(battery.soc_percent[0]))
    assert np.all(np.diff(used) >= 0.0)
    assert np.all(np.diff(soc) <= 0.0)
    drop_take_off = soc[0] - soc[50]
    drop_hover = soc[50] - soc[100]
    assert drop_take_off > 1.3 * drop_hover
    assert battery.energy_used_wh[0] == pytest.approx(used[-1] / 3600.0)


def test_battery_draws_the_load_plus_its_internal_losses() -> None:
    battery = Battery(1, 55.5, nominal_voltage_v=11.1, internal_resistance_ohm=0.015)
    battery.update([111.0], 3600.0)  # 10 A at the open-circuit voltage, less the sag
    current = (11.1 - (11.1**2 - 4 * 0.015 * 111.0) ** 0.5) / (2 * 0.015)
    assert current == pytest.approx(10.14, abs=0.01)
    assert battery.energy_used_wh[0] == pytest.approx(111.0 + 0.015 * current**2, rel=1e-9)
    # A load beyond the pack's maximum V^2 / 4R draws the current of that maximum.
    assert battery.drawn_power_w(1e6) == pytest.approx(11.1 * 11.1 / (2 * 0.015))


def test_battery_ignores_negative_power_and_depletes() -> None:
    battery = Battery(2, capacity_wh=[1.0, 10.0], initial_soc_percent=50.0, efficiency=0.8)
    assert battery.soc_percent.tolist() == [50.0, 50.0]
    battery.update([-100.0, -100.0], 10.0)
    assert battery.energy_used_j.tolist() == [0.0, 0.0]
    battery.update([100.0, 100.0], 14.4)  # 0.4 Wh shaft = 0.5 Wh electrical
    assert battery.soc_percent == pytest.approx([0.0, 45.0])
    assert battery.depleted.tolist() == [True, False]
    with pytest.raises(ValueError):
        Battery(1, capacity_wh=0.0)


def test_compiled_power_matches_the_numpy_reference() -> None:
    rng = np.random.default_rng(6)
    model = RotaryWingPower()
    v = rng.normal(0.0, 8.0, (300, 3))
    thrust = rng.uniform(-1.0, 20.0, 300)
    landed = rng.random(300) < 0.2
    for args in ((v,), (v, thrust), (v, thrust, landed), (v, None, landed)):
        np.testing.assert_allclose(model.update(*args), model.update_numpy(*args), rtol=1e-12)
