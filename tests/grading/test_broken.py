"""Broken bundles each get a clear row; the batch goes on and writes only under --out."""

from __future__ import annotations

import csv
import io
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from grading.bundle import LIMITS, Bundle, Limits, discover, to_zip, write_folder
from grading.grade import catalog, grade_items
from tests.grading.classgen import ROOT, Profile


def _zip(entries: dict[str, bytes], compression: int = zipfile.ZIP_DEFLATED) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression) as zf:
        for name, data in entries.items():
            zf.writestr(name, data)
    return buf.getvalue()


def grade_cli(inbox: Path, out: Path) -> list[dict[str, str]]:
    """The gradebook's rows after `python -m grading INBOX --out OUT`, which must succeed."""
    done = subprocess.run(
        [sys.executable, "-m", "grading", str(inbox), "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    return list(csv.DictReader((out / "gradebook.csv").open(encoding="utf-8")))


def test_broken_bundles_get_rows(klass: list[tuple[Profile, Bundle]], tmp_path: Path) -> None:
    good = klass[0][1]
    inbox = tmp_path / "inbox"
    inbox.mkdir()
    (inbox / "good.zip").write_bytes(to_zip(good))
    (inbox / "bad-json.zip").write_bytes(_zip({"report.json": b'{"format": "sedlab-report",'}))
    missing = json.loads(json.dumps(good.report))
    missing["figures"].append(
        {"id": "own", "kind": "svg", "file": "figures/own.svg", "caption": "x"}
    )
    (inbox / "missing-figure.zip").write_bytes(_zip({"report.json": json.dumps(missing).encode()}))
    (inbox / "climbs.zip").write_bytes(
        _zip({"report.json": good.files["report.json"], "../../escaped.txt": b"owned"})
    )
    huge = {
        "report.json": good.files["report.json"],
        "figures/huge.svg": b"<svg>" + b" " * (6 << 20),
    }
    (inbox / "huge.zip").write_bytes(_zip(huge))
    wrong = json.loads(json.dumps(good.report))
    del wrong["student"]["id"]
    (inbox / "no-id.zip").write_bytes(_zip({"report.json": json.dumps(wrong).encode()}))
    (inbox / "notes.txt").write_text("not a bundle")
    (inbox / "not-a-zip.zip").write_bytes(b"PK\x03\x04 garbage")
    os.symlink("/etc", inbox / "link")
    out = tmp_path / "out"
    before = set(tmp_path.rglob("*"))
    rows = {
        Path(r["Student"]).stem if r["Total"] == "" else "good": r for r in grade_cli(inbox, out)
    }
    why = {k: r["Status"] for k, r in rows.items()}
    assert why["good"] == "graded"
    assert "not valid JSON" in why["bad-json"]
    assert "own.svg" in why["missing-figure"] and "missing" in why["missing-figure"]
    assert "climbs out of its folder" in why["climbs"]
    assert "huge.svg" in why["huge"] and "limit" in why["huge"]
    assert "student" in why["no-id"] and "'id' is a required property" in why["no-id"]
    assert "not a report bundle" in why["notes"]
    assert "not a readable zip" in why["not-a-zip"]
    assert "link" in why["link"]
    assert len(rows) == 9
    new = set(tmp_path.rglob("*")) - before
    assert all(p.is_relative_to(out) for p in new), [p for p in new if not p.is_relative_to(out)]
    assert not (tmp_path / "escaped.txt").exists() and not (ROOT.parent / "escaped.txt").exists()


def test_lms_zip_of_zips_and_folders(klass: list[tuple[Profile, Bundle]], tmp_path: Path) -> None:
    a, b = klass[0][1], klass[1][1]
    inner = {f"Ann_{i}_assignsubmission_file_/report.zip": to_zip(x) for i, x in enumerate([a])}
    inner.update({f"Bob_folder/{n}": d for n, d in b.files.items()})
    inner["Cid_7/broken.zip"] = b"nonsense"
    path = tmp_path / "download.zip"
    path.write_bytes(_zip(inner))
    items = list(discover([path]))
    assert sorted(i.bundle is not None for i in items) == [False, True, True]
    assert "not a readable zip" in next(i.error for i in items if i.error)


def test_zips_nested_1199_deep_are_one_row_and_the_batch_goes_on(
    klass: list[tuple[Profile, Bundle]], tmp_path: Path
) -> None:
    """Each level is a zip holding the next one: reading it all would recurse past Python's
    limit. The grader stops at its depth limit with a row, and grades the good bundle beside it.
    The levels are stored, not deflated: deflating each level again is most of the test's time."""
    nested = to_zip(klass[0][1])
    for level in range(1199):
        nested = _zip({f"level{level}.zip": nested}, zipfile.ZIP_STORED)
    inbox = tmp_path / "inbox"
    inbox.mkdir()
    (inbox / "deep.zip").write_bytes(nested)
    (inbox / "good.zip").write_bytes(to_zip(klass[1][1]))
    rows = grade_cli(inbox, tmp_path / "out")
    assert len(rows) == 2
    statuses = sorted(r["Status"] for r in rows)
    assert statuses[0] == "graded"
    assert "nested more than" in statuses[1] and "deep" in statuses[1]


def test_folders_nested_deep_and_a_batch_past_its_budget_get_rows(
    klass: list[tuple[Profile, Bundle]], tmp_path: Path
) -> None:
    deep = tmp_path / "deep"
    folder = deep
    for level in range(LIMITS.depth + 2):
        folder = folder / f"d{level}"
    write_folder(klass[0][1], folder)
    (item,) = list(discover([deep]))
    assert item.bundle is None and "nested more than" in (item.error or "")

    many = tmp_path / "many"
    many.mkdir()
    for n in range(4):
        (many / f"{n}.zip").write_bytes(to_zip(klass[n % len(klass)][1]))
    inflated = max(sum(map(len, b.files.values())) for _, b in klass[:4])
    small = Limits(batch_bytes=int(1.5 * inflated))
    items = list(discover([many], small))
    assert len(items) == 4
    assert any(i.bundle is not None for i in items)
    assert any("split it into smaller batches" in (i.error or "") for i in items)


@pytest.mark.timeout(300)  # a safety net for a loaded machine, not the check
def test_200_bundles_graded(klass: list[tuple[Profile, Bundle]], tmp_path: Path) -> None:
    folder = tmp_path / "big"
    folder.mkdir()
    for n in range(200):
        p, b = klass[n % len(klass)]
        report = json.loads(json.dumps(b.report))
        report["student"]["id"] = f"x{n:04d}"
        copy = Bundle(report, {**b.files, "report.json": json.dumps(report).encode()})
        (folder / f"{n:04d}.zip").write_bytes(to_zip(copy))
    grades = grade_items(discover([folder]), catalog())
    assert len(grades) == 200 and all(g.error is None for g in grades)
