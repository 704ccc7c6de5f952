"""QGroundControl .plan files: the structure QGC reads, the waypoints the simulator flies."""

from __future__ import annotations

import itertools
import json

import numpy as np
from export_helpers import CIRCLES_MISSION, grid_box, site_lat_lon

from uavmrta.export import load_export_source, mission_items, qgc_plan, write_qgc_plans
from uavmrta.export.source import (
    CONTOUR_WAYPOINTS,
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_DO_SET_ROI_LOCATION,
    MAV_CMD_DO_SET_ROI_NONE,
    MAV_CMD_NAV_LOITER_TURNS,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
)
from uavmrta.mission.geo import haversine_m


def _plans(source, tmp_path):
    return {p.stem: json.loads(p.read_text()) for p in write_qgc_plans(source, tmp_path)}


def test_each_plan_has_qgcs_structure(laugui_source, tmp_path):
    plans = _plans(laugui_source, tmp_path)
    assert sorted(plans) == ["r1", "r2", "r3", "r4"]
    for plan in plans.values():
        assert plan["fileType"] == "Plan" and plan["version"] == 1
        assert plan["groundStation"] == "QGroundControl"
        mission = plan["mission"]
        assert mission["version"] == 2 and len(mission["plannedHomePosition"]) == 3
        fence = plan["geoFence"]
        assert fence["version"] == 2 and fence["circles"] == [] and fence["polygons"]
        for polygon in fence["polygons"]:
            assert polygon["inclusion"] is False and polygon["version"] == 1
            assert len(polygon["polygon"]) >= 3 and polygon["polygon"][0] != polygon["polygon"][-1]
            assert all(len(vertex) == 2 for vertex in polygon["polygon"])
        assert plan["rallyPoints"] == {"points": [], "version": 2}
        items = mission["items"]
        assert [i["doJumpId"] for i in items] == list(range(1, len(items) + 1))
        for item in items:
            assert item["type"] == "SimpleItem" and item["autoContinue"] is True
            assert len(item["params"]) == 7
        assert mission["globalPlanAltitudeMode"] == 1
        positioned = [i for i in items if i["frame"] != 2]
        assert all(i["frame"] == 3 and i["AltitudeMode"] == 1 for i in positioned)
        assert len({i["params"][6] for i in positioned}) == 1  # one level per UAV
        unplaced = [i for i in items if i["frame"] == 2]
        assert all("Altitude" not in i for i in unplaced)
        assert items[0]["command"] == MAV_CMD_NAV_TAKEOFF
        assert items[-1]["command"] == MAV_CMD_NAV_RETURN_TO_LAUNCH
        assert {i["command"] for i in items[1:-1]} <= {
            MAV_CMD_NAV_WAYPOINT,
            MAV_CMD_NAV_LOITER_TURNS,
            MAV_CMD_DO_CHANGE_SPEED,
            MAV_CMD_DO_SET_ROI_LOCATION,
            MAV_CMD_DO_SET_ROI_NONE,
        }


def test_each_uav_flies_its_own_layer_5_m_apart(laugui_source, tmp_path):
    levels = sorted(
        plan["mission"]["items"][0]["params"][6]
        for plan in _plans(laugui_source, tmp_path).values()
    )
    assert levels == [30.0, 35.0, 40.0, 45.0]
    assert all(b - a >= 5.0 for a, b in itertools.pairwise(levels))


def test_the_cruise_speed_is_set_after_take_off(laugui_source, tmp_path):
    for plan in _plans(laugui_source, tmp_path).values():
        items = plan["mission"]["items"]
        assert items[1]["command"] == MAV_CMD_DO_CHANGE_SPEED
        speed_type, speed, throttle, *_ = items[1]["params"]
        assert (speed_type, speed, throttle) == (1.0, 5.0, -1.0)


