"""Two students never see, change or cancel each other's runs, sweeps, reports or uploads, by any
endpoint; nor does a course's instructor reach another course's. Every route that takes an id or
a name is listed here, so a new one fails this test until it is added."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient

from server.app import create_app
from tests.server.conftest import LONG, SHORT, TEACHER, Lab, make_settings
from tests.server.test_sweeps import SCENE as SWEEP_SCENE

PROFILE = "z,u\n0.001,0.1\n0.01,0.3\n"
DRAFT = {
    "student": {"id": "2001"},
    "exercise": "single-grain-study",
    "text": {"A": "I varied the diameter.", "B": "It hopped lower."},
    "series": [],
    "figures": [],
}


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    """ana's finished run, running run, sweep, report and upload; ben, and another course."""
    var = tmp_path_factory.mktemp("isolation") / "var"
    with TestClient(create_app(make_settings(var))) as client:
        lab = Lab(client)
        ana, ben = lab.student("ana"), lab.student("ben")
        other = lab.student("ana", course="geo")  # the same login in another course
        geo_teacher = lab.student("prof", course="geo", role="instructor")
        done = lab.submit(ana, SHORT)
        assert lab.finish(ana, done["id"])["status"] == "succeeded"
        going = lab.submit(ana, LONG)
        sweep = client.post(
            "/api/sweeps",
            json={"scene": SWEEP_SCENE, "ranks": [1], "grains": [100], "repeats": 1},
            headers=ana,
        )
        assert sweep.status_code == 202, sweep.text
        report = client.post("/api/reports", json=DRAFT, headers=ana)
        assert report.status_code == 201, report.text
        client.post("/api/reports/grade", json={}, headers=TEACHER)
        # released, so that ana reaches her feedback page (before, it awaits release)
        assert client.post("/api/courses/lab/release", headers=TEACHER).status_code == 201
        up = client.post(
            "/api/uploads?name=mine.csv",
            content=PROFILE,
            headers={**ana, "Content-Type": "text/csv"},
        )
        assert up.status_code == 201
        yield {
            "lab": lab,
            "ana": ana,
            "ben": ben,
            "other": other,
            "geo_teacher": geo_teacher,
            "run": done["id"],
            "going": going["id"],
            "sweep": sweep.json()["id"],
            "report": report.json()["id"],
        }
        client.delete(f"/api/runs/{going['id']}", headers=ana)


def requests(w: dict[str, Any]) -> dict[str, tuple[str, str, dict[str, Any]]]:
    """Each route with an id or a name, as ana's; the key is the route's own path."""
    run, sweep, report = w["run"], w["sweep"], w["report"]
    override = {"criterion": "A", "score": 5, "reason": "mine now"}
    return {
        "/api/runs/{run_id}": ("GET", f"/api/runs/{run}", {}),
        "/api/runs/{run_id}/events": ("GET", f"/api/runs/{run}/events", {}),
        "/api/runs/{run_id}/files/{name}": ("GET", f"/api/runs/{run}/files/timing.json", {}),
        "/api/runs/{run_id}/trajectory": ("GET", f"/api/runs/{run}/trajectory", {}),
        "/api/runs/{run_id}/frames": ("GET", f"/api/runs/{run}/frames", {}),
        "/api/sweeps/{sweep_id}": ("GET", f"/api/sweeps/{sweep}", {}),
        "/api/sweeps/{sweep_id}/files/{name}": ("GET", f"/api/sweeps/{sweep}/files/table.csv", {}),
        "/api/reports/{report_id}/versions/{version}": (
            "GET",
            f"/api/reports/{report}/versions/1",
            {},
        ),
        "/api/reports/{report_id}/feedback": ("GET", f"/api/reports/{report}/feedback", {}),
        "/api/reports/{report_id}/override": (
            "POST",
            f"/api/reports/{report}/override",
            {"json": override},
        ),
        "/api/reports/{report_id}/review": (
            "POST",
            f"/api/reports/{report}/review",
            {"json": {"decision": "keep", "comment": "mine now"}},
        ),
        "/api/uploads/{name}": ("GET", "/api/uploads/mine.csv", {}),
        "DELETE /api/uploads/{name}": ("DELETE", "/api/uploads/mine.csv", {}),
        "DELETE /api/runs/{run_id}": ("DELETE", f"/api/runs/{w['going']}", {}),
        "DELETE /api/sweeps/{sweep_id}": ("DELETE", f"/api/sweeps/{sweep}", {}),
    }


