"""Fixtures of the export tests: the plans they export, each read for export once a session."""

from __future__ import annotations

import pytest
from export_helpers import CIRCLES_MISSION, GOLDEN_PLAN

from uavmrta.export import ExportSource, load_export_source
from uavmrta.mission import parse_mission
from uavmrta.planning.planner import plan_mission


@pytest.fixture(scope="session")
def laugui_source() -> ExportSource:
    """The golden MinMax plan of the bundled example, read for export."""
    return load_export_source(GOLDEN_PLAN)


@pytest.fixture(scope="session")
def circles_source(tmp_path_factory: pytest.TempPathFactory) -> ExportSource:
    """A MinMax plan of a 12 x 10 mission with two circular obstacles, read for export."""
    mission = parse_mission(CIRCLES_MISSION, source="circles.yaml")
    path = tmp_path_factory.mktemp("circles") / "circles.plan.json"
    plan_mission(mission, objective="minmax", seed=0).save(path)
    return load_export_source(path)
