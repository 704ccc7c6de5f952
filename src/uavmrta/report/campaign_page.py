"""A campaign's figures and its self-contained ``report.html`` (figures embedded, no network).

- `success_figure`: the share of runs that performed every task, against the wind speed (runs
  binned by speed), one line per plan;
- `battery_figure`: battery left at landing, per robot, as box plots (whiskers at the 1st and
  99th percentiles: the worst 1 % is the whisker's end), with the robot's reserve as a line;
- `makespan_figure`: the distribution of the makespan (the last UAV's landing), per plan;
- `replan_figure` (when several ``--replan`` modes were flown): success rate and makespan of
  each plan with and without re-allocation, on the same scenarios.

A group is one plan in one re-plan mode; with several modes each line, box or outline is one.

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
from uavmrta.report.campaign import RunRow, landed_battery
from uavmrta.report.figures import MAX_WIDTH_IN, MIN_FONT_PT, ROBOT_PALETTE, panels, save
from uavmrta.report.html import PAGE_STYLE, html_table, image_tag

Group = tuple[str, str, Sequence[RunRow], dict[str, float]]
"""One plan of a campaign in one re-plan mode: the plan's label, the mode, its rows, its
robots' reserves (% of battery)."""

MAX_WIND_BINS = 8


def group_labels(groups: Sequence[Group]) -> list[str]:
    """Return how the figures name each group: the plan, with its mode when several were flown."""
    several = len({mode for _, mode, _, _ in groups}) > 1
    return [f"{label} [{mode}]" if several else label for label, mode, _, _ in groups]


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
    for k, (label, (_, _, rows, _)) in enumerate(zip(group_labels(groups), groups, strict=True)):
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
    """Return, per plan, each robot's battery left at landing as a box plot, reserve dashed
    (a UAV lost in flight did not land: not counted)."""
    figure, axes = panels(len(groups), (6.0, 4.0))
    for ax, label, (_, _, rows, reserve) in zip(axes, group_labels(groups), groups, strict=True):
        robots = list(reserve) or sorted({robot for r in rows for robot in r.robots})
        values: dict[str, list[float]] = {robot: [] for robot in robots}
        values |= landed_battery(rows)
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
    for k, (label, (_, _, rows, _)) in enumerate(zip(group_labels(groups), groups, strict=True)):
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
    if any(r.makespan_s is not None for _, _, rows, _ in groups for r in rows):
        ax.legend(fontsize=MIN_FONT_PT)
    return figure


def replan_figure(groups: Sequence[Group]) -> Figure:
    """Return, per plan and re-plan mode, the success rate (over every run, and over the runs
    that lost a UAV) and the makespan as box plots: the modes side by side per plan."""
    figure = Figure(figsize=(min(10.0, MAX_WIDTH_IN), 4.2))
    left, right = figure.subplots(1, 2)
    plans = list(dict.fromkeys(label for label, _, _, _ in groups))
    modes = list(dict.fromkeys(mode for _, mode, _, _ in groups))
    by_key = {(label, mode): rows for label, mode, rows, _ in groups}
    width = 0.8 / max(1, len(modes))
    spans, ticks, names = [], [], []
    for m, mode in enumerate(modes):
        colour = ROBOT_PALETTE[m % len(ROBOT_PALETTE)]
        every, lost = [], []
        for p, plan in enumerate(plans):
            rows = by_key.get((plan, mode), ())
            every.append(100.0 * _share(rows))
            lost.append(100.0 * _share([r for r in rows if r.lost_robots]))
            spans.append([r.makespan_s for r in rows if r.makespan_s is not None] or [math.nan])
            ticks.append(p * (len(modes) + 1) + m + 1)
            names.append(mode)
        x = np.arange(len(plans)) + (m - (len(modes) - 1) / 2) * width
        left.bar(x - width / 4, every, width / 2, color=colour, label=f"{mode}: every run")
        left.bar(
            x + width / 4, lost, width / 2, color=colour, alpha=0.45, hatch="//",
            label=f"{mode}: runs that lost a UAV",
        )  # fmt: skip
    left.set_xticks(range(len(plans)), [_short(p) for p in plans])
    left.set_ylim(0, 135)  # room above 100 % for the legend
    left.set_yticks(range(0, 101, 20))
    left.set_ylabel("runs with every task performed (%)")
    left.set_title("Success rate with and without re-allocation")
    left.grid(axis="y", alpha=0.3)
    left.legend(fontsize=MIN_FONT_PT, loc="upper center", ncols=2)
    order = sorted(range(len(ticks)), key=ticks.__getitem__)
    right.boxplot([spans[i] for i in order], positions=[ticks[i] for i in order], whis=(1, 99))
    right.set_xticks([ticks[i] for i in order], [names[i] for i in order])
    right.set_ylabel("makespan: last UAV landed (s)")
    right.set_title(f"Makespan per mode ({', '.join(_short(p) for p in plans)})")
    right.grid(axis="y", alpha=0.3)
    return figure


def _share(rows: Sequence[RunRow]) -> float:
    return sum(r.success for r in rows) / len(rows) if rows else math.nan


def _short(label: str, length: int = 28) -> str:
    return label if len(label) <= length else label[: length - 3] + "..."


def write_figures(
    folder: Path, groups: Sequence[Group], wind_m_s: tuple[float, float]
) -> dict[str, Path]:
    """Write the figures (PNG and SVG) into ``folder``, the re-allocation one only when the
    groups hold several modes; return the PNGs by name."""
    figures = {
        "success_vs_wind": success_figure(groups, wind_m_s),
        "battery_at_landing": battery_figure(groups),
        "makespan": makespan_figure(groups),
    }
    if len({mode for _, mode, _, _ in groups}) > 1:
        figures["replan_comparison"] = replan_figure(groups)
    return {name: save(figure, folder, name)[0] for name, figure in figures.items()}


