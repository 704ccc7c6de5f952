"""Load a mission file (YAML or JSON) into a `Mission`, or say exactly what is wrong with it.

Parsing keeps the line of every node so that an error names ``file:line`` as well as the item;
duplicate keys, which YAML would silently overwrite, are errors. Validation runs in two steps:
the schema (`uavmrta.mission.schema`), then the cross-references a schema cannot express (ids,
measurement names, the depot, cells on the grid and off obstacles).
"""

from __future__ import annotations

import hashlib
import importlib.resources
import math
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray
from pydantic import ValidationError

from uavmrta.errors import MissionError
from uavmrta.mission.airframe import (
    DEFAULT_INSPECTION_SPEED_M_S,
    F450_CLASS,
    LIPO_CELL_R0_OHM,
    STANDARD_GRAVITY_M_S2,
    Airframe,
    lipo_cells,
)
from uavmrta.mission.model import (
    CircleArea,
    GeoReference,
    Grid,
    Measurement,
    Mission,
    Robot,
    Site,
)
from uavmrta.mission.schema import (
    MAX_BACKGROUND_BYTES,
    MAX_MAP_CELLS,
    UNION_TAGS,
    AirframeSpec,
    CellsObstacle,
    CircleObstacle,
    EnergyBudgetSpec,
    MapSpec,
    MissionSpec,
    RectangleObstacle,
)
from uavmrta.mission.wind import Wind

EXAMPLES = ("laugui",)
"""Missions shipped inside the package; ``laugui`` is the paper's scenario."""


class _LineLoader(yaml.SafeLoader):
    """A safe YAML loader that refuses duplicate keys instead of keeping the last one."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None,
                    None,
                    f"duplicate key {key!r} (first given on line {seen[key]})",
                    key_node.start_mark,
                )
            seen[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=deep)


def example_path(name: str = "laugui") -> Path:
    """Return the path of a mission shipped with the package."""
    if name not in EXAMPLES:
        raise MissionError(f"unknown example {name!r}; examples: {', '.join(EXAMPLES)}")
    resource = importlib.resources.files("uavmrta.mission") / "examples" / f"{name}.yaml"
    return Path(str(resource))


def load_mission(path: str | Path) -> Mission:
    """Return the mission in a YAML or JSON file; raise `MissionError` naming what is wrong."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise MissionError(f"cannot read mission file: {exc.strerror}", location=str(path)) from exc
    return parse_mission(raw, source=str(path), base_dir=path.parent)


def parse_mission(
    raw: bytes | str, *, source: str = "<memory>", base_dir: Path | None = None
) -> Mission:
    """Return the mission in a file's text; ``base_dir`` resolves an image mask's path."""
    data_bytes = raw.encode() if isinstance(raw, str) else raw
    try:
        text = data_bytes.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MissionError("the file is not UTF-8 text", location=source) from exc
    data, root = _parse_yaml(text, source)
    lines = _LineIndex(root, source)
    try:
        spec = MissionSpec.model_validate(data)
    except ValidationError as exc:
        raise _schema_error(exc, data, lines) from None
    return build_mission(
        spec,
        source=source,
        sha256=hashlib.sha256(data_bytes).hexdigest(),
        lines=lines,
        base_dir=base_dir or Path.cwd(),
    )


def mission_from_document(document: Any, *, source: str = "<plan>") -> Mission:
    """Return the mission a plan file embeds (`Mission.to_document` output)."""
    try:
        spec = MissionSpec.model_validate(document)
    except ValidationError as exc:
        raise _schema_error(exc, document, _LineIndex(None, source)) from None
    return build_mission(spec, source=source)


def _reason(exc: yaml.YAMLError) -> str:
    """Return a YAML error's reason in one line (the reader's messages span several)."""
    return " ".join(str(exc).split())


