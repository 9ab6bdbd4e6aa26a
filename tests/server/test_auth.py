"""Who may see what: students their own runs, the instructor everything."""

from __future__ import annotations

from tests.server.conftest import SHORT, Lab

TEACHER = {"Authorization": "Bearer teacher-secret"}


def test_no_token_is_401(lab: Lab) -> None:
    r = lab.client.post("/api/runs", json={"scene": SHORT})
    assert r.status_code == 401 and "POST /api/session" in r.json()["detail"]
    r = lab.client.get("/api/runs", headers={"Authorization": "Bearer made-up"})
    assert r.status_code == 401


def test_students_see_only_their_own_runs(lab: Lab) -> None:
    ana, ben = lab.student("ana"), lab.student("ben")
    run = lab.submit(ana, SHORT)
    assert lab.client.get(f"/api/runs/{run['id']}", headers=ben).status_code == 404
    assert lab.client.delete(f"/api/runs/{run['id']}", headers=ben).status_code == 404
    assert lab.client.get(f"{run['links']['events']}", headers=ben).status_code == 404
    assert lab.client.get(run["links"]["files"]["timing.json"], headers=ben).status_code == 404
    assert lab.client.get("/api/runs", headers=ben).json() == []
    assert lab.finish(ana, run["id"])["owner"] == "ana"
    assert lab.client.get(run["links"]["files"]["timing.json"], headers=ana).status_code == 200
    assert [r["id"] for r in lab.client.get("/api/runs", headers=TEACHER).json()] == [run["id"]]


def test_cookie_works_like_the_bearer_token(lab: Lab) -> None:
    r = lab.client.post("/api/session", json={"name": "cookie monster"})
    assert r.cookies.get("sedlab_token") == r.json()["token"]
    lab.client.cookies.set("sedlab_token", r.json()["token"])
    me = lab.client.get("/api/session")
    assert me.json() == {"name": "cookie monster", "instructor": False}


def test_instructor_endpoints_need_the_instructor_token(lab: Lab) -> None:
    ana = lab.student("ana")
    assert lab.client.get("/api/instructor/runs", headers=ana).status_code == 403
    assert lab.client.get("/api/instructor/queue").status_code == 401
    queue = lab.client.get("/api/instructor/queue", headers=TEACHER).json()
    assert queue["cores"] == 2 and queue["ranks_in_flight"] == 0
    assert lab.client.get("/api/instructor/runs?owner=ana", headers=TEACHER).json() == []


def test_bad_names_and_the_reserved_name(lab: Lab) -> None:
    for name in ["", "../x", "instructor", "x" * 65, "<script>"]:
        r = lab.client.post("/api/session", json={"name": name})
        assert r.status_code == 422, name


def test_trusted_header_is_off_by_default(lab: Lab) -> None:
    r = lab.client.get("/api/session", headers={"X-Remote-User": "mallory"})
    assert r.status_code == 401


def test_trusted_header_when_configured(lab_factory) -> None:
    lab = lab_factory(trusted_header="X-Remote-User")
    r = lab.client.get("/api/session", headers={"X-Remote-User": "campus-ana"})
    assert r.json() == {"name": "campus-ana", "instructor": False}


def test_generated_instructor_token_is_kept(lab_factory, tmp_path) -> None:
    lab = lab_factory(instructor_token=None)
    token = (tmp_path / "var" / "instructor_token").read_text().strip()
    assert len(token) >= 24
    assert (tmp_path / "var" / "instructor_token").stat().st_mode & 0o077 == 0
    r = lab.client.get("/api/session", headers={"Authorization": f"Bearer {token}"})
    assert r.json()["instructor"] is True
