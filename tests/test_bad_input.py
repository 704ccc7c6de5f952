"""Every bad mission, plan file or option gets a one-line message naming the item, never a traceback.

The CLI runs in-process (``uavmrta.cli.main`` with a patched ``sys.argv``); one test runs it as a
subprocess to prove that no traceback reaches stderr. Each mission case breaks one thing in the
small valid mission ``BASE`` below, whose line numbers the expected messages quote.
"""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from uavmrta.cli import main
from uavmrta.planning.mission_plan import MissionPlan

# A 6 x 6 grid, depot at [0, 0]. Only r1 carries m2; s2's round trip costs 2 * (5 + 1) = 12 moves.
BASE = """\
version: 1
name: tiny
map:
  size: [6, 6]
  cell_size: 10.0
  georef:
    latitude: 49.0
    longitude: 0.1
obstacles: []
measurements:
  - id: m1
    color: "#ff0000"
  - id: m2
sites:
  - id: d
    cell: [0, 0]
    depot: true
  - id: s1
    cell: [3, 3]
    measurements: [m1]
  - id: s2
    cell: [5, 1]
    measurements: [m2]
robots:
  - id: r1
    sensors: [m1, m2]
    budget: 100
  - id: r2
    sensors: [m1]
"""
# Line numbers of BASE, for the messages: 4 size, 5 cell_size, 9 obstacles, 12 m1's color,
# 13 m2, 15 depot d (the sites list), 18 s1, 19 s1.cell, 21 s2, 22 s2.cell, 23 s2.measurements,
# 25 r1, 27 r1.budget, 28 r2, 29 r2.sensors.


def _edit(old: str, new: str) -> str:
    assert BASE.count(old) == 1, f"{old!r} must occur exactly once in BASE"
    return BASE.replace(old, new)


def run_cli(monkeypatch: pytest.MonkeyPatch, *args: object) -> None:
    monkeypatch.setattr(sys, "argv", ["uavmrta", *(str(a) for a in args)])
    main()


def cli_fails(
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    *args: object,
    code: int = 2,
) -> str:
    """Run the CLI, expect exit status ``code``, return its stderr."""
    with pytest.raises(SystemExit) as exc:
        run_cli(monkeypatch, *args)
    err = capsys.readouterr().err
    assert exc.value.code == code, err
    assert "Traceback" not in err
    return err


def assert_one_line_error(err: str, *fragments: str) -> None:
    text = err.strip()
    assert text.startswith("error:"), err
    assert "\n" not in text, f"not one line:\n{err}"
    for fragment in fragments:
        assert fragment in text, f"{fragment!r} not in {text!r}"


def write(tmp_path: Path, text: str | bytes, name: str = "mission.yaml") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


# --- missions --------------------------------------------------------------------------------

