"""The report's figures (matplotlib, PNG and SVG), each readable on its own: units, legends, titles.

- `mission_map`: the grid, obstacles, sites as circles coloured by measurement type, the depot,
  and each robot's route in its own colour with arrows in the direction of flight, one panel
  per plan;
- `battery_figure`: battery over time per robot, samples and a smoothed line (paper's Figure 3);
- `cumulative_figure`: cumulative energy or flight time and cumulative planned cost at each stop
  of each robot's sequence (Figures 4 and 5);
- `correlation_figure`: the same points as a scatter of energy or time against cost, with each
  robot's fitted line and r;
- `planned_flown_figure`: per robot, the transit predicted from the plan and the fitted rate
  beside the transit and the whole mission flown.

Readable on the report's page: no figure is wider than `MAX_WIDTH_IN` and no text smaller than
`MIN_FONT_PT`, so that shown at `html.PAGE_IMAGE_WIDTH_PX` no text is under 9 px; panels of
several robots wrap onto rows of at most `MAX_COLUMNS`.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, FancyArrowPatch, Patch, Wedge

from uavmrta.files import make_folder, write_bytes_atomic
from uavmrta.mission.model import Mission
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.report.analysis import LinearFit, Sequence
from uavmrta.sim.flight_logs import FlightLogs

SAVE_DPI = 120
"""Resolution of the PNG figures (dots per inch)."""
MIN_FONT_PT = 9.0
"""The smallest text in any figure (points)."""
MAX_WIDTH_IN = 12.0
"""The widest figure (inches): 1440 px at `SAVE_DPI`, shown at 1200 px, 9 pt stays 12.5 px."""
MAX_COLUMNS = 2
"""Panels per row in figures with one panel per robot."""
ROBOT_PALETTE = (
    "#e69f00",
    "#8c564b",
    "#e7298a",
    "#bcbd22",
    "#56b4e9",
    "#009e73",
    "#7f7f7f",
    "#17becf",
    "#cc79a7",
    "#d55e00",
    "#a6761d",
    "#f0e442",
)
"""Candidate robot colours, first choice first (from Okabe-Ito, tab10 and Dark2): none black,
the depot's colour on the map."""
MIN_COLOUR_DISTANCE = 0.3
"""A robot's colour is at least this far (RGB, 0-1 per channel, Euclidean) from every
measurement colour, so a route is never read as a measurement type."""


def _rgb(colour: str) -> tuple[float, ...]:
    return tuple(int(colour[n : n + 2], 16) / 255.0 for n in (1, 3, 5))


def colour_distance(a: str, b: str) -> float:
    """Return the Euclidean RGB distance (0 to sqrt(3)) of two '#rrggbb' colours."""
    return math.dist(_rgb(a), _rgb(b))


def palette(mission: Mission) -> tuple[dict[str, str], dict[str, str]]:
    """Return the colours of the figures: (measurement id -> colour, robot id -> colour).

    Measurements keep the mission's colours; robots take, in order, the `ROBOT_PALETTE` colours
    at least `MIN_COLOUR_DISTANCE` from every measurement colour (then, if too few remain, the
    farthest of the others, never a measurement's own colour), so that the same robot has the
    same colour in every figure and no robot looks like a measurement type.
    """
    measurements = {m.id: m.color.lower() for m in mission.measurements}

    def nearest(colour: str) -> float:
        return min((colour_distance(colour, m) for m in measurements.values()), default=2.0)

    free = [c for c in ROBOT_PALETTE if c not in measurements.values()]
    ranked = [c for c in free if nearest(c) >= MIN_COLOUR_DISTANCE]
    ranked += sorted((c for c in free if c not in ranked), key=nearest, reverse=True)
    robots = {r.id: ranked[k % len(ranked)] for k, r in enumerate(mission.robots)}
    return measurements, robots


def _figure(
    rows: int, columns: int, size: tuple[float, float], **options: Any
) -> tuple[Figure, Any]:
    """Return a figure and its axes grid; Figure objects need no display nor pyplot state."""
    figure = Figure(figsize=(min(size[0], MAX_WIDTH_IN), size[1]))
    return figure, figure.subplots(rows, columns, squeeze=False, **options)


