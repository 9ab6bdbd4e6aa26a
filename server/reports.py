"""Submitted report bundles: every version kept under var/reports/, graded on request.

A report is one student's hand-in for one exercise; each submission adds a version (a zip under
var/reports/<id>/v<N>.zip, listed in the lab's SQLite file beside the runs, server/db.py). Runs a
bundle lists by their lab id are filled in from the lab's own files: their resolved scene and the
summary numbers grading.summary makes, so a bundle's numbers come from the runs themselves.
"""

from __future__ import annotations

import base64
import binascii
import json
import sqlite3
import time
import uuid
from contextlib import AbstractContextManager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from grading import build
from grading.bundle import Bundle, BundleError, Item, parse, read_zip, to_zip
from grading.checks import Grade
from grading.grade import Override, apply_overrides, catalog, context, grade_items
from grading.gradebook import (
    feedback_html,
    from_json,
    gradebook_csv,
    levels_of,
    load_comments,
    summary_data,
    to_json,
)
from grading.summary import SummaryError
from server.models import RunStatus
from server.store import Store

SCHEMA = """
CREATE TABLE IF NOT EXISTS reports (
    id TEXT PRIMARY KEY, owner TEXT NOT NULL, exercise TEXT NOT NULL, created REAL NOT NULL,
    UNIQUE (owner, exercise)
);
CREATE TABLE IF NOT EXISTS versions (
    report_id TEXT NOT NULL, version INTEGER NOT NULL, created REAL NOT NULL,
    bytes INTEGER NOT NULL, PRIMARY KEY (report_id, version)
);
CREATE TABLE IF NOT EXISTS overrides (
    id INTEGER PRIMARY KEY AUTOINCREMENT, report_id TEXT NOT NULL, criterion TEXT NOT NULL,
    score INTEGER NOT NULL, reason TEXT NOT NULL, by TEXT NOT NULL, created REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS grades (
    report_id TEXT PRIMARY KEY, version INTEGER NOT NULL, graded REAL NOT NULL,
    data TEXT NOT NULL, page TEXT NOT NULL
);
"""


def grade_from_json(data: dict[str, Any]) -> Grade:
    """A stored grade (gradebook.to_json's layout) back as a Grade, for the gradebook CSV."""
    return from_json(data)


class ReportRefused(Exception):
    """The submission is not a readable bundle; the text says why."""


@dataclass
class Submitted:
    id: str
    version: int
    warnings: list[str]


def bundle_from_json(body: dict[str, Any]) -> tuple[dict[str, Any], dict[str, bytes]]:
    """{"report": {...}, "files": {"figures/x.svg": base64}} or a bare report.json object."""
    if "report" not in body:
        return body, {}
    given = body.get("files") or {}
    if not isinstance(given, dict):
        raise ReportRefused(
            f"files must be a JSON object of name: base64 text, not {type(given).__name__}"
        )
    files = {}
    for name, data in given.items():
        try:
            files[str(name)] = base64.b64decode(str(data), validate=True)
        except (binascii.Error, ValueError) as e:
            raise ReportRefused(f"file {name}: not base64 ({e})") from e
    if not isinstance(body["report"], dict):
        raise ReportRefused("report must be a JSON object")
    return body["report"], files


def bundle_from_zip(data: bytes) -> tuple[dict[str, Any], dict[str, bytes]]:
    items = list(read_zip(data, "upload"))
    if len(items) != 1:
        raise ReportRefused(f"the zip holds {len(items)} bundles; submit one")
    item = items[0]
    if item.bundle is None:
        raise ReportRefused(item.error or "unreadable")
    return item.bundle.report, item.bundle.files


# where a feedback page served by the lab links back to: the reports page (the class for an
# instructor, their own reports for a student)
REPORTS_PAGE = ("/report.html", "Back to the reports page")