def _parse_yaml(text: str, source: str) -> tuple[Any, yaml.Node | None]:
    if not text.strip():
        raise MissionError("the file is empty", location=source)
    try:
        loader = _LineLoader(text)  # its reader refuses NUL and control characters at once
    except yaml.YAMLError as exc:
        raise MissionError(f"malformed YAML/JSON: {_reason(exc)}", location=source) from None
    try:  # one parse: the composed node tree keeps the lines, the data is built from it
        root = loader.get_single_node()
        data = loader.construct_document(root) if root is not None else None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"{source}:{mark.line + 1}" if mark else source
        raise MissionError(f"malformed YAML/JSON: {exc.problem or exc}", location=where) from None
    except yaml.YAMLError as exc:
        raise MissionError(f"malformed YAML/JSON: {_reason(exc)}", location=source) from None
    except RecursionError:
        raise MissionError("malformed YAML/JSON: nested too deeply", location=source) from None
    except TypeError:  # a complex key, ``? [a, b]``: unhashable as a mapping key
        raise MissionError(
            "malformed YAML/JSON: a mapping key must be a plain value", location=source
        ) from None
    except ValueError as exc:  # an integer of more digits than Python converts
        reason = str(exc).split(";")[0]
        raise MissionError(f"malformed YAML/JSON: {reason}", location=source) from None
    finally:
        loader.dispose()
    if not isinstance(data, dict):
        raise MissionError("a mission file must be a mapping of keys to values", location=source)
    _check_shape(data, source)
    return data, root


MAX_DEPTH = 64
"""Nesting a mission never needs (a contour point is 4 deep): deeper is a recursive alias."""
MAX_VALUES = 2_000_000
"""Values after YAML aliases are expanded: a few aliases of aliases can stand for billions."""


def _check_shape(data: Any, source: str) -> None:
    """Refuse a document nested deeper than `MAX_DEPTH` (``&r [*r]`` is infinitely deep) or
    holding more than `MAX_VALUES` values once its aliases are expanded, before the schema
    walks it."""
    stack = [(data, 0)]
    seen = 0
    while stack:
        value, depth = stack.pop()
        seen += 1
        if depth > MAX_DEPTH:
            raise MissionError(
                f"malformed YAML/JSON: nested more than {MAX_DEPTH} deep (a recursive alias?)",
                location=source,
            )
        if seen > MAX_VALUES:
            raise MissionError(
                f"malformed YAML/JSON: more than {MAX_VALUES:,} values once aliases are expanded",
                location=source,
            )
        if isinstance(value, dict):
            stack.extend((v, depth + 1) for v in value.values())
        elif isinstance(value, list):
            stack.extend((v, depth + 1) for v in value)


class _LineIndex:
    """Find the file line of an item path (``('sites', 3, 'cell')``) in the composed YAML."""

    def __init__(self, root: yaml.Node | None, source: str):
        self.root = root
        self.source = source

    def node(self, path: Sequence[str | int]) -> yaml.Node | None:
        node = self.root
        for part in path:
            child = None
            if isinstance(node, yaml.MappingNode):
                child = next((v for k, v in node.value if k.value == part), None)
                if child is None:  # an unknown key: point at the key itself
                    child = next((k for k, _ in node.value if k.value == part), None)
            elif isinstance(node, yaml.SequenceNode) and isinstance(part, int):
                child = node.value[part] if 0 <= part < len(node.value) else None
            if child is None:
                continue  # a path step that is not in the file (a union tag): skip it
            node = child
        return node

    def where(self, path: Sequence[str | int]) -> str:
        node = self.node(path)
        return f"{self.source}:{node.start_mark.line + 1}" if node is not None else self.source


def _item_name(path: Sequence[str | int], data: Any) -> str:
    """Return ``sites[3] (a4).cell`` for a path, naming list entries by their id."""
    text = ""
    node = data
    for part in path:
        if isinstance(part, int):
            text += f"[{part}]"
            node = node[part] if isinstance(node, list) and 0 <= part < len(node) else None
            if isinstance(node, dict) and isinstance(node.get("id"), str):
                text += f" ({node['id']})"
        else:
            if isinstance(node, dict) and part in node:
                node = node[part]
            elif part in UNION_TAGS:
                continue  # the union tag of an obstacle or a budget, not a key
            else:
                node = None
            text += f".{part}" if text else str(part)
    return text or "mission"