MISSION_CASES: dict[str, tuple[str | bytes, tuple[str, ...]]] = {
    "malformed-yaml": (
        _edit("cell: [3, 3]", "cell: [3, 3"),
        ("mission.yaml:20", "malformed YAML"),
    ),
    "empty": ("", ("mission.yaml", "the file is empty")),
    "blank": ("\n   \n", ("mission.yaml", "the file is empty")),
    "not-utf8": (b"name: \xff\xfe\n", ("mission.yaml", "not UTF-8")),
    "not-a-mapping": ("- a\n- b\n", ("mission.yaml", "must be a mapping")),
    "scalar": ("just text\n", ("mission.yaml", "must be a mapping")),
    "unknown-top-level-key": (
        _edit("obstacles: []", "obstacle: []"),
        ("mission.yaml:9", "obstacle", "unknown key"),
    ),
    "unknown-robot-key": (
        _edit("    budget: 100", "    budjet: 100"),
        ("mission.yaml:27", "robots[0] (r1).budjet", "unknown key"),
    ),
    "unknown-georef-key": (
        _edit("    longitude: 0.1", "    longitude: 0.1\n    altitud: 3"),
        ("mission.yaml:9", "map.georef.altitud", "unknown key"),
    ),
    "duplicate-yaml-key": (
        _edit("    budget: 100", "    budget: 100\n    budget: 50"),
        ("mission.yaml:28", "duplicate key 'budget'", "line 27"),
    ),
    # What a YAML parser can be fed: every one a message, none a traceback.
    "nul-character": ("name: t\x00\n", ("mission.yaml", "unacceptable character #x0000")),
    "control-character": ('name: "\x07bell"\n', ("mission.yaml", "unacceptable character")),
    "complex-key": ("? [a, b]\n: 1\n", ("mission.yaml", "a mapping key must be a plain value")),
    "deep-yaml": ("a: " + "[" * 3000 + "]" * 3000 + "\n", ("mission.yaml", "nested too deeply")),
    "deep-json": ('{"a": ' + "[" * 3000 + "]" * 3000 + "}", ("mission.yaml", "nested too deeply")),
    "5000-digit-integer": ("version: " + "9" * 5000 + "\n", ("mission.yaml", "4300 digits")),
    "recursive-alias": (_edit("obstacles: []", "obstacles: &r [*r]"), ("recursive alias",)),
    "obstacle-not-a-mapping": (
        _edit("obstacles: []", "obstacles: [5]"),
        ("obstacles[0]", "an obstacle needs one of the keys"),
    ),
    "alias-bomb": (
        "a: &a [x, x, x, x, x, x, x, x, x, x]\n"
        + "".join(
            f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n"
            for p, c in zip("abcdef", "bcdefg", strict=True)
        )
        + "name: t\n",
        ("once aliases are expanded",),
    ),
    # Every number finite and in its documented range, named with its line.
    "nan-altitude": (
        _edit("    longitude: 0.1", "    longitude: 0.1\n    altitude: .nan"),
        ("mission.yaml:9", "map.georef.altitude", "finite"),
    ),
    "infinite-cell-size": (
        _edit("cell_size: 10.0", "cell_size: .inf"),
        ("map.cell_size", "finite"),
    ),
    "infinite-cost-factor": (
        _edit("    budget: 100", "    budget: 100\n    cost_factor: .inf"),
        ("robots[0] (r1).cost_factor", "finite"),
    ),
    "huge-circle": (
        _edit("obstacles: []", "obstacles: [{circle: [35, 35], radius: 1e308}]"),
        ("obstacles[0]", "radius", "less than or equal"),
    ),
    "nan-circle-centre": (
        _edit("obstacles: []", "obstacles: [{circle: [.nan, 35], radius: 3}]"),
        ("obstacles[0]", "finite"),
    ),
    # Ids name files and page elements: a path, a hidden name or markup is refused at load.
    "robot-id-a-path": (_edit("  - id: r2", '  - id: "../../x"'), ("robots[1]", "id")),
    "robot-id-dot-dot": (_edit("  - id: r2", '  - id: ".."'), ("robots[1]", "id")),
    "site-id-markup": (
        _edit("  - id: s2", '  - id: "<img src=x onerror=alert(1)>"'),
        ("sites[2]", "id"),
    ),
    "duplicate-site-id": (
        _edit("  - id: s2", "  - id: s1"),
        ("mission.yaml:21", "sites[2]", "duplicate id 's1'"),
    ),
    "duplicate-robot-id": (
        _edit("  - id: r2", "  - id: r1"),
        ("mission.yaml:28", "robots[1]", "duplicate id 'r1'"),
    ),
    "duplicate-measurement-id": (
        _edit("  - id: m2", "  - id: m1"),
        ("mission.yaml:13", "measurements[1]", "duplicate id 'm1'"),
    ),
    "duplicate-measurement-in-site": (
        _edit("measurements: [m2]", "measurements: [m2, m2]"),
        ("mission.yaml:23", "sites[2].measurements", "duplicate id 'm2'"),
    ),
    "unknown-measurement-in-site": (
        _edit("measurements: [m2]", "measurements: [m9]"),
        ("mission.yaml:23", "sites[2] (s2).measurements[0]", "unknown measurement type 'm9'"),
    ),
    "unknown-measurement-in-sensors": (
        _edit("    sensors: [m1]\n", "    sensors: [m7]\n"),
        ("mission.yaml:29", "robots[1] (r2).sensors[0]", "unknown measurement type 'm7'"),
    ),
    "no-depot": (
        _edit("    depot: true", "    depot: false"),
        ("mission.yaml:15", "sites", "no site is the depot"),
    ),
    "two-depots": (
        _edit("    measurements: [m2]", "    depot: true"),
        ("mission.yaml:21", "sites[2] (s2)", "2 depots (d, s2)"),
    ),
    "depot-with-measurements": (
        _edit("    depot: true", "    depot: true\n    measurements: [m1]"),
        ("mission.yaml:18", "sites[0] (d).measurements", "the depot takes no measurement"),
    ),
    "site-without-measurement": (
        _edit("measurements: [m2]", "measurements: []"),
        ("mission.yaml:23", "sites[2] (s2).measurements", "at least one measurement"),
    ),
    "site-outside-grid": (
        _edit("cell: [5, 1]", "cell: [6, 1]"),
        ("mission.yaml:22", "sites[2] (s2).cell", "[6, 1]", "outside the 6 x 6 grid"),
    ),
    "two-sites-one-cell": (
        _edit("cell: [5, 1]", "cell: [3, 3]"),
        ("mission.yaml:22", "sites[2] (s2).cell", "also site s1"),
    ),
    "site-in-circle": (
        # Cell [3, 3] has its centre at (35 m, 35 m).
        _edit("obstacles: []", "obstacles: [{circle: [35, 35], radius: 4}]"),
        ("mission.yaml:19", "sites[1] (s1).cell", "[3, 3]", "inside an obstacle"),
    ),
    "site-in-rectangle": (
        _edit("obstacles: []", "obstacles: [{rectangle: [[3, 3], [4, 4]], units: cells}]"),
        ("mission.yaml:19", "sites[1] (s1).cell", "inside an obstacle"),
    ),
    "site-in-cells": (
        _edit("obstacles: []", "obstacles: [{cells: [[1, 1], [3, 3]]}]"),
        ("mission.yaml:19", "sites[1] (s1).cell", "inside an obstacle"),
    ),
    "site-in-text-grid": (
        # Top row first: s1 at y = 3 is the third row from the top.
        _edit("  size: [6, 6]", '  rows: "......\\n......\\n...#..\\n......\\n......\\n......"'),
        ("mission.yaml:19", "sites[1] (s1).cell", "inside an obstacle"),
    ),
    "text-grid-unequal-rows": (
        _edit("  size: [6, 6]", '  rows: "......\\n.....\\n......\\n......\\n......\\n......"'),
        ("mission.yaml:4", "map.rows", "row 2 (from the top) has 5 cells, the first has 6"),
    ),
    "text-grid-bad-character": (
        _edit("  size: [6, 6]", '  rows: "......\\n..x...\\n......\\n......\\n......\\n......"'),
        ("mission.yaml:4", "map.rows", "row 2", "'x'"),
    ),
    "obstacle-cell-outside-grid": (
        _edit("obstacles: []", "obstacles: [{cells: [[9, 0]]}]"),
        ("mission.yaml:9", "obstacles[0].cells[0]", "[9, 0]", "outside the 6 x 6 grid"),
    ),
    "obstacle-without-shape": (
        _edit("obstacles: []", "obstacles: [{radius: 3}]"),
        ("mission.yaml:9", "obstacles[0]", "'circle', 'rectangle' or 'cells'"),
    ),
    "walled-in-site": (
        _edit("obstacles: []", "obstacles: [{cells: [[2, 3], [4, 3], [3, 2], [3, 4]]}]"),
        ("mission.yaml:18", "site s1", "(s1, m1)", "r1 cannot reach s1", "r2 cannot reach s1"),
    ),
    "site-behind-no-fly-cells": (
        # s2 [5, 1] has the neighbours [4, 1], [5, 0], [5, 2]: all no-fly for r1, its only carrier.
        _edit("    budget: 100", "    no_fly: [[4, 1], [5, 0], [5, 2]]"),
        ("mission.yaml:21", "site s2", "(s2, m2)", "r1 cannot reach s2"),
    ),
    "no-fly-on-depot": (
        _edit("    budget: 100", "    no_fly: [[0, 0]]"),
        ("mission.yaml:27", "robots[0] (r1).no_fly[0]", "depot cell"),
    ),
    "measurement-nobody-carries": (
        _edit("    sensors: [m1, m2]", "    sensors: [m1]"),
        ("mission.yaml:21", "site s2", "(s2, m2)", "no robot carries a sensor for m2"),
    ),
    "budget-below-round-trip": (
        _edit("    budget: 100", "    budget: 11"),
        ("mission.yaml:21", "site s2", "r1 needs 12 for the round trip, budget 11"),
    ),
    "bad-colour": (
        _edit('"#ff0000"', '"red"'),
        ("mission.yaml:12", "measurements[0] (m1).color", "'red'", "#rrggbb"),
    ),
    "negative-cell-size": (
        _edit("cell_size: 10.0", "cell_size: -1.0"),
        ("mission.yaml:5", "map.cell_size", "greater than 0"),
    ),
    "negative-budget": (
        _edit("    budget: 100", "    budget: -5"),
        ("mission.yaml:27", "robots[0] (r1).budget", "greater than 0"),
    ),
    "missing-image-mask": (
        _edit("  size: [6, 6]", "  image: {path: missing.png}"),
        ("mission.yaml:4", "map.image.path", "missing.png", "does not exist"),
    ),
    "wrong-version": (
        _edit("version: 1", "version: 2"),
        ("mission.yaml:1", "version"),
    ),
}


