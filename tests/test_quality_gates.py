"""The quality gates CI enforces through this test run: ruff's lint and format, and mypy.

Each runs the pinned tool of the ``test`` extra over the same files as the pre-commit hooks
(.pre-commit-config.yaml), with the configuration in pyproject.toml.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
CHECKED = ["src", "tests", "benchmarks"]

GATES = {
    "ruff check": [sys.executable, "-m", "ruff", "check", "--no-cache", *CHECKED],
    "ruff format": [sys.executable, "-m", "ruff", "format", "--check", "--no-cache", *CHECKED],
    "mypy": [sys.executable, "-m", "mypy"],  # files and strictness from pyproject.toml
}


@pytest.mark.parametrize("gate", sorted(GATES))
def test_gate_passes(gate: str) -> None:
    done = subprocess.run(
        GATES[gate], cwd=ROOT, capture_output=True, text=True, timeout=600, check=False
    )
    report = (done.stdout + done.stderr).strip()
    assert done.returncode == 0, f"{gate} failed:\n{report[-6000:]}"
