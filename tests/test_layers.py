"""Imports run one way, down the layers: sedlab (the shared library that knows the engine) <-
grading <- server <- cli (the command line). A module may import its own layer and those below,
never one above: this walks every import statement, including those inside functions."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ["sedlab", "grading", "server", "cli"]  # bottom first


def imported_packages(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("package", LAYERS)
def test_no_import_reaches_up(package: str) -> None:
    above = set(LAYERS[LAYERS.index(package) + 1 :])
    wrong = {
        str(p.relative_to(ROOT)): sorted(imported_packages(p) & above)
        for p in sorted((ROOT / package).rglob("*.py"))
        if imported_packages(p) & above
    }
    assert not wrong, f"{package} imports a layer above it: {wrong}"


def test_the_walk_sees_an_upward_import(tmp_path: Path) -> None:
    bad = tmp_path / "m.py"
    bad.write_text("def f():\n    from server.lab import Lab\n    import cli.commands\n")
    assert imported_packages(bad) == {"server", "cli"}


def test_exit_codes_match_the_engine_header() -> None:
    from sedlab.engine import Exit

    header = (ROOT / "engine" / "src" / "errors.h").read_text()
    body = header[header.index("enum ExitCode") : header.index("};")]
    codes = {}
    for line in body.splitlines():
        if "=" in line:
            name, value = line.strip().rstrip(",").split("=")
            codes[name.strip().removeprefix("EXIT_")] = int(value)
    assert codes == {e.name: e.value for e in Exit}


ENGINE = ROOT / "engine" / "src"


def includes(path: Path) -> set[str]:
    """The headers a C file includes, by name ("mpi.h", "grains.h")."""
    found: set[str] = set()
    for line in path.read_text().splitlines():
        words = line.replace("#", " # ", 1).split()
        if words[:2] == ["#", "include"] and len(words) > 2:
            found.add(words[2].strip('<>"'))
    return found


def test_engine_rooms_include_one_way() -> None:
    """comm.c alone talks to MPI and knows no grains; grains know neither comm nor the
    decomposition (which packs them for comm)."""
    files = sorted(ENGINE.glob("*.[ch]"))
    assert [p.name for p in files if "mpi.h" in includes(p)] == ["comm.c"]
    for name in ("comm.c", "comm.h"):
        assert not includes(ENGINE / name) & {"grains.h", "decomposition.h"}, name
    for name in ("grains.c", "grains.h"):
        assert not includes(ENGINE / name) & {"comm.h", "decomposition.h"}, name


def test_the_include_walk_sees_an_include(tmp_path: Path) -> None:
    bad = tmp_path / "x.c"
    bad.write_text('#include <mpi.h>\n#  include "grains.h"\n/* #include "no.h" */\n')
    assert includes(bad) == {"mpi.h", "grains.h"}