def panels(count: int, panel: tuple[float, float], **options: Any) -> tuple[Figure, list[Any]]:
    """Return a figure with ``count`` panels of size ``panel`` on rows of `MAX_COLUMNS` at most,
    the unused cells of the last row hidden."""
    columns = max(1, min(count, MAX_COLUMNS))
    rows = max(1, math.ceil(count / columns))
    figure, grid = _figure(rows, columns, (panel[0] * columns, panel[1] * rows), **options)
    axes = [ax for row in grid for ax in row]
    for ax in axes[count:]:
        ax.set_visible(False)
    return figure, axes[:count]


def save(figure: Figure, folder: Path, name: str) -> list[Path]:
    """Write a figure as PNG and SVG, each rendered in memory then written atomically (a
    half-drawn image is never on disk); return both paths."""
    make_folder(folder)
    paths = []
    for kind, dpi in (("png", SAVE_DPI), ("svg", "figure")):
        image = io.BytesIO()
        figure.savefig(image, format=kind, dpi=dpi, bbox_inches="tight")
        paths.append(write_bytes_atomic(folder / f"{name}.{kind}", image.getvalue()))
    return paths


def _draw_map(ax: Any, mission: Mission, measurement_colours: Mapping[str, str]) -> None:
    grid = mission.grid
    size = grid.cell_size
    extent = (0, grid.nx * size, 0, grid.ny * size)
    ax.imshow(
        grid.blocked, origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=1.6, alpha=0.9
    )
    for circle in mission.obstacle_circles:
        ax.add_patch(Circle((circle.east, circle.north), circle.radius, color="0.3", alpha=0.3))
    for site in mission.sites:
        x, y = grid.centre_m(site.cell)
        if site.is_depot:
            ax.plot(x, y, marker="s", color="black", markersize=9, zorder=5)
            ax.annotate(
                f"{site.id} (depot)",
                (x, y),
                xytext=(6, 6),
                textcoords="offset points",
                fontsize=MIN_FONT_PT,
            )
            continue
        radius = max(site.radius, 0.35 * size)
        share = 360.0 / len(site.measurements)
        for n, q in enumerate(site.measurements):
            ax.add_patch(
                Wedge(
                    (x, y),
                    radius,
                    n * share,
                    (n + 1) * share,
                    color=measurement_colours[q],
                    alpha=0.85,
                    zorder=4,
                )
            )
        ax.add_patch(Circle((x, y), radius, fill=False, color="black", linewidth=0.6, zorder=4))
        ax.annotate(
            site.id, (x, y), xytext=(6, 6), textcoords="offset points", fontsize=MIN_FONT_PT
        )
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")


