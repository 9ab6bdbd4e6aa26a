"""The order the suite's test files are handed to the xdist workers in (`--dist loadfile`: each
file to one worker, so that a module's fixtures are built once).

The folders whose tests wait longest (the browser, the service, the grading class) go first,
so that short engine and library files fill the end of the run on each worker.
"""

from __future__ import annotations

from pathlib import Path

import pytest

HERE = Path(__file__).parent
FIRST = ("web", "server", "grading")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    def rank(item: pytest.Item) -> int:
        top = item.path.relative_to(HERE).parts[0] if item.path.is_relative_to(HERE) else ""
        return FIRST.index(top) if top in FIRST else len(FIRST)

    items.sort(key=rank)  # stable: the order within each folder stays
