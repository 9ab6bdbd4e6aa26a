"""Files: profile tables only from the caller's own uploads; the engine sandboxed; checks capped.

The issue's second and third attacks: `fluid.table` naming any path the service could read (its
numbers came back in the reply; another student's CSV was parsed; the error told existing files
from missing ones), and `/dev/zero`, which hung each check 30 s and, 42 at once, the whole API.
"""

from __future__ import annotations

import json
import os
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from server.accounts import Identity
from tests.server.conftest import SEDSIM, SHORT, TEACHER, Lab

PROFILE = "z,u\n0.001,0.12\n0.01,0.31\n0.1,0.52\n"
TABLE_SCENE = {**SHORT, "fluid": {"profile": "table", "table": "river.csv"}}


def table_scene(table: str) -> dict[str, Any]:
    return {**SHORT, "fluid": {"profile": "table", "table": table}}


def upload(lab: Lab, who: dict[str, str], name: str, text: str = PROFILE) -> Any:
    return lab.client.post(
        f"/api/uploads?name={name}", content=text, headers={**who, "Content-Type": "text/csv"}
    )


# the engine itself, told it runs sandboxed
def engine_check(folder: Path, table: str, sandbox: bool = True) -> subprocess.CompletedProcess:
    scene = folder / "scene.json"
    scene.write_text(json.dumps(table_scene(table)))
    env = {**os.environ, "OMPI_MCA_ess_singleton_isolated": "1"}
    if sandbox:
        env["SEDSIM_SANDBOX"] = "1"
    return subprocess.run(
        [str(SEDSIM), "--check", str(scene)], capture_output=True, text=True, timeout=20, env=env
    )


@pytest.mark.timeout(60)
def test_engine_sandbox_refuses_paths_links_and_devices(tmp_path: Path) -> None:
    (tmp_path / "river.csv").write_text(PROFILE)
    outside = tmp_path.parent / f"{tmp_path.name}-outside.csv"
    outside.write_text(PROFILE)
    (tmp_path / "link.csv").symlink_to(outside)
    (tmp_path / "zero.csv").symlink_to("/dev/zero")
    os.mkfifo(tmp_path / "fifo.csv")
    ok = engine_check(tmp_path, "river.csv")
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["fluid"]["table"][1] == [0.01, 0.31]
    for table in [str(outside), "/dev/zero", f"../{outside.name}", "./../x.csv", "sub/x.csv"]:
        r = engine_check(tmp_path, table)
        assert r.returncode == 2 and "sandboxed" in r.stderr and "no '/'" in r.stderr, table
    for table in ["link.csv", "zero.csv"]:  # a link is not followed
        r = engine_check(tmp_path, table)
        assert r.returncode == 2 and "cannot open" in r.stderr, (table, r.stderr)
    r = engine_check(tmp_path, "fifo.csv")  # opened without blocking, then refused
    assert r.returncode == 2 and "not a regular file" in r.stderr
    # without the sandbox the command line keeps reading a path as before
    r = engine_check(tmp_path, str(outside), sandbox=False)
    assert r.returncode == 0, r.stderr


def test_paths_in_a_scene_are_refused_alike(lab: Lab, tmp_path: Path) -> None:
    who = lab.student("mo")
    secret = tmp_path / "numbers.csv"
    secret.write_text("z,u\n0.5,7.25\n0.75,9.125\n")
    other = lab.student("nia")
    done = lab.finish(other, lab.submit(other, {**SHORT, "output": {"csv": True}})["id"])
    theirs = tmp_path / "var" / "runs" / done["id"] / "out" / "csv" / "trajectory.0.csv"
    assert theirs.exists()
    texts = []
    for table in [str(secret), str(theirs), "/etc/shadow", "/no/such/file.csv", "../x.csv"]:
        r = lab.client.post("/api/runs", json={"scene": table_scene(table)}, headers=who)
        assert r.status_code == 422, r.text
        (err,) = r.json()["errors"]
        assert err["field"] == "fluid.table" and "never by a path" in err["message"]
        assert "7.25" not in r.text and "columns" not in r.text
        texts.append(err["message"].replace(repr(table), "TABLE"))
    assert len(set(texts)) == 1, texts  # an existing file and a missing one read the same