def _schema_error(exc: ValidationError, data: Any, lines: _LineIndex) -> MissionError:
    messages = []
    for error in exc.errors():
        path = [p for p in error["loc"] if isinstance(p, str | int)]
        message = str(error["msg"])
        if error["type"] == "extra_forbidden":
            message = "unknown key"
        elif error["type"] == "missing":
            message = "required key missing"
        messages.append(f"{lines.where(path)}: {_item_name(path, data)}: {message}")
    if len(messages) == 1:
        return MissionError(messages[0])
    return MissionError(f"{len(messages)} errors in the mission file:\n  " + "\n  ".join(messages))


def build_mission(
    spec: MissionSpec,
    *,
    source: str = "<memory>",
    sha256: str = "",
    lines: _LineIndex | None = None,
    base_dir: Path | None = None,
) -> Mission:
    """Return the mission a validated spec describes, after its cross-reference checks."""
    lines = lines or _LineIndex(None, source)

    def fail(message: str, path: Sequence[str | int], item: str | None = None) -> MissionError:
        return MissionError(message, item=item or _item_name(path, raw), location=lines.where(path))

    raw = spec.model_dump(mode="python")
    base_blocked = _base_map(spec.map, base_dir or Path.cwd(), lines, fail)
    if spec.background is not None and base_dir is not None:
        # Checked where the file is read from (a plan's embedded mission has no folder).
        try:
            read_background_image(base_dir, spec.background.image)
        except ValueError as exc:
            raise fail(str(exc), ["background", "image"]) from None
    ny, nx = base_blocked.shape
    blocked = base_blocked.copy()
    circles: list[CircleArea] = []
    for n, obstacle in enumerate(spec.obstacles):
        blocked |= _rasterise(obstacle, nx, ny, spec.map.cell_size, fail, ("obstacles", n))
        if isinstance(obstacle, CircleObstacle):
            scale = spec.map.cell_size if obstacle.units == "cells" else 1.0
            offset = 0.5 * spec.map.cell_size if obstacle.units == "cells" else 0.0
            circles.append(
                CircleArea(
                    obstacle.circle[0] * scale + offset,
                    obstacle.circle[1] * scale + offset,
                    obstacle.radius * scale,
                )
            )
    grid = Grid(nx, ny, spec.map.cell_size, spec.map.connectivity, blocked, base_blocked)

    _check_unique((m.id for m in spec.measurements), "measurements", fail)
    _check_unique((s.id for s in spec.sites), "sites", fail)
    _check_unique((r.id for r in spec.robots), "robots", fail)
    known = {m.id for m in spec.measurements}

    depots = [n for n, s in enumerate(spec.sites) if s.depot]
    if not depots:
        raise fail("no site is the depot; mark exactly one site with 'depot: true'", ["sites"])
    if len(depots) > 1:
        ids = ", ".join(spec.sites[n].id for n in depots)
        raise fail(f"{len(depots)} depots ({ids}); a mission has exactly one", ["sites", depots[1]])

    cells_seen: dict[tuple[int, int], str] = {}
    for n, s in enumerate(spec.sites):
        where: list[str | int] = ["sites", n]
        if not grid.contains(s.cell):
            raise fail(f"cell {list(s.cell)} is outside the {nx} x {ny} grid", [*where, "cell"])
        if blocked[s.cell[1], s.cell[0]]:
            raise fail(f"cell {list(s.cell)} is inside an obstacle", [*where, "cell"])
        if s.cell in cells_seen:
            raise fail(f"cell {list(s.cell)} is also site {cells_seen[s.cell]}", [*where, "cell"])
        cells_seen[s.cell] = s.id
        if s.depot and s.measurements:
            raise fail("the depot takes no measurement", [*where, "measurements"])
        if not s.depot and not s.measurements:
            raise fail("a site needs at least one measurement type", [*where, "measurements"])
        _check_unique(s.measurements, f"sites[{n}].measurements", fail, [*where, "measurements"])
        for k, q in enumerate(s.measurements):
            if q not in known:
                raise fail(_unknown(q, known), [*where, "measurements", k])

    for n, r in enumerate(spec.robots):
        where = ["robots", n]
        _check_unique(r.sensors, f"robots[{n}].sensors", fail, [*where, "sensors"])
        for k, q in enumerate(r.sensors):
            if q not in known:
                raise fail(_unknown(q, known), [*where, "sensors", k])
        for k, c in enumerate(r.no_fly):
            if not grid.contains(c):
                raise fail(f"no-fly cell {list(c)} is outside the grid", [*where, "no_fly", k])
            if c == spec.sites[depots[0]].cell:
                raise fail("the depot cell cannot be a no-fly cell", [*where, "no_fly", k])

    order = depots + [n for n in range(len(spec.sites)) if n != depots[0]]
    sites = tuple(
        Site(
            id=spec.sites[n].id,
            cell=spec.sites[n].cell,
            radius=spec.sites[n].radius,
            measurements=tuple(spec.sites[n].measurements),
            is_depot=spec.sites[n].depot,
            contour=tuple(spec.sites[n].contour or ()) or None,
        )
        for n in order
    )
    robots = tuple(_robot(spec, n, fail) for n in range(len(spec.robots)))
    locations = {f"sites[{m}]": lines.where(["sites", n]) for m, n in enumerate(order)}
    locations.update({f"robots[{n}]": lines.where(["robots", n]) for n in range(len(robots))})
    document = spec.model_dump(mode="json", exclude_none=True)
    document["map"]["rows"] = grid.rows_text()
    document["map"].pop("image", None)
    document["map"]["size"] = [nx, ny]
    for entry, robot in zip(document["robots"], robots, strict=True):
        entry["speed"] = robot.speed  # a fleet's speed written out: the robot's own from now on
    # In the schema's order, so that a mission read back from a plan writes the same bytes.
    document["map"] = {k: document["map"][k] for k in MapSpec.model_fields if k in document["map"]}
    return Mission(
        name=spec.name,
        description=spec.description,
        objective=spec.objective,
        grid=grid,
        georef=GeoReference(**spec.map.georef.model_dump()),
        measurements=tuple(Measurement(m.id, m.name, m.color) for m in spec.measurements),
        sites=sites,
        robots=robots,
        obstacle_circles=tuple(circles),
        document=document,
        source=source,
        sha256=sha256,
        locations=locations,
        wind=None if spec.wind is None else Wind(**spec.wind.model_dump()),
    )