def test_the_camera_points_at_every_site_it_inspects(laugui_source, tmp_path):
    plans = _plans(laugui_source, tmp_path)
    for entry in laugui_source.plan.to_document()["robots"]:
        if not entry["stops"]:
            continue
        items = plans[entry["id"]]["mission"]["items"]
        commands = [i["command"] for i in items]
        rois = [n for n, c in enumerate(commands) if c == MAV_CMD_DO_SET_ROI_LOCATION]
        assert len(rois) == len(entry["stops"])
        for n, stop in zip(rois, entry["stops"], strict=True):
            lat, lon = items[n]["params"][4:6]
            assert haversine_m(lat, lon, *site_lat_lon(laugui_source, stop["site"])) < 0.01
            # ROI, inspection speed, the loiter, ROI cancel, cruise speed again
            assert commands[n + 1 : n + 5] == [
                MAV_CMD_DO_CHANGE_SPEED,
                MAV_CMD_NAV_LOITER_TURNS,
                MAV_CMD_DO_SET_ROI_NONE,
                MAV_CMD_DO_CHANGE_SPEED,
            ]
            assert items[n + 1]["params"][1] == 2.0  # the inspection speed


def test_the_fence_covers_the_walls_and_no_flown_waypoint(laugui_source):
    from shapely.geometry import Point

    route = laugui_source.routes[0]
    fence = laugui_source.fence_polygons(route)
    grid = laugui_source.mission.grid
    for y, x in np.argwhere(grid.blocked):
        assert any(p.buffer(1e-6).contains(Point(grid.centre_m((x, y)))) for p in fence)
    for other in laugui_source.routes:
        for leg in other.legs:
            for e, n in leg.waypoints:
                assert not any(p.contains(Point(e, n)) for p in fence)
    assert all(not p.interiors for p in fence)
    # merged: far fewer polygons than cells
    assert len(fence) < int(grid.blocked.sum()) / 4


def test_waypoints_lie_inside_the_grid_and_take_off_at_the_home_pad(laugui_source, tmp_path):
    lat0, lat1, lon0, lon1 = grid_box(laugui_source)
    depot = site_lat_lon(laugui_source, 0)
    for plan in _plans(laugui_source, tmp_path).values():
        home = plan["mission"]["plannedHomePosition"]
        takeoff = plan["mission"]["items"][0]["params"]
        assert haversine_m(home[0], home[1], takeoff[4], takeoff[5]) < 0.01
        # the pads ring the depot at the safety distance (10 m), inside the grid
        assert 9.0 < haversine_m(home[0], home[1], *depot) < 20.0
        for item in plan["mission"]["items"]:
            if item["frame"] == 2:  # no position: speed, ROI cancel, return to launch
                continue
            lat, lon = item["params"][4:6]
            assert lat0 < lat < lat1 and lon0 < lon < lon1


def test_every_stop_is_a_loiter_of_one_turn_around_its_site(laugui_source, tmp_path):
    plans = _plans(laugui_source, tmp_path)
    scales = {"a6": 0.2}  # the simulator shrinks a6's contour to keep 4.5 m off the wall east of it
    for entry in laugui_source.plan.to_document()["robots"]:
        if not entry["stops"]:
            continue
        loiters = [
            i
            for i in plans[entry["id"]]["mission"]["items"]
            if i["command"] == MAV_CMD_NAV_LOITER_TURNS
        ]
        assert [s["site"] for s in entry["stops"]] == [
            laugui_source.mission.site_index(s) for s in entry["sites"]
        ]
        assert len(loiters) == len(entry["stops"])
        for loiter, stop in zip(loiters, entry["stops"], strict=True):
            turns, _, radius, _, lat, lon, _ = loiter["params"]
            site = laugui_source.mission.sites[stop["site"]]
            assert turns == 1.0
            assert np.isclose(-radius, site.radius * scales.get(site.id, 1.0))
            assert haversine_m(lat, lon, *site_lat_lon(laugui_source, stop["site"])) < 0.01


def test_the_waypoints_are_the_simulators(laugui_source):
    for route in laugui_source.routes:
        items = [
            i
            for i in mission_items(laugui_source, route)
            if i.command in (MAV_CMD_NAV_TAKEOFF, MAV_CMD_NAV_LOITER_TURNS, MAV_CMD_NAV_WAYPOINT)
            or i.command == MAV_CMD_NAV_RETURN_TO_LAUNCH
        ]
        flown = np.vstack([leg.waypoints[1:] for leg in route.legs])  # every point after the pad
        located = [*items[1:-1], items[0]]  # the last point is the pad: return to launch
        east, north = flown[:, 0], flown[:, 1]
        lat, lon, _ = laugui_source.geodetic(east, north, 0.0)
        assert len(located) == len(flown)
        for item, a, b in zip(located, lat, lon, strict=True):
            assert haversine_m(item.lat_deg, item.lon_deg, a, b) < 0.01