# routes with a parameter that are not a student's things: courses (instructors only, tested in
# test_auth and test_lti), the public course page, the exercises, the engine's source, the static
# files
NOT_OWNED = {
    "/api/courses/{course}",
    "/api/courses/{course}/public",
    "/api/courses/{course}/roster",
    "/api/courses/{course}/roster/{login}",
    "/api/courses/{course}/roster/{login}/code",
    "/api/courses/{course}/roster/sync",
    "/api/courses/{course}/scores",
    "/api/courses/{course}/review",  # review before release: tested in test_releases
    "/api/courses/{course}/release",
    "/api/courses/{course}/releases",
    "/api/courses/{course}/integrity",
    "/api/courses/{course}/gradebook/{name}",
    "/api/exercises/{exercise_id}",
    "/api/exercises/{exercise_id}/scene",
    "/api/model/files/{name}",  # the engine's own sources, the same for all: test_model
    "/{path}",
}


def test_every_route_with_an_id_is_covered(world: dict[str, Any]) -> None:
    """Every route of the OpenAPI document with an id in its path (the app's own route list
    holds included routers, not their routes, in this FastAPI version)."""
    covered = {k.split(" ")[-1] for k in requests(world)}
    with_ids = [p for p in world["lab"].app.openapi()["paths"] if "{" in p]
    assert len(with_ids) > 20, with_ids  # the document is read, so the loop below checks something
    missing = [p for p in with_ids if p not in covered and p not in NOT_OWNED]
    assert missing == [], f"not checked here: {missing}"


@pytest.mark.parametrize("intruder", ["ben", "other", "geo_teacher"])
def test_nobody_else_reaches_anas_things(world: dict[str, Any], intruder: str) -> None:
    lab, who = world["lab"], world[intruder]
    for key, (method, path, kw) in requests(world).items():
        r = lab.client.request(method, path, headers=who, **kw)
        assert r.status_code in (403, 404), (intruder, key, r.status_code, r.text)
    for listing in ["/api/runs", "/api/sweeps", "/api/reports", "/api/uploads"]:
        got = lab.client.get(listing, headers=who)
        assert got.status_code == 200 and got.json() == [], (intruder, listing)
    r = lab.client.post(
        "/api/runs",
        json={"scene": {**SHORT, "fluid": {"profile": "table", "table": "mine.csv"}}},
        headers=who,
    )
    assert r.status_code == 422 and "not one of your uploads" in r.text
    # ana's things are all still there and still hers
    ana = world["ana"]
    assert lab.client.get(f"/api/runs/{world['going']}", headers=ana).json()["status"] in (
        "queued",
        "running",
    )
    assert [u["name"] for u in lab.client.get("/api/uploads", headers=ana).json()] == ["mine.csv"]
    (mine,) = lab.client.get("/api/reports", headers=ana).json()
    assert mine["overrides"] == []


def test_ana_reaches_her_own(world: dict[str, Any]) -> None:
    lab, ana = world["lab"], world["ana"]
    for key, (method, path, _) in requests(world).items():
        if method != "GET" or key.endswith("/events"):
            continue
        r = lab.client.get(path, headers=ana)
        assert r.status_code in (200, 409), (key, r.status_code, r.text)  # 409: not ended yet


def test_each_course_instructor_sees_only_the_course(world: dict[str, Any]) -> None:
    lab = world["lab"]
    geo = lab.client.get("/api/runs", headers=world["geo_teacher"]).json()
    assert geo == []
    assert (
        lab.client.get("/api/courses/lab/roster", headers=world["geo_teacher"]).status_code == 403
    )
    owners = {r["owner"] for r in lab.client.get("/api/runs", headers=TEACHER).json()}
    assert owners == {"lab/ana"}