def _robot(spec: MissionSpec, n: int, fail: Any) -> Robot:
    """Return robot n of a spec with the fleet's defaults under its own keys, key by key."""
    r = spec.robots[n]
    fleet = spec.fleet
    speed = r.speed
    if "speed" not in r.model_fields_set and fleet is not None and fleet.speed is not None:
        speed = fleet.speed
    inspection = _first(r.inspection_speed, fleet.inspection_speed if fleet else None)
    altitude = _first(r.altitude, fleet.altitude if fleet else None)
    airframe = _airframe(spec, n, fail)
    budget: float | None = None
    energy_wh: float | None = None
    if isinstance(r.budget, EnergyBudgetSpec):
        energy_wh = _energy_budget_wh(r.budget, airframe, fail, ["robots", n, "budget"])
    else:
        budget = r.budget
    return Robot(
        r.id,
        tuple(r.sensors),
        budget,
        speed,
        r.cost_factor,
        tuple(r.no_fly),
        airframe=airframe,
        inspection_speed=DEFAULT_INSPECTION_SPEED_M_S if inspection is None else inspection,
        altitude=altitude,
        energy_budget_wh=energy_wh,
    )


def _first(*values: float | None) -> float | None:
    return next((v for v in values if v is not None), None)


#: The mission's airframe keys and the `Airframe` fields they set (the same unit).
_AIRFRAME_FIELDS = {
    "mass_kg": "mass_kg",
    "rotors": "rotor_count",
    "rotor_diameter_m": "rotor_diameter_m",
    "frontal_area_m2": "frontal_area_drag_m2",
    "rotor_drag_per_s": "rotor_drag_per_s",
    "figure_of_merit": "figure_of_merit",
    "induced_power_factor": "induced_power_factor",
    "drivetrain_efficiency": "drivetrain_efficiency",
}

