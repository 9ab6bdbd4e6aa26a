"""The lab's one SQLite file (var/sedlab.sqlite3): runs, sweeps, reports, uploads and accounts.

open_db is the one schema step, run once at start by the composition root (server/lab.py): every
part's tables made, the columns added since given to an older file, and what an older lab kept
in files of its own taken in (var/reports/reports.sqlite3, var/sweeps/<id>/sweep.json); each old
file is then renamed with MIGRATED added to its name, kept but never read again.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

from server import accounts, releases, reports, store, sweeps, uploads
from server.store import connect

log = logging.getLogger("sedlab.db")
SCHEMAS = (
    store.SCHEMA,
    sweeps.SCHEMA,
    reports.SCHEMA,
    releases.SCHEMA,
    uploads.SCHEMA,
    accounts.SCHEMA,
)
OLD_REPORTS = Path("reports") / "reports.sqlite3"
OLD_SWEEPS = "sweeps/*/sweep.json"
REPORT_TABLES = ("reports", "versions", "overrides", "grades")
MIGRATED = ".migrated"


def open_db(path: Path) -> None:
    """Make or bring up to date the lab's file at `path` (its folder is the lab's var/)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with connect(path) as db:
        db.execute("PRAGMA journal_mode=WAL")
        for schema in SCHEMAS:
            db.executescript(schema)
        have = {row["name"] for row in db.execute("PRAGMA table_info(runs)")}
        for name, kind in store.ADDED.items():
            if name not in have:
                db.execute(f"ALTER TABLE runs ADD COLUMN {name} {kind}")
    _take_in_old_files(path)


def _take_in_old_files(path: Path) -> None:
    """The reports database and the sweep files of a lab from before the one file, copied into
    it in one transaction (rows already there are kept), each sweep's runs marked with its id."""
    var = path.parent
    old_reports = var / OLD_REPORTS
    old_sweeps = sorted(var.glob(OLD_SWEEPS))
    if not old_reports.is_file() and not old_sweeps:
        return
    taken: list[Path] = []
    with connect(path) as db:
        if old_reports.is_file():
            db.execute("ATTACH DATABASE ? AS old", (str(old_reports),))
        db.execute("BEGIN IMMEDIATE")
        if old_reports.is_file():
            for table in REPORT_TABLES:
                cols = ",".join(
                    f'"{r["name"]}"' for r in db.execute(f"PRAGMA old.table_info({table})")
                )
                if cols:
                    db.execute(
                        f"INSERT OR IGNORE INTO main.{table} ({cols}) "
                        f"SELECT {cols} FROM old.{table}"
                    )
            taken.append(old_reports)
        for file in old_sweeps:
            try:
                sweep = sweeps.Sweep.from_dict(json.loads(file.read_text()))
            except (OSError, ValueError, TypeError, KeyError) as e:
                log.warning("sweep file %s not taken in (left where it is): %s", file, e)
                continue
            sweeps.save_sweep(db, sweep, replace=False)
            db.executemany(
                "UPDATE runs SET sweep_id = ? WHERE id = ? AND sweep_id IS NULL",
                [(sweep.id, p.run_id) for p in sweep.points if p.run_id],
            )
            taken.append(file)
        db.execute("COMMIT")
        if old_reports.is_file():
            db.execute("DETACH DATABASE old")
    for file in taken:
        for part in (file, file.with_name(file.name + "-wal"), file.with_name(file.name + "-shm")):
            if part.exists():
                part.rename(part.with_name(file.name + MIGRATED + part.name[len(file.name) :]))
    log.info("took %d files of an older lab into %s", len(taken), path)
