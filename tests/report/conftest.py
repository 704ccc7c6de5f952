"""One `uavmrta run` of the bundled example, shared by the report tests (it takes a minute)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from uavmrta.report.experiment import run_experiments


@pytest.fixture(scope="session")
def run_dir(tmp_path_factory, laugui) -> Path:
    out = tmp_path_factory.mktemp("run")
    run_experiments(laugui, out, seed=0, cost_model="transit")
    return out


@pytest.fixture(scope="session")
def summary(run_dir) -> dict:
    return json.loads((run_dir / "summary.json").read_text())


@pytest.fixture(scope="session")
def flight_summary(tmp_path_factory, laugui) -> dict:
    """`uavmrta run` as the quick start runs it: flight costs (the default)."""
    out = tmp_path_factory.mktemp("run-flight")
    return run_experiments(laugui, out, seed=0)