@pytest.mark.timeout(30)
def test_dev_zero_is_refused_at_once(shared_lab: Lab) -> None:
    lab = shared_lab
    who = lab.student("ola")
    for table in ["/dev/zero", "zero"]:
        r = lab.client.post("/api/runs", json={"scene": table_scene(table)}, headers=who)
        assert r.status_code == 422 and r.json()["errors"][0]["field"] == "fluid.table"


def test_upload_then_name_it_in_a_scene(lab: Lab) -> None:
    ana, ben = lab.student("ana"), lab.student("ben")
    r = upload(lab, ana, "river.csv")
    assert r.status_code == 201, r.text
    assert r.json()["rows"] == 3 and r.json()["name"] == "river.csv"
    run = lab.submit(ana, TABLE_SCENE)
    assert run["scene"]["fluid"]["table"] == [[0.001, 0.12], [0.01, 0.31], [0.1, 0.52]]
    assert lab.finish(ana, run["id"])["status"] == "succeeded"
    # the same name means nothing to another student
    r = lab.client.post("/api/runs", json={"scene": TABLE_SCENE}, headers=ben)
    assert r.status_code == 422 and "not one of your uploads" in r.text
    assert "river.csv" not in r.json()["errors"][0]["message"].split("yours:")[1]
    assert [u["name"] for u in lab.client.get("/api/uploads", headers=ana).json()] == ["river.csv"]
    assert lab.client.get("/api/uploads", headers=ben).json() == []
    assert lab.client.get("/api/uploads/river.csv", headers=ben).status_code == 404
    assert lab.client.delete("/api/uploads/river.csv", headers=ben).status_code == 404
    assert lab.client.get("/api/uploads/river.csv", headers=ana).text == PROFILE
    # as a multipart form too
    r = lab.client.post(
        "/api/uploads", files={"file": ("bank.csv", PROFILE, "text/csv")}, headers=ben
    )
    assert r.status_code == 201 and r.json()["name"] == "bank.csv"
    assert lab.client.delete("/api/uploads/river.csv", headers=ana).status_code == 200
    assert lab.client.get("/api/uploads", headers=ana).json() == []


def test_listing_reads_row_counts_kept_at_save_time(lab: Lab) -> None:
    ana = lab.student("ana")
    assert upload(lab, ana, "river.csv").status_code == 201
    uploads = lab.app.state.lab.uploads
    # a table an older lab saved (no count kept): counted once by the engine, then kept
    older = uploads.root / "lab" / "ana" / "old.csv"
    older.write_text(PROFILE + "0.2,0.6\n")
    listed = {u["name"]: u["rows"] for u in lab.client.get("/api/uploads", headers=ana).json()}
    assert listed == {"old.csv": 4, "river.csv": 3}
    uploads.sedsim = Path("/bin/false")  # an engine started now would fail the listing
    listed = {u["name"]: u["rows"] for u in lab.client.get("/api/uploads", headers=ana).json()}
    assert listed == {"old.csv": 4, "river.csv": 3}


@pytest.mark.parametrize(
    ("name", "text", "says"),
    [
        ("../up.csv", PROFILE, "name"),
        ("a%2Fb.csv", PROFILE, "name"),
        (".hidden.csv", PROFILE, "name"),
        ("table.txt", PROFILE, "name"),
        ("flat.csv", "z,u\n0.1,1\n0.05,2\n", "does not increase"),
        ("fast.csv", "z,u\n0.1,1\n0.2,99\n", "u in -20 to 20 m/s"),
        ("words.csv", "a,b\nx,y\n", "'words.csv' has columns a, b"),
        ("bin.csv", "z,u\n\xff\xfe", "UTF-8"),
    ],
)
def test_bad_uploads_are_refused(shared_lab: Lab, name: str, text: str, says: str) -> None:
    lab = shared_lab
    who = lab.student("pia")
    r = lab.client.post(
        f"/api/uploads?name={name}",
        content=text.encode("latin-1"),
        headers={**who, "Content-Type": "text/csv"},
    )
    assert r.status_code == 422 and says in r.json()["detail"], r.text
    assert lab.client.get("/api/uploads", headers=who).json() == []


