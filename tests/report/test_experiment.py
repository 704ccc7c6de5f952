"""`uavmrta run` on the bundled example: numbers against the logs, figures, the HTML report."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest
from PIL import Image


def _rows(path: Path) -> list[dict]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def _transit_series(folder: Path) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Cumulative cost, energy and time over transit legs, recomputed here from legs.csv."""
    series = {}
    legs = [row for row in _rows(folder / "legs.csv") if row.get("kind", "transit") == "transit"]
    for robot in sorted({row["robot"] for row in legs}):
        mine = [row for row in legs if row["robot"] == robot]
        cost = np.cumsum([0.0] + [float(r["planned_cost"]) for r in mine])
        energy = np.cumsum([0.0] + [float(r["energy_wh"]) for r in mine])
        time = np.cumsum([0.0] + [float(r["flight_time_s"]) for r in mine])
        series[robot] = (cost, energy, time)
    return series


@pytest.mark.parametrize(
    ("objective", "column", "key"),
    [
        ("minsum", 1, "energy_vs_cost"),
        ("minmax", 2, "time_vs_cost"),
    ],
)
def test_correlations_match_the_flight_logs(run_dir, summary, objective, column, key):
    series = _transit_series(run_dir / objective / "flight")
    numbers = summary["experiments"][objective]
    assert set(series) == set(numbers["robots"])
    for robot, values in series.items():
        r = np.corrcoef(values[0], values[column])[0, 1]
        assert numbers["robots"][robot]["fits"]["transit"][key]["r"] == pytest.approx(r, abs=1e-9)
        assert numbers["robots"][robot]["planned_cost"] == pytest.approx(values[0][-1])
    pooled = np.corrcoef(
        np.concatenate([v[0] for v in series.values()]),
        np.concatenate([v[column] for v in series.values()]),
    )[0, 1]
    assert numbers["fits"]["transit"][key]["r"] == pytest.approx(pooled, abs=1e-9)
    overall = "transit_energy_cost_r" if objective == "minsum" else "transit_time_cost_r"
    assert summary[overall] == pytest.approx(pooled, abs=1e-9)


def test_totals_and_tasks_match_the_simulation_summary(run_dir, summary):
    for objective in ("minsum", "minmax"):
        flight = json.loads((run_dir / objective / "flight" / "summary.json").read_text())
        numbers = summary["experiments"][objective]
        assert numbers["tasks_performed"] == flight["tasks_performed"] == 15
        assert numbers["flown_whole_mission_energy_wh"] == pytest.approx(
            sum(r["energy_wh"] for r in flight["robots"].values())
        )
        plan = json.loads((run_dir / objective / "plan.json").read_text())
        assert numbers["planned_objective"] == plan["objective_value"]
        # the flight folder holds its plan too, so that it replays alone (`supervise`)
        assert json.loads((run_dir / objective / "flight" / "plan.json").read_text()) == plan
    assert summary["minsum_robots"] == ["r3", "r4"]


FIGURES = (
    "map",
    "battery_minsum",
    "battery_minmax",
    "planned_flown_minsum",
    "planned_flown_minmax",
    "cumulative_energy_minsum",
    "cumulative_time_minmax",
    "correlation_energy_minsum",
    "correlation_time_minmax",
)


@pytest.mark.parametrize("name", FIGURES)
def test_every_figure_is_written_and_not_blank(run_dir, name):
    png = run_dir / "figures" / f"{name}.png"
    with Image.open(png) as image:
        assert image.width > 400 and image.height > 250
        colours = image.convert("RGB").getcolors(maxcolors=1_000_000)
    assert colours is not None and len(colours) > 50  # axes, text, data: not an empty canvas
    svg = ElementTree.parse(run_dir / "figures" / f"{name}.svg").getroot()
    assert svg.tag.endswith("svg")


def test_the_html_report_needs_no_network(run_dir, summary):
    text = (run_dir / "report.html").read_text()
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", text)
    images = re.findall(r"<img [^>]*src=\"([^\"]{0,30})", text)
    assert len(images) == len(FIGURES) and all(
        src.startswith("data:image/png;base64,") for src in images
    )
    assert f"{summary['transit_energy_cost_r']:.4f}" in text


def test_tables_are_written(run_dir):
    rows = _rows(run_dir / "correlations.csv")
    assert {row["experiment"] for row in rows} == {"minsum", "minmax"}
    sequences = _rows(run_dir / "sequences.csv")
    assert any(row["site"] == "a1" and row["stop"] == "0" for row in sequences)


def test_calibrate_reads_a_run_folder(run_dir, monkeypatch, capsys):
    import sys

    from uavmrta.cli import main

    monkeypatch.setattr(sys, "argv", ["uavmrta", "calibrate", str(run_dir), "--percent", "60"])
    main()  # returns normally on success: only failures exit
    out = capsys.readouterr().out
    assert "from 2 simulation(s)" in out and "r3" in out and "60%" in out


def test_the_papers_findings_hold_on_the_bundled_example(summary):
    minsum, minmax = summary["experiments"]["minsum"], summary["experiments"]["minmax"]
    # Energy tracks the MinSum cost for every robot used (issue 5: r >= 0.98).
    fits = [r["fits"]["transit"] for r in minsum["robots"].values()]
    assert all(f["energy_vs_cost"]["r"] >= 0.98 for f in fits)
    # Time tracks the MinMax cost for every robot (issue 5: r >= 0.99).
    fits = [r["fits"]["transit"] for r in minmax["robots"].values()]
    assert all(f["time_vs_cost"]["r"] >= 0.99 for f in fits)
    assert minsum["tasks_performed"] == minmax["tasks_performed"] == 15
    assert summary["min_separation_m"] >= 5.0
