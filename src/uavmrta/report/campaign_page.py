"""A campaign's figures and its self-contained ``report.html`` (figures embedded, no network).

- `success_figure`: the share of runs that performed every task, against the wind speed (runs
  binned by speed), one line per plan;
- `battery_figure`: battery left at landing, per robot, as box plots (whiskers at the 1st and
  99th percentiles: the worst 1 % is the whisker's end), with the robot's reserve as a line;
- `makespan_figure`: the distribution of the makespan (the last UAV's landing), per plan.

The figures follow `uavmrta.report.figures`' rules for the page: its widths and font sizes,
its robot colours.
"""

from __future__ import annotations

import html
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from uavmrta.files import write_text_atomic
from uavmrta.report.campaign import RunRow
from uavmrta.report.figures import MAX_WIDTH_IN, MIN_FONT_PT, ROBOT_PALETTE, panels, save
from uavmrta.report.html import PAGE_STYLE, html_table, image_tag

Group = tuple[str, Sequence[RunRow], dict[str, float]]
"""One plan of a campaign: its label, its rows, its robots' reserves (% of battery)."""

MAX_WIND_BINS = 8


def wind_bins(low: float, high: float) -> np.ndarray:
    """Return the edges of the wind-speed bins: about 1 m/s wide, at most `MAX_WIND_BINS`."""
    if high <= low:
        return np.array([low, low])
    count = max(1, min(MAX_WIND_BINS, math.ceil(high - low)))
    return np.linspace(low, high, count + 1)


def success_by_wind(rows: Sequence[RunRow], edges: np.ndarray) -> list[tuple[float, float, int]]:
    """Return (bin centre m/s, success rate, runs) for each bin of ``edges`` holding runs."""
    speeds = np.array([r.wind_speed_m_s for r in rows], dtype=float)
    ok = np.array([r.success for r in rows], dtype=bool)
    found = []
    for n in range(len(edges) - 1):
        last = n == len(edges) - 2
        inside = (speeds >= edges[n]) & (
            (speeds <= edges[n + 1]) if last else (speeds < edges[n + 1])
        )
        if inside.any():
            centre = 0.5 * (edges[n] + edges[n + 1])
            found.append((float(centre), float(ok[inside].mean()), int(inside.sum())))
    return found