_CAPACITY_KEYS = ("capacity_wh", "capacity_mah")


def _airframe(spec: MissionSpec, n: int, fail: Any) -> Airframe:
    """Return robot n's airframe: its own keys over the fleet's over the default's.

    Each merged key remembers the item path it was written at, so that an error names the
    robot's key or the fleet's, whichever the value came from.
    """
    own = spec.robots[n].airframe
    fleet = spec.fleet.airframe if spec.fleet is not None else None
    keys: dict[str, tuple[Any, list[str | int]]] = {}
    battery: dict[str, tuple[Any, list[str | int]]] = {}
    blocks: list[tuple[AirframeSpec | None, list[str | int]]] = [
        (fleet, ["fleet", "airframe"]),
        (own, ["robots", n, "airframe"]),
    ]
    for block, where in blocks:
        if block is None:
            continue
        for key, value in block.model_dump(exclude_none=True).items():
            if key != "battery":
                keys[key] = (value, [*where, key])
        pack = block.battery.model_dump(exclude_none=True) if block.battery is not None else {}
        if any(key in pack for key in _CAPACITY_KEYS):  # one key in two units
            for key in _CAPACITY_KEYS:
                battery.pop(key, None)
        battery.update({key: (value, [*where, "battery", key]) for key, value in pack.items()})
    if not keys and not battery:
        return F450_CLASS
    fields: dict[str, Any] = {
        field: keys[key][0] for key, field in _AIRFRAME_FIELDS.items() if key in keys
    }
    if "max_tilt_deg" in keys:
        fields["max_tilt_rad"] = math.radians(keys["max_tilt_deg"][0])
    mass = fields.get("mass_kg", F450_CLASS.mass_kg)
    if "max_thrust_n" in keys:
        thrust, thrust_item = keys["max_thrust_n"]
        weight = mass * STANDARD_GRAVITY_M_S2
        if thrust <= weight:
            raise fail(
                f"{thrust:g} N of thrust cannot lift the {mass:g} kg airframe "
                f"(its weight is {weight:.3g} N)",
                thrust_item,
            )
        fields["max_vertical_accel_m_s2"] = thrust / mass - STANDARD_GRAVITY_M_S2
    fields.update(_battery_fields(battery, fail))
    try:
        return Airframe(**{**_default_fields(), **fields})
    except ValueError as exc:
        item: list[str | int] = ["fleet", "airframe"]
        if own is not None:
            item = ["robots", n, "airframe"]
        raise fail(str(exc), item) from None


def _default_fields() -> dict[str, Any]:
    return {name: getattr(F450_CLASS, name) for name in Airframe.__dataclass_fields__}


def _battery_fields(battery: dict[str, tuple[Any, list[str | int]]], fail: Any) -> dict[str, Any]:
    """Return the `Airframe` battery fields of a merged battery block."""
    value = {key: v for key, (v, _) in battery.items()}
    fields: dict[str, Any] = {}
    voltage = value.get("voltage_v")
    if voltage is not None:
        fields["battery_nominal_voltage_v"] = voltage
        # Unless given, 5 mOhm per LiPo cell of that voltage (3.7 V each).
        fields["battery_internal_resistance_ohm"] = lipo_cells(voltage) * LIPO_CELL_R0_OHM
    if "internal_resistance_ohm" in value:
        fields["battery_internal_resistance_ohm"] = value["internal_resistance_ohm"]
    if "capacity_wh" in value:
        fields["battery_capacity_wh"] = value["capacity_wh"]
    if "capacity_mah" in value:
        if voltage is None:
            raise fail(
                "a capacity in mAh needs the pack's 'voltage_v' (here or in the fleet's battery)",
                battery["capacity_mah"][1],
            )
        fields["battery_capacity_wh"] = value["capacity_mah"] / 1000.0 * voltage
    if "reserve_percent" in value:
        fields["battery_reserve_fraction"] = value["reserve_percent"] / 100.0
    return fields


