"""Shared fixtures: the bundled mission, tiny named missions, and random problems."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

# pymavlink fixes its dialect at its first import, whichever test module collects first: the
# package's is MAVLink 2 (`uavmrta.fleet.mavlink.mavutil`), so the tests' is too.
os.environ.setdefault("MAVLINK20", "1")

import pytest

from helpers import tiny_mission
from uavmrta.mission import Mission, example_path, load_mission


@pytest.fixture(scope="session")
def laugui() -> Mission:
    return load_mission(example_path("laugui"))


@pytest.fixture
def make_tiny() -> Callable[..., Mission]:
    return tiny_mission


@pytest.fixture
def examples_dir() -> Path:
    return example_path("laugui").parent
