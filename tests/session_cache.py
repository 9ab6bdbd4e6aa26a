"""A value built once per test session and shared by every pytest-xdist worker.

The first worker to ask builds it under a file lock and leaves its pickle in the session's
shared temporary folder (the parent of each worker's base temp); the others wait for the lock
and read the pickle. Without xdist the folder is the session's own base temp.
"""

from __future__ import annotations

import fcntl
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import pytest

T = TypeVar("T")


def session_folder(factory: pytest.TempPathFactory, worker_id: str) -> Path:
    """A folder every worker of this session sees, created on first use."""
    base = factory.getbasetemp()
    folder = (base if worker_id == "master" else base.parent) / "shared"
    folder.mkdir(exist_ok=True)
    return folder


def once_per_session(
    factory: pytest.TempPathFactory, worker_id: str, name: str, build: Callable[[], T]
) -> T:
    """build() in the first worker that asks for `name`, its pickle in every other one."""
    folder = session_folder(factory, worker_id)
    path = folder / f"{name}.pickle"
    with open(folder / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if path.exists():
            return pickle.loads(path.read_bytes())
        value = build()
        partial = path.with_suffix(".partial")
        partial.write_bytes(pickle.dumps(value))
        partial.replace(path)
        return value
