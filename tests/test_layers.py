"""The package's layers: a lower layer never imports a higher one, and no module passes 800 lines.

Bottom to top: errors -> files -> mission -> costs -> planning -> sim -> fleet -> supervise,
report, export (side by side, none importing another) -> cli and the package's own
``__init__`` (the public API). Imports are read with `ast`, so a lazy import inside a function counts too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).parents[1] / "src" / "uavmrta"

LAYERS: dict[str, int] = {
    "errors": 0,
    "files": 1,
    "mission": 2,
    "costs": 3,
    "planning": 4,
    "sim": 5,
    "fleet": 6,
    "supervise": 7,
    "report": 7,
    "export": 7,
    "cli": 8,
    "": 9,  # uavmrta/__init__.py and __main__.py: the public API, above everything
}
MAX_MODULE_LINES = 800


def _part(module: str) -> str | None:
    """Return the package part of a dotted module name (``uavmrta.sim.route`` -> ``sim``)."""
    parts = module.split(".")
    if parts[0] != "uavmrta":
        return None
    if len(parts) == 1:
        return ""
    return parts[1] if parts[1] in LAYERS else ""


def _own_part(path: Path) -> str:
    relative = path.relative_to(PACKAGE)
    if len(relative.parts) == 1:
        name = relative.stem
        return name if name in LAYERS else ""
    return relative.parts[0]


def _imports(path: Path) -> list[tuple[int, str, tuple[str, ...]]]:
    """Return (line, module, names) of every absolute import of ``path``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name, ()) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.lineno, node.module, tuple(a.name for a in node.names)))
    return found


MODULES = sorted(PACKAGE.rglob("*.py"))


def test_the_walk_sees_every_layer() -> None:
    assert {_own_part(p) for p in MODULES} == set(LAYERS)


def upward_imports(path: Path, own: str) -> list[str]:
    """Return every import of ``path`` (a module of layer ``own``) that is not allowed: of a
    higher layer or a side-by-side one, or relative (which the walk could not place)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.level > 0:
            found.append(f"{path.name}:{node.lineno}: a relative import; import absolutely")
    for line, module, names in _imports(path):
        part = _part(module)
        if part is None or part == own:
            continue
        if part == "" and names and set(names) <= {"__version__"}:
            continue  # the version string, which the root defines and imports nothing for
        if LAYERS[part] >= LAYERS[own]:
            found.append(f"{path.name}:{line} imports {module} ({part or 'the package root'})")
    return found


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_imports_a_higher_layer(path: Path) -> None:
    upward = upward_imports(path, _own_part(path))
    assert not upward, "\n".join(upward)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_passes_800_lines(path: Path) -> None:
    lines = len(path.read_text(encoding="utf-8").splitlines())
    assert lines <= MAX_MODULE_LINES, f"{path.name} has {lines} lines: split it along its concerns"


def test_an_upward_import_is_caught(tmp_path: Path) -> None:
    # The rule itself, on modules written for it: upward, side by side, relative, allowed.
    module = tmp_path / "bad.py"
    module.write_text(
        "from uavmrta.sim.simulator import simulate\n"
        "import uavmrta.report.html\n"
        "from . import sibling\n"
        "from uavmrta.costs import SiteCosts\n"
        "from uavmrta import __version__\n"
    )
    found = upward_imports(module, "planning")
    assert [f.split(":")[1].split()[0] for f in found] == ["3", "1", "2"]
    assert upward_imports(module, "cli") == [found[0]]  # only the relative one stays wrong
    assert len(upward_imports(module, "export")) == 2  # relative, and report beside export
