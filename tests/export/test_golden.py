"""The exports of the bundled example's MinMax plan match the golden files committed beside.

Regenerate them after a deliberate change with ``UAVMRTA_REGEN_GOLDEN=1 python -m pytest
tests/export/test_golden.py``, then read the diff before committing it.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from export_helpers import GOLDEN, assert_close

from uavmrta.export import write_geojson, write_qgc_plans, write_wpl_files

REGENERATE = os.environ.get("UAVMRTA_REGEN_GOLDEN") == "1"


def _compare_dir(written: list[Path], golden_dir: Path, parse: Callable[[str], Any]) -> None:
    if REGENERATE:
        golden_dir.mkdir(parents=True, exist_ok=True)
        for old in golden_dir.iterdir():
            old.unlink()
        for path in written:
            (golden_dir / path.name).write_text(path.read_text())
    assert sorted(p.name for p in written) == sorted(p.name for p in golden_dir.iterdir())
    for path in written:
        assert_close(parse(path.read_text()), parse((golden_dir / path.name).read_text()))


def _wpl_values(text: str) -> list[object]:
    header, *rows = text.splitlines()
    return [header, *([float(v) for v in row.split("\t")] for row in rows)]


def test_qgc_plans_match_the_golden_files(laugui_source, tmp_path):
    written = write_qgc_plans(laugui_source, tmp_path)
    assert [p.name for p in written] == ["r1.plan", "r2.plan", "r3.plan", "r4.plan"]
    _compare_dir(written, GOLDEN / "qgc", json.loads)


def test_wpl_files_match_the_golden_files(laugui_source, tmp_path):
    written = write_wpl_files(laugui_source, tmp_path)
    _compare_dir(written, GOLDEN / "wpl", _wpl_values)


def test_geojson_matches_the_golden_file(laugui_source, tmp_path):
    path = write_geojson(laugui_source, tmp_path / "laugui-minmax.geojson")
    _compare_dir([path], GOLDEN / "geojson", json.loads)