def test_circular_obstacles_are_exclusion_circles(circles_source, tmp_path):
    plans = _plans(circles_source, tmp_path)
    assert sorted(plans) == ["r1", "r3"]  # r2 has nothing to do
    for plan in plans.values():
        circles = plan["geoFence"]["circles"]
        assert [c["circle"]["radius"] for c in circles] == [15.0, 6.0]
        assert all(c["inclusion"] is False and c["version"] == 1 for c in circles)
        for circle, obstacle in zip(circles, circles_source.mission.obstacle_circles, strict=True):
            lat, lon, _ = circles_source.geodetic([obstacle.east], [obstacle.north], 0.0)
            assert haversine_m(*circle["circle"]["center"], lat[0], lon[0]) < 0.01
        assert plan["mission"]["items"][0]["params"][6] in (25.0, 30.0)  # two layers
        # the ground of the georef: 40 m above the ellipsoid
        assert abs(plan["mission"]["plannedHomePosition"][2] - 40.0) < 0.01
    assert plans["r3"]["mission"]["cruiseSpeed"] == 4.0


def test_a_contour_is_flown_as_waypoints_around_it(tmp_path):
    from uavmrta.costs.clearance import inspection_contour
    from uavmrta.mission import parse_mission
    from uavmrta.planning.planner import plan_mission

    text = CIRCLES_MISSION.replace(
        "{id: c, cell: [1, 8], measurements: [m1]}",
        "{id: c, cell: [1, 8], measurements: [m1], contour: [[-4, -3], [4, -3], [4, 3], [-4, 3]]}",
    )
    mission = parse_mission(text, source="contour.yaml")
    path = tmp_path / "contour.plan.json"
    plan_mission(mission, objective="minmax", seed=0).save(path)
    source = load_export_source(path)
    c = mission.site_index("c")
    (route,) = [r for r in source.routes if any(s[0] == c for s in r.stops)]
    items = [i for i in mission_items(source, route) if i.site == c]
    around = [i for i in items if i.command == MAV_CMD_NAV_WAYPOINT]
    assert len(around) == CONTOUR_WAYPOINTS + 1
    assert (around[0].lat_deg, around[0].lon_deg) == (around[-1].lat_deg, around[-1].lon_deg)
    assert not any(i.command == MAV_CMD_NAV_LOITER_TURNS for i in items)
    contour, _ = inspection_contour(
        mission.grid, mission.sites[c], source.params.contour_clearance_m
    )
    centre = np.array(mission.grid.centre_m(mission.sites[c].cell))
    ref = contour.reference_point(centre)
    curve = contour.point_at(np.linspace(0, 2 * np.pi, 721), centre)
    east_north = [_enu(source, item) for item in around]
    for point in east_north:
        assert np.hypot(*(curve - np.array(point)).T).min() < 0.2  # on the flown contour
    # not a circle: a rectangle's corners are farther from its centre than its sides
    distances = [np.hypot(*(np.array(p) - ref)) for p in east_north]
    assert max(distances) - min(distances) > 1.0
    # counter-clockwise: bearings from the reference point increase
    bearings = np.unwrap([np.arctan2(p[1] - ref[1], p[0] - ref[0]) for p in east_north])
    assert np.all(np.diff(bearings) > 0)


def _enu(source, item):
    from uavmrta.mission.geo import geodetic_to_enu

    e, n, _ = geodetic_to_enu(item.lat_deg, item.lon_deg, 0.0, source.origin)
    return float(e), float(n)


def test_home_is_above_mean_sea_level_by_the_geoid_separation(circles_source, tmp_path):
    shifted = load_export_source(circles_source.path, geoid_separation_m=47.5)
    for route in shifted.routes:
        home = qgc_plan(shifted, route)["mission"]["plannedHomePosition"]
        assert abs(home[2] - (40.0 - 47.5)) < 0.01
