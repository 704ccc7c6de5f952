"""Atomic writes: the new text or the old, the usual permissions, no debris on failure."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from uavmrta.errors import InputError
from uavmrta.files import write_text_atomic


def test_writes_and_replaces_leaving_only_the_target(tmp_path: Path) -> None:
    target = tmp_path / "plan.json"
    write_text_atomic(target, "old\n")
    assert write_text_atomic(target, "new\n") == target
    assert target.read_text(encoding="utf-8") == "new\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]


def test_permissions_follow_the_umask(tmp_path: Path) -> None:
    previous = os.umask(0o027)
    try:
        target = write_text_atomic(tmp_path / "a.json", "{}")
    finally:
        os.umask(previous)
    assert stat.S_IMODE(target.stat().st_mode) == 0o640


def test_a_missing_folder_is_an_input_error_naming_the_file(tmp_path: Path) -> None:
    target = tmp_path / "gone" / "plan.json"
    with pytest.raises(InputError, match=r"gone/plan.json: cannot write"):
        write_text_atomic(target, "{}")
    assert list(tmp_path.iterdir()) == []


def test_an_interrupted_write_keeps_the_old_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    target = tmp_path / "plan.json"
    target.write_text("old\n", encoding="utf-8")

    def broken_replace(src: object, dst: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(KeyboardInterrupt):
        write_text_atomic(target, "new\n")
    assert target.read_text(encoding="utf-8") == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]
