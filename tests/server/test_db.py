"""The one SQLite file: a var/ an older lab left (runs db, reports db, sweep JSON files) is taken
in on first start with nothing lost, once, and served by the API as before."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

from fastapi.testclient import TestClient

from server.app import create_app
from tests.server.conftest import TEACHER, make_settings

# the tables as the lab wrote them before the one file (server/store.py, server/reports.py)
OLD_RUNS = """
CREATE TABLE runs (
    id TEXT PRIMARY KEY, owner TEXT NOT NULL, label TEXT NOT NULL DEFAULT '',
    status TEXT NOT NULL, ranks INTEGER NOT NULL, mode TEXT NOT NULL,
    oversubscribe INTEGER NOT NULL, wall_seconds REAL NOT NULL, scene TEXT NOT NULL,
    created REAL NOT NULL, started REAL, finished REAL, step INTEGER NOT NULL DEFAULT 0,
    steps INTEGER NOT NULL DEFAULT 0, sim_time REAL NOT NULL DEFAULT 0,
    message TEXT NOT NULL DEFAULT '', exit_code INTEGER, timing TEXT,
    backend TEXT NOT NULL DEFAULT 'local', job_id TEXT, scheduler TEXT,
    exercise TEXT NOT NULL DEFAULT ''
);
"""
OLD_REPORTS = """
CREATE TABLE reports (
    id TEXT PRIMARY KEY, owner TEXT NOT NULL, exercise TEXT NOT NULL, created REAL NOT NULL,
    UNIQUE (owner, exercise)
);
CREATE TABLE versions (
    report_id TEXT NOT NULL, version INTEGER NOT NULL, created REAL NOT NULL,
    bytes INTEGER NOT NULL, PRIMARY KEY (report_id, version)
);
CREATE TABLE overrides (
    id INTEGER PRIMARY KEY AUTOINCREMENT, report_id TEXT NOT NULL, criterion TEXT NOT NULL,
    score INTEGER NOT NULL, reason TEXT NOT NULL, by TEXT NOT NULL, created REAL NOT NULL
);
CREATE TABLE grades (
    report_id TEXT PRIMARY KEY, version INTEGER NOT NULL, graded REAL NOT NULL,
    data TEXT NOT NULL, page TEXT NOT NULL
);
"""
SWEEP, SWEPT, ALONE, REPORT = "5" * 32, "a" * 32, "b" * 32, "c" * 32
TABLE = {"cores": 2, "rows": [], "fits": [], "weak": [], "summary": {}, "failed": []}


def old_var(var: Path) -> None:
    """A var/ as the older lab wrote it: two runs (one a sweep's), one report, one sweep."""
    var.mkdir(parents=True)
    with sqlite3.connect(var / "sedlab.sqlite3") as db:
        db.execute("PRAGMA journal_mode=WAL")
        db.executescript(OLD_RUNS)
        for run_id, label in ((SWEPT, f"sweep {SWEEP[:8]}: 100 grains"), (ALONE, "by hand")):
            db.execute(
                "INSERT INTO runs (id, owner, label, status, ranks, mode, oversubscribe, "
                "wall_seconds, scene, created, started, finished, steps, step, message, "
                "exit_code, timing) VALUES (?, 'lab/ada', ?, 'succeeded', 2, 'domain', 0, 60, "
                "?, 10, 11, 12, 100, 100, 'done', 0, ?)",
                (run_id, label, json.dumps({"time": {"dt": 1e-5}}), json.dumps({"steps": 100})),
            )
    (var / "reports" / REPORT).mkdir(parents=True)
    (var / "reports" / REPORT / "v1.zip").write_bytes(b"zip one")
    (var / "reports" / REPORT / "v2.zip").write_bytes(b"zip two!")
    with sqlite3.connect(var / "reports" / "reports.sqlite3") as db:
        db.execute("PRAGMA journal_mode=WAL")
        db.executescript(OLD_REPORTS)
        db.execute("INSERT INTO reports VALUES (?, 'lab/ada', 'settling', 20)", (REPORT,))
        db.executemany(
            "INSERT INTO versions VALUES (?, ?, ?, ?)", [(REPORT, 1, 21, 7), (REPORT, 2, 22, 8)]
        )
        db.execute(
            "INSERT INTO overrides (report_id, criterion, score, reason, by, created) "
            "VALUES (?, 'C1', 4, 'the fit is fine', 'teacher', 23)",
            (REPORT,),
        )
        db.execute(
            "INSERT INTO grades VALUES (?, 2, 24, ?, '<p>feedback</p>')",
            (REPORT, json.dumps({"report": REPORT, "verify_sample": 0, "total": 17})),
        )
    point = {"mode": "domain", "grains": 100, "ranks": 2, "repeat": 0, "run_id": SWEPT}
    sweep = {
        "id": SWEEP,
        "owner": "lab/ada",
        "label": "my sweep",
        "created": 30.0,
        "cores": 2,
        "request": {"ranks": [2], "grains": [100], "repeats": 1, "box": "fixed"},
        "scenes": {"domain/100": {"time": {"dt": 1e-5}}},
        "points": [point, {**point, "grains": 200, "run_id": None}],
        "wall_seconds": 60.0,
        "steps": {"domain/100": 100},
        "status": "cancelled",
        "finished": 31.0,
        "message": "cancelled by ada",
        "next": 1,
        "failures": 0,
    }
    (var / "sweeps" / SWEEP).mkdir(parents=True)
    (var / "sweeps" / SWEEP / "sweep.json").write_text(json.dumps(sweep))
    (var / "sweeps" / SWEEP / "table.json").write_text(json.dumps(TABLE))


def served(var: Path) -> tuple[list[dict], dict, list[dict]]:
    with TestClient(create_app(make_settings(var))) as client:
        runs = client.get("/api/runs", headers=TEACHER).json()
        sweep = client.get(f"/api/sweeps/{SWEEP}", headers=TEACHER).json()
        reports = client.get("/api/reports", headers=TEACHER).json()
        got = client.get(f"/api/reports/{REPORT}/versions/2", headers=TEACHER)
        assert got.status_code == 200 and got.content == b"zip two!"
    return runs, sweep, reports


def test_an_older_var_is_taken_in_once_with_nothing_lost(tmp_path: Path) -> None:
    var = tmp_path / "var"
    old_var(var)
    runs, sweep, reports = served(var)
    # the runs keep every field; the sweep's run now says which sweep queued it
    by_id = {r["id"]: r for r in runs}
    assert set(by_id) == {SWEPT, ALONE}
    assert by_id[SWEPT]["sweep_id"] == SWEEP and by_id[ALONE]["sweep_id"] is None
    assert by_id[ALONE]["label"] == "by hand" and by_id[ALONE]["timing"] == {"steps": 100}
    assert (by_id[ALONE]["started"], by_id[ALONE]["finished"]) == (11, 12)
    # the sweep, its status (the enum's value), its points and its kept table
    assert (sweep["status"], sweep["message"], sweep["label"]) == (
        "cancelled",
        "cancelled by ada",
        "my sweep",
    )
    assert [p["run"] for p in sweep["points"]] == [SWEPT, None] and sweep["runs_done"] == 1
    assert sweep["table"]["cores"] == 2 and sweep["table"]["rows"] == []
    # the report: its versions, the instructor's override and the stored grade
    (report,) = reports
    assert report["id"] == REPORT and report["exercise"] == "settling"
    assert [(v["version"], v["bytes"]) for v in report["versions"]] == [(1, 7), (2, 8)]
    assert [(o["criterion"], o["score"], o["by"]) for o in report["overrides"]] == [
        ("C1", 4, "teacher")
    ]
    assert report["grade"]["total"] == 17 and report["grade"]["version"] == 2
    # one file now; the old ones are kept aside, never read again
    assert not (var / "reports" / "reports.sqlite3").exists()
    assert (var / "reports" / "reports.sqlite3.migrated").is_file()
    assert not (var / "sweeps" / SWEEP / "sweep.json").exists()
    assert sorted(p.name for p in var.rglob("*.sqlite3")) == ["sedlab.sqlite3"]
    with sqlite3.connect(var / "sedlab.sqlite3") as db:
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    assert {"runs", "sweeps", "reports", "versions", "overrides", "grades", "users"} <= tables
    # a second start serves the same, nothing taken in twice
    assert served(var) == (runs, sweep, reports)