@pytest.mark.parametrize("case", sorted(MISSION_CASES))
def test_bad_mission(
    case: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    text, fragments = MISSION_CASES[case]
    path = write(tmp_path, text)
    err = cli_fails(monkeypatch, capsys, "validate", path)
    assert_one_line_error(err, *fragments)


def test_base_mission_is_valid(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The cases above fail because of their one edit, not because BASE is bad."""
    run_cli(monkeypatch, "validate", write(tmp_path, BASE))
    assert capsys.readouterr().out.strip().endswith("valid")


def test_several_schema_errors_are_all_named(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    text = BASE.replace("obstacles: []", "obstacle: []").replace("budget: 100", "budjet: 100")
    err = cli_fails(monkeypatch, capsys, "validate", write(tmp_path, text))
    assert "2 errors" in err
    assert "mission.yaml:9: obstacle: unknown key" in err
    assert "mission.yaml:27: robots[0] (r1).budjet: unknown key" in err


def test_nonexistent_mission(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "no-such-mission.yaml"
    err = cli_fails(monkeypatch, capsys, "validate", missing)
    assert_one_line_error(err, "no-such-mission.yaml", "cannot read mission file")


@pytest.mark.parametrize("command", ["plan", "check"])
def test_bad_mission_through_plan_and_check(
    command: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    plan_path: Path,
) -> None:
    """``plan`` and ``check`` load missions the same way ``validate`` does."""
    path = write(tmp_path, _edit("    budget: 100", "    budjet: 100"), "broken.yaml")
    args = (
        ["plan", path, "--solver", "brute-force", "--out", tmp_path / "out.json"]
        if command == "plan"
        else ["check", path, plan_path]
    )
    err = cli_fails(monkeypatch, capsys, *args)
    assert_one_line_error(err, "broken.yaml:27", "robots[0] (r1).budjet", "unknown key")
    assert not (tmp_path / "out.json").exists()


def test_no_traceback_reaches_stderr(tmp_path: Path) -> None:
    """The real entry point, in its own process: exit status 2 and one line on stderr."""
    path = write(tmp_path, _edit("    budget: 100", "    budjet: 100"))
    done = subprocess.run(
        [sys.executable, "-m", "uavmrta.cli", "validate", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    assert_one_line_error(done.stderr, "mission.yaml:27", "robots[0] (r1).budjet", "unknown key")


# --- plan files ------------------------------------------------------------------------------


@pytest.fixture
def mission_path(tmp_path: Path) -> Path:
    return write(tmp_path, BASE)


@pytest.fixture
def plan_path(
    tmp_path: Path,
    mission_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> Path:
    """The optimal plan of BASE: r1 flies d -> s1 -> s2 -> d (6 + 4 + 6 = 16), r2 stays."""
    path = tmp_path / "tiny.plan.json"
    run_cli(
        monkeypatch,
        "plan",
        mission_path,
        "--solver",
        "brute-force",
        "--costs",
        "transit",
        "--out",
        path,
    )
    capsys.readouterr()
    document = json.loads(path.read_text())
    assert document["objective_value"] == 16
    assert sorted(document["routes"][0]) == [1, 2] and document["routes"][1] == []
    return path


def _edited_plan(plan_path: Path, edit: Any) -> Path:
    document = copy.deepcopy(json.loads(plan_path.read_text()))
    edit(document)
    path = plan_path.with_name("edited.plan.json")
    path.write_text(json.dumps(document))
    return path


def test_valid_plan_checks(
    mission_path: Path,
    plan_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    for args in (["check", plan_path], ["check", mission_path, plan_path]):
        run_cli(monkeypatch, *args)  # no SystemExit: status 0
        out = " ".join(capsys.readouterr().out.split())  # rich wraps stdout at 80 columns
        assert "tiny.plan.json: valid; objective minsum = 16, route costs 16, 0" in out


def _set(key: str, value: Any) -> Any:
    return lambda d: d.__setitem__(key, value)


def _set_robot(key: str, value: Any) -> Any:
    return lambda d: d["robots"][0].__setitem__(key, value)


def _set_first_leg_cells(value: Any) -> Any:
    return lambda d: d["robots"][0]["legs"][0].__setitem__("cells", value)


MALFORMED_PLANS: dict[str, tuple[Any, tuple[str, ...]]] = {
    "wrong-format": (_set("format", "geojson"), ("not a plan file", "'geojson'")),
    "wrong-version": (_set("version", 7), ("version 7",)),
    "routes-of-strings": (_set("routes", [["1", 2], []]), ("routes", "lists of site indices")),
    "routes-of-floats": (_set("routes", [[1, 2.5], []]), ("routes", "lists of site indices")),
    "routes-of-bools": (_set("routes", [[True], []]), ("routes", "lists of site indices")),
    "routes-not-a-list": (_set("routes", "1 2"), ("routes", "lists of site indices")),
    "routes-missing": (lambda d: d.pop("routes"), ("routes", "lists of site indices")),
    "assignment-of-strings": (_set("assignment", ["r1", 0]), ("assignment", "robot indices")),
    "route-cost-string": (_set_robot("route_cost", "16"), ("robots[0].route_cost", "number")),
    "robot-index-negative": (_set_robot("index", -1), ("robots[0].index", "robot index")),
    "robot-index-out-of-range": (_set_robot("index", 7), ("robots[0]", "robot or site index")),
    "leg-to-unknown-site": (
        lambda d: d["robots"][0]["legs"][0].__setitem__("to", 9),
        ("robots[0]", "robot or site index"),
    ),
    "leg-without-cost": (
        lambda d: d["robots"][0]["legs"][0].pop("cost"),
        ("robots[0].legs[0]", "'cost'"),
    ),
    "leg-cells-of-strings": (
        _set_first_leg_cells([[0, 0], [0, "1"]]),
        ("robots[0].legs[0].cells", "[x, y]"),
    ),
    "robots-not-a-list": (_set("robots", {"r1": 1}), ("robots", "list")),
    "route-cost-nan": (_set_robot("route_cost", math.nan), ("NaN is not a JSON number",)),
    "solver-param-infinity": (
        lambda d: d["solver"]["params"].__setitem__("weight", math.inf),
        ("Infinity is not a JSON number",),
    ),
}


@pytest.mark.parametrize("case", sorted(MALFORMED_PLANS))
def test_malformed_plan_file(
    case: str,
    mission_path: Path,
    plan_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    edit, fragments = MALFORMED_PLANS[case]
    path = _edited_plan(plan_path, edit)
    err = cli_fails(monkeypatch, capsys, "check", mission_path, path)
    assert_one_line_error(err, "edited.plan.json", *fragments)


def test_a_written_plan_is_strict_json(
    mission_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # ga-lns keeps an infinite budget_weight (hard budgets): JSON has no Infinity, so the file
    # says "inf", and any JSON parser reads it.
    path = mission_path.with_name("lns.plan.json")
    run_cli(monkeypatch, "plan", mission_path, "--time-limit", "0.2", "--out", path)
    capsys.readouterr()

    def refuse(name: str) -> None:
        raise AssertionError(f"{name} in a plan file")

    document = json.loads(path.read_text(), parse_constant=refuse)
    assert document["solver"]["params"]["budget_weight"] == "inf"
    assert MissionPlan.load(path).solver.params["budget_weight"] == "inf"


@pytest.mark.parametrize(
    ("text", "fragments"),
    [
        ("{oops", ("bad.plan.json:1", "not valid JSON")),
        ('{\n "routes": [[1, 2],\n', ("bad.plan.json:3", "not valid JSON")),
        ("", ("bad.plan.json", "not valid JSON")),
        ("[1, 2]", ("bad.plan.json", "a plan file is a JSON object")),
        ('{"seed": ' + "9" * 5000 + "}", ("bad.plan.json", "an integer of over 4300 digits")),
    ],
)
def test_plan_file_not_json(
    text: str,
    fragments: tuple[str, ...],
    tmp_path: Path,
    mission_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = write(tmp_path, text, "bad.plan.json")
    err = cli_fails(monkeypatch, capsys, "check", mission_path, path)
    assert_one_line_error(err, *fragments)


def test_missing_plan_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    err = cli_fails(monkeypatch, capsys, "check", tmp_path / "gone.plan.json")
    assert_one_line_error(err, "gone.plan.json", "cannot read plan file")


def test_plan_without_mission(
    plan_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _edited_plan(plan_path, lambda d: d.pop("mission"))
    err = cli_fails(monkeypatch, capsys, "check", path)
    assert_one_line_error(err, "edited.plan.json", "embeds no mission")


def test_plan_embedding_a_bad_mission(
    plan_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _edited_plan(plan_path, lambda d: d["mission"]["sites"][1].__setitem__("cell", [9, 9]))
    err = cli_fails(monkeypatch, capsys, "check", path)
    assert_one_line_error(err, "edited.plan.json", "sites[1] (s1).cell", "outside the 6 x 6 grid")


def _give_s2_to_r2(d: dict[str, Any]) -> None:
    d["routes"] = [[1], [2]]
    d["assignment"] = [0, 1]


VIOLATIONS: dict[str, tuple[Any, tuple[str, ...]]] = {
    "task-to-robot-without-sensor": (
        _give_s2_to_r2,
        ("task (s2, m2) goes to r2, which lacks its sensor",),
    ),
    "site-dropped-from-route": (
        _set("routes", [[1], []]),
        ("task (s2, m2) goes to r1, which never visits the site", "recomputed 12"),
    ),
    "site-visited-twice": (_set("routes", [[1, 2, 1], []]), ("robot r1 visits s1 more than once",)),
    "task-measurement-renamed": (
        lambda d: d["tasks"][0].__setitem__("measurement", "x"),
        ("the plan's tasks are not the mission's",),
    ),
    "site-ids-swapped": (
        lambda d: d.__setitem__("sites", list(reversed(d["sites"]))),
        ("the plan's site ids are not the mission's",),
    ),
    "site-index-out-of-range": (
        _set("routes", [[1, 2, 9], []]),
        ("robot r1 visits site indices [9], outside 1..2",),
    ),
    "assignment-to-no-robot": (
        _set("assignment", [0, 5]),
        ("task (s2, m2) goes to robot index 5, not a robot",),
    ),
    "too-few-routes": (_set("routes", [[1, 2]]), ("the plan has 1 routes for 2 robots",)),
    "false-objective": (_set("objective_value", 3), ("claims objective 3; recomputed 16",)),
    "false-route-cost": (
        _set_robot("route_cost", 10.0),
        ("robot r1's route cost claims 10; recomputed 16",),
    ),
    "leg-jumps": (
        _set_first_leg_cells([[0, 0], [3, 3]]),
        ("robot r1 leg d->s1 jumps from [0, 0] to [3, 3]",),
    ),
    # What the simulator, the fleet and the exports fly is the stops: they must be the routes'.
    "stops-emptied": (
        _set_robot("stops", []),
        ("robot r1's stops do not match its route and the tasks assigned to it",),
    ),
    "stop-task-changed": (
        lambda d: d["robots"][0]["stops"][0].__setitem__("tasks", [1]),
        ("robot r1's stops do not match",),
    ),
    "robot-entry-removed": (
        lambda d: d["robots"].pop(1),
        ("the plan has 1 robot entries for 2 robots",),
    ),
    "robot-entries-swapped": (
        lambda d: d["robots"].reverse(),
        ("robots[0] is r2 (index 1), not r1",),
    ),
    "site-ids-renamed": (_set_robot("sites", ["zz", "s2"]), ("robot r1's site ids ['zz', 's2']",)),
    "false-total-cost": (_set("total_cost", 3), ("claims total cost 3; recomputed 16",)),
    "false-longest-route": (_set("max_cost", 3), ("claims longest route 3; recomputed 16",)),
}


@pytest.mark.parametrize("case", sorted(VIOLATIONS))
def test_plan_violating_constraints(
    case: str,
    mission_path: Path,
    plan_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    edit, fragments = VIOLATIONS[case]
    path = _edited_plan(plan_path, edit)
    err = cli_fails(monkeypatch, capsys, "check", mission_path, path, code=1)
    assert "violation(s) in" in err and "edited.plan.json" in err
    for fragment in fragments:
        assert fragment in err, err


def test_plan_over_a_tighter_budget(
    tmp_path: Path,
    plan_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """The plan costs r1 16; checked against the same mission with r1's budget 15, it breaks it.

    The tighter mission is itself valid (each round trip costs 12 <= 15)."""
    tighter = write(tmp_path, _edit("    budget: 100", "    budget: 15"), "tighter.yaml")
    err = cli_fails(monkeypatch, capsys, "check", tighter, plan_path, code=1)
    assert "1 violation(s)" in err
    assert "robot r1's tour costs 16, over its budget 15 by 1" in err


@pytest.mark.parametrize(
    ("field", "value", "fragment"),
    [
        ("budget_used", 0.5, "robot r1 claims budget_used 0.5; the mission gives 0.16"),
        ("budget", 1000.0, "robot r1 claims budget 1000; the mission gives 100"),
        ("budget", None, "robot r1 claims budget none; the mission gives 100"),
    ],
)
def test_budget_claims_are_checked_against_the_embedded_mission(
    field: str,
    value: float | None,
    fragment: str,
    plan_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = _edited_plan(plan_path, _set_robot(field, value))
    err = cli_fails(monkeypatch, capsys, "check", path, code=1)
    assert "1 violation(s)" in err and fragment in err, err


# --- options ---------------------------------------------------------------------------------


def test_unknown_solver(
    mission_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    err = cli_fails(monkeypatch, capsys, "plan", mission_path, "--solver", "simplex")
    assert_one_line_error(err, "unknown solver 'simplex'", "brute-force", "ga-lns", "ga-paper")


def test_mission_and_instance_together(
    tmp_path: Path,
    mission_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    instance = write(tmp_path, "{}", "instance.json")
    err = cli_fails(monkeypatch, capsys, "plan", mission_path, "--instance", instance)
    assert_one_line_error(err, "MISSION", "--instance", "not both")


def test_brute_force_on_a_large_mission(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The bundled Laugui mission: 15 tasks over 9 sites is beyond brute force."""
    out = tmp_path / "laugui.plan.json"
    err = cli_fails(monkeypatch, capsys, "plan", "--solver", "brute-force", "--out", out)
    assert_one_line_error(err, "brute force would try", "9 sites", "at most")
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "fragments"),
    [
        (["--solver", "brute-force", "--population", "8"], ("--population", "GA solvers only")),
        (["--generations", "-1"], ("--generations",)),
        (["--time-limit", "0"], ("--time-limit",)),
        (["--objective", "minavg"], ("--objective", "minavg")),
        (["--bogus"], ("--bogus",)),
    ],
)
def test_bad_plan_options(
    args: list[str],
    fragments: tuple[str, ...],
    mission_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    err = cli_fails(monkeypatch, capsys, "plan", mission_path, *args)
    assert_one_line_error(err, *fragments)


def test_check_with_three_files(
    mission_path: Path,
    plan_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    err = cli_fails(monkeypatch, capsys, "check", mission_path, plan_path, plan_path)
    assert_one_line_error(err, "at most MISSION and PLAN")


# --- infeasible budgets ----------------------------------------------------------------------

# One robot, budget 11. Each round trip fits: d [0, 0] -> east [5, 0] -> d costs 10, and so does
# d -> north [0, 5] -> d. But r1 must serve both, and every tour through both costs
# 5 + 10 + 5 = 20 (east -> north is 5 + 5 moves): every plan exceeds the budget by 9.
FAR_APART = """\
version: 1
name: far
map:
  size: [6, 6]
  cell_size: 10.0
  georef: {latitude: 49.0, longitude: 0.1}
measurements:
  - id: m1
sites:
  - {id: d, cell: [0, 0], depot: true}
  - {id: east, cell: [5, 0], measurements: [m1]}
  - {id: north, cell: [0, 5], measurements: [m1]}
robots:
  - {id: r1, sensors: [m1], budget: 11}
"""


def test_far_apart_mission_is_valid(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Every single round trip fits the budget: the mission itself is not the problem."""
    run_cli(monkeypatch, "validate", write(tmp_path, FAR_APART))
    out = capsys.readouterr().out
    assert "r1: sensors m1; budget 11; farthest site 5" in out


@pytest.mark.parametrize("solver", ["ga-lns", "ga-paper"])
def test_plan_infeasible_within_budgets(
    solver: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    out = tmp_path / "far.plan.json"
    args = ["--solver", solver, "--generations", "5", "--population", "10", "--out", out]
    args += ["--costs", "transit"]  # budgets in the paper's units
    err = cli_fails(monkeypatch, capsys, "plan", write(tmp_path, FAR_APART), *args, code=3)
    text = err.strip()
    assert text.startswith("infeasible:") and "\n" not in text, err
    assert "robot r1's tour costs 20, over its budget 11 by 9" in text
    assert not out.exists()


def test_brute_force_infeasible_within_budgets(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["--solver", "brute-force", "--costs", "transit", "--out", tmp_path / "far.plan.json"]
    err = cli_fails(monkeypatch, capsys, "plan", write(tmp_path, FAR_APART), *args, code=3)
    assert "exceeds robot r1's budget by 9" in err


def test_a_solution_without_claims_checks_valid(
    mission_path: Path,
    plan_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """Routes and an assignment alone (a hand-written solution) claim no objective, costs or
    entries: checked, it is valid, under the mission's objective."""
    document = json.loads(plan_path.read_text())
    bare = {k: document[k] for k in ("format", "routes", "assignment")}
    path = write(plan_path.parent, json.dumps(bare), "bare.plan.json")
    run_cli(monkeypatch, "check", mission_path, path)
    assert "valid; objective minsum = 16" in capsys.readouterr().out


def test_a_given_mission_is_checked_not_the_embedded_one(
    mission_path: Path,
    plan_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = _edited_plan(plan_path, lambda d: d["mission"]["sites"][1].__setitem__("cell", [9, 9]))
    run_cli(monkeypatch, "check", mission_path, path)
    assert "valid" in capsys.readouterr().out
    err = cli_fails(monkeypatch, capsys, "check", path)  # the embedded one, named as such
    assert_one_line_error(err, "edited.plan.json", "mission.sites[1] (s1).cell")


def test_a_mission_name_never_makes_plan_write_outside_the_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "work").mkdir()
    path = write(tmp_path / "work", BASE.replace("name: tiny", "name: ../escaped"))
    monkeypatch.chdir(tmp_path / "work")
    run_cli(monkeypatch, "plan", path, "--solver", "brute-force")
    assert [p.name for p in (tmp_path / "work").glob("*.plan.json")] == ["escaped-minsum.plan.json"]
    assert not list(tmp_path.glob("*.plan.json"))


def test_an_unwritable_out_is_refused_before_solving(
    mission_path: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    out = tmp_path / "missing" / "p.json"
    err = cli_fails(monkeypatch, capsys, "plan", mission_path, "--out", out)
    assert_one_line_error(err, "p.json", "cannot write: no such folder")


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--port", "70000"], "'--port'"),
        (["--speed", "nan"], "'--speed'"),
        (["--speed", "0"], "'--speed'"),
        (["--rate", "1e308"], "'--rate'"),
        (["--loss", "1"], "'--loss'"),
        (["--start-at", "1e300"], "'--start-at'"),
        (["--start-at", "5"], "--start-at"),
        (["--mavlink", "garbage"], "'--mavlink'"),
        (["--mavlink", "udpout:127.0.0.1:99999"], "'--mavlink'"),
    ],
)
def test_bad_fleet_options_exit_2_before_any_uav_starts(
    args: list[str],
    fragment: str,
    plan_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    err = cli_fails(monkeypatch, capsys, "fleet", plan_path, "--no-supervise", *args)
    assert_one_line_error(err, fragment)
