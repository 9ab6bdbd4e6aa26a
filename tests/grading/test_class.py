"""The grader gives each bundle of the class the scores the rubric's wording implies."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

from grading.bundle import Bundle, Item
from grading.checks import Grade
from grading.grade import Override, apply_overrides, catalog, grade_bundle, grade_items
from grading.gradebook import IDENTITY, gradebook_csv
from tests.grading.classgen import ROOT, Profile, engine_digest, profiles
from tests.session_cache import once_per_session


@pytest.fixture(scope="module")
def graded(
    klass: list[tuple[Profile, Bundle]], tmp_path_factory: pytest.TempPathFactory, worker_id: str
) -> dict[str, Grade]:
    """The whole class graded as an instructor does: every run re-run, integrity class-wide
    (once per session: the first xdist worker whose tests need it grades, the others read it)."""

    def grade() -> dict[str, Grade]:
        grades = grade_items([Item(p.name, b) for p, b in klass], catalog(), verify_sample=1)
        return {g.source: g for g in grades}

    return once_per_session(tmp_path_factory, worker_id, f"graded-{engine_digest()}", grade)


def exported(g: Grade) -> tuple[int | None, ...]:
    """The scores as every export gives them: None where a score is held."""
    return tuple(None if g.held or c.held else c.score for c in g.criteria)


@pytest.mark.parametrize("profile", profiles(), ids=lambda p: p.name)
def test_scores_follow_the_rubric(profile: Profile, graded: dict[str, Grade]) -> None:
    g = graded[profile.name]
    assert g.error is None
    assert exported(g) == profile.expect, (
        f"{profile.why}; grader: {[c.summary for c in g.criteria]}"
    )
    assert bool(g.review) == profile.review, g.review
    assert g.held == profile.integrity, g.integrity
    if not profile.integrity:  # honest work: every run re-run, every number reproduced
        assert g.verify and all("gives the report's numbers" in v for v in g.verify), g.verify
    assert (g.total is None) == (None in profile.expect)


def test_integrity_cases_name_their_evidence(graded: dict[str, Grade]) -> None:
    forged = graded["fabricated"].integrity
    assert any("max_height" in x and "do not give the numbers" in x for x in forged)
    copied = " ".join(graded["copier"].integrity)
    assert "identical text" in copied and "lab run id" in copied and "copied-original" in copied


def test_text_is_judged_per_parameter(graded: dict[str, Grade]) -> None:
    careful = _criterion(graded["careful-two"], "A")
    shear = next(x for x in careful.splitlines() if x.startswith("Shear velocity"))
    assert "gives these values with a reason or a source" in shear, shear
    stuffing = _criterion(graded["keyword-stuffing"], "A")
    assert stuffing.count("does not explain this choice") == 5


def test_class_spans_the_scale(klass: list[tuple[Profile, Bundle]]) -> None:
    assert len(klass) >= 12
    scores = {p.expect for p, _ in klass}
    assert (5, 5) in scores and (1, 1) in scores


def _criterion(g: Grade, cid: str) -> str:
    return "\n".join(next(c for c in g.criteria if c.id == cid).evidence)


def test_evidence_names_values_ranges_and_sources(graded: dict[str, Grade]) -> None:
    a = _criterion(graded["partly-outside"], "A")
    assert "6000 kg/m^3 lies above the sensible range 1050 to 5000 kg/m^3" in a
    ranges = json.loads((ROOT / "exercises" / "ranges.json").read_text())["parameters"]
    assert ranges["particles.density"]["source"] in a
    assert "Grain diameter: 4 values" in _criterion(graded["excellent"], "A")
    nonsense = _criterion(graded["nonsense-density"], "A")
    assert "20000" in nonsense and "far outside" in nonsense


def test_evidence_of_series_and_figures(graded: dict[str, Grade]) -> None:
    b = _criterion(graded["confounded"], "B")
    assert "changes 2 parameters at once" in b and "grain density" in b
    assert "particles." not in b and "varies the grain density alone" in b
    assert "lacks a caption" in _criterion(graded["no-captions"], "B")
    units = _criterion(graded["no-units"], "B")
    assert "the unit on the x axis" in units and "the unit on the y axis" in units
    one = _criterion(graded["one-single"], "B")
    assert "Start velocity: no series varies it on its own" in one
    bare = _criterion(graded["one-run-each"], "B")
    assert "lacks a title, an x-axis label, a y-axis label, a caption" in bare
    assert "one run only" in bare
    svg = _criterion(graded["excellent-svg"], "B")
    assert "has a title, labelled axes with units and a caption" in svg


def test_override_is_kept_and_exported(graded: dict[str, Grade]) -> None:
    g = graded["two-densities"]
    grades = [g]
    left = apply_overrides(
        grades,
        [
            Override(g.student["id"], "A", 5, "density range agreed in class"),
            Override("nobody", "A", 1, "x"),
        ],
    )
    assert left == ["override for nobody criterion A matched no report"]
    a = g.criteria[0]
    assert (a.score, a.override_from) == (5, 4)
    table = list(csv.DictReader(io.StringIO(gradebook_csv(grades))))
    assert table[0]["A score"] == "5" and "density range agreed in class" in table[0]["Override"]
    assert "the grader gave 4" in table[0]["A feedback"]


def test_cli_grades_an_lms_folder(
    class_dir: Path, klass: list[tuple[Profile, Bundle]], tmp_path: Path
) -> None:
    out = tmp_path / "out"
    roster = tmp_path / "roster.csv"
    logins = [b.student["login"] for _, b in klass]
    roster.write_text(
        "Name,SIS Login ID,Email,SIS User ID,Section\n"
        + "".join(f"Roster Name {n},{x},{x},R{n:03d},Lab A\n" for n, x in enumerate(logins))
    )
    args = [str(class_dir), "--out", str(out), "--roster", str(roster), "--item", "Report 2"]
    done = subprocess.run(
        [sys.executable, "-m", "cli", "grade", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    table = list(csv.DictReader((out / "gradebook.csv").open(encoding="utf-8")))
    header = list(table[0])
    assert header[:5] == IDENTITY and header[5:8] == ["A score", "B score", "Total"]
    assert len(table) == len(profiles())
    by_name = {r["Student"]: r for r in table}
    for p in profiles():
        row = next(r for n, r in by_name.items() if f"({p.name})" in n)
        if p.integrity:  # the CLI ran without --verify: only the copy is caught
            continue
        got = tuple(int(row[f"{c} score"]) if row[f"{c} score"] else None for c in "AB")
        assert got == p.expect, (p.name, row["Status"])
        assert row["Total"] == ("" if None in p.expect else str(sum(p.expect)))
    pages = sorted((out / "feedback").glob("*.html"))
    assert len(pages) == len(profiles())
    summary = json.loads((out / "summary.json").read_text())
    held = [p for p in profiles() if p.copy_of or p.name == "copied-original"]
    assert summary["graded"] == len(profiles()) - len(held) and summary["shortcomings"]
    assert sum(summary["scores"]["A"].values()) == len(profiles()) - len(held)
    assert "Class summary" in (out / "summary.html").read_text()
    canvas = list(csv.DictReader((out / "canvas.csv").open(encoding="utf-8")))
    assert list(canvas[0]) == IDENTITY + ["Report 2"] and len(canvas) == len(profiles())
    assert all(r["Student"].startswith("Roster Name") for r in canvas)
    moodle = list(csv.DictReader((out / "moodle.csv").open(encoding="utf-8")))
    assert list(moodle[0])[-2:] == ["Report 2 (Real)", "Report 2 (Feedback)"]
    assert (out / "canvas_feedback.csv").exists()


def test_lab_figure_data_are_checked_against_their_runs(
    klass: list[tuple[Profile, Bundle]],
) -> None:
    """mm plotted on an axis in m is a unit that does not fit (one graph of five: B 4); heights
    above anything the run reached wait for a human look."""
    honest = next(b for p, b in klass if p.name == "excellent")
    cat = catalog()
    one_mm = json.loads(json.dumps(honest.report))
    line = one_mm["figures"][0]["lines"][0]
    line["y"] = [v * 1000 for v in line["y"]]
    g = grade_bundle(Bundle(one_mm, honest.files, "one-mm"), cat)
    b = g.criteria[1]
    assert (b.score, b.held) == (4, False) and "1000 times" in "\n".join(b.evidence)
    higher = json.loads(json.dumps(honest.report))
    line = higher["figures"][1]["lines"][1]
    line["y"] = [v * 1.5 for v in line["y"]]
    b = grade_bundle(Bundle(higher, honest.files, "higher"), cat).criteria[1]
    assert b.held and any("not that run's" in x for x in b.review)
