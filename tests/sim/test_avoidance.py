"""Collision avoidance (eqs. 15-16): magnitude, range, direction, obstacles, head-on flights."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from uavmrta.mission.geo import GeoOrigin, enu_to_geodetic, separation_m
from uavmrta.sim.avoidance import (
    GOAL_PUSH_M_S,
    clip_push_to_free,
    inside_another_sphere,
    repulsion_magnitude,
    repulsive_velocity,
    repulsive_velocity_geodetic,
)
from uavmrta.sim.control import CascadedController
from uavmrta.sim.dynamics import GpsNoiseParams, MultirotorDynamics

ORIGIN = GeoOrigin(49.44, 1.09, 100.0)
D_BAR = 10.0
V_BAR = 10.0


@dataclass(frozen=True)
class _Circle:
    east: float
    north: float
    radius: float


def test_magnitude_follows_eq_16() -> None:
    d = np.array([0.0, 2.5, 5.0, 7.5, 9.999])
    expected = V_BAR * np.cos(np.pi * d / (2 * D_BAR))
    assert repulsion_magnitude(d, D_BAR, V_BAR) == pytest.approx(expected)
    assert repulsion_magnitude(5.0, D_BAR, V_BAR) == pytest.approx(V_BAR * math.cos(math.pi / 4))
    assert repulsion_magnitude([10.0, 10.5, 1e4], D_BAR, V_BAR).tolist() == [0.0, 0.0, 0.0]


def test_pair_repulsion_magnitude_direction_and_range() -> None:
    for gap in (2.0, 6.0, 9.0):
        p = np.array([[0.0, 0.0, 20.0], [gap * 0.6, gap * 0.8, 20.0]])
        v = repulsive_velocity(p, ORIGIN, D_BAR, V_BAR)
        # D_ij is the haversine distance of the fixes (eq. 15), within ~0.1 % of the ENU gap.
        lat, lon, alt = enu_to_geodetic(p[:, 0], p[:, 1], p[:, 2], ORIGIN)
        d_ij = float(separation_m(lat[0], lon[0], alt[0], lat[1], lon[1], alt[1]))
        assert d_ij == pytest.approx(gap, rel=2e-3)
        expected = V_BAR * math.cos(math.pi * d_ij / (2 * D_BAR))
        assert np.linalg.norm(v[0]) == pytest.approx(expected, rel=1e-9)
        assert v[0] / np.linalg.norm(v[0]) == pytest.approx([-0.6, -0.8, 0.0], abs=1e-9)
        assert v[1] == pytest.approx(-v[0])
    far = np.array([[0.0, 0.0, 20.0], [8.0, 0.0, 26.5]])  # 10.4 m in 3-D: outside D-bar
    assert np.all(repulsive_velocity(far, ORIGIN, D_BAR, V_BAR) == 0.0)


def test_altitude_difference_counts_as_eq_15() -> None:
    p = np.array([[0.0, 0.0, 20.0], [0.0, 0.0, 26.0]])  # 6 m straight above
    v = repulsive_velocity(p, ORIGIN, D_BAR, V_BAR)
    assert v[0] == pytest.approx([0.0, 0.0, -V_BAR * math.cos(math.pi * 0.3)], abs=1e-4)


def test_contributions_add_and_per_robot_thresholds_apply() -> None:
    p = np.array([[0.0, 0.0, 10.0], [5.0, 0.0, 10.0], [-5.0, 0.0, 10.0]])
    v = repulsive_velocity(p, ORIGIN, D_BAR, V_BAR)
    assert np.linalg.norm(v[0]) < 1e-6  # symmetric neighbours cancel
    # r_2 guards only 3 m: it no longer pushes r_0, so r_1 wins and pushes r_0 west.
    v = repulsive_velocity(p, ORIGIN, [D_BAR, D_BAR, 3.0], V_BAR)
    assert v[0, 0] < -1.0
    v = repulsive_velocity(p, ORIGIN, D_BAR, V_BAR, active=[True, True, False])
    assert v[0, 0] < -1.0 and np.all(v[2] == 0.0)


def test_geodetic_input_gives_the_same_field() -> None:
    rng = np.random.default_rng(1)
    p = rng.uniform([-15, -15, 5], [15, 15, 15], size=(12, 3))
    lat, lon, alt = enu_to_geodetic(p[:, 0], p[:, 1], p[:, 2], ORIGIN)
    a = repulsive_velocity(p, ORIGIN, D_BAR, V_BAR)
    b = repulsive_velocity_geodetic(lat, lon, alt, ORIGIN, D_BAR, V_BAR)
    assert np.abs(a).max() > 1.0
    assert a == pytest.approx(b, abs=1e-6)


def test_obstacle_pushes_away_from_its_edge() -> None:
    p = np.array([[30.0, 0.0, 10.0], [0.0, 40.0, 10.0], [0.0, 0.0, 10.0]])
    obstacles = [_Circle(east=20.0, north=0.0, radius=6.0)]  # edge 4 m from UAV 0
    v = repulsive_velocity(p, ORIGIN, D_BAR, V_BAR, obstacles=obstacles)
    assert v[0, 0] == pytest.approx(V_BAR * math.cos(math.pi * 4.0 / 20.0), rel=1e-2)
    assert v[0, 1:] == pytest.approx([0.0, 0.0], abs=1e-9)
    assert np.all(v[1] == 0.0)
    # The same obstacle as an (M, 3) array of east, north, radius.
    w = repulsive_velocity(p, ORIGIN, D_BAR, V_BAR, obstacles=np.array([[20.0, 0.0, 6.0]]))
    assert np.array_equal(v, w)


def test_coincident_uavs_are_parted_deterministically() -> None:
    p = np.array([[0.0, 0.0, 10.0], [0.0, 0.0, 10.0]])
    v = repulsive_velocity(p, ORIGIN, D_BAR, V_BAR)
    assert v[0, 0] == pytest.approx(-V_BAR) and v[1, 0] == pytest.approx(V_BAR)


def _head_on(lateral_offset: float, avoid: bool, gps: GpsNoiseParams, seed: int = 0):
    dt = 0.02
    start = np.array([[-40.0, 0.0, 10.0], [40.0, lateral_offset, 10.0]])
    target = np.array([[40.0, 0.0, 10.0], [-40.0, lateral_offset, 10.0]])
    dyn = MultirotorDynamics(start, np.random.default_rng(seed), gps=gps)
    ctl = CascadedController(2)
    s = dyn.state()
    min_sep = min_measured_sep = np.inf
    for _ in range(round(50.0 / dt)):
        rep = repulsive_velocity(s.measured_position, ORIGIN, D_BAR, V_BAR) if avoid else None
        out = ctl.update(
            s.measured_position,
            s.measured_velocity,
            s.attitude[:, 2],
            target,
            dt,
            velocity_offset=rep,
        )
        s = dyn.update(out.command, dt)
        min_sep = min(min_sep, float(np.linalg.norm(s.position[0] - s.position[1])))
        gap = float(np.linalg.norm(s.measured_position[0] - s.measured_position[1]))
        min_measured_sep = min(min_measured_sep, gap)
    return min_sep, min_measured_sep, np.linalg.norm(s.position - target, axis=1)


def test_head_on_uavs_keep_their_separation_and_still_arrive() -> None:
    min_sep, _, _ = _head_on(1.0, avoid=False, gps=GpsNoiseParams.perfect())
    assert min_sep < 1.5  # without the field they (nearly) collide
    min_sep, _, final_error = _head_on(1.0, avoid=True, gps=GpsNoiseParams.perfect())
    assert min_sep > 3.5
    assert np.all(final_error < 0.5)  # they slid past each other
    # Exactly head-on, the field stops them facing each other (a known APF equilibrium).
    min_sep, _, final_error = _head_on(0.0, avoid=True, gps=GpsNoiseParams.perfect())
    assert min_sep > 3.5 and np.all(final_error > 30.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_head_on_with_gps_noise_keeps_the_measured_separation(seed: int) -> None:
    # The field acts on the fixes, so it is their distance it keeps; the true distance then
    # differs by the two receivers' unshared errors (metres for an M8-class receiver).
    min_sep, min_measured_sep, _ = _head_on(0.0, avoid=True, gps=GpsNoiseParams(), seed=seed)
    assert min_measured_sep > 2.5
    assert min_sep > 1.0


def test_compiled_field_matches_the_numpy_path_from_the_same_fixes() -> None:
    rng = np.random.default_rng(7)
    origin = GeoOrigin(49.4944, 0.1079, 0.0)
    p = rng.uniform([0.0, 0.0, 25.0], [40.0, 40.0, 35.0], (12, 3))
    p[3] = p[2]  # coincident pair: parted along east by index on both paths
    obstacles = np.array([[20.0, 20.0, 4.0], [45.0, 10.0, 2.0]])
    active = rng.random(12) < 0.8
    d_bar = rng.uniform(8.0, 12.0, 12)
    fast = repulsive_velocity(p, origin, d_bar, 10.0, obstacles, active)
    lat, lon, alt = enu_to_geodetic(p[:, 0], p[:, 1], p[:, 2], origin)
    ref = repulsive_velocity_geodetic(lat, lon, alt, origin, d_bar, 10.0, obstacles, active)
    assert np.abs(fast).max() > 1.0
    np.testing.assert_allclose(fast, ref, rtol=0.0, atol=1e-6)


def test_a_push_toward_a_wall_or_the_grid_edge_is_clipped() -> None:
    # A 3 x 3 grid of 10 m cells with the east-middle cell blocked. A UAV at the centre of the
    # middle cell, 4 m from the wall, is pushed east (into it) and north; one on the top row is pushed north
    # (off the grid) and west. Only the components pointing into a wall within 4.5 m go.
    blocked = np.zeros((3, 3), dtype=bool)
    blocked[1, 2] = True
    position = np.array([[16.0, 15.0, 30.0], [15.0, 27.0, 30.0], [16.0, 15.0, 30.0]])
    push = np.array([[3.0, 2.0, 0.5], [-1.0, 4.0, 0.0], [-3.0, -2.0, 0.0]])
    clip_push_to_free(position, push, blocked, 10.0, 4.5)
    assert push.tolist() == [[0.0, 2.0, 0.5], [-1.0, 0.0, 0.0], [-3.0, -2.0, 0.0]]


def test_an_obstacle_pushes_a_uav_only_by_what_it_exceeds_at_its_goal() -> None:
    # An obstacle edge at x = 0 (circle of 20 m at x = -20); the goal 5 m from the edge, where
    # the plain field (7.1 m/s) exceeds the 5 m/s the position loop can pull with.
    obstacles = np.array([[-20.0, 0.0, 20.0]])
    goal = np.array([5.0, 0.0, 30.0])
    p = np.array([[5.0, 0.0, 30.0], [5.0, 3.0, 30.0], [2.0, 0.0, 30.0], [8.0, 0.0, 30.0]])
    # One UAV at a time: no UAV-UAV push.
    plain = np.concatenate(
        [repulsive_velocity(q[None], ORIGIN, D_BAR, V_BAR, obstacles) for q in p]
    )
    assert plain[0, 0] > 7.0  # the goal unreachable: the UAV stopped 1.5 m short of it
    rel = np.concatenate(
        [repulsive_velocity(q[None], ORIGIN, D_BAR, V_BAR, obstacles, None, goal[None]) for q in p]
    )
    # At the goal the push is cut to GOAL_PUSH_M_S, which the position loop's integrator
    # holds at zero error; nearer the edge, that plus the field's increase; 3 m farther, none.
    assert rel[0, 0] == pytest.approx(GOAL_PUSH_M_S, abs=1e-4)  # haversine vs ENU
    assert rel[0, 0] < 0.5 * 5.0  # integral clamp: half the 5 m saturation distance x 1/s
    assert rel[2, 0] == pytest.approx(plain[2, 0] - plain[0, 0] + GOAL_PUSH_M_S, abs=1e-4)
    assert rel[2, 0] > GOAL_PUSH_M_S
    assert rel[[0, 2], 1:] == pytest.approx(np.zeros((2, 2)), abs=1e-9)
    assert np.all(rel[3] == 0.0)
    # UAVs still push each other by the plain field, whatever their goals.
    pair = np.array([[0.0, 30.0, 30.0], [4.0, 30.0, 30.0]])
    assert np.array_equal(
        repulsive_velocity(pair, ORIGIN, D_BAR, V_BAR, goals_enu=pair + 50.0),
        repulsive_velocity(pair, ORIGIN, D_BAR, V_BAR),
    )
    with pytest.raises(ValueError, match="goals_enu"):
        repulsive_velocity(p, ORIGIN, D_BAR, V_BAR, obstacles=obstacles, goals_enu=goal)


def test_a_uav_lands_on_a_pad_within_the_field_of_an_obstacle() -> None:
    # The depot's centre, the pad, is 5 m from an obstacle circle's edge: the plain field held
    # the UAV 1.5 m west of it for ever (never within the 1 m arrival tolerance: "timeout";
    # clearance-2 of benchmarks/clearance.py, robot r4, with exact GPS).
    from uavmrta.mission.load import build_mission
    from uavmrta.mission.schema import MissionSpec
    from uavmrta.planning.planner import plan_mission
    from uavmrta.sim.params import SimulationParams
    from uavmrta.sim.simulator import simulate

    spec = MissionSpec.model_validate(
        {
            "name": "pad-by-an-obstacle",
            "map": {
                "size": [10, 10],
                "cell_size": 10.0,
                "georef": {"latitude": 49.49, "longitude": 0.11},
            },
            "obstacles": [{"circle": [7.5, 5.0], "radius": 2.0, "units": "cells"}],
            "measurements": [{"id": "m1"}],
            "sites": [
                {"id": "depot", "cell": [5, 5], "depot": True},
                {"id": "s1", "cell": [2, 2], "measurements": ["m1"]},
            ],
            "robots": [{"id": "r1", "sensors": ["m1"]}],
        }
    )
    plan = plan_mission(build_mission(spec), objective="minmax", seed=0)
    flight = simulate(plan, seed=0, params=SimulationParams(gps=GpsNoiseParams.perfect()))
    robot = flight.summary["robots"]["r1"]
    assert robot["status"] == "mission complete"
    assert robot["flight_time_s"] < 80.0  # 67.8 s; the time limit is 398 s
    assert flight.summary["obstacle_incursion_steps"] == 0
    track = flight.timeseries["r1"]
    assert math.hypot(track.east_m[-1] - 55.0, track.north_m[-1] - 55.0) < 1.0  # on the pad


def test_inside_another_sphere_uses_the_guarding_uavs_radius_and_skips_inactive_ones() -> None:
    # 0 and 1 are 8 m apart, 2 is 12 m from 1, 3 sits on 0 but is inactive (landed).
    p = np.array([[0.0, 0.0, 30.0], [8.0, 0.0, 30.0], [8.0, 12.0, 30.0], [0.0, 0.0, 30.0]])
    assert inside_another_sphere(p, 10.0, [True, True, True, False]).tolist() == [
        True, True, False, False,
    ]  # fmt: skip
    # Pair (i, j) uses r_j's D-bar: with 2 guarding 13 m, 1 is inside its sphere, not 2 in 1's.
    pair = [False, True, True, False]
    assert inside_another_sphere(p, [10.0, 10.0, 13.0, 10.0], pair).tolist() == [
        False, True, False, False,
    ]  # fmt: skip
    assert inside_another_sphere(p, [10.0, 13.0, 10.0, 10.0], pair).tolist() == [
        False, False, True, False,
    ]  # fmt: skip


def test_along_a_clear_segment_an_obstacle_pushes_only_across_it() -> None:
    # Edges 4 m west and 4 m north-east of a UAV flying a segment north: the plain push has a
    # component against the segment (south) that the route-relative one drops.
    obstacles = np.array([[-10.0, 0.0, 6.0], [10.0, 10.0, np.hypot(10.0, 10.0) - 4.0]])
    p = np.array([[0.0, 0.0, 30.0]])
    north = np.array([[0.0, -50.0, 0.0, 50.0]])
    plain = repulsive_velocity(p, ORIGIN, D_BAR, V_BAR, obstacles)
    along = repulsive_velocity(p, ORIGIN, D_BAR, V_BAR, obstacles, None, None, north, 4.5)
    assert plain[0, 1] < -1.0
    assert along[0, 1] == pytest.approx(0.0, abs=1e-12)
    assert along[0, 0] == pytest.approx(plain[0, 0])  # the push across it is kept
    # More than the clearance off the segment (or no segment: NaN), the plain field.
    off = north + np.array([[6.0, 0.0, 6.0, 0.0]])
    assert repulsive_velocity(p, ORIGIN, D_BAR, V_BAR, obstacles, None, None, off, 4.5) == (
        pytest.approx(plain)
    )
    none = np.full((1, 4), np.nan)
    assert repulsive_velocity(p, ORIGIN, D_BAR, V_BAR, obstacles, None, None, none, 4.5) == (
        pytest.approx(plain)
    )
    # UAVs push each other by the plain field whatever their segments.
    pair = np.array([[0.0, 0.0, 30.0], [0.0, 5.0, 30.0]])
    segments = np.array([[0.0, -50.0, 0.0, 50.0], [0.0, 50.0, 0.0, -50.0]])
    assert repulsive_velocity(pair, ORIGIN, D_BAR, V_BAR, (), None, None, segments, 4.5) == (
        pytest.approx(repulsive_velocity(pair, ORIGIN, D_BAR, V_BAR))
    )
    with pytest.raises(ValueError, match="segments_enu"):
        repulsive_velocity(p, ORIGIN, D_BAR, V_BAR, obstacles, None, None, np.zeros((1, 3)))


def test_a_uav_flies_through_a_one_cell_corridor_between_two_obstacle_circles() -> None:
    # The corridor of clearance-2 (benchmarks/clearance.py), MinSum with flight costs, robot r5:
    # the only way south is column 5, between two circles whose edges reach into it. At its
    # mouth their pushes across it cancelled and those along it added up to the 5 m/s pull:
    # the UAV hovered 24 m north of the circles' centres until the time limit ("timeout").
    from uavmrta.mission.load import build_mission
    from uavmrta.mission.schema import MissionSpec
    from uavmrta.planning.planner import plan_mission
    from uavmrta.sim.params import SimulationParams
    from uavmrta.sim.predict import predict_flight
    from uavmrta.sim.simulator import simulate

    spec = MissionSpec.model_validate(
        {
            "name": "one-cell-corridor",
            "map": {
                "size": [11, 16],
                "cell_size": 10.0,
                "georef": {"latitude": 49.49, "longitude": 0.11},
            },
            "obstacles": [
                {"circle": [11.766, 74.114], "radius": 42.727},
                {"circle": [94.396, 78.052], "radius": 38.267},
            ],
            "measurements": [{"id": "m1"}],
            "sites": [
                {"id": "depot", "cell": [5, 14], "depot": True},
                {"id": "s1", "cell": [5, 1], "measurements": ["m1"]},
            ],
            "robots": [{"id": "r1", "sensors": ["m1"]}],
        }
    )
    mission = build_mission(spec)
    assert not mission.grid.blocked[7, 5] and mission.grid.blocked[7, 4:7:2].all()
    plan = plan_mission(mission, objective="minmax", seed=0)
    flight = simulate(plan, seed=0, params=SimulationParams(gps=GpsNoiseParams.perfect()))
    robot = flight.summary["robots"]["r1"]
    assert robot["status"] == "mission complete"
    predicted = predict_flight(plan).robot("r1").time_s  # 103.3 s; flown 103.0 s
    assert robot["flight_time_s"] == pytest.approx(predicted, rel=0.08)
    assert min(flight.timeseries["r1"].north_m) < 20.0  # south of the corridor, at the site
    assert flight.summary["obstacle_incursion_steps"] == 0
