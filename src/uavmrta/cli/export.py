"""``uavmrta export``: write a mission plan in ground-station and GIS formats."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from uavmrta.cli.common import output_folder, overwrite_option, plan_argument
from uavmrta.errors import InputError

if TYPE_CHECKING:
    from uavmrta.export.source import ExportSource
    from uavmrta.files import OutputFolder

#: Largest --layer-spacing accepted, m (a level 10 km above the first is no inspection flight).
MAX_LAYER_SPACING_M = 1000.0
#: Largest |--geoid-separation|, m: the geoid departs from the ellipsoid by at most ~110 m.
MAX_GEOID_SEPARATION_M = 200.0


@dataclass(frozen=True)
class ExportOptions:
    """The options every export shares: how UAVs are separated, and the geoid separation."""

    separation: str
    layer_spacing_m: float
    geoid_separation_m: float


def _separation_options(command: Callable[..., Any]) -> Callable[..., Any]:
    command = click.option(
        "--geoid-separation",
        "geoid_separation_m",
        type=float,
        default=0.0,
        show_default=True,
        metavar="METRES",
        help="Geoid height above the WGS-84 ellipsoid at the map's origin (N): the home "
        "altitude written is the mission's georef.altitude (ellipsoidal) less N. No geoid "
        "model is bundled: 0 takes the ellipsoid for mean sea level.",
    )(command)
    command = click.option(
        "--layer-spacing",
        "layer_spacing_m",
        type=float,
        default=5.0,
        show_default=True,
        metavar="METRES",
        help="Vertical distance between two UAVs' flight levels with --separation layers.",
    )(command)
    return click.option(
        "--separation",
        type=click.Choice(["layers", "holds", "none"]),
        default="layers",
        show_default=True,
        help="layers: each flying UAV its own flight level; holds: every UAV at its mission "
        "level, waiting outside a site another holds for the seconds the calm-air schedule "
        "gives; none: every UAV at its mission level, no waits.",
    )(command)


def _options(separation: str, layer_spacing_m: float, geoid_separation_m: float) -> ExportOptions:
    if not (math.isfinite(layer_spacing_m) and 0.0 < layer_spacing_m <= MAX_LAYER_SPACING_M):
        raise InputError(
            f"--layer-spacing must be above 0 and at most {MAX_LAYER_SPACING_M:g} m, "
            f"not {layer_spacing_m}"
        )
    if not (
        math.isfinite(geoid_separation_m) and abs(geoid_separation_m) <= MAX_GEOID_SEPARATION_M
    ):
        raise InputError(
            f"--geoid-separation must be within ±{MAX_GEOID_SEPARATION_M:g} m, "
            f"not {geoid_separation_m}"
        )
    return ExportOptions(separation, layer_spacing_m, geoid_separation_m)


def _load(plan_path: str, options: ExportOptions) -> ExportSource:
    from uavmrta.export.source import load_export_source

    source = load_export_source(
        plan_path,
        separation=options.separation,  # type: ignore[arg-type]
        layer_spacing_m=options.layer_spacing_m,
        geoid_separation_m=options.geoid_separation_m,
    )
    levels = ", ".join(f"{r.robot_id} {r.altitude_m:g} m" for r in source.routes)
    if levels:
        click.echo(f"flight levels above home ({options.separation}): {levels}")
    return source


@click.group()
def export() -> None:
    """Export a mission plan: QGroundControl .plan, QGC WPL 110 waypoints, GeoJSON."""


def _report(paths: list[Path], skipped: list[str]) -> None:
    for path in paths:
        click.echo(f"wrote {path}")
    if skipped:
        click.echo(f"no file for {', '.join(skipped)}: no site to visit (stays at the depot)")


def _per_uav(
    plan_path: str,
    out_dir: str,
    overwrite: bool,
    layout: OutputFolder,
    writer: Callable[..., list[Path]],
    options: ExportOptions,
) -> None:
    source = _load(plan_path, options)
    output_folder(out_dir, layout, overwrite)
    flying = {r.robot_id for r in source.routes}
    skipped = [r.id for r in source.plan.robots if r.id not in flying]
    _report(writer(source, out_dir), skipped)


@export.command()
@plan_argument()
@click.argument("out_dir", metavar="DIR", type=click.Path(file_okay=False))
@overwrite_option()
@_separation_options
def qgc(
    plan_path: str,
    out_dir: str,
    overwrite: bool,
    separation: str,
    layer_spacing_m: float,
    geoid_separation_m: float,
) -> None:
    """Write one QGroundControl .plan per UAV of PLAN into DIR (new or empty; with
    --overwrite, one holding only .plan files, which are all replaced)."""
    from uavmrta.export.qgc import QGC_OUTPUT, write_qgc_plans

    options = _options(separation, layer_spacing_m, geoid_separation_m)
    _per_uav(plan_path, out_dir, overwrite, QGC_OUTPUT, write_qgc_plans, options)


@export.command()
@plan_argument()
@click.argument("out_dir", metavar="DIR", type=click.Path(file_okay=False))
@overwrite_option()
@_separation_options
def wpl(
    plan_path: str,
    out_dir: str,
    overwrite: bool,
    separation: str,
    layer_spacing_m: float,
    geoid_separation_m: float,
) -> None:
    """Write one QGC WPL 110 waypoint file per UAV of PLAN into DIR (new or empty; with
    --overwrite, one holding only .waypoints files, which are all replaced)."""
    from uavmrta.export.wpl import WPL_OUTPUT, write_wpl_files

    options = _options(separation, layer_spacing_m, geoid_separation_m)
    _per_uav(plan_path, out_dir, overwrite, WPL_OUTPUT, write_wpl_files, options)


@export.command(name="geojson")
@plan_argument()
@click.argument("out_file", metavar="FILE", type=click.Path(dir_okay=False))
@_separation_options
def geojson_command(
    plan_path: str,
    out_file: str,
    separation: str,
    layer_spacing_m: float,
    geoid_separation_m: float,
) -> None:
    """Write PLAN's sites, obstacles and routes to FILE as RFC 7946 GeoJSON."""
    from uavmrta.export.geojson import write_geojson

    options = _options(separation, layer_spacing_m, geoid_separation_m)
    _report([write_geojson(_load(plan_path, options), out_file)], [])
