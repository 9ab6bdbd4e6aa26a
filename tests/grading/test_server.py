"""The service's report endpoints over the real app, engine and mpirun."""

from __future__ import annotations

import base64
import csv
import html
import io
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from grading.gradebook import load_comments
from server.app import create_app
from tests.grading.classgen import EXERCISE, base_scene, good_values
from tests.server.conftest import Lab, make_settings

TEACHER = {"Authorization": "Bearer teacher-secret"}


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Lab]:
    var = tmp_path_factory.mktemp("reports") / "var"
    with TestClient(create_app(make_settings(var))) as client:
        yield Lab(client)


def _runs(lab: Lab, who: dict[str, str], values: list[float]) -> list[str]:
    ids = []
    for d in values:
        scene = base_scene()
        scene["time"]["duration"] = 0.05
        scene["particles"]["diameter"] = d
        ids.append(lab.submit(who, scene, label=f"d = {d * 1000:g} mm")["id"])
    for run_id in ids:
        assert lab.finish(who, run_id)["status"] == "succeeded"
    return ids


def _draft(
    ids: list[str], caption: str = "Paths for three grain diameters; all else held fixed."
) -> dict:
    return {
        "student": {"name": "Ann Lee", "id": "1001"},
        "exercise": EXERCISE,
        "text": {"A": "I chose grain diameter values of fine to coarse sand.", "B": ""},
        "series": [{"id": "s1", "title": "diameter", "runs": [{"id": i} for i in ids]}],
        "figures": [
            {
                "id": "f1",
                "kind": "lab",
                "series": "s1",
                "title": "Grain paths",
                "x": {"label": "x", "unit": "m"},
                "y": {"label": "z", "unit": "m"},
                "lines": [{"run": i, "label": i[:4]} for i in ids],
                "caption": caption,
            }
        ],
    }


def bank_texts(bank: dict[str, Any]) -> set[str]:
    """Every comment of a comment bank (criterion -> level -> [{when, text}])."""
    return {x["text"] for levels in bank.values() for level in levels.values() for x in level}


def test_submit_versions_grade_override(lab: Lab, tmp_path: Path) -> None:
    ann = lab.student("ann")
    ids = _runs(lab, ann, good_values("particles.diameter", 3))
    first = lab.client.post("/api/reports", json=_draft(ids), headers=ann)
    assert first.status_code == 201, first.text
    rid = first.json()["id"]
    assert first.json()["version"] == 1 and first.json()["warnings"] == []
    # the lab filled in the scenes, the numbers and the figure's lines from its own runs
    zipped = lab.client.get(f"/api/reports/{rid}/versions/1", headers=ann)
    with zipfile.ZipFile(io.BytesIO(zipped.content)) as zf:
        import json

        report = json.loads(zf.read("report.json"))
    run = report["series"][0]["runs"][0]
    assert run["scene"]["particles"]["diameter"] == good_values("particles.diameter")[0]
    assert run["summary"]["max_height"] > 0 and len(report["figures"][0]["lines"][0]["x"]) > 2
    # a second version, as a zip upload with an own SVG figure; both versions kept
    svg = b'<svg xmlns="http://www.w3.org/2000/svg"><title>Hops</title></svg>'
    second = _draft(ids)
    second["figures"].append(
        {"id": "own", "kind": "svg", "file": "figures/own.svg", "caption": "x y z"}
    )
    body = {"report": second, "files": {"figures/own.svg": base64.b64encode(svg).decode()}}
    r = lab.client.post("/api/reports", json=body, headers=ann)
    assert r.status_code == 201 and r.json() == {**r.json(), "id": rid, "version": 2}
    exported = lab.client.post("/api/reports/bundle", json=_draft(ids), headers=ann)
    assert exported.headers["content-type"] == "application/zip"
    up = lab.client.post("/api/reports", files={"bundle": ("r.zip", exported.content)}, headers=ann)
    assert up.status_code == 201 and up.json()["version"] == 3, up.text
    mine = lab.client.get("/api/reports", headers=ann).json()
    assert [v["version"] for v in mine[0]["versions"]] == [1, 2, 3]
    # another student sees none of it; a broken bundle is refused with a reason
    bob = lab.student("bob")
    assert lab.client.get("/api/reports", headers=bob).json() == []
    assert lab.client.get(f"/api/reports/{rid}/feedback", headers=bob).status_code == 404
    bad = lab.client.post("/api/reports", json={**_draft(ids), "series": "nope"}, headers=bob)
    assert bad.status_code == 422 and "series" in bad.json()["detail"]
    foreign = lab.client.post("/api/reports", json=_draft(ids), headers=bob)
    assert foreign.status_code == 422  # ann's runs are not bob's: no scene, no numbers
    # grading is the instructor's
    assert lab.client.post("/api/reports/grade", json={}, headers=ann).status_code == 403
    graded = lab.client.post(
        "/api/reports/grade", json={"verify": True, "sample": 1}, headers=TEACHER
    )
    assert graded.status_code == 200, graded.text
    g = graded.json()["grades"][0]
    assert g["criteria"][0]["id"] == "A" and g["total"] == sum(c["score"] for c in g["criteria"])
    assert len(g["verify"]) == 3  # every run is re-run, none sampled out
    assert all("gives the report's numbers" in v for v in g["verify"])
    rows = list(csv.DictReader(io.StringIO(graded.json()["gradebook_csv"])))
    assert rows[0]["ID"] == "1001" and rows[0]["SIS Login ID"] == "ann"
    # an override with a reason is kept and exported
    o = lab.client.post(
        f"/api/reports/{rid}/override",
        headers=TEACHER,
        json={"criterion": "B", "score": 4, "reason": "figures shown in class"},
    )
    assert o.status_code == 201, o.text
    assert o.json()["grade"]["criteria"][1]["score"] == 4
    assert (
        lab.client.post(
            f"/api/reports/{rid}/override",
            headers=TEACHER,
            json={"criterion": "B", "score": 9, "reason": "x"},
        ).status_code
        == 422
    )
    listed = lab.client.get("/api/reports", headers=TEACHER).json()
    assert listed[0]["overrides"][0]["reason"] == "figures shown in class"
    page = lab.client.get(f"/api/reports/{rid}/feedback", headers=ann)
    assert page.status_code == 403 and "awaiting release" in page.json()["detail"]
    assert lab.client.post("/api/courses/lab/release", headers=TEACHER).status_code == 201
    page = lab.client.get(f"/api/reports/{rid}/feedback", headers=ann)
    assert page.status_code == 200 and "figures shown in class" in page.text
    assert '<a href="/report.html">' in page.text  # back to the page it came from, no dead link
    banked = bank_texts(load_comments())
    assert any(html.escape(t) in page.text for t in banked), "the comment bank's words are used"
    book = lab.client.get("/api/reports/gradebook.csv", headers=TEACHER)
    assert book.status_code == 200 and "Total" in book.text.splitlines()[0]