def _percent(value: float | None) -> str:
    return "-" if value is None else f"{100.0 * value:.1f} %"


def _seconds(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f}"


def _plans_table(summary: dict[str, Any]) -> str:
    several = len(summary["replan"]) > 1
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
                *([entry["replan"]] if several else []),
                entry["runs"],
                _percent(entry["success_rate"]),
                entry["errors"],
                _seconds(span["p50"]),
                _seconds(span["p95"]),
                _seconds(span["max"]),
                worst,
            ]
        )
    return html_table(
        [
            "plan",
            *(["re-plan"] if several else []),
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


def _replan_table(summary: dict[str, Any]) -> str:
    rows = []
    for entry in summary["plans"]:
        paired = entry.get("vs_none")
        span = entry["makespan_s"]
        rows.append(
            [
                entry["plan"],
                entry["replan"],
                _percent(entry["success_rate"]),
                entry["runs_with_loss"],
                _percent(entry["success_rate_with_loss"]),
                entry["reallocations"],
                "-" if paired is None else f"{paired['rescued']} / {paired['spoiled']}",
                _seconds(span["p50"]),
                _seconds(span["p95"]),
            ]
        )
    return html_table(
        [
            "plan",
            "re-plan",
            "success rate",
            "runs that lost a UAV",
            "their success rate",
            "re-allocations",
            "rescued / spoiled vs none",
            "makespan p50 (s)",
            "p95 (s)",
        ],
        rows,
    )


def _sampling_note(summary: dict[str, Any]) -> str:
    low, high = summary["wind_m_s"]
    gps_low, gps_high = summary["gps_noise"]
    gps = f"{gps_low:g}" if gps_low == gps_high else f"uniform in {gps_low:g}-{gps_high:g}"
    parts = [
        f"{summary['run_count']} runs ({summary['runs_per_plan']} scenarios per plan"
        + (
            f", each flown with --replan {', '.join(summary['replan'])}"
            if summary["replan"]
            else ""
        )
        + f"), seed {summary['seed']}",
        f"mean wind uniform in {low:g}-{high:g} m/s from a uniform direction, Dryden "
        "turbulence from its speed",
        f"GPS noise {gps} x a u-blox M8",
        (
            f"each UAV lost with probability {summary['loss_prob']:g} at a time uniform over "
            "its predicted flight time"
            if summary["loss_prob"] > 0
            else "no sampled UAV loss"
        ),
    ]
    if summary.get("events"):
        parts.append(f"events of {html.escape(summary['events'])} in every run")
    return (
        "; ".join(parts)
        + f"; simulated at {summary['dt_s']:g} s steps. "
        + f"Made by uavmrta {html.escape(summary['version'])}."
    )


def write_campaign_report(path: Path, summary: dict[str, Any], figures: dict[str, Path]) -> None:
    """Write ``report.html``: the summary's numbers and the figures, in one file (no link,
    script or font from elsewhere: it opens offline)."""
    comparison = []
    if "replan_comparison" in figures:
        comparison = [
            "<h2>With and without re-allocation</h2>",
            "<p class='note'>Every scenario is flown once per mode, with the same wind, GPS "
            "noise, losses and events: the modes differ by the re-allocation alone. A scenario "
            "without events flies alike in every mode. <i>Rescued</i>: scenarios that perform "
            "every task with this mode but not with none; <i>spoiled</i>: the reverse. Hatched "
            "bars: the success rate over the runs that lost a UAV, where re-allocation can "
            "help.</p>",
            _replan_table(summary),
            image_tag(figures["replan_comparison"], "success rate and makespan per re-plan mode"),
        ]
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        "<title>uavmrta campaign report</title>",
        f"<style>{PAGE_STYLE}</style></head><body>",
        "<h1>Campaign: how often does each plan perform every task?</h1>",
        f"<p class='note'>{_sampling_note(summary)}</p>",
        f"<p>Success rate over every run: <b>{_percent(summary['success_rate'])}</b> (a run "
        "succeeds when every planned task was performed).</p>",
        _plans_table(summary),
        *comparison,
        "<h2>Success rate against wind</h2>",
        "<p class='note'>Runs binned by mean wind speed; the number above each point is the "
        "runs in its bin: a rate over few runs is rough.</p>",
        image_tag(figures["success_vs_wind"], "success rate against wind speed"),
        "<h2>Battery left at landing</h2>",
        "<p class='note'>Per robot: the box holds the middle half of the runs, the whiskers "
        "end at the 1st and 99th percentiles (the lower one is the worst 1 %), points beyond "
        "are single runs. The dashed line is the robot's landing reserve: a box reaching below "
        "it means the plan lands under reserve in those winds. A UAV lost in flight did not "
        "land and is not counted.</p>",
        image_tag(figures["battery_at_landing"], "battery left at landing per robot"),
        "<h2>Makespan</h2>",
        image_tag(figures["makespan"], "makespan distribution"),
        "<h2>Files</h2><p class='note'><code>runs.parquet</code> holds one row per run (its "
        "scenario, mode, outcome and per-robot numbers); <code>summary.json</code> every "
        "number above; each run flies again alone with <code>uavmrta simulate PLAN --seed "
        "FLIGHT_SEED --wind SPEED FROM [--events FILE --replan MODE] DIR</code>, its sampled "
        "losses written in the events file as <code>{at: LOSS_AT_S, lose: ROBOT}</code> "
        "(docs/campaigns.md).</p>",
        "</body></html>",
    ]
    write_text_atomic(path, "\n".join(parts))
