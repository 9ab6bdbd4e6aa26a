"""How the suite's tests are handed to the xdist workers (`--dist loadgroup`).

Each test file is one unit, so that a module's fixtures are built by one worker only; the
browser tests are one unit (one service and one Chromium), and so are the tests that use the
graded class (`klass`), so that one worker builds it and none waits for it. The units of the
folders whose tests wait longest (the browser, the service, the grading class) go first, so
that short engine and library tests fill the end of the run on each worker.
"""

from __future__ import annotations

from pathlib import Path

import pytest

HERE = Path(__file__).parent
FIRST = ("web", "server", "grading")


def unit(item: pytest.Item) -> str:
    top = item.path.relative_to(HERE).parts[0] if item.path.is_relative_to(HERE) else ""
    if top == "web":
        return "browser"
    if "klass" in getattr(item, "fixturenames", ()):
        return "grading-class"
    return item.nodeid.split("::")[0]


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    def rank(item: pytest.Item) -> int:
        top = item.path.relative_to(HERE).parts[0] if item.path.is_relative_to(HERE) else ""
        return FIRST.index(top) if top in FIRST else len(FIRST)

    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(unit(item)))
    items.sort(key=rank)  # stable: the order within each folder stays
