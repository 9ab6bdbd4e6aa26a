"""The page at "/" when web/ has one, else a pointer to the API docs."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from tests.server.conftest import SEDSIM, Lab


def test_root_points_to_docs_without_a_page(lab: Lab) -> None:
    r = lab.client.get("/")
    assert r.status_code == 200 and r.json()["docs"] == "/docs"
    assert lab.client.get("/docs").status_code == 200
    assert "/api/runs" in lab.client.get("/openapi.json").json()["paths"]


def test_root_serves_the_page_and_its_files(lab_factory, tmp_path: Path) -> None:
    web = tmp_path / "var" / "web"
    web.mkdir(parents=True)
    (web / "index.html").write_text("<h1>sedlab</h1>")
    (web / "app.js").write_text("console.log(1)")
    (tmp_path / "var" / "secret.txt").write_text("no")
    lab = lab_factory()
    assert lab.client.get("/").text == "<h1>sedlab</h1>"
    assert lab.client.get("/app.js").text == "console.log(1)"
    for path in ["/../secret.txt", "/%2e%2e/secret.txt", "/..%2Fsecret.txt", "/nothing.css"]:
        r = lab.client.get(path)
        assert r.status_code == 404, path


def test_schema_and_limits_for_the_form(lab: Lab) -> None:
    engine = subprocess.run([str(SEDSIM), "--schema"], capture_output=True, text=True, check=True)
    assert lab.client.get("/api/schema").json() == json.loads(engine.stdout)
    assert lab.client.get("/api/limits").json()["cores"] == 2