def _energy_budget_wh(
    budget: EnergyBudgetSpec, airframe: Airframe, fail: Any, where: list[str | int]
) -> float:
    """Return a budget in energy, Wh, after checking it fits the pack's usable energy."""
    capacity, usable = airframe.battery_capacity_wh, airframe.usable_energy_wh
    reserve = 100.0 * airframe.battery_reserve_fraction
    if budget.energy_wh is not None:
        energy, given = budget.energy_wh, f"{budget.energy_wh:g} Wh"
    else:
        assert budget.battery_percent is not None  # the schema requires one of the two
        energy = budget.battery_percent / 100.0 * capacity
        given = f"{budget.battery_percent:g} % of the {capacity:.4g} Wh pack ({energy:.4g} Wh)"
    if energy > usable * (1.0 + 1e-12):
        raise fail(
            f"{given} exceeds the pack's usable {usable:.4g} Wh "
            f"({capacity:.4g} Wh less its {reserve:g} % landing reserve)",
            where,
        )
    return energy


def _unknown(name: str, known: Iterable[str]) -> str:
    return f"unknown measurement type {name!r}; the mission defines {', '.join(sorted(known))}"


def _check_unique(
    values: Iterable[str], what: str, fail: Any, path: Sequence[str | int] = ()
) -> None:
    seen: dict[str, int] = {}
    for n, value in enumerate(values):
        if value in seen:
            where = list(path) if path else [what, n]
            raise fail(f"duplicate id {value!r} (also entry {seen[value]})", where, f"{what}[{n}]")
        seen[value] = n


def _base_map(spec: MapSpec, base_dir: Path, lines: _LineIndex, fail: Any) -> NDArray[np.bool_]:
    """Return the base occupancy ``[y, x]`` from the text grid, the image, or an empty map."""
    if spec.rows is not None:
        rows = [row.strip() for row in spec.rows.strip("\n").splitlines()]
        rows = [row for row in rows if row]
        if not rows:
            raise fail("the text grid has no rows", ["map", "rows"])
        width = len(rows[0])
        for n, row in enumerate(rows):
            if len(row) != width:
                raise fail(
                    f"row {n + 1} (from the top) has {len(row)} cells, the first has {width}",
                    ["map", "rows"],
                )
            bad = set(row) - {"#", "."}
            if bad:
                raise fail(
                    f"row {n + 1} (from the top) holds {''.join(sorted(bad))!r}; use '#' or '.'",
                    ["map", "rows"],
                )
        mask = np.array([[c == "#" for c in row] for row in rows[::-1]], dtype=bool)
    elif spec.image is not None:
        mask = _image_mask(spec, base_dir, fail)
    else:
        assert spec.size is not None  # the schema requires it then
        return np.zeros((spec.size[1], spec.size[0]), dtype=bool)
    if spec.size is not None and tuple(spec.size) != (mask.shape[1], mask.shape[0]):
        raise fail(
            f"size {list(spec.size)} disagrees with the base map's {mask.shape[1]} x {mask.shape[0]}",
            ["map", "size"],
        )
    return mask


#: The first bytes of the background images accepted, and their media types.
BACKGROUND_MAGIC = {b"\x89PNG\r\n\x1a\n": "image/png", b"\xff\xd8\xff": "image/jpeg"}


