"""The planner's flight costs: stops, take-off and landing, and what a tour's cost means."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavmrta.costs.contour import FourierContour
from uavmrta.costs.flight import (
    LANDING_SPEED_UP,
    contour_length_m,
    flight_costs,
    turn_distance_m,
)
from uavmrta.mission.airframe import DEFAULT_CLIMB_SPEED_M_S, DEFAULT_DESCENT_SPEED_M_S
from uavmrta.mission.load import build_mission
from uavmrta.mission.model import Mission
from uavmrta.mission.schema import MissionSpec


def _mission() -> Mission:
    spec = MissionSpec.model_validate(
        {
            "name": "two-sites",
            "map": {
                "size": [20, 20],
                "cell_size": 10.0,
                "georef": {"latitude": 49.49, "longitude": 0.11},
            },
            "measurements": [{"id": "m1"}],
            "sites": [
                {"id": "depot", "cell": [4, 5], "depot": True},
                {"id": "s1", "cell": [14, 12], "measurements": ["m1"], "radius": 5.0},
                {"id": "s2", "cell": [10, 3], "measurements": ["m1"], "radius": 8.0},
            ],
            "robots": [
                {"id": "r1", "sensors": ["m1"]},
                {"id": "r2", "sensors": ["m1"], "speed": 4.0, "cost_factor": 1.1},
            ],
        }
    )
    return build_mission(spec)


def test_a_circle_turns_its_circumference() -> None:
    circle = FourierContour.circle(6.0)
    assert turn_distance_m(circle) == pytest.approx(2 * math.pi * 6.0, rel=1e-6)


def test_a_square_turns_less_than_its_length() -> None:
    # The target point moves v / d rad/s in bearing, so a contour whose distance varies is
    # turned in less than its length over the speed (the corners are passed faster).
    square = FourierContour.from_polygon(
        np.array([[-5.0, -5.0], [5.0, -5.0], [5.0, 5.0], [-5.0, 5.0]])
    )
    assert turn_distance_m(square) < 0.97 * contour_length_m(square)


def test_depot_stop_is_the_climb_and_the_faster_descent() -> None:
    costs = flight_costs(_mission())
    altitude = 30.0
    expected = altitude / DEFAULT_CLIMB_SPEED_M_S + altitude / (
        LANDING_SPEED_UP * DEFAULT_DESCENT_SPEED_M_S
    )
    assert costs.stop_time_s[0, 0] == pytest.approx(expected)
    assert costs.stop_time_s[0, 0] == pytest.approx(15.0 + 20.0)


def test_estimate_adds_transit_at_the_robot_rates_and_one_stop_per_site() -> None:
    costs = flight_costs(_mission())
    time_s, energy_wh = costs.estimate(1, 30.0, [2, 1])
    t_unit, e_unit = costs.transit_time_s_per_unit[1], costs.transit_energy_wh_per_unit[1]
    assert t_unit == pytest.approx(10.0 / (1.1 * 4.0))
    assert time_s == pytest.approx(30.0 * t_unit + costs.stop_time_s[1, [0, 1, 2]].sum())
    assert energy_wh == pytest.approx(30.0 * e_unit + costs.stop_energy_wh[1, [0, 1, 2]].sum())
    assert costs.stop_time_s[1, 2] == pytest.approx(2 * math.pi * 8.0 / 2.0, rel=1e-6)


def test_service_cost_is_energy_under_minsum_and_time_under_minmax() -> None:
    costs = flight_costs(_mission())
    minsum, minmax = costs.service_cost("minsum"), costs.service_cost("minmax")
    assert minsum[0, 1] == pytest.approx(
        costs.stop_energy_wh[0, 1] / costs.transit_energy_wh_per_unit[0]
    )
    assert minmax[0, 1] == pytest.approx(costs.stop_time_s[0, 1] / costs.transit_time_s_per_unit[0])
    # The power hardly changes between 2 and 5 m/s, so the two units nearly agree.
    assert minsum[0, 1] == pytest.approx(minmax[0, 1], rel=0.02)
    assert minsum[0, 1] != minmax[0, 1]
