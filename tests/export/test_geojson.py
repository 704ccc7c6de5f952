"""GeoJSON: valid for a GeoJSON reader, RFC 7946 order and ring orientation, every feature."""

from __future__ import annotations

import json

import geojson
import numpy as np
from export_helpers import assert_close, grid_box, site_lat_lon

from uavmrta.export import plan_feature_collection, write_geojson
from uavmrta.mission.geo import haversine_m


def signed_area(ring: list[list[float]]) -> float:
    """Return the shoelace signed area of a ring in (x, y) = (lon, lat): > 0 counter-clockwise."""
    xy = np.asarray(ring)
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


def test_round_trips_through_a_geojson_reader(circles_source, laugui_source, tmp_path):
    for source in (laugui_source, circles_source):
        path = write_geojson(source, tmp_path / f"{source.mission.name}.geojson")
        collection = geojson.loads(path.read_text())
        assert collection.is_valid, collection.errors()
        assert isinstance(collection, geojson.FeatureCollection)
        # the reader keeps 6 decimals of a degree (RFC 7946 section 11.2: about 10 cm)
        assert_close(json.loads(geojson.dumps(collection)), json.loads(path.read_text()), tol=1e-6)


def test_sites_are_points_in_lon_lat_order(laugui_source):
    features = plan_feature_collection(laugui_source)["features"]
    sites = [f for f in features if f["properties"]["kind"] == "site"]
    assert [f["properties"]["id"] for f in sites] == [s.id for s in laugui_source.mission.sites]
    for n, feature in enumerate(sites):
        lon, lat = feature["geometry"]["coordinates"]
        assert haversine_m(lat, lon, *site_lat_lon(laugui_source, n)) < 0.01
        site = laugui_source.mission.sites[n]
        props = feature["properties"]
        assert props["radius_m"] == site.radius and props["depot"] is site.is_depot
        assert props["measurements"] == list(site.measurements)
    assert 49 < sites[0]["geometry"]["coordinates"][1] < 50  # latitude second: Le Havre


def test_obstacles_are_closed_counter_clockwise_rings_on_the_circle(circles_source):
    features = plan_feature_collection(circles_source)["features"]
    obstacles = [f for f in features if f["properties"]["kind"] == "obstacle"]
    assert [f["properties"]["radius_m"] for f in obstacles] == [15.0, 6.0]
    for feature, circle in zip(obstacles, circles_source.mission.obstacle_circles, strict=True):
        assert feature["geometry"]["type"] == "Polygon"
        (ring,) = feature["geometry"]["coordinates"]
        assert ring[0] == ring[-1] and len(ring) >= 4
        assert signed_area(ring) > 0.0
        lat, lon, _ = circles_source.geodetic([circle.east], [circle.north], 0.0)
        distances = [haversine_m(la, lo, lat[0], lon[0]) for lo, la in ring]
        assert np.allclose(distances, circle.radius, rtol=0.01)


def test_one_route_per_flying_uav_inside_the_grid(circles_source, laugui_source):
    for source in (laugui_source, circles_source):
        lat0, lat1, lon0, lon1 = grid_box(source)
        features = plan_feature_collection(source)["features"]
        routes = [f for f in features if f["properties"]["kind"] == "route"]
        assert [f["properties"]["robot"] for f in routes] == [r.robot_id for r in source.routes]
        for feature, route in zip(routes, source.routes, strict=True):
            line = feature["geometry"]["coordinates"]
            assert feature["geometry"]["type"] == "LineString" and line[0] == line[-1]
            assert len(line) == 1 + sum(len(leg.waypoints) - 1 for leg in route.legs)
            assert all(lon0 < lo < lon1 and lat0 < la < lat1 for lo, la, _ in line)
            # 3-D: height above the ellipsoid, the ground's plus the UAV's level
            level = source.mission.georef.altitude + route.altitude_m
            assert all(abs(h - level) < 0.05 for _, _, h in line)
            assert feature["properties"]["altitude_m"] == route.altitude_m


def test_blocked_cells_are_counter_clockwise_polygons(laugui_source, circles_source):
    blocked = [
        f
        for f in plan_feature_collection(laugui_source)["features"]
        if f["properties"]["kind"] == "blocked"
    ]
    assert blocked  # Laugui's map has walls
    for feature in blocked:
        (ring,) = feature["geometry"]["coordinates"]
        assert ring[0] == ring[-1] and len(ring) >= 4 and signed_area(ring) > 0.0
    # the circles mission has no blocked cell but its circles: they stay circles
    kinds = [f["properties"]["kind"] for f in plan_feature_collection(circles_source)["features"]]
    assert "blocked" not in kinds and kinds.count("obstacle") == 2
