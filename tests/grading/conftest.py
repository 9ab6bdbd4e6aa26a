"""Fixtures: the class of bundles made once per test session (across xdist workers) from real
engine runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from grading.bundle import Bundle
from tests.grading.classgen import SEDSIM, Engine, Profile, engine_digest, make_class, profiles
from tests.session_cache import once_per_session


@pytest.fixture(scope="session")
def engine(tmp_path_factory: pytest.TempPathFactory) -> Engine:
    if not SEDSIM.exists():
        pytest.fail(f"{SEDSIM} is missing: run `make build` first")
    return Engine(tmp_path_factory.mktemp("runs"))


@pytest.fixture(scope="session")
def klass(
    engine: Engine, tmp_path_factory: pytest.TempPathFactory, worker_id: str
) -> list[tuple[Profile, Bundle]]:
    """The class, built by the first worker that needs it; the others read its bundles (profiles
    hold functions, so they are matched again by name)."""

    def build() -> list[tuple[str, Bundle]]:
        return [(p.name, b) for p, b in make_class(engine)]

    bundles = dict(once_per_session(tmp_path_factory, worker_id, f"class-{engine_digest()}", build))
    return [(p, bundles[p.name]) for p in profiles()]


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
