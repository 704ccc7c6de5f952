"""Issue 14, item 6: the report says what it measures (whole mission or transit), shows both
correlations, planned against flown per robot, the MinMax bottleneck, and readable figures."""

from __future__ import annotations

import csv
import io
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from matplotlib.patches import FancyArrowPatch
from matplotlib.text import Text
from PIL import Image

from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.report import figures as fig
from uavmrta.report.analysis import bottleneck
from uavmrta.report.experiment import draw_figures
from uavmrta.report.html import PAGE_IMAGE_WIDTH_PX, bottleneck_sentence
from uavmrta.sim.flight_logs import read_flight_logs

OBJECTIVES = ("minsum", "minmax")
SMALLEST_TEXT_PX = 9.0


def _legs(folder: Path) -> list[dict]:
    with (folder / "legs.csv").open(newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.fixture(scope="module")
def drawn(run_dir, laugui, summary) -> dict:
    plans = {o: MissionPlan.load(run_dir / o / "plan.json", mission=laugui) for o in OBJECTIVES}
    logs = {o: read_flight_logs(run_dir / o / "flight") for o in OBJECTIVES}
    return draw_figures(laugui, plans, logs, summary["experiments"])


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_each_robot_has_whole_mission_and_transit_numbers_labelled(run_dir, summary, objective):
    flight = json.loads((run_dir / objective / "flight" / "summary.json").read_text())
    legs = [row for row in _legs(run_dir / objective / "flight") if row["kind"] == "transit"]
    for robot, entry in summary["experiments"][objective]["robots"].items():
        assert "energy_wh" not in entry and "flight_time_s" not in entry  # no unlabelled totals
        whole = flight["robots"][robot]
        assert entry["whole_mission_energy_wh"] == pytest.approx(whole["energy_wh"])
        assert entry["whole_mission_time_s"] == pytest.approx(whole["flight_time_s"])
        mine = [row for row in legs if row["robot"] == robot]
        assert entry["transit_energy_wh"] == pytest.approx(sum(float(r["energy_wh"]) for r in mine))
        assert entry["transit_time_s"] == pytest.approx(
            sum(float(r["flight_time_s"]) for r in mine)
        )
        # Take-off, inspections and landing are flown too: the whole mission is more.
        assert entry["whole_mission_energy_wh"] > 1.5 * entry["transit_energy_wh"]


def test_the_summary_carries_both_headline_correlations(summary):
    minsum, minmax = summary["experiments"]["minsum"], summary["experiments"]["minmax"]
    for scope in ("transit", "whole_mission"):
        energy = minsum["fits"][scope]["energy_vs_cost"]["r"]
        time = minmax["fits"][scope]["time_vs_cost"]["r"]
        assert summary[f"{scope}_energy_cost_r"] == energy
        assert summary[f"{scope}_time_cost_r"] == time
    assert "energy_cost_r" not in summary and "time_cost_r" not in summary  # say which
    # Counting take-off, inspections and landing, cost predicts the battery less well.
    assert summary["whole_mission_energy_cost_r"] < summary["transit_energy_cost_r"]
    assert summary["whole_mission_time_cost_r"] < summary["transit_time_cost_r"]


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_per_leg_correlations_are_of_single_legs(run_dir, summary, objective):
    legs = [row for row in _legs(run_dir / objective / "flight") if row["kind"] == "transit"]
    cost = np.array([float(r["planned_cost"]) for r in legs])
    energy = np.array([float(r["energy_wh"]) for r in legs])
    fit = summary["experiments"][objective]["fits"]["transit_per_leg"]["energy_vs_cost"]
    assert fit["points"] == len(legs)
    assert fit["r"] == pytest.approx(np.corrcoef(cost, energy)[0, 1], abs=1e-9)


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_predicted_transit_is_planned_cost_times_the_fitted_rate(summary, objective):
    numbers = summary["experiments"][objective]
    rate = numbers["fits"]["transit"]["energy_vs_cost"]["slope"]
    assert numbers["wh_per_cost_unit_transit"] == rate
    for entry in numbers["robots"].values():
        assert entry["predicted_transit_energy_wh"] == pytest.approx(entry["planned_cost"] * rate)


def test_the_minmax_bottleneck_is_stated_predicted_and_flown(run_dir, summary):
    plan = json.loads((run_dir / "minmax" / "plan.json").read_text())
    flight = json.loads((run_dir / "minmax" / "flight" / "summary.json").read_text())
    # The plan carries its calm-air prediction; the pick is the robot predicted longest.
    predicted = {robot: p["time_s"] for robot, p in plan["predicted"]["robots"].items()}
    times = {robot: r["flight_time_s"] for robot, r in flight["robots"].items()}
    found = summary["experiments"]["minmax"]["bottleneck"]
    assert found["basis"] == "predicted time"
    assert found["predicted_robots"] == [max(predicted, key=predicted.__getitem__)]
    assert found["flown_robot"] == max(times, key=times.__getitem__)
    assert found["agree"] == (found["flown_robot"] in found["predicted_robots"])
    text = (run_dir / "report.html").read_text()
    assert "MinMax bottleneck: the plan says" in text and found["flown_robot"] in text


def test_a_wrong_bottleneck_is_called_wrong():
    # The random mission: r1 planned longest (94.8) but r2 flew longest.
    found = bottleneck({"r1": 94.8, "r2": 76.5}, {"r1": 299.0, "r2": 325.0})
    assert found["predicted_robots"] == ["r1"] and found["flown_robot"] == "r2"
    assert found["agree"] is False and found["near_tie"] is False
    assert "picked the wrong robot" in bottleneck_sentence(found)


def test_a_miss_within_two_percent_is_a_near_tie():
    found = bottleneck({"r1": 127.0, "r2": 125.0}, {"r1": 125.0, "r2": 126.0}, "predicted time")
    assert found["agree"] is False and found["near_tie"] is True
    sentence = bottleneck_sentence(found)
    assert "near-tie" in sentence and "predicted 125.0 s" in sentence


def test_the_console_labels_what_it_shows(monkeypatch, capsys, summary, tmp_path):
    from uavmrta.cli import main
    from uavmrta.report import experiment

    # The run itself is the session's; here only what the console makes of its summary.
    monkeypatch.setattr(experiment, "run_experiments", lambda *a, **k: summary)
    monkeypatch.setattr(sys, "argv", ["uavmrta", "run", "--out", str(tmp_path / "run")])
    main()  # returns normally on success: only failures exit
    out = capsys.readouterr().out
    assert "mission: the whole mission, take-off to landing" in out
    assert f"{summary['transit_energy_cost_r']:.4f} transit" in out
    assert f"{summary['whole_mission_energy_cost_r']:.4f} whole mission" in out
    assert "MinMax bottleneck: the plan says" in out
    assert "(objective 68)" in out and "(objective 24)" in out


def test_robot_colours_never_reuse_measurement_colours(laugui):
    measurements, robots = fig.palette(laugui)
    assert len(set(robots.values())) == len(robots)
    for colour in robots.values():
        assert all(
            fig.colour_distance(colour, m) >= fig.MIN_COLOUR_DISTANCE for m in measurements.values()
        )
    # A mission whose measurements take the palette's own first colours still gets others.
    taken = tuple(replace(m, color=fig.ROBOT_PALETTE[n]) for n, m in enumerate(laugui.measurements))
    measurements, robots = fig.palette(replace(laugui, measurements=taken))
    assert not set(robots.values()) & set(measurements.values())


def test_the_map_draws_robots_in_their_palette_colours(drawn, laugui):
    measurements, robots = fig.palette(laugui)
    lines = [
        line for ax in drawn["map"].axes for line in ax.get_lines() if len(line.get_xdata()) > 1
    ]
    colours = {line.get_color() for line in lines}
    assert colours == set(robots.values())
    assert not colours & set(measurements.values())


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_every_leg_on_the_map_has_a_direction_arrow(drawn, run_dir, laugui, objective):
    plan = MissionPlan.load(run_dir / objective / "plan.json", mission=laugui)
    ax = drawn["map"].axes[OBJECTIVES.index(objective)]
    size = laugui.grid.cell_size
    for robot in plan.flying_robots:
        arrows = [
            p
            for p in ax.patches
            if isinstance(p, FancyArrowPatch) and p.get_gid() == f"direction {robot.id}"
        ]
        legs = [leg for leg in robot.legs if len(leg.cells) > 1]
        assert len(arrows) == len(legs)
        for arrow, leg in zip(arrows, legs, strict=True):
            (x0, y0), (x1, y1) = arrow._posA_posB  # tail, head
            first, last = np.array(leg.cells[0]), np.array(leg.cells[-1])
            # The head is nearer the leg's end than the tail is: it points the way flown.
            head = np.array([x1, y1]) / size - 0.5  # back to cell indices
            tail = np.array([x0, y0]) / size - 0.5
            assert np.linalg.norm(head - last) < np.linalg.norm(tail - last)
            assert np.linalg.norm(tail - first) < np.linalg.norm(head - first)


def _shown_scale(figure) -> tuple[float, float]:
    """Return the PNG's width in px as saved, and the factor the page shrinks it by."""
    image = io.BytesIO()
    figure.savefig(image, format="png", dpi=fig.SAVE_DPI, bbox_inches="tight")
    with Image.open(image) as png:
        width = png.width
    return width, min(1.0, PAGE_IMAGE_WIDTH_PX / width)


def test_no_figure_text_is_under_9_px_at_the_page_width(drawn, run_dir):
    for name, figure in drawn.items():
        width, scale = _shown_scale(figure)  # draws the figure: every tick label exists now
        with Image.open(run_dir / "figures" / f"{name}.png") as png:
            assert png.width == width  # the report embeds what is measured here
        texts = [
            t
            for t in figure.findobj(Text)
            if t.get_visible() and t.get_text().strip() and (t.axes is None or t.axes.get_visible())
        ]
        assert texts
        smallest = min(t.get_fontsize() for t in texts)
        shown = smallest * fig.SAVE_DPI / 72.0 * scale
        assert shown >= SMALLEST_TEXT_PX, f"{name}: {smallest:g} pt shows as {shown:.1f} px"


def test_planned_flown_bars_show_predicted_and_flown_for_every_robot(drawn, summary):
    for objective, unit in (("minsum", "energy_wh"), ("minmax", "time_s")):
        robots = summary["experiments"][objective]["robots"]
        (ax,) = drawn[f"planned_flown_{objective}"].axes
        for key in (f"predicted_transit_{unit}", f"transit_{unit}", f"whole_mission_{unit}"):
            bars = [p for p in ax.patches if p.get_gid() == f"bars {key}"]
            heights = [b.get_height() for b in bars]
            assert heights == pytest.approx([r[key] for r in robots.values()])


def test_both_experiments_have_a_battery_plot(drawn, summary):
    for objective in OBJECTIVES:
        titles = {ax.get_title() for ax in drawn[f"battery_{objective}"].axes if ax.get_visible()}
        assert titles == set(summary["experiments"][objective]["robots"])


def test_run_says_what_each_cost_model_decides(summary):
    # The fixture flies transit costs (the paper's); flight costs are planned to compare.
    assert summary["cost_model"] == "transit"
    models = summary["cost_models"]
    assert models["transit"]["minsum"]["objective_value"] == 68
    assert list(models["transit"]["minsum"]["robots"]) == ["r3", "r4"]
    assert models["transit"]["minmax"]["objective_value"] == 24
    flight = models["flight"]
    assert flight["minsum"]["objective_value"] > 68 and flight["minmax"]["objective_value"] > 24
    from uavmrta.cli.run import cost_model_lines

    lines = cost_model_lines(summary)
    assert lines[0].startswith("transit costs (flown): MinSum on r3+r4 (objective 68")
    assert lines[1].startswith("flight costs (planned only): ")


def test_under_flight_costs_the_report_separates_transit_from_the_whole_flight(flight_summary):
    assert flight_summary["cost_model"] == "flight"
    for objective in ("minsum", "minmax"):
        numbers = flight_summary["experiments"][objective]
        rate = numbers["wh_per_cost_unit_transit"]
        for entry in numbers["robots"].values():
            # The transit bar prices the legs only; the route cost also holds the service.
            transit_cost = entry["predicted_transit_energy_wh"] / rate
            assert transit_cost < entry["planned_cost"]
            # The plan's own prediction of the whole flight is within a few % of the flight.
            predicted = entry["predicted_whole_mission_time_s"]
            assert predicted == pytest.approx(entry["whole_mission_time_s"], rel=0.05)
    # With the service priced, cost tracks the whole mission, not only the transit.
    assert flight_summary["whole_mission_energy_cost_r"] > 0.99
    assert flight_summary["whole_mission_time_cost_r"] > 0.99