class Reports:
    def __init__(
        self, root: Path, runs: Store, runs_dir: Path, bank: dict[str, Any] | None = None
    ) -> None:
        self.root = root
        self.runs = runs
        self.runs_dir = runs_dir
        self.bank = load_comments() if bank is None else bank
        root.mkdir(parents=True, exist_ok=True)

    def _db(self) -> AbstractContextManager[sqlite3.Connection]:
        """The lab's one file, where the runs are too (its tables made by server.db.open_db)."""
        return self.runs.db()

    # making a bundle complete
    def complete(
        self, owner: str, login: str, name: str, report: dict[str, Any], files: dict[str, bytes]
    ) -> tuple[Bundle, list[str]]:
        """Fill in the caller's lab runs (scene, numbers, figure lines); then check the format.

        The student's login is the signed-in one's, whatever the bundle says."""
        warnings: list[str] = []
        h5s: dict[str, Path] = {}
        student = report.get("student")
        if isinstance(student, dict):
            if student.get("login") not in (None, login):
                warnings.append(f"student.login {student['login']!r} replaced by yours, {login!r}")
            student["login"] = login
            student.setdefault("name", name)
            student.setdefault("id", login)
        for s in report.get("series") or []:
            for r in (s.get("runs") or []) if isinstance(s, dict) else []:
                if not isinstance(r, dict) or not isinstance(r.get("id"), str):
                    continue
                run = self.runs.get(r["id"]) if len(r["id"]) == 32 else None
                if run is None or run.owner != owner:
                    warnings.append(
                        f"run {r['id']} is not one of your runs in the lab; "
                        "its scene and numbers are taken as the bundle gives them"
                    )
                    continue
                if run.status is not RunStatus.SUCCEEDED:
                    raise ReportRefused(f"run {r['id']} has not succeeded ({run.status.value})")
                h5 = self.runs_dir.resolve() / run.id / "out" / "particles.h5"
                try:
                    entry = build.run_entry(h5, run.id, r.get("label") or run.label)
                except (OSError, KeyError, SummaryError) as e:
                    raise ReportRefused(f"run {run.id}: its output cannot be read ({e})") from e
                r.update(entry)
                h5s[run.id] = h5
        for fig in report.get("figures") or []:
            if not isinstance(fig, dict) or fig.get("kind") != "lab":
                continue
            for line in fig.get("lines") or []:
                if isinstance(line, dict) and line.get("run") in h5s and "x" not in line:
                    line["x"], line["y"] = build.path_xz(h5s[line["run"]])
        report.setdefault("format", "sedlab-report")
        report.setdefault("version", 1)
        report.setdefault("submitted", time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
        raw = json.dumps(report).encode()
        try:
            bundle = parse({**files, "report.json": raw}, "submission")
        except BundleError as e:
            raise ReportRefused(str(e)) from e
        return bundle, warnings

    # storing
    def submit(self, owner: str, bundle: Bundle, warnings: list[str]) -> Submitted:
        data = to_zip(bundle)
        exercise = bundle.report["exercise"]
        with self._db() as db:
            db.execute("BEGIN IMMEDIATE")
            row = db.execute(
                "SELECT id FROM reports WHERE owner = ? AND exercise = ?", (owner, exercise)
            ).fetchone()
            report_id = row["id"] if row else uuid.uuid4().hex
            if not row:
                db.execute(
                    "INSERT INTO reports VALUES (?, ?, ?, ?)",
                    (report_id, owner, exercise, time.time()),
                )
            (last,) = db.execute(
                "SELECT COALESCE(MAX(version), 0) FROM versions WHERE report_id = ?", (report_id,)
            ).fetchone()
            version = last + 1
            folder = self.root / report_id
            folder.mkdir(exist_ok=True)
            (folder / f"v{version}.zip").write_bytes(data)
            db.execute(
                "INSERT INTO versions VALUES (?, ?, ?, ?)",
                (report_id, version, time.time(), len(data)),
            )
            db.execute("COMMIT")
        return Submitted(report_id, version, warnings)

    def get(self, report_id: str) -> dict[str, Any] | None:
        with self._db() as db:
            row = db.execute("SELECT * FROM reports WHERE id = ?", (report_id,)).fetchone()
        return dict(row) if row else None

    def list(
        self, owner: str | None = None, only: str | None = None, course: str | None = None
    ) -> list[dict[str, Any]]:
        with self._db() as db:
            q, args = "SELECT * FROM reports", ()
            if owner is not None:
                q, args = q + " WHERE owner = ?", (owner,)
            elif only is not None:
                q, args = q + " WHERE id = ?", (only,)
            elif course is not None:
                q, args = q + " WHERE substr(owner, 1, ?) = ?", (len(course) + 1, course + "/")
            reports = [dict(r) for r in db.execute(q + " ORDER BY created", args)]
            for r in reports:
                r["versions"] = [
                    dict(v)
                    for v in db.execute(
                        "SELECT version, created, bytes FROM versions WHERE report_id = ? "
                        "ORDER BY version",
                        (r["id"],),
                    )
                ]
                r["overrides"] = [
                    dict(o)
                    for o in db.execute(
                        "SELECT criterion, score, reason, by, created FROM overrides "
                        "WHERE report_id = ? "
                        "ORDER BY id",
                        (r["id"],),
                    )
                ]
                g = db.execute(
                    "SELECT version, graded, data FROM grades WHERE report_id = ?", (r["id"],)
                ).fetchone()
                r["grade"] = (
                    None
                    if g is None
                    else {"version": g["version"], "graded": g["graded"], **json.loads(g["data"])}
                )
        return reports

    def version_path(self, report_id: str, version: int) -> Path | None:
        path = self.root / report_id / f"v{version}.zip"
        return path if path.is_file() else None

    # grading
    def add_override(
        self, report_id: str, criterion: str, score: int, reason: str, by: str
    ) -> None:
        with self._db() as db:
            db.execute(
                "INSERT INTO overrides (report_id, criterion, score, reason, by, created) "
                "VALUES (?, ?, ?, ?, ?, ?)",
                (report_id, criterion, score, reason, by, time.time()),
            )

    def grade(
        self,
        exercise: str | None = None,
        verify_sample: int = 0,
        only: str | None = None,
        course: str | None = None,
    ) -> tuple[list[Grade], str, dict[str, Any]]:
        """Grade the latest version of each report (of one course); store each grade and page.

        A batch (only=None) writes the course's gradebook; regrading one report (after an
        override) rewrites each batch's gradebook that holds it with the report's new row.
        """
        cat = catalog()
        reports = [
            r
            for r in self.list(only=only, course=course)
            if (exercise is None or r["exercise"] == exercise)
            and (only is None or r["id"] == only)
            and r["versions"]
        ]
        grades: list[Grade] = []
        for r in reports:
            version = r["versions"][-1]["version"]
            path = self.version_path(r["id"], version)
            items = (
                list(read_zip(path, f"report {r['id']} v{version}"))
                if path
                else [Item(f"report {r['id']} v{version}", error="its file is missing")]
            )
            (g,) = grade_items(items[:1], cat, verify_sample)
            g.student.setdefault("login", r["owner"])
            g.report_id = r["id"]  # what a release names and the LMS files match
            overrides = [
                Override(
                    g.student.get("id") or g.student.get("name", ""),
                    o["criterion"],
                    o["score"],
                    o["reason"],
                    o["by"],
                )
                for o in r["overrides"]
            ]
            apply_overrides([g], overrides)
            levels = {}
            if g.exercise:
                try:
                    levels = levels_of(context(cat, g.exercise).criteria)
                except LookupError:
                    pass
            with self._db() as db:
                db.execute(
                    "INSERT OR REPLACE INTO grades VALUES (?, ?, ?, ?, ?)",
                    (
                        r["id"],
                        version,
                        time.time(),
                        json.dumps(
                            {"report": r["id"], "verify_sample": verify_sample, **to_json(g)}
                        ),
                        feedback_html(g, levels, self.bank, *REPORTS_PAGE),
                    ),
                )
            grades.append(g)
        csv_text = gradebook_csv(grades)
        if only is None:
            self._write_gradebook(_book(course), csv_text, [r["id"] for r in reports])
        else:
            for ids_file in self.root.glob("gradebook*.ids.json"):
                self._rewrite_gradebook(ids_file.name.removesuffix(".ids.json"), only)
        return grades, csv_text, summary_data(grades)

    def _write_gradebook(self, book: str, csv_text: str, ids: list[str]) -> None:
        (self.root / f"{book}.ids.json").write_text(json.dumps(ids), encoding="utf-8")
        (self.root / f"{book}.csv").write_text(csv_text, encoding="utf-8")

    def _rewrite_gradebook(self, book: str, report_id: str) -> None:
        """The last batch's gradebook again, from the stored grades, when it holds report_id."""
        try:
            ids = json.loads((self.root / f"{book}.ids.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return
        if report_id not in ids:
            return
        stored = {r["id"]: r["grade"] for r in self.list() if r["grade"] is not None}
        grades = [grade_from_json(stored[i]) for i in ids if i in stored]
        grades.sort(key=lambda g: (g.error is not None, g.student.get("name", ""), g.exercise))
        (self.root / f"{book}.csv").write_text(gradebook_csv(grades), encoding="utf-8")

    def last_verify_sample(self, report_id: str) -> int:
        """How many runs the report's stored grade re-ran (0 when not graded or not verified)."""
        graded = self.list(only=report_id)
        grade = graded[0]["grade"] if graded else None
        return int(grade.get("verify_sample", 0)) if grade else 0

    def feedback(self, report_id: str) -> str | None:
        with self._db() as db:
            row = db.execute("SELECT page FROM grades WHERE report_id = ?", (report_id,)).fetchone()
        return row["page"] if row else None

    def gradebook(self, course: str | None = None) -> Path | None:
        path = self.root / f"{_book(course)}.csv"
        return path if path.is_file() else None


def _book(course: str | None) -> str:
    """The gradebook of one course's batch, or of the whole lab's (the instructor token's)."""
    return "gradebook" if course is None else f"gradebook-{course}"
