"""The SQLite job store: WAL mode, round trips, the per-student cap under concurrent inserts."""

from __future__ import annotations

import sqlite3
import threading
import time
from pathlib import Path

import pytest

from server.db import open_db
from server.models import RunStatus
from server.store import Run, Store


def open_store(path: Path) -> Store:
    open_db(path)
    return Store(path)


def run(i: int, owner: str = "ana", status: RunStatus = RunStatus.QUEUED) -> Run:
    return Run(
        id=f"{i:032x}",
        owner=owner,
        label=f"run {i}",
        status=status,
        ranks=1,
        mode="replicated",
        oversubscribe=False,
        wall_seconds=60,
        scene={"time": {"dt": 1e-5}},
        created=time.time() + i * 1e-3,
    )


def test_wal_and_round_trip(tmp_path: Path) -> None:
    store = open_store(tmp_path / "db.sqlite3")
    with sqlite3.connect(tmp_path / "db.sqlite3") as db:
        assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    store.add(run(1))
    assert store.get(run(1).id).scene == {"time": {"dt": 1e-5}}
    assert store.update(run(1).id, status=RunStatus.RUNNING, step=10, steps=100)
    got = store.get(run(1).id)
    assert got.status is RunStatus.RUNNING and got.progress == 0.1
    assert not store.update(run(1).id, only_if=RunStatus.QUEUED, status=RunStatus.CANCELLED)
    assert store.get("f" * 32) is None


def test_lists_oldest_first_by_owner_and_state(tmp_path: Path) -> None:
    store = open_store(tmp_path / "db.sqlite3")
    for i, owner in enumerate(["ana", "ben", "ana"]):
        store.add(run(i, owner))
    assert [r.id for r in store.list(owner="ana")] == [run(0).id, run(2).id]
    store.update(run(0).id, status=RunStatus.SUCCEEDED)
    assert [r.id for r in store.list(status=RunStatus.QUEUED)] == [run(1).id, run(2).id]


def test_cap_holds_under_concurrent_inserts(tmp_path: Path) -> None:
    store = open_store(tmp_path / "db.sqlite3")
    results: list[bool] = []
    threads = [
        threading.Thread(target=lambda i=i: results.append(store.add_if_under_cap(run(i), 3)))
        for i in range(12)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results.count(True) == 3
    store.update(store.list()[0].id, status=RunStatus.SUCCEEDED)
    assert store.add_if_under_cap(run(99), 3)
    assert store.add_if_under_cap(run(100, owner="ben"), 3)


def test_created_follows_the_order_runs_became_visible(tmp_path: Path) -> None:
    """The queue runs oldest first by `created`: a run stamped before another but inserted after
    it must not count as older (the runner may already have started the other)."""
    store = open_store(tmp_path / "db.sqlite3")
    stale = [run(i, owner=f"s{i}") for i in range(16)]
    for i, r in enumerate(stale):
        r.created = 1000.0 - i  # stamped in the reverse of any insertion order
    threads = [threading.Thread(target=store.add_if_under_cap, args=(r, 3)) for r in stale]
    threads += [threading.Thread(target=store.add, args=(run(50 + i),)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    with sqlite3.connect(tmp_path / "db.sqlite3") as db:
        created = [c for (c,) in db.execute("SELECT created FROM runs ORDER BY rowid")]
    assert len(created) == 20 and created == sorted(created)
    assert created[0] > 1000.0  # taken at the insert, not the caller's


def test_a_refused_write_is_kept_shown_and_written_later(tmp_path: Path) -> None:
    """A full disk refuses the run's end: reads show it at once, the cap and the queue count it
    as ended, a conditional update judges by it, and the write lands once the disk takes it."""
    store = open_store(tmp_path / "db.sqlite3")
    store.add(run(1, status=RunStatus.RUNNING))
    store.add(run(2, status=RunStatus.QUEUED))
    real = store._write
    full = sqlite3.OperationalError("database or disk is full")

    def refuse(*args: object) -> bool:
        raise full

    store._write = refuse  # type: ignore[method-assign]
    assert store.update(run(1).id, status=RunStatus.FAILED, exit_code=4, message="disk full: x")
    assert store.pending() == [run(1).id]
    assert store.get(run(1).id).status is RunStatus.FAILED
    assert store.get(run(1).id).exit_code == 4
    assert [r.id for r in store.list(status=RunStatus.RUNNING)] == []
    assert [r.id for r in store.list(status=RunStatus.FAILED)] == [run(1).id]
    assert not store.update(run(1).id, only_if=RunStatus.RUNNING, status=RunStatus.CANCELLED)
    assert store.flush() == 1  # still refused
    with pytest.raises(sqlite3.OperationalError):  # a conditional write is never deferred
        store.update(run(2).id, only_if=RunStatus.QUEUED, status=RunStatus.RUNNING)
    store._write = real  # type: ignore[method-assign]
    # the cap (1) counts run 2 only: run 1 has ended, though the file does not say so yet
    assert not store.add_if_under_cap(run(3), cap=1)
    assert store.flush() == 0
    with sqlite3.connect(tmp_path / "db.sqlite3") as db:
        row = db.execute("SELECT status, exit_code FROM runs WHERE id = ?", (run(1).id,))
        assert row.fetchone() == ("failed", 4)
    assert store.add_if_under_cap(run(3), cap=2)


def test_add_writes_what_goes_with_the_run_in_its_transaction(tmp_path: Path) -> None:
    """A sweep's step to its next run is written with the run, or neither is."""
    store = open_store(tmp_path / "db.sqlite3")

    def refused(db: sqlite3.Connection) -> None:
        db.execute("INSERT INTO probe (id, at) VALUES (1, 0)")
        raise sqlite3.OperationalError("disk I/O error")

    with pytest.raises(sqlite3.OperationalError):
        store.add(run(1), also=refused)
    assert store.get(run(1).id) is None
    store.add(run(2), also=lambda db: db.execute("INSERT INTO probe (id, at) VALUES (2, 0)"))
    assert store.get(run(2).id) is not None
    with store.db() as db:
        assert [r["id"] for r in db.execute("SELECT id FROM probe")] == [2]