def _direction_arrow(ax: Any, xs: list[float], ys: list[float], colour: str, gid: str) -> None:
    """Draw an arrowhead halfway along one leg's polyline, pointing the way the robot flies."""
    if len(xs) < 2:
        return
    n = max(1, len(xs) // 2)
    ax.add_patch(
        FancyArrowPatch(
            (xs[n - 1], ys[n - 1]),
            (xs[n], ys[n]),
            arrowstyle="-|>",
            mutation_scale=16,
            color=colour,
            linewidth=0,
            zorder=6,
            gid=gid,
        )
    )


def mission_map(mission: Mission, plans: Mapping[str, MissionPlan]) -> Figure:
    """Return the map with each plan's routes, one panel per plan (``{"MinSum": plan, ...}``).

    Each leg carries an arrowhead (gid ``direction <robot>``) halfway along it, so a tour's
    direction reads off the map.
    """
    measurement_colours, robot_colours = palette(mission)
    figure, axes = _figure(1, len(plans), (5.8 * len(plans), 6.2))
    size = mission.grid.cell_size
    for ax, (title, plan) in zip(axes[0], plans.items(), strict=True):
        _draw_map(ax, mission, measurement_colours)
        handles: list[Any] = []
        for robot in plan.flying_robots:
            k, colour = robot.index, robot_colours[robot.id]
            offset = (k - 1.5) * 0.08 * size  # routes that share cells stay distinguishable
            cells = [cell for leg in robot.legs for cell in leg.cells]
            xs = [(c[0] + 0.5) * size + offset for c in cells]
            ys = [(c[1] + 0.5) * size + offset for c in cells]
            ax.plot(xs, ys, color=colour, linewidth=2, alpha=0.9, zorder=3)
            for leg in robot.legs:
                _direction_arrow(
                    ax,
                    [(c[0] + 0.5) * size + offset for c in leg.cells],
                    [(c[1] + 0.5) * size + offset for c in leg.cells],
                    colour,
                    f"direction {robot.id}",
                )
            handles.append(
                Line2D(
                    [],
                    [],
                    color=colour,
                    linewidth=2,
                    marker=">",
                    label=f"{robot.id}: cost {robot.route_cost:g}",
                )
            )
        handles += [
            Patch(color=measurement_colours[m.id], label=f"{m.id} {m.name}".strip())
            for m in mission.measurements
        ]
        handles.append(Line2D([], [], marker="s", color="black", linestyle="", label="depot"))
        ax.legend(handles=handles, loc="upper left", fontsize=MIN_FONT_PT, framealpha=0.9)
        ax.set_title(f"{title}: objective {plan.objective_value:g} (cost units)")
    figure.suptitle(f"{mission.name}: plans on the grid map ({mission.grid.cell_size:g} m cells)")
    return figure


def _smooth(values: np.ndarray, window: int) -> np.ndarray:
    window = max(1, min(window, values.size))
    kernel = np.ones(window) / window
    padded = np.pad(values, (window // 2, window - 1 - window // 2), mode="edge")
    return np.convolve(padded, kernel, mode="valid")


def battery_figure(
    logs: FlightLogs, robots: list[str], title: str, colours: Mapping[str, str]
) -> Figure:
    """Return the battery over time for each robot: the percentage the flight controller
    reports from the pack voltage (samples and a 5 s moving average, as the paper's Figure 3)
    and the true state of charge, until the robot lands."""
    figure, axes = panels(len(robots), (5.5, 3.8), sharey=True)
    for ax, robot in zip(axes, robots, strict=True):
        series = logs.timeseries[robot]
        flying = series["t_s"] <= float(logs.summary["robots"][robot]["flight_time_s"])
        t = series["t_s"][flying]
        reported = series["reported_battery_percent"][flying]
        colour = colours[robot]
        ax.plot(t, reported, ".", color=colour, markersize=3, label="reported (from voltage)")
        ax.plot(t, _smooth(reported, 11), color="black", linewidth=1.5, label="smoothed (5 s)")
        ax.plot(
            t,
            series["battery_percent"][flying],
            "--",
            color="0.4",
            linewidth=1,
            label="true state of charge",
        )
        ax.set_title(robot)
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
        ax.set_ylabel("battery (%)")
        ax.legend(fontsize=MIN_FONT_PT)
    figure.suptitle(title)
    figure.set_layout_engine("tight")
    return figure


def _label(quantity: str, scope: str) -> str:
    """Return the axis label of a cumulative quantity, saying what it counts."""
    what = "energy (Wh)" if quantity == "energy_wh" else "flight time (s)"
    return f"cumulative {scope} {what}"


def cumulative_figure(
    series: Mapping[str, Sequence],
    quantity: str,
    title: str,
    colours: Mapping[str, str],
    *,
    whole: Mapping[str, Sequence] | None = None,
) -> Figure:
    """Return cumulative ``quantity`` ('energy_wh' or 'time_s') and cost at each stop per robot.

    ``series`` count transit (what the cost models); ``whole``, when given, is drawn beside it
    dashed: the same stops counting take-off, inspections and landing (what the battery sees).
    """
    label = _label(quantity, "transit")
    what = "energy (Wh)" if quantity == "energy_wh" else "flight time (s)"
    figure, axes = panels(len(series), (5.5, 4.2))
    for ax, (robot, s) in zip(axes, series.items(), strict=True):
        steps = np.arange(len(s.sites))
        ax.plot(steps, getattr(s, quantity), "o-", color=colours[robot], label=label)
        if whole is not None and robot in whole:
            ax.plot(
                steps,
                getattr(whole[robot], quantity),
                "^:",
                color=colours[robot],
                label=_label(quantity, "whole-mission"),
            )
        ax.set_ylabel(f"cumulative {what}")
        ax.set_xticks(steps, s.sites, rotation=60, fontsize=MIN_FONT_PT)
        ax.set_xlabel("stop in the robot's sequence")
        twin = ax.twinx()
        twin.plot(
            steps, s.cost, "s--", color="black", markersize=4, label="cumulative planned cost"
        )
        twin.set_ylabel("cumulative cost (cost units)")
        ax.set_title(robot)
        lines = ax.get_legend_handles_labels()
        more = twin.get_legend_handles_labels()
        ax.legend(lines[0] + more[0], lines[1] + more[1], fontsize=MIN_FONT_PT, loc="upper left")
        ax.grid(alpha=0.3)
    figure.suptitle(title)
    figure.set_layout_engine("tight")
    return figure


def correlation_figure(
    series: Mapping[str, Sequence],
    quantity: str,
    fits: Mapping[str, LinearFit],
    pooled: LinearFit,
    title: str,
    colours: Mapping[str, str],
) -> Figure:
    """Return the scatter of transit energy or time against cost with each robot's fitted line."""
    label = _label(quantity, "transit")
    figure, axes = _figure(1, 1, (6.4, 4.8))
    ax = axes[0][0]
    for robot, s in series.items():
        fit = fits[robot]
        colour = colours[robot]
        ax.plot(s.cost, getattr(s, quantity), "o", color=colour, label=f"{robot}: r = {fit.r:.3f}")
        xs = np.array([0.0, float(s.cost.max())])
        ax.plot(xs, fit.slope * xs + fit.intercept, "-", color=colour, alpha=0.6)
    ax.set_xlabel("cumulative planned cost (cost units)")
    ax.set_ylabel(label)
    unit = "Wh" if quantity == "energy_wh" else "s"
    ax.set_title(
        f"{title}\nall robots: r = {pooled.r:.3f}, {pooled.slope:.3g} {unit} per cost unit"
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=MIN_FONT_PT)
    return figure


def planned_flown_figure(
    numbers: Mapping[str, Any], quantity: str, title: str, colours: Mapping[str, str]
) -> Figure:
    """Return, per robot, bars of the transit predicted (planned cost x the fitted rate), the
    transit flown, the whole mission predicted (the plan's calm-air prediction, when it carries
    one) and the whole mission flown, for ``quantity`` 'energy' or 'time'.

    ``numbers`` is one experiment of the run summary (`analysis.experiment_numbers`). The gap
    between the transit bars and the whole-mission ones is what a transit-only cost leaves out.
    """
    unit = "energy_wh" if quantity == "energy" else "time_s"
    robots = list(numbers["robots"])
    whole = f"predicted_whole_mission_{unit}"
    bars = (
        ("predicted transit (plan × fitted rate)", f"predicted_transit_{unit}", "//", 0.35),
        ("flown transit", f"transit_{unit}", "", 0.6),
        *(
            [("predicted whole mission (the plan's prediction)", whole, "//", 0.7)]
            if all(numbers["robots"][r].get(whole) is not None for r in robots)
            else []
        ),
        ("flown whole mission", f"whole_mission_{unit}", "", 1.0),
    )
    figure, axes = _figure(1, 1, (max(6.4, 1.6 * len(robots) + 2.5), 4.6))
    ax = axes[0][0]
    width = 0.8 / len(bars)
    tallest = max((numbers["robots"][r][key] for r in robots for _, key, _, _ in bars), default=1)
    ax.set_ylim(0, 1.3 * tallest)  # headroom: the legend never hides a bar
    for n, (label, key, hatch, alpha) in enumerate(bars):
        xs = np.arange(len(robots)) + (n - (len(bars) - 1) / 2) * width
        ax.bar(
            xs,
            [numbers["robots"][r][key] for r in robots],
            width,
            color=[colours[r] for r in robots],
            alpha=alpha,
            hatch=hatch,
            edgecolor="black",
            linewidth=0.6,
            label=label,
            gid=f"bars {key}",
        )
    ax.set_xticks(np.arange(len(robots)), robots)
    ax.set_xlabel("robot")
    ax.set_ylabel("energy (Wh)" if quantity == "energy" else "flight time (s)")
    ax.set_title(title)
    ax.grid(alpha=0.3, axis="y")
    legend = ax.legend(fontsize=MIN_FONT_PT, loc="upper left")
    for patch in legend.get_patches():  # the legend shows the kind of bar, not a robot's colour
        patch.set_facecolor("0.5")
    return figure
