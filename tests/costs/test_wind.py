"""Wind at plan time: leg energy factors, airspeed margins and the legs a wind forbids."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from uavmrta.costs import site_costs
from uavmrta.costs.flight import level_power_w
from uavmrta.costs.wind import (
    Wind,
    max_airspeed_m_s,
    needed_airspeed_m_s,
    priced_transit,
    require_flyable,
    wind_check,
    wind_leg_factors,
)
from uavmrta.errors import InfeasibleError
from uavmrta.mission.airframe import F450_CLASS

EAST, NORTH = np.array([1.0, 0.0]), np.array([0.0, 1.0])


def _cross(make_tiny, connectivity=4, robot="{id: r1, sensors: [m1, m2]}"):
    # depot in the south-west corner; "e" due east of it, "n" due north: straight 4-cell legs.
    return make_tiny(
        "\n".join(["....."] * 5),
        [
            "{id: d, cell: [0, 0], depot: true}",
            "{id: e, cell: [4, 0], measurements: [m1]}",
            "{id: n, cell: [0, 4], measurements: [m2]}",
        ],
        [robot],
        connectivity=connectivity,
    )


def test_max_airspeed_is_where_tilted_thrust_meets_drag():
    v = max_airspeed_m_s(F450_CLASS)
    assert v == pytest.approx(13.96, abs=0.01)  # docs/simulation.md: 14.0 m/s at 30 deg
    assert F450_CLASS.drag_n(v) == pytest.approx(
        F450_CLASS.weight_n * math.tan(F450_CLASS.max_tilt_rad), rel=1e-9
    )
    steeper = replace(F450_CLASS, max_tilt_rad=math.radians(35.0))
    assert max_airspeed_m_s(steeper) > v


def test_needed_airspeed_head_tail_and_cross():
    wind = Wind(4.0, 90.0)  # from the east: the air moves west
    assert needed_airspeed_m_s(5.0, EAST, wind) == pytest.approx(9.0)  # into the wind
    assert needed_airspeed_m_s(5.0, -EAST, wind) == pytest.approx(1.0)  # with it
    cross = needed_airspeed_m_s(5.0, np.stack([NORTH, -NORTH]), wind)
    np.testing.assert_allclose(cross, [math.hypot(5.0, 4.0)] * 2)  # same both ways


def test_calm_air_gives_exactly_one(make_tiny):
    mission = _cross(make_tiny)
    energy, margin = wind_leg_factors(mission, site_costs(mission), Wind(0.0, 123.0))
    assert np.array_equal(energy, np.ones((1, 3, 3)))
    assert np.array_equal(margin, np.zeros((1, 3, 3)))
    assert wind_check(mission, site_costs(mission), Wind(0.0, 0.0)) == []


def test_headwind_leg_costs_more_than_a_crosswind_one(make_tiny):
    mission = _cross(make_tiny)
    energy, margin = wind_leg_factors(mission, site_costs(mission), Wind(4.0, 90.0))
    d, e, n = 0, 1, 2
    calm = level_power_w(F450_CLASS, 5.0)
    along = (level_power_w(F450_CLASS, 9.0) + level_power_w(F450_CLASS, 1.0)) / (2 * calm)
    assert energy[0, d, e] == pytest.approx(along) and along > 1.0
    assert energy[0, d, n] == pytest.approx(level_power_w(F450_CLASS, math.hypot(5, 4)) / calm)
    assert energy[0, d, e] > energy[0, d, n] > 1.0
    assert margin[0, d, e] == pytest.approx(9.0 / max_airspeed_m_s(F450_CLASS))


def test_crosswind_from_either_side_prices_the_same(make_tiny):
    mission = _cross(make_tiny)
    costs = site_costs(mission)
    east = wind_leg_factors(mission, costs, Wind(6.0, 90.0))
    west = wind_leg_factors(mission, costs, Wind(6.0, 270.0))
    for a, b in zip(east, west, strict=True):
        np.testing.assert_allclose(a[0, 0, 2], b[0, 0, 2])  # the north leg, crosswind


def test_factor_matrices_are_symmetric(make_tiny):
    mission = make_tiny(
        "\n".join([".......", "..##...", "..#....", ".......", "...#..."]),
        [
            "{id: d, cell: [0, 0], depot: true}",
            "{id: a, cell: [6, 4], measurements: [m1]}",
            "{id: b, cell: [4, 2], measurements: [m2]}",
            "{id: c, cell: [6, 0], measurements: [m1]}",
        ],
        ["{id: r1, sensors: [m1, m2]}", "{id: r2, sensors: [m1], speed: 3}"],
        connectivity=8,
    )
    energy, margin = wind_leg_factors(mission, site_costs(mission), Wind(5.0, 37.0))
    np.testing.assert_array_equal(energy, energy.transpose(0, 2, 1))
    np.testing.assert_array_equal(margin, margin.transpose(0, 2, 1))
    off = ~np.eye(4, dtype=bool)
    assert np.all(energy[:, off] > 1.0) and np.all(margin[:, off] > 0.0)
    assert not np.allclose(energy[0], energy[1])  # each robot at its own cruise speed


def test_a_wind_above_the_airspeed_refuses_naming_the_leg(make_tiny):
    mission = _cross(make_tiny)
    costs = site_costs(mission)
    wind = Wind(9.5, 90.0)  # into it: 14.5 m/s > 13.96; across it: 10.7 m/s, 77 %
    problems = wind_check(mission, costs, wind)
    refused = [p for p in problems if p.severity == "refuse"]
    assert [(p.robot, p.origin, p.target) for p in refused] == [("r1", "d", "e"), ("r1", "e", "n")]
    assert refused[0].needed_m_s == pytest.approx(14.5)
    with pytest.raises(InfeasibleError) as info:
        require_flyable(mission, costs, wind)
    message = str(info.value)
    assert "robot r1 leg d - e: needs 14.50 m/s of airspeed, the airframe holds 13.96" in message
    assert "leg d - n" not in message  # a crosswind leg within the margin is not named
    assert len(message.splitlines()) == 3  # the reason, then one line per leg


def test_a_marginal_wind_warns_on_the_inspection_contour(make_tiny):
    mission = _cross(make_tiny, robot="{id: r1, sensors: [m1, m2], speed: 3}")
    costs = site_costs(mission)
    lines = require_flyable(mission, costs, Wind(10.0, 0.0))  # legs 13 m/s, 93 %
    assert lines[0].startswith("a wind of 10 m/s from 0 deg is beyond 80%")
    assert any("robot r1 leg d - n: needs 13.00 m/s" in line for line in lines)
    # On the contour, every heading at the 2 m/s inspection speed: 12 m/s, 86 %.
    assert any("robot r1 inspection of n: needs 12.00 m/s" in line for line in lines[1:])
    assert require_flyable(mission, costs, Wind(3.0, 0.0)) == []


def test_a_robot_is_checked_only_on_legs_it_may_fly(make_tiny):
    mission = make_tiny(
        "\n".join(["....."] * 5),
        [
            "{id: d, cell: [0, 0], depot: true}",
            "{id: e, cell: [4, 0], measurements: [m1]}",
            "{id: n, cell: [0, 4], measurements: [m2]}",
        ],
        ["{id: r1, sensors: [m2]}", "{id: r2, sensors: [m1]}"],
    )
    problems = wind_check(mission, site_costs(mission), Wind(9.5, 90.0))
    assert {(p.robot, p.origin, p.target) for p in problems if p.severity == "refuse"} == {
        ("r2", "d", "e")
    }


@pytest.mark.parametrize("speed", [-1.0, 40.5, math.nan, math.inf])
def test_wind_speed_is_checked(speed):
    with pytest.raises(ValueError, match="wind speed"):
        Wind(speed, 0.0)


def test_wind_direction_is_checked():
    with pytest.raises(ValueError, match="direction"):
        Wind(3.0, math.nan)
    np.testing.assert_allclose(Wind(2.0, 90.0).velocity_en_m_s, [-2.0, 0.0], atol=1e-12)


def test_priced_transit_scales_and_keeps_unreachable():
    cost = np.array([[[0.0, 4.0, np.inf], [4.0, 0.0, 2.0], [np.inf, 2.0, 0.0]]])
    factor = np.full((1, 3, 3), 1.5)
    priced = priced_transit(cost, factor)
    assert priced[0, 0, 1] == 6.0 and np.isinf(priced[0, 0, 2])
    with pytest.raises(ValueError):
        priced_transit(cost, factor[:, :2])
