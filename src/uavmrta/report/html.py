"""The self-contained HTML report: one file, figures embedded as data URIs, no network needed."""

from __future__ import annotations

import base64
import html
from pathlib import Path
from typing import Any

from uavmrta.files import write_text_atomic
from uavmrta.report.analysis import NEAR_TIE

PAGE_IMAGE_WIDTH_PX = 1200
"""The widest a figure is shown on the page (CSS px): the body's maximum width. A wider PNG is
scaled down to it, so the figures' font sizes are chosen for this width (figures.py)."""

PAGE_STYLE = f"""
body {{ font-family: system-ui, sans-serif; max-width: {PAGE_IMAGE_WIDTH_PX}px; margin: 2em auto; color: #222; }}
h1 {{ font-size: 1.6em; }} h2 {{ margin-top: 1.8em; border-bottom: 1px solid #ccc; }}
table {{ border-collapse: collapse; margin: 0.6em 0; font-size: 0.92em; }}
th, td {{ border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }}
th:first-child, td:first-child {{ text-align: left; }}
img {{ max-width: 100%; border: 1px solid #eee; margin: 0.4em 0; }}
.ok {{ color: #186a1d; font-weight: bold; }} .bad {{ color: #b00020; font-weight: bold; }}
.note {{ color: #555; font-size: 0.9em; }}
"""


def metres(value: float | None) -> str:
    """Return a distance for the report, or "- (one UAV at a time)" where there is none."""
    return "- (one UAV at a time)" if value is None else f"{value:.1f} m"


