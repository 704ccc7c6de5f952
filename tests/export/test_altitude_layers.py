"""Altitude layers: one flight level per flying robot, kept when the mission already has them."""

from __future__ import annotations

from dataclasses import replace

import pytest

from uavmrta.mission.layers import layered_altitudes, with_altitudes


def test_each_flying_robot_gets_its_own_level(laugui_source):
    mission = laugui_source.mission
    plain = replace(mission, robots=tuple(replace(r, altitude=None) for r in mission.robots))
    assert layered_altitudes(plain, [2, 0, 3], 5.0) == {2: 30.0, 0: 35.0, 3: 40.0}


def test_levels_already_apart_are_kept(laugui_source):
    mission = with_altitudes(laugui_source.mission, {0: 60.0, 1: 30.0})
    assert layered_altitudes(mission, [0, 1], 5.0) == {0: 60.0, 1: 30.0}
    # too close: re-layered from the lowest
    close = with_altitudes(laugui_source.mission, {0: 33.0, 1: 30.0})
    assert layered_altitudes(close, [0, 1], 5.0) == {0: 30.0, 1: 35.0}


def test_the_exported_mission_flies_the_layers(laugui_source):
    levels = {r.robot: r.altitude_m for r in laugui_source.routes}
    assert {laugui_source.mission.robots[k].altitude for k in levels} == set(levels.values())
    assert layered_altitudes(laugui_source.mission, list(levels), 5.0) == levels  # idempotent


@pytest.mark.parametrize("spacing", [0.0, -1.0, float("nan")])
def test_a_bad_spacing_is_refused(laugui_source, spacing):
    with pytest.raises(ValueError, match="layer spacing"):
        layered_altitudes(laugui_source.mission, [0, 1], spacing)
