"""QGC WPL 110 files load with pymavlink's waypoint loader, home first, as the mission items."""

from __future__ import annotations

from pymavlink import mavwp

from uavmrta.export import mission_items, write_wpl_files


def test_files_load_with_pymavlink(circles_source, laugui_source, tmp_path):
    for source in (laugui_source, circles_source):
        paths = write_wpl_files(source, tmp_path / source.mission.name)
        assert [p.stem for p in paths] == [r.robot_id for r in source.routes]
        for path, route in zip(paths, source.routes, strict=True):
            assert path.read_text().startswith("QGC WPL 110\n")
            loader = mavwp.MAVWPLoader()
            items = mission_items(source, route)
            assert loader.load(str(path)) == 1 + len(items)
            home = loader.wp(0)
            lat, lon, alt = source.home(route)
            assert (home.seq, home.current, home.frame, home.command) == (0, 1, 0, 16)
            assert abs(home.x - lat) < 1e-7 and abs(home.y - lon) < 1e-7
            assert abs(home.z - alt) < 1e-5
            for n, item in enumerate(items, start=1):
                wp = loader.wp(n)
                assert (wp.seq, wp.current, wp.autocontinue) == (n, 0, 1)
                assert (wp.command, wp.frame) == (item.command, item.frame)
                assert abs(wp.x - item.lat_deg) < 1e-7 and abs(wp.y - item.lon_deg) < 1e-7
                assert abs(wp.z - item.alt_m) < 1e-5
            loiters = [loader.wp(n) for n in range(loader.count()) if loader.wp_is_loiter(n)]
            entry = next(
                r for r in source.plan.to_document()["robots"] if r["id"] == route.robot_id
            )
            assert len(loiters) == len(entry["stops"])
            assert all(wp.param1 == 1 and wp.param3 < 0 for wp in loiters)