def read_background_image(folder: str | Path, image: str) -> tuple[bytes, str]:
    """Return the bytes and media type of a mission's background image ``image`` (its
    ``background.image``), a file inside ``folder`` (the mission file's).

    Raises:
        ValueError: the path leaves the folder (absolute, ``..``, a symbolic link out), the
            file is missing or larger than `MAX_BACKGROUND_BYTES`, or it is not a PNG or JPEG
            by its first bytes; the message says which.
    """
    base = Path(folder).resolve()
    path = (base / image).resolve()
    if not path.is_relative_to(base):
        raise ValueError(
            f"background image {image!r} is outside the mission's folder {str(base)!r}"
        )
    try:
        with path.open("rb") as fh:
            data = fh.read(MAX_BACKGROUND_BYTES + 1)
    except FileNotFoundError:
        raise ValueError(f"background image {str(path)!r} does not exist") from None
    except OSError as exc:
        raise ValueError(f"cannot read background image {str(path)!r}: {exc.strerror}") from None
    if len(data) > MAX_BACKGROUND_BYTES:
        raise ValueError(
            f"background image {str(path)!r} is larger than {MAX_BACKGROUND_BYTES} bytes"
        )
    media = next((kind for magic, kind in BACKGROUND_MAGIC.items() if data.startswith(magic)), None)
    if media is None:
        raise ValueError(f"background image {str(path)!r} is neither a PNG nor a JPEG file")
    return data, media


def _image_mask(spec: MapSpec, base_dir: Path, fail: Any) -> NDArray[np.bool_]:
    from PIL import Image, UnidentifiedImageError

    assert spec.image is not None
    path = base_dir / spec.image.path
    try:
        with Image.open(path) as image:  # reads the header only: the size comes first
            width, height = image.size
            if not (1 <= width <= MAX_MAP_CELLS and 1 <= height <= MAX_MAP_CELLS):
                raise fail(
                    f"image {str(path)!r} is {width} x {height} pixels; a map has at most "
                    f"{MAX_MAP_CELLS} x {MAX_MAP_CELLS} cells, one per pixel",
                    ["map", "image", "path"],
                )
            grey = np.asarray(image.convert("L"), dtype=np.uint8)
    except FileNotFoundError:
        raise fail(f"image {str(path)!r} does not exist", ["map", "image", "path"]) from None
    except (UnidentifiedImageError, OSError, Image.DecompressionBombError) as exc:
        raise fail(f"cannot read image {str(path)!r}: {exc}", ["map", "image", "path"]) from None
    dark = grey < spec.image.threshold
    mask = dark if spec.image.obstacle == "dark" else ~dark
    return np.ascontiguousarray(mask[::-1])


def _rasterise(
    obstacle: CircleObstacle | RectangleObstacle | CellsObstacle,
    nx: int,
    ny: int,
    cell_size: float,
    fail: Any,
    path: tuple[str, int],
) -> NDArray[np.bool_]:
    """Return the cells an obstacle blocks: those whose centre it covers."""
    xs, ys = np.meshgrid(np.arange(nx), np.arange(ny))
    if isinstance(obstacle, CellsObstacle):
        mask = np.zeros((ny, nx), dtype=bool)
        for k, (x, y) in enumerate(obstacle.cells):
            if not (x < nx and y < ny):
                raise fail(f"cell {[x, y]} is outside the {nx} x {ny} grid", [*path, "cells", k])
            mask[y, x] = True
        return mask
    # Cell centres in the obstacle's own units: cells put cell [i, j]'s centre at (i, j).
    cx, cy = (
        (xs, ys) if obstacle.units == "cells" else ((xs + 0.5) * cell_size, (ys + 0.5) * cell_size)
    )
    if isinstance(obstacle, CircleObstacle):
        ox, oy = obstacle.circle
        return np.asarray((cx - ox) ** 2 + (cy - oy) ** 2 <= obstacle.radius**2)
    (x0, y0), (x1, y1) = obstacle.rectangle
    return np.asarray((cx >= x0) & (cx <= x1) & (cy >= y0) & (cy <= y1))


def iter_examples() -> Iterator[tuple[str, Path]]:
    """Yield every shipped example mission with its path."""
    for name in EXAMPLES:
        yield name, example_path(name)
