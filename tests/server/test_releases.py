"""Review before release, per course: held reports wait for the instructor's decision, and only
released grades reach the LMS files and the student; another course's instructor is refused."""

from __future__ import annotations

import base64
import csv
import io
from typing import Any

import pytest

from grading.grade import catalog
from tests.server.conftest import Lab

EXERCISE = "single-grain-study"
COURSE = "physics"
ITEM = catalog().get(EXERCISE)["title"]  # the LMS column is the exercise's title


def draft(text_a: str = "I varied the diameter.") -> dict[str, Any]:
    return {
        "student": {"id": "1001"},
        "exercise": EXERCISE,
        "text": {"A": text_a, "B": "It hopped lower."},
        "series": [],
        "figures": [],
    }


def unread_png_draft() -> dict[str, Any]:
    """A report whose one figure is a PNG without its metadata: B waits for a human look."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2, 2))
    fig.add_subplot().plot([0, 1], [0, 1])
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    report = {
        **draft(),
        "figures": [
            {"id": "p1", "kind": "png", "file": "figures/p1.png", "caption": "Grain heights."}
        ],
    }
    return {
        "report": report,
        "files": {"figures/p1.png": base64.b64encode(buf.getvalue()).decode()},
    }


@pytest.fixture(scope="module")
def lab(shared_lab: Lab) -> Lab:
    """One service for the module (conftest's shared_lab): the tests follow one course along."""
    return shared_lab


@pytest.fixture(scope="module")
def course(lab: Lab) -> dict[str, Any]:
    """Two reports of one course graded: ann's may go out, bob's waits for a look."""
    people = {
        "prof": lab.student("prof", COURSE, "instructor"),
        "other": lab.student("other", "chem", "instructor"),
        "ann": lab.student("ann", COURSE),
        "bob": lab.student("bob", COURSE),
    }
    ann = lab.client.post("/api/reports", json=draft(), headers=people["ann"])
    bob = lab.client.post("/api/reports", json=unread_png_draft(), headers=people["bob"])
    assert ann.status_code == bob.status_code == 201, (ann.text, bob.text)
    graded = lab.client.post("/api/reports/grade", json={}, headers=people["prof"])
    assert graded.status_code == 200 and len(graded.json()["grades"]) == 2, graded.text
    # the service names each grade by its report, which the LMS files match released ids by
    named = {g["student"]["login"]: g["report_id"] for g in graded.json()["grades"]}
    assert named == {"ann": ann.json()["id"], "bob": bob.json()["id"]}
    return {**people, "ids": {"ann": ann.json()["id"], "bob": bob.json()["id"]}}


def canvas(lab: Lab, who: dict[str, str]) -> dict[str, dict[str, str]]:
    r = lab.client.get(f"/api/courses/{COURSE}/gradebook/canvas.csv", headers=who)
    assert r.status_code == 200, r.text
    return {row["SIS Login ID"]: row for row in csv.DictReader(io.StringIO(r.text))}


def moodle(lab: Lab, who: dict[str, str]) -> dict[str, dict[str, str]]:
    r = lab.client.get(f"/api/courses/{COURSE}/gradebook/moodle.csv", headers=who)
    assert r.status_code == 200, r.text
    rows = list(csv.DictReader(io.StringIO(r.text)))
    return {f"{row['First name']} {row['Last name']}".strip(): row for row in rows}


def own(lab: Lab, who: dict[str, str]) -> dict[str, Any]:
    (mine,) = lab.client.get("/api/reports", headers=who).json()
    return mine


def states(lab: Lab, who: dict[str, str]) -> dict[str, str]:
    queue = lab.client.get(f"/api/courses/{COURSE}/review", headers=who).json()
    return {r["owner"].split("/")[1]: r["release"]["state"] for r in queue["reports"]}


def test_another_course_and_students_are_refused(lab: Lab, course: dict[str, Any]) -> None:
    for who, status in [(course["other"], 403), (course["ann"], 403)]:
        for method, path in [
            ("GET", f"/api/courses/{COURSE}/review"),
            ("POST", f"/api/courses/{COURSE}/release"),
            ("GET", f"/api/courses/{COURSE}/gradebook/canvas.csv"),
        ]:
            r = lab.client.request(method, path, headers=who)
            assert r.status_code == status, (path, r.text)
            assert "instructor" in r.json()["detail"] or COURSE in r.json()["detail"]
    r = lab.client.post(
        f"/api/reports/{course['ids']['bob']}/review",
        json={"decision": "accept", "comment": "looked at it"},
        headers=course["other"],
    )
    assert r.status_code == 404 and "no report" in r.json()["detail"]
    assert states(lab, course["prof"]) == {"ann": "unreleased", "bob": "held"}


def test_release_sends_only_what_nothing_holds(lab: Lab, course: dict[str, Any]) -> None:
    prof, ann, bob = course["prof"], course["ann"], course["bob"]
    # before the release: nothing in the LMS files, the student waits
    assert canvas(lab, prof)["ann"][ITEM] == ""
    mine = own(lab, ann)
    assert mine["grade"]["state"] == "awaiting release" and "criteria" not in mine["grade"]
    r = lab.client.get(f"/api/reports/{mine['id']}/feedback", headers=ann)
    assert r.status_code == 403 and "awaiting release" in r.json()["detail"]
    queue = lab.client.get(f"/api/courses/{COURSE}/review", headers=prof).json()
    assert [q["owner"] for q in queue["queue"]] == [f"{COURSE}/bob"]
    assert "B needs a human look" in queue["queue"][0]["release"]["words"]
    assert queue["counts"] == {"to_release": 1, "already_released": 0, "held": 1, "not_graded": 0}

    r = lab.client.post(f"/api/courses/{COURSE}/release", headers=prof)
    assert r.status_code == 201, r.text
    done = r.json()
    assert (done["released"], done["held"], done["by"]) == (1, 1, "prof")
    ann_grade = lab.client.get("/api/reports", headers=prof).json()
    total = next(r["grade"]["total"] for r in ann_grade if r["owner"] == f"{COURSE}/ann")
    rows = canvas(lab, prof)
    assert rows["ann"][ITEM] == str(total)
    assert rows["bob"][ITEM] == ""  # held: blank in every export
    m = moodle(lab, prof)
    assert m["ann"][f"{ITEM} (Real)"] == str(total)
    assert m["bob"][f"{ITEM} (Real)"] == "" and m["bob"][f"{ITEM} (Feedback)"] == ""
    notes = lab.client.get(f"/api/courses/{COURSE}/gradebook/canvas-feedback.csv", headers=prof)
    said = {row["SIS Login ID"]: row["Feedback"] for row in csv.DictReader(io.StringIO(notes.text))}
    assert said["ann"].startswith("A") and said["bob"] == ""
    # the student sees it now; the held one still waits
    assert own(lab, ann)["grade"]["total"] == total
    assert lab.client.get(f"/api/reports/{mine['id']}/feedback", headers=ann).status_code == 200
    assert own(lab, bob)["grade"]["state"] == "awaiting release"
    audit = lab.client.get("/api/audit", headers=prof).json()
    (entry,) = [a for a in audit if a["action"] == "grades released"]
    assert entry["actor"] == f"{COURSE}/prof"
    assert f"{course['ids']['ann'][:8]} v1" in entry["detail"]
    assert f"{course['ids']['bob'][:8]} v1 (held)" in entry["detail"]

    # the look: kept held first, then the grader's score accepted; out only at the next release
    keep = {"decision": "keep", "comment": "ask the student for the plot's axes"}
    r = lab.client.post(f"/api/reports/{course['ids']['bob']}/review", json=keep, headers=prof)
    assert r.status_code == 201 and r.json()["release"]["state"] == "held"
    bad = lab.client.post(
        f"/api/reports/{course['ids']['bob']}/review",
        json={"decision": "edit", "comment": "no score given"},
        headers=prof,
    )
    assert bad.status_code == 422 and "score (1 to 5 points)" in bad.json()["detail"]
    accept = {"decision": "accept", "comment": "the axes are labelled on the PNG"}
    r = lab.client.post(f"/api/reports/{course['ids']['bob']}/review", json=accept, headers=prof)
    assert r.status_code == 201, r.text
    assert r.json()["release"]["state"] == "unreleased"
    assert "decided after the release" in r.json()["release"]["words"]
    assert canvas(lab, prof)["bob"][ITEM] == ""
    again = lab.client.post(f"/api/courses/{COURSE}/release", headers=prof).json()
    assert (again["released"], again["held"]) == (2, 0)
    bob_total = r.json()["grade"]["total"]
    assert canvas(lab, prof)["bob"][ITEM] == str(bob_total)
    assert own(lab, bob)["grade"]["total"] == bob_total
    decided = [a["action"] for a in lab.client.get("/api/audit", headers=prof).json()]
    assert {"review: keep", "review: accept"} <= set(decided)


def test_a_new_version_after_release_is_unreleased(lab: Lab, course: dict[str, Any]) -> None:
    prof, ann = course["prof"], course["ann"]
    if states(lab, prof)["ann"] != "released":
        assert lab.client.post(f"/api/courses/{COURSE}/release", headers=prof).status_code == 201
    longer = draft("I varied the grain diameter from fine to coarse sand in three runs.")
    assert lab.client.post("/api/reports", json=longer, headers=ann).status_code == 201
    lab.client.post("/api/reports/grade", json={}, headers=prof)
    queue = lab.client.get(f"/api/courses/{COURSE}/review", headers=prof).json()
    ann_row = next(r for r in queue["reports"] if r["owner"] == f"{COURSE}/ann")
    assert ann_row["release"]["state"] == "unreleased" and ann_row["grade"]["version"] == 2
    assert "version 2 came in after the release" in ann_row["release"]["words"]
    assert canvas(lab, prof)["ann"][ITEM] == ""
    assert own(lab, ann)["grade"]["state"] == "awaiting release"
    assert lab.client.post(f"/api/courses/{COURSE}/release", headers=prof).status_code == 201
    assert canvas(lab, prof)["ann"][ITEM] != ""
    history = lab.client.get(f"/api/courses/{COURSE}/releases", headers=prof).json()
    assert len(history) >= 2 and all(h["by"] == "prof" for h in history)


def test_a_regrade_unreleases_only_what_it_changes(lab: Lab, course: dict[str, Any]) -> None:
    prof = course["prof"]
    assert lab.client.post(f"/api/courses/{COURSE}/release", headers=prof).status_code == 201
    assert lab.client.post("/api/reports/grade", json={}, headers=prof).status_code == 200
    assert states(lab, prof)["ann"] == "released"  # the same grade again stays out
    edit = {"decision": "edit", "criterion": "A", "score": 3, "comment": "values named in class"}
    r = lab.client.post(f"/api/reports/{course['ids']['ann']}/review", json=edit, headers=prof)
    assert r.status_code == 201, r.text
    assert r.json()["release"]["words"].startswith("unreleased: regraded, its scores changed")
    assert canvas(lab, prof)["ann"][ITEM] == ""
    assert own(lab, course["ann"])["grade"]["state"] == "awaiting release"


SHARED_TEXT = (
    "I varied the grain diameter over fine, medium and coarse sand, from a quarter of a "
    "millimetre to one millimetre, inside the Wentworth classes, and kept the density of quartz "
    "and the shear velocity of the flow fixed so that only the diameter changes between runs."
)


def test_the_class_check_holds_shared_work_until_decided(lab: Lab, course: dict[str, Any]) -> None:
    """Two reports with one text are flagged by the class-wide check (grading/integrity.py)
    and held, with the evidence, in the review queue; a third goes out."""
    geo = lab.student("geoprof", "geo", "instructor")
    ids = {}
    for login, text in [("cy", SHARED_TEXT), ("dee", SHARED_TEXT), ("eli", "I varied it.")]:
        r = lab.client.post("/api/reports", json=draft(text), headers=lab.student(login, "geo"))
        assert r.status_code == 201, r.text
        ids[login] = r.json()["id"]
    lab.client.post("/api/reports/grade", json={}, headers=geo)
    r = lab.client.post("/api/courses/geo/integrity", headers=course["prof"])
    assert r.status_code == 403 and "you do not teach course 'geo'" in r.json()["detail"]
    r = lab.client.post("/api/courses/geo/integrity", headers=geo)
    assert r.status_code == 200, r.text
    (finding,) = r.json()["findings"]
    assert finding["kind"] == "text" and finding["evidence"] == "identical text"
    assert set(finding["reports"]) == {ids["cy"], ids["dee"]} and r.json()["held"] == 2
    queue = lab.client.get("/api/courses/geo/review", headers=geo).json()
    held = {q["owner"]: q["release"]["reasons"] for q in queue["queue"]}
    assert held == {
        "geo/cy": ["integrity case: shared with geo/dee: identical text"],
        "geo/dee": ["integrity case: shared with geo/cy: identical text"],
    }
    done = lab.client.post("/api/courses/geo/release", headers=geo).json()
    assert (done["released"], done["held"]) == (1, 2)
    accept = {"decision": "accept", "comment": "they worked together, as allowed"}
    r = lab.client.post(f"/api/reports/{ids['cy']}/review", json=accept, headers=geo)
    assert r.status_code == 201 and r.json()["release"]["state"] == "unreleased", r.text
    # checking again keeps the decided finding decided and the other still held
    lab.client.post("/api/courses/geo/integrity", headers=geo)
    after = lab.client.get("/api/courses/geo/review", headers=geo).json()
    assert [q["owner"] for q in after["queue"]] == ["geo/dee"]
    assert after["counts"]["to_release"] == 1