def test_upload_size_limit(lab_factory) -> None:
    lab = lab_factory(max_upload_bytes=2048)
    who = lab.student("quinn")
    rows = "".join(f"{0.001 * (k + 1):.4f},0.1\n" for k in range(400))
    r = upload(lab, who, "big.csv", "z,u\n" + rows)
    assert r.status_code in (413, 422) and "2048" in r.text.replace("2 KiB", "2048")


def blocked_checks(lab: Lab) -> threading.Event:
    """The engine's check made to wait until the test lets it go (the real check after)."""
    engine = lab.app.state.lab.engine
    real, release = engine.check, threading.Event()

    def check(scene: dict[str, Any]) -> Any:
        release.wait(30)
        return real(scene)

    engine.check = check
    return release


@pytest.mark.timeout(90)
def test_checks_never_hold_the_api(lab_factory) -> None:
    """45 checks waiting at once: the API still answers, and each check then gets its answer."""
    lab = lab_factory(check_concurrency=1)
    accounts = lab.app.state.lab.accounts
    heads = []
    for k in range(45):  # sessions made directly: the sign-in is not what is tested here
        accounts.add_session(f"token-{k}", Identity("lab", f"s{k}", f"s{k}"))
        heads.append({"Authorization": f"Bearer token-{k}"})
    release = blocked_checks(lab)
    answers: list[int] = []
    bad = {"time": {"dt": -1}}  # refused by the engine: no run is queued

    def submit(h: dict[str, str]) -> None:
        answers.append(lab.client.post("/api/runs", json={"scene": bad}, headers=h).status_code)

    threads = [threading.Thread(target=submit, args=(h,)) for h in heads]
    for t in threads:
        t.start()
    deadline = time.monotonic() + 30
    while sum(lab.app.state.lab.checks.busy.values()) < 45 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert sum(lab.app.state.lab.checks.busy.values()) == 45
    queue = lab.client.get("/api/instructor/queue", headers=TEACHER, timeout=20)
    assert queue.status_code == 200 and not answers  # answered while all 45 still wait
    release.set()
    for t in threads:
        t.join(60)
    assert answers == [422] * 45


@pytest.mark.timeout(60)
def test_checks_capped_per_student(lab: Lab) -> None:
    who = lab.student("ray")
    release = blocked_checks(lab)
    codes: list[int] = []
    threads = [
        threading.Thread(
            target=lambda: codes.append(
                lab.client.post(
                    "/api/runs", json={"scene": {"time": {"dt": -1}}}, headers=who
                ).status_code
            )
        )
        for _ in range(2)
    ]
    for t in threads:
        t.start()
    deadline = time.monotonic() + 20
    while lab.app.state.lab.checks.busy["lab/ray"] < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    third = lab.client.post("/api/runs", json={"scene": SHORT}, headers=who)
    assert third.status_code == 429 and "scene checks in progress" in third.json()["detail"]
    release.set()
    for t in threads:
        t.join(30)
    assert codes == [422, 422]


def test_check_has_its_own_short_limit(lab_factory, monkeypatch: pytest.MonkeyPatch) -> None:
    lab = lab_factory(check_seconds=1)
    who = lab.student("sal")
    engine = lab.app.state.lab.engine
    slow = lab.app.state.lab.settings.var_dir / "slow-sedsim"
    slow.write_text(f'#!/bin/sh\nsleep 5\nexec {SEDSIM} "$@"\n')
    slow.chmod(0o700)
    monkeypatch.setattr(engine, "sedsim", slow)
    r = lab.client.post("/api/runs", json={"scene": SHORT}, headers=who)
    assert r.status_code == 422 and "took over 1 s" in r.json()["errors"][0]["message"]
