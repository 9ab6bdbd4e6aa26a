"""The job store: the runs table of the lab's SQLite file (server/db.py), one row per run."""

from __future__ import annotations

import json
import logging
import sqlite3
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from server.models import RunStatus
from server.storage import is_storage_fault

log = logging.getLogger("sedlab.store")

SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    id TEXT PRIMARY KEY,
    owner TEXT NOT NULL,
    label TEXT NOT NULL DEFAULT '',
    status TEXT NOT NULL,
    ranks INTEGER NOT NULL,
    mode TEXT NOT NULL,
    oversubscribe INTEGER NOT NULL,
    wall_seconds REAL NOT NULL,
    scene TEXT NOT NULL,
    created REAL NOT NULL,
    started REAL,
    finished REAL,
    step INTEGER NOT NULL DEFAULT 0,
    steps INTEGER NOT NULL DEFAULT 0,
    sim_time REAL NOT NULL DEFAULT 0,
    message TEXT NOT NULL DEFAULT '',
    exit_code INTEGER,
    timing TEXT,
    backend TEXT NOT NULL DEFAULT 'local',
    job_id TEXT,
    scheduler TEXT,
    exercise TEXT NOT NULL DEFAULT '',
    sweep_id TEXT
);
CREATE INDEX IF NOT EXISTS runs_status ON runs (status, created);
CREATE INDEX IF NOT EXISTS runs_owner ON runs (owner, created);
CREATE TABLE IF NOT EXISTS probe (id INTEGER PRIMARY KEY, at REAL NOT NULL);
"""


@dataclass
class Run:
    id: str
    owner: str
    label: str
    status: RunStatus
    ranks: int
    mode: str
    oversubscribe: bool
    wall_seconds: float
    scene: dict[str, Any]
    created: float
    started: float | None = None
    finished: float | None = None
    step: int = 0
    steps: int = 0
    sim_time: float = 0.0
    message: str = ""
    exit_code: int | None = None
    timing: dict[str, Any] | None = None
    backend: str = "local"  # where it runs (server/backends.py)
    job_id: str | None = None  # the backend's handle: mpirun's session id, a Slurm job id
    scheduler: dict[str, Any] | None = None  # a batch scheduler's word on it (state, queue)
    exercise: str = ""  # the exercise it was run for (its history on the page)
    sweep_id: str | None = None  # the sweep that queued it

    @property
    def progress(self) -> float:
        if self.status is RunStatus.SUCCEEDED:
            return 1.0
        return min(1.0, self.step / self.steps) if self.steps else 0.0


COLUMNS = [f.name for f in fields(Run)]
JSON_COLUMNS = {"scene", "timing", "scheduler"}
# columns added since the first store, with their types: given to an older file on opening
ADDED = {
    "backend": "TEXT NOT NULL DEFAULT 'local'",
    "job_id": "TEXT",
    "scheduler": "TEXT",
    "exercise": "TEXT NOT NULL DEFAULT ''",
    "sweep_id": "TEXT",
}


def _to_row(name: str, value: Any) -> Any:
    if name in JSON_COLUMNS and value is not None:
        return json.dumps(value)
    if isinstance(value, RunStatus):
        return value.value
    return value


def _from_row(row: sqlite3.Row) -> Run:
    values = {k: row[k] for k in COLUMNS}
    for k in JSON_COLUMNS:
        values[k] = json.loads(values[k]) if values[k] is not None else None
    values["status"] = RunStatus(values["status"])
    values["oversubscribe"] = bool(values["oversubscribe"])
    return Run(**values)


def _insert(db: sqlite3.Connection, run: Run) -> None:
    """Insert the run inside a write transaction (BEGIN IMMEDIATE), stamping its `created` while
    that transaction holds the write lock: so the queue's order (oldest created first) is the
    order in which runs became visible to the runner, and a run stamped earlier but inserted
    later is never "older" than one already started."""
    run.created = time.time()
    db.execute(
        f"INSERT INTO runs ({','.join(COLUMNS)}) VALUES ({','.join('?' for _ in COLUMNS)})",
        [_to_row(k, getattr(run, k)) for k in COLUMNS],
    )


@contextmanager
def connect(path: Path) -> Iterator[sqlite3.Connection]:
    """One connection in autocommit mode (transactions are BEGIN IMMEDIATE where needed)."""
    db = sqlite3.connect(path, timeout=30, isolation_level=None)
    db.row_factory = sqlite3.Row
    db.execute("PRAGMA synchronous=NORMAL")
    try:
        yield db
    finally:
        db.close()


class Store:
    """Runs in SQLite. An unconditional update the disk refuses (full, failing) is kept in memory,
    shown by every read at once and written again before each later write and on each of the
    runner's rounds (flush), so a run's end is never lost to a full disk while the service lives."""

    def __init__(self, path: Path) -> None:
        """path: the lab's file, made and brought up to date by server.db.open_db."""
        self.path = path
        self._pending: dict[str, dict[str, Any]] = {}
        self._lock = threading.Lock()
        # Held open while the service lives: SQLite drops the -wal and -shm files when the last
        # connection closes, and a reader that has to make them anew fails on a full disk.
        self._keeper = sqlite3.connect(path, check_same_thread=False)
        self._keeper.execute("SELECT COUNT(*) FROM runs").fetchone()

    def close(self) -> None:
        self._keeper.close()

    def db(self) -> AbstractContextManager[sqlite3.Connection]:
        """A connection to the lab's file, for the tables beside runs (sweeps, reports)."""
        return connect(self.path)

    def probe(self) -> None:
        """Write one row (readiness: the store takes writes); raises what the disk says."""
        with self.db() as db:
            db.execute("INSERT OR REPLACE INTO probe (id, at) VALUES (1, ?)", (time.time(),))

    # runs
    def add(self, run: Run, also: Callable[[sqlite3.Connection], None] | None = None) -> None:
        """Insert the run; `also` writes more in the same transaction (its sweep's row)."""
        with self.db() as db:
            db.execute("BEGIN IMMEDIATE")
            _insert(db, run)
            if also is not None:
                also(db)
            db.execute("COMMIT")

    def add_if_under_cap(self, run: Run, cap: int) -> bool:
        """Insert the run unless its owner already has `cap` queued or running runs."""
        with self.db() as db:
            db.execute("BEGIN IMMEDIATE")
            rows = db.execute(
                "SELECT id FROM runs WHERE owner = ? AND status IN (?, ?)",
                (run.owner, RunStatus.QUEUED.value, RunStatus.RUNNING.value),
            ).fetchall()
            if len(self._live([r["id"] for r in rows])) >= cap:
                db.execute("ROLLBACK")
                return False
            _insert(db, run)
            db.execute("COMMIT")
            return True

    def get(self, run_id: str) -> Run | None:
        with self.db() as db:
            row = db.execute("SELECT * FROM runs WHERE id = ?", (run_id,)).fetchone()
        return self._shown(_from_row(row)) if row else None

    def list(
        self, owner: str | None = None, status: RunStatus | None = None, course: str | None = None
    ) -> list[Run]:
        """Runs oldest first; `course` keeps those whose owner key is in that course."""
        query, args = "SELECT * FROM runs WHERE 1=1", []
        if owner is not None:
            query, args = query + " AND owner = ?", [*args, owner]
        if course is not None:
            query += " AND substr(owner, 1, ?) = ?"
            args = [*args, len(course) + 1, course + "/"]
        if status is not None:
            # a run whose new state is still only in memory is read too, then judged by it
            moved = self.pending()
            query += f" AND (status = ? OR id IN ({','.join('?' for _ in moved)}))"
            args = [*args, status.value, *moved]
        with self.db() as db:
            rows = db.execute(query + " ORDER BY created, rowid", args).fetchall()
        runs = [self._shown(_from_row(r)) for r in rows]
        return [r for r in runs if status is None or r.status is status]

    def update(self, run_id: str, only_if: RunStatus | None = None, **values: Any) -> bool:
        """Set columns of a run; with `only_if`, only while the run is in that state. An
        unconditional update the disk refuses is kept and written later (see the class);
        a conditional one raises."""
        self.flush()
        if only_if is not None:
            with self._lock:
                held = self._pending.get(run_id, {}).get("status")
            if held is not None and held != only_if:
                return False
            return self._write(run_id, only_if, values)
        with self._lock:  # what is still waiting goes with it, so nothing older lands later
            held = self._pending.get(run_id)
            merged = {**held, **values} if held else values
            if held:
                self._pending[run_id] = merged
        try:
            written = self._write(run_id, None, merged)
        except Exception as e:
            if not is_storage_fault(e):
                raise
            with self._lock:
                if run_id not in self._pending:
                    log.error("cannot write run %s (%s); kept until the store takes it", run_id, e)
                self._pending[run_id] = {**self._pending.get(run_id, {}), **merged}
            return True
        with self._lock:
            if self._pending.get(run_id) is merged:
                del self._pending[run_id]
        return written

    def flush(self) -> int:
        """Write the updates kept in memory; how many are still waiting."""
        with self._lock:
            waiting = list(self._pending.items())
        for run_id, values in waiting:
            try:
                self._write(run_id, None, values)
            except Exception as e:
                if not is_storage_fault(e):
                    raise
                break
            with self._lock:
                if self._pending.get(run_id) is values:
                    del self._pending[run_id]
                    log.info("run %s written to the store after all", run_id)
        with self._lock:
            return len(self._pending)

    def pending(self) -> list[str]:
        with self._lock:
            return list(self._pending)

    def _write(self, run_id: str, only_if: RunStatus | None, values: dict[str, Any]) -> bool:
        sets = ",".join(f"{k} = ?" for k in values)
        args = [_to_row(k, v) for k, v in values.items()] + [run_id]
        query = f"UPDATE runs SET {sets} WHERE id = ?"
        if only_if is not None:
            query, args = query + " AND status = ?", [*args, only_if.value]
        with self.db() as db:
            return db.execute(query, args).rowcount == 1

    def _shown(self, run: Run) -> Run:
        with self._lock:
            values = dict(self._pending.get(run.id, {}))
        for k, v in values.items():
            setattr(run, k, RunStatus(v) if k == "status" else v)
        return run

    def _live(self, run_ids: list[str]) -> list[str]:
        """Those of run_ids whose state, kept in memory or not, is queued or running."""
        with self._lock:
            held = {k: v.get("status") for k, v in self._pending.items()}
        return [i for i in run_ids if held.get(i) in (None, RunStatus.QUEUED, RunStatus.RUNNING)]
