"""The mission's background picture: checked where it is read (inside the mission's folder,
bounded, a PNG or a JPEG by its first bytes), kept in the plan's mission, and served by the
page's server from memory (never fetched from anywhere)."""

from __future__ import annotations

import io
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from PIL import Image
from supervise_helpers import png_bytes, tiny_mission

from uavmrta.errors import MissionError
from uavmrta.mission import load_mission
from uavmrta.mission.load import read_background_image
from uavmrta.supervise.replay import background_corners, background_files
from uavmrta.supervise.server import SupervisionServer


def _jpeg() -> bytes:
    buffer = io.BytesIO()
    Image.new("RGB", (16, 8), (10, 200, 30)).save(buffer, format="JPEG")
    return buffer.getvalue()


def test_a_mission_with_a_background_keeps_it_in_its_document(tmp_path: Path) -> None:
    mission = load_mission(tiny_mission(tmp_path))
    block = mission.document["background"]
    assert block["image"] == "site.png"
    corners = background_corners(mission)
    assert corners is not None
    # the bounds given are about the 80 x 60 m grid, south-west a little outside its origin
    assert -10.0 < corners["west"] < 0.0 and -15.0 < corners["south"] < 0.0
    assert 80.0 < corners["east"] < 100.0 and 60.0 < corners["north"] < 80.0
    data, media = read_background_image(tmp_path, "site.png")
    assert (data, media) == (png_bytes(), "image/png")


def test_a_jpeg_is_accepted(tmp_path: Path) -> None:
    (tmp_path / "photo.jpg").write_bytes(_jpeg())
    assert read_background_image(tmp_path, "photo.jpg")[1] == "image/jpeg"


@pytest.mark.parametrize(
    ("image", "words"),
    [
        ("../outside.png", "outside the mission's folder"),
        ("/etc/hostname", "outside the mission's folder"),
        ("link.png", "outside the mission's folder"),
        ("missing.png", "does not exist"),
        ("notes.txt", "neither a PNG nor a JPEG"),
        ("sub", "cannot read"),
    ],
)
def test_a_bad_background_is_refused_naming_the_item(
    tmp_path: Path, image: str, words: str
) -> None:
    folder = tmp_path / "mission"
    folder.mkdir()
    (tmp_path / "outside.png").write_bytes(png_bytes())
    (folder / "link.png").symlink_to(tmp_path / "outside.png")
    (folder / "notes.txt").write_text("GIF89a is not what this says", encoding="utf-8")
    (folder / "sub").mkdir()
    path = tiny_mission(folder, background=image)
    with pytest.raises(MissionError) as caught:
        load_mission(path)
    message = str(caught.value)
    assert "background.image" in message and words in message, message


def test_a_background_too_large_is_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "site.png").write_bytes(png_bytes())
    monkeypatch.setattr("uavmrta.mission.load.MAX_BACKGROUND_BYTES", 100)
    with pytest.raises(ValueError, match="larger than 100 bytes"):
        read_background_image(tmp_path, "site.png")


def test_bounds_must_run_south_west_to_north_east(tmp_path: Path) -> None:
    path = tiny_mission(tmp_path, bounds=[[49.5006, 0.0999], [49.4999, 0.1012]])
    with pytest.raises(MissionError, match="north-east of the first"):
        load_mission(path)


def _get(url: str) -> tuple[int, str | None, bytes]:
    try:
        with urllib.request.urlopen(url, timeout=10) as response:
            return response.status, response.headers.get("Content-Type"), response.read()
    except urllib.error.HTTPError as exc:
        return exc.code, None, b""


def test_the_server_serves_the_picture_from_memory(tmp_path: Path) -> None:
    picture = read_background_image(*_written(tmp_path))
    server = SupervisionServer({"scene": {}}, port=0, files=background_files(picture)).start()
    try:
        (tmp_path / "site.png").unlink()  # held in memory: the file is no longer needed
        status, kind, body = _get(server.url + "api/background")
        assert (status, kind, body) == (200, "image/png", png_bytes())
        assert _get(server.url + "api/site.png")[0] == 404  # no other path reaches a file
    finally:
        server.stop()
    bare = SupervisionServer({"scene": {}}, port=0, files=background_files(None)).start()
    try:
        assert _get(bare.url + "api/background")[0] == 404
    finally:
        bare.stop()


def _written(folder: Path) -> tuple[Path, str]:
    (folder / "site.png").write_bytes(png_bytes())
    return folder, "site.png"