def image_tag(path: Path, alt: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


def html_table(header: list[str], rows: list[list[Any]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(_fmt(v))}</td>" for v in row) + "</tr>" for row in rows
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}" if abs(value) < 1e4 else f"{value:.0f}"
    return str(value)


def bottleneck_sentence(bottleneck: dict[str, Any]) -> str:
    """Return which robot the plan says is longest and which flew longest, in one sentence."""
    predicted = ", ".join(bottleneck["predicted_robots"])
    tied = " (tied)" if len(bottleneck["predicted_robots"]) > 1 else ""
    if bottleneck["agree"]:
        verdict = "the plan was right"
    elif bottleneck.get("near_tie"):
        verdict = (
            f"a near-tie: the plan gave {bottleneck['flown_robot']} "
            f"{_value(bottleneck, bottleneck['flown_robot_planned'])}, within "
            f"{100 * NEAR_TIE:g} % of the longest"
        )
    else:
        verdict = "the plan picked the wrong robot"
    return (
        f"MinMax bottleneck: the plan says {predicted}{tied} ({_basis(bottleneck)}); "
        f"{bottleneck['flown_robot']} flew longest ({bottleneck['flown_time_s']:.1f} s, whole "
        f"mission): {verdict}."
    )


def _basis(bottleneck: dict[str, Any]) -> str:
    """Return what the plan's pick rests on: its predicted time, or its cost."""
    return _value(bottleneck, bottleneck["predicted_cost"])


def _value(bottleneck: dict[str, Any], value: float) -> str:
    if bottleneck.get("basis") == "predicted time":
        return f"predicted {value:.1f} s"
    return f"cost {value:g}"


_SCOPE_NAMES = {
    "transit": "transit, cumulative",
    "whole_mission": "whole mission, cumulative",
    "transit_per_leg": "transit, per leg",
}


def _experiment(numbers: dict[str, Any], quantity: str) -> str:
    unit = "Wh" if quantity == "energy" else "s"
    key = f"{quantity}_vs_cost"
    rows = [
        [
            robot,
            " → ".join(r["sites"]),
            r["planned_cost"],
            r[f"predicted_transit_{'energy_wh' if quantity == 'energy' else 'time_s'}"],
            r["transit_energy_wh"],
            r["whole_mission_energy_wh"],
            r["transit_time_s"],
            r["whole_mission_time_s"],
            *(r["fits"][scope][key]["r"] for scope in _SCOPE_NAMES),
            r["status"],
        ]
        for robot, r in numbers["robots"].items()
    ]
    pooled = ", ".join(
        f"{name} r = <b>{numbers['fits'][scope][key]['r']:.4f}</b>"
        for scope, name in _SCOPE_NAMES.items()
    )
    rate = numbers[f"{'wh' if quantity == 'energy' else 's'}_per_cost_unit_transit"]
    transit, whole = numbers["flown_transit_energy_wh"], numbers["flown_whole_mission_energy_wh"]
    ratio = f" (whole mission {whole / transit:.2f}× transit)" if transit > 0 else ""
    # The longest robot is what MinMax minimises; under MinSum it is no claim of the plan.
    bottleneck = (
        f" {html.escape(bottleneck_sentence(numbers['bottleneck']))}"
        if numbers["objective"] == "minmax"
        else ""
    )
    return (
        f"<p>Planned objective <b>{numbers['planned_objective']:g}</b> cost units (transit only: "
        f"the cost prices the legs between sites, not take-off, inspection or landing). Flown: "
        f"{numbers['flown_whole_mission_energy_wh']:.2f} Wh over the whole mission, of which "
        f"{numbers['flown_transit_energy_wh']:.2f} Wh in transit{ratio}; mission complete after "
        f"{numbers['flown_completion_time_s']:.1f} s. Tasks "
        f"performed {numbers['tasks_performed']}/{numbers['tasks_planned']}; minimum separation "
        f"between UAVs {metres(numbers['min_separation_m'])}.</p>"
        f"<p>{quantity.capitalize()} against cost, all robots: {pooled}. Fitted rate "
        f"{rate:.4g} {unit} per cost unit (transit); the predicted column is planned cost × this "
        f"rate.{bottleneck}</p>"
        + html_table(
            [
                "robot",
                "sequence",
                "planned cost",
                f"predicted transit {unit}",
                "transit energy (Wh)",
                "whole-mission energy (Wh)",
                "transit time (s)",
                "whole-mission time (s)",
                *(f"r {quantity} vs cost ({name})" for name in _SCOPE_NAMES.values()),
                "status",
            ],
            rows,
        )
    )


def write_report(path: Path, summary: dict[str, Any], figures: dict[str, Path]) -> None:
    """Write the report: the summary's numbers and every PNG figure, in one HTML file."""
    minsum, minmax = summary["experiments"]["minsum"], summary["experiments"]["minmax"]
    checks = summary["checks"]
    verdicts = "".join(
        f'<li class="{"ok" if ok else "bad"}">{"✔" if ok else "✘"} {html.escape(text)}</li>'
        for text, ok in checks.items()
    )
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>uavmrta report: {html.escape(summary['mission'])}</title>",
        f"<style>{PAGE_STYLE}</style></head><body>",
        f"<h1>Mission {html.escape(summary['mission'])}: does the planned cost predict the flight?</h1>",
        f"<p class='note'>Seed {summary['seed']}; solver {html.escape(summary['solver'])}; "
        f"simulated at {summary['dt_s']:g} s steps. Made by uavmrta {html.escape(summary['version'])}.</p>",
        f"<ul>{verdicts}</ul>",
        "<h2>Plans</h2>",
        image_tag(figures["map"], "map with both plans"),
        "<h2>MinSum (patrol): energy against cost</h2>",
        _experiment(minsum, "energy"),
        image_tag(figures["planned_flown_minsum"], "predicted and flown energy per robot, MinSum"),
        image_tag(figures["battery_minsum"], "battery over time, MinSum"),
        image_tag(figures["cumulative_energy_minsum"], "cumulative energy and cost, MinSum"),
        image_tag(figures["correlation_energy_minsum"], "energy against cost, MinSum"),
        "<h2>MinMax (emergency): flight time against cost</h2>",
        _experiment(minmax, "time"),
        image_tag(figures["planned_flown_minmax"], "predicted and flown time per robot, MinMax"),
        image_tag(figures["battery_minmax"], "battery over time, MinMax"),
        image_tag(figures["cumulative_time_minmax"], "cumulative time and cost, MinMax"),
        image_tag(figures["correlation_time_minmax"], "time against cost, MinMax"),
        "<h2>Files</h2><p class='note'>Plans, flight logs (CSV) and figures (PNG, SVG) are in the "
        "folder of this report; <code>summary.json</code> holds every number above.</p>",
        "</body></html>",
    ]
    write_text_atomic(path, "\n".join(parts))
