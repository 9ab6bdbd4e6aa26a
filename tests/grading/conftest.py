"""Fixtures: the class of bundles made once per session from real engine runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from grading.bundle import Bundle
from tests.grading.classgen import SEDSIM, Engine, Profile, make_class


@pytest.fixture(scope="session")
def engine(tmp_path_factory: pytest.TempPathFactory) -> Engine:
    if not SEDSIM.exists():
        pytest.fail(f"{SEDSIM} is missing: run `make build` first")
    return Engine(tmp_path_factory.mktemp("runs"))


@pytest.fixture(scope="session")
def klass(engine: Engine) -> list[tuple[Profile, Bundle]]:
    return make_class(engine)


@pytest.fixture(scope="session")
def class_dir(
    klass: list[tuple[Profile, Bundle]], tmp_path_factory: pytest.TempPathFactory
) -> Path:
    """The class as an LMS download gives it: a folder of zips (one is a folder bundle)."""
    from grading.bundle import to_zip, write_folder

    folder = tmp_path_factory.mktemp("class")
    for i, (p, b) in enumerate(klass):
        if i == 0:
            write_folder(b, folder / p.name)
        else:
            (folder / f"{p.name}.zip").write_bytes(to_zip(b))
    return folder