def success_figure(groups: Sequence[Group], wind_m_s: tuple[float, float]) -> Figure:
    """Return the success rate against the wind speed, one line per plan, runs per bin noted."""
    figure = Figure(figsize=(min(8.0, MAX_WIDTH_IN), 4.0))
    ax = figure.subplots()
    edges = wind_bins(*wind_m_s)
    for k, (label, rows, _) in enumerate(groups):
        points = success_by_wind(rows, edges)
        xs, ys, counts = zip(*points, strict=True) if points else ((), (), ())
        colour = ROBOT_PALETTE[k % len(ROBOT_PALETTE)]
        ax.plot(xs, [100.0 * y for y in ys], "o-", color=colour, label=label)
        for x, y, count in zip(xs, ys, counts, strict=True):
            ax.annotate(
                f"{count}",
                (x, 100.0 * y),
                textcoords="offset points",
                xytext=(0, 6),
                ha="center",
                fontsize=MIN_FONT_PT,
                color=colour,
            )
    ax.set_ylim(-5, 110)
    ax.set_xlabel("mean wind speed (m/s)")
    ax.set_ylabel("runs with every task performed (%)")
    ax.set_title("Success rate against wind (numbers: runs in the bin)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=MIN_FONT_PT)
    return figure


def battery_figure(groups: Sequence[Group]) -> Figure:
    """Return, per plan, each robot's battery left at landing as a box plot, reserve dashed."""
    figure, axes = panels(len(groups), (6.0, 4.0))
    for ax, (label, rows, reserve) in zip(axes, groups, strict=True):
        robots = list(reserve) or sorted({robot for r in rows for robot in r.robots})
        values: dict[str, list[float]] = {robot: [] for robot in robots}
        for row in rows:
            for robot, left in zip(row.robots, row.battery_percent, strict=True):
                values.setdefault(robot, []).append(left)
        data = [values[robot] or [math.nan] for robot in robots]
        ax.boxplot(data, whis=(1, 99), showfliers=True)
        ax.set_xticks(range(1, len(robots) + 1), robots)
        for n, robot in enumerate(robots, start=1):
            if robot in reserve:
                ax.hlines(
                    reserve[robot],
                    n - 0.4,
                    n + 0.4,
                    colors="#b00020",
                    linestyles="--",
                    label="reserve" if n == 1 else None,
                )
        ax.set_ylabel("battery left at landing (%)")
        ax.set_title(f"{label}: battery at landing (whiskers 1-99 %)")
        ax.grid(axis="y", alpha=0.3)
        if reserve:
            ax.legend(fontsize=MIN_FONT_PT)
    return figure


def makespan_figure(groups: Sequence[Group]) -> Figure:
    """Return the histogram of the makespan of each plan's runs, one outline per plan."""
    figure = Figure(figsize=(min(8.0, MAX_WIDTH_IN), 4.0))
    ax = figure.subplots()
    for k, (label, rows, _) in enumerate(groups):
        spans = [r.makespan_s for r in rows if r.makespan_s is not None]
        if spans:
            ax.hist(
                spans,
                bins=min(30, max(1, len(spans) // 5)),
                histtype="step",
                linewidth=1.6,
                color=ROBOT_PALETTE[k % len(ROBOT_PALETTE)],
                label=label,
            )
    ax.set_xlabel("makespan: last UAV landed (s)")
    ax.set_ylabel("runs")
    ax.set_title("Makespan distribution")
    ax.grid(alpha=0.3)
    if any(r.makespan_s is not None for _, rows, _ in groups for r in rows):
        ax.legend(fontsize=MIN_FONT_PT)
    return figure


def write_figures(
    folder: Path, groups: Sequence[Group], wind_m_s: tuple[float, float]
) -> dict[str, Path]:
    """Write the three figures (PNG and SVG) into ``folder``; return the PNGs by name."""
    figures = {
        "success_vs_wind": success_figure(groups, wind_m_s),
        "battery_at_landing": battery_figure(groups),
        "makespan": makespan_figure(groups),
    }
    return {name: save(figure, folder, name)[0] for name, figure in figures.items()}


def _percent(value: float | None) -> str:
    return "-" if value is None else f"{100.0 * value:.1f} %"


def _plans_table(summary: dict[str, Any]) -> str:
    rows = []
    for entry in summary["plans"]:
        worst = ", ".join(
            f"{robot} {b['p01']:.1f} %" if b["p01"] is not None else f"{robot} -"
            for robot, b in entry["battery_percent_at_landing"].items()
        )
        span = entry["makespan_s"]
        rows.append(
            [
                entry["plan"],
                entry["runs"],
                _percent(entry["success_rate"]),
                entry["errors"],
                "-" if span["p50"] is None else f"{span['p50']:.1f}",
                "-" if span["p95"] is None else f"{span['p95']:.1f}",
                "-" if span["max"] is None else f"{span['max']:.1f}",
                worst,
            ]
        )
    return html_table(
        [
            "plan",
            "runs",
            "success rate",
            "errors",
            "makespan p50 (s)",
            "p95 (s)",
            "max (s)",
            "battery at landing, worst 1 %",
        ],
        rows,
    )


def write_campaign_report(path: Path, summary: dict[str, Any], figures: dict[str, Path]) -> None:
    """Write ``report.html``: the summary's numbers and the figures, in one file."""
    low, high = summary["wind_m_s"]
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        "<title>uavmrta campaign report</title>",
        f"<style>{PAGE_STYLE}</style></head><body>",
        "<h1>Campaign: how often does each plan perform every task?</h1>",
        f"<p class='note'>{summary['run_count']} runs ({summary['runs_per_plan']} per plan), "
        f"seed {summary['seed']}; mean wind uniform in {low:g}-{high:g} m/s from a uniform "
        f"direction, Dryden turbulence from its speed; simulated at {summary['dt_s']:g} s steps. "
        f"Made by uavmrta {html.escape(summary['version'])}.</p>",
        f"<p>Success rate over every run: <b>{_percent(summary['success_rate'])}</b> (a run "
        "succeeds when every planned task was performed).</p>",
        _plans_table(summary),
        "<h2>Success rate against wind</h2>",
        "<p class='note'>Runs binned by mean wind speed; the number above each point is the "
        "runs in its bin: a rate over few runs is rough.</p>",
        image_tag(figures["success_vs_wind"], "success rate against wind speed"),
        "<h2>Battery left at landing</h2>",
        "<p class='note'>Per robot: the box holds the middle half of the runs, the whiskers "
        "end at the 1st and 99th percentiles (the lower one is the worst 1 %), points beyond "
        "are single runs. The dashed line is the robot's landing reserve: a box reaching below "
        "it means the plan lands under reserve in those winds.</p>",
        image_tag(figures["battery_at_landing"], "battery left at landing per robot"),
        "<h2>Makespan</h2>",
        image_tag(figures["makespan"], "makespan distribution"),
        "<h2>Files</h2><p class='note'><code>runs.parquet</code> holds one row per run (its "
        "scenario, outcome and per-robot numbers); <code>summary.json</code> every number "
        "above; each run flies again alone with <code>uavmrta simulate PLAN --seed "
        "FLIGHT_SEED --wind SPEED DIR</code>.</p>",
        "</body></html>",
    ]
    write_text_atomic(path, "\n".join(parts))
