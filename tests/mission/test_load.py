"""Loading missions: the bundled example, map sources, obstacles, and the plan round trip."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from uavmrta.errors import MissionError
from uavmrta.mission import load_mission, parse_mission
from uavmrta.mission.load import iter_examples, mission_from_document
from uavmrta.mission.schema import mission_json_schema

ROOT = Path(__file__).resolve().parents[2]


def test_laugui_is_the_papers_scenario(laugui):
    assert (laugui.grid.nx, laugui.grid.ny) == (17, 19)
    assert laugui.sites[0].id == "a1" and laugui.sites[0].is_depot
    assert len(laugui.sites) == 10 and len(laugui.tasks) == 15
    assert [r.sensors for r in laugui.robots] == [("m1", "m3"), ("m2",), ("m2", "m3"), ("m1", "m4")]
    # the paper numbers cells from 1: a3 is (11, 2) there
    assert laugui.sites[laugui.site_index("a3")].cell == (10, 1)
    # the top row is all obstacle, the bottom row starts with six obstacle cells
    assert laugui.grid.blocked[-1].all()
    assert laugui.grid.blocked[0, :6].all() and not laugui.grid.blocked[0, 6]


def test_every_example_loads():
    names = [name for name, path in iter_examples() if load_mission(path).tasks]
    assert names == ["laugui"]


def test_an_image_mask_gives_the_same_map_as_the_text_grid(tmp_path, laugui):
    grey = np.where(laugui.grid.blocked[::-1], 0, 255).astype(np.uint8)
    Image.fromarray(grey).save(tmp_path / "mask.png")
    text = laugui.source and Path(laugui.source).read_text()
    rows_start = text.index("  rows: |")
    rows_end = text.index("measurements:")
    masked = text[:rows_start] + "  image: {path: mask.png, threshold: 128}\n" + text[rows_end:]
    (tmp_path / "m.yaml").write_text(masked)
    mission = load_mission(tmp_path / "m.yaml")
    np.testing.assert_array_equal(mission.grid.blocked, laugui.grid.blocked)


def test_obstacles_rasterise_by_cell_centre(make_tiny):
    rows = "\n".join(["......"] * 6)
    extra = """
obstacles:
  - {circle: [30, 30], radius: 10}
  - {rectangle: [[0, 5], [1, 5]], units: cells}
  - {cells: [[5, 0]]}
"""
    mission = make_tiny(
        rows,
        ["{id: d, cell: [0, 0], depot: true}", "{id: a, cell: [5, 5], measurements: [m1]}"],
        ["{id: r, sensors: [m1]}"],
        extra=extra,
    )
    blocked = mission.grid.blocked
    # centres (25, 25), (35, 25), (25, 35), (35, 35) are within 10 m of (30, 30): cells 2..3
    assert blocked[2:4, 2:4].all() and blocked[2:4, 2:4].sum() == 4
    assert blocked[5, 0] and blocked[5, 1] and not blocked[5, 2]
    assert blocked[0, 5]
    assert int(blocked.sum()) == 7
    assert mission.obstacle_circles[0].radius == 10


def test_a_plan_embeds_a_mission_that_loads_back_the_same(laugui):
    again = mission_from_document(json.loads(json.dumps(laugui.to_document())))
    np.testing.assert_array_equal(again.grid.blocked, laugui.grid.blocked)
    assert again.sites == laugui.sites and again.robots == laugui.robots
    assert again.georef == laugui.georef


def test_json_missions_are_accepted(laugui):
    mission = parse_mission(json.dumps(laugui.to_document()), source="laugui.json")
    assert mission.tasks == laugui.tasks


def test_the_published_json_schema_is_current():
    published = json.loads((ROOT / "docs" / "mission-schema.json").read_text())
    assert published == json.loads(json.dumps(mission_json_schema()))


@pytest.mark.parametrize("key", ["map", "sites", "robots", "measurements"])
def test_the_schema_requires_the_main_sections(key):
    assert key in mission_json_schema()["required"]


def _png_header(width: int, height: int) -> bytes:
    """Return a PNG that claims ``width`` x ``height`` grey pixels and holds none (a bomb's
    header: whatever decodes it first allocates width * height bytes)."""
    import struct
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IEND", b"")


@pytest.mark.parametrize(
    ("width", "height", "reason"),
    [(20000, 20000, "decompression bomb"), (5000, 10, "a map has at most 4096 x 4096 cells")],
)
def test_an_image_larger_than_a_map_is_refused_before_decoding(
    tmp_path, laugui, width, height, reason
):
    (tmp_path / "big.png").write_bytes(_png_header(width, height))
    text = Path(laugui.source).read_text()
    rows_start, rows_end = text.index("  rows: |"), text.index("measurements:")
    masked = text[:rows_start] + "  image: {path: big.png}\n" + text[rows_end:]
    (tmp_path / "m.yaml").write_text(masked)
    # Pillow's own bomb guard answers first at 20000 x 20000; the map's bound at 5000 x 10.
    with pytest.raises(MissionError, match=rf"map\.image\.path: .*{reason}"):
        load_mission(tmp_path / "m.yaml")


def test_a_free_form_meta_is_kept_and_ignored_but_other_keys_are_errors(laugui):
    text = Path(laugui.source).read_text()
    meta = "meta: {generator: ring, args: {seed: 3, sizes: [1, 2.5, null]}}\n"
    mission = parse_mission(text + meta, source="m.yaml")
    assert mission.tasks == laugui.tasks
    assert mission.to_document()["meta"]["args"]["seed"] == 3  # kept in the plan's copy
    with pytest.raises(MissionError, match="metadata"):
        parse_mission(text + meta.replace("meta:", "metadata:"), source="m.yaml")
