"""The order the suite's tests are handed to the xdist workers in."""

from __future__ import annotations

from pathlib import Path

import pytest

HERE = Path(__file__).parent
# folders whose tests wait longest (on the service, on many engine runs) go first, so that the
# short tests fill the end of the run on each worker; any other folder keeps its place after them
FIRST = ("server", "grading", "web")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    def rank(item: pytest.Item) -> int:
        top = item.path.relative_to(HERE).parts[0] if item.path.is_relative_to(HERE) else ""
        return FIRST.index(top) if top in FIRST else len(FIRST)

    items.sort(key=rank)  # stable: the order within each folder stays
