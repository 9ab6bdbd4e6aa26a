"""Runs through the API with the real engine: progress, success, cancel, wall time, failures."""

from __future__ import annotations

import io
import json
import time
import zipfile
from pathlib import Path

import h5py
import numpy as np
import pytest

from server.models import RunStatus
from server.runner import engine_message
from server.store import Run
from tests.server.conftest import BLOWUP, LONG, SEDSIM, SHORT, Lab


def sse_events(text_lines: list[str]) -> list[tuple[str, dict]]:
    events, name = [], None
    for line in text_lines:
        if line.startswith("event: "):
            name = line.removeprefix("event: ")
        elif line.startswith("data: "):
            events.append((name, json.loads(line.removeprefix("data: "))))
    return events


def group_alive(var: Path) -> bool:
    """Whether any process still runs on a folder under this var/."""
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                if str(var) in (proc / "cmdline").read_bytes().decode(errors="replace"):
                    return True
            except OSError:
                pass
    return False


@pytest.mark.timeout(300)  # a safety net for a loaded machine, not the check
def test_submit_streams_progress_then_succeeds(lab: Lab) -> None:
    who = lab.student("ana")
    # 3e6 steps of one grain on one rank: a second or more of steps on any machine, long enough
    # for progress events between (a run on two ranks spends most of a loaded machine's time
    # with one rank waiting for the other at every step)
    scene = {"time": {"duration": 30}, "output": {"interval": 3.75}}
    run = lab.submit(who, scene, label="first")
    assert run["status"] == "queued"
    assert run["links"]["events"] == f"/api/runs/{run['id']}/events"
    assert run["steps"] == 3_000_000
    with lab.client.stream("GET", run["links"]["events"], headers=who) as r:
        assert r.headers["content-type"].startswith("text/event-stream")
        events = sse_events(list(r.iter_lines()))
    progress = [d["progress"] for name, d in events if name == "progress"]
    assert any(0 < p < 1 for p in progress), events
    assert progress == sorted(progress)
    name, final = events[-1]
    assert name == "status" and final["status"] == "succeeded", final
    assert final["progress"] == 1.0 and final["exit_code"] == 0
    assert final["timing"]["ranks"] == 1 and final["timing"]["mode"] == "serial"
    assert final["timing"]["frames"] == 9
    polled = lab.client.get(run["links"]["self"], headers=who).json()
    assert polled["status"] == "succeeded" and polled["label"] == "first"


@pytest.mark.timeout(60)
def test_cancel_mid_run_keeps_frames(lab: Lab, tmp_path: Path) -> None:
    who = lab.student("ben")
    run = lab.submit(who, LONG, ranks=1)
    running = lab.wait(who, run["id"], lambda r: r["step"] > 200_000, timeout=30)
    assert running["status"] == "running", running
    r = lab.client.delete(run["links"]["cancel"], headers=who)
    assert r.status_code == 202, r.text
    done = lab.finish(who, run["id"], timeout=20)
    assert done["status"] == "cancelled", done
    assert "cancelled by ben" in done["message"]
    assert 0 < done["progress"] < 1
    assert not group_alive(tmp_path / "var")
    h5 = lab.client.get(f"{run['links']['self']}/files/particles.h5", headers=who)
    assert h5.status_code == 200
    with h5py.File(io.BytesIO(h5.content), "r") as f:
        assert len(f["frames/time"]) >= 2
    again = lab.client.delete(run["links"]["cancel"], headers=who)
    assert again.status_code == 409 and "already ended" in again.json()["detail"]


@pytest.mark.timeout(60)
def test_queued_run_cancels_at_once(lab: Lab) -> None:
    who = lab.student("cai")
    blocker = lab.submit(who, LONG, ranks=2)
    waiting = lab.submit(who, SHORT)
    lab.wait(who, blocker["id"], lambda r: r["status"] == "running", timeout=20)
    r = lab.client.delete(waiting["links"]["cancel"], headers=who)
    assert r.json()["status"] == "cancelled"
    assert "before it started" in r.json()["message"]
    lab.client.delete(blocker["links"]["cancel"], headers=who)
    assert lab.finish(who, blocker["id"], timeout=20)["status"] == "cancelled"


@pytest.mark.timeout(60)
def test_wall_time_limit_stops_the_run(lab: Lab) -> None:
    who = lab.student("dee")
    # long enough for mpirun to start and the engine to write its first frames on a loaded
    # machine (at 1.5 s a loaded 2-core machine sometimes killed it before any frame)
    run = lab.submit(who, LONG, wall_seconds=4)
    done = lab.finish(who, run["id"], timeout=40)
    assert done["status"] == "timed_out", done
    assert "wall-time limit of 4 s" in done["message"]
    assert 4 <= done["finished"] - done["started"] < 15
    frames = lab.client.get(f"{run['links']['self']}/files/csv.zip", headers=who)
    assert frames.status_code == 200
    assert len(zipfile.ZipFile(io.BytesIO(frames.content)).namelist()) >= 1


@pytest.mark.timeout(60)
def test_blowup_fails_with_the_engines_words(lab: Lab, tmp_path: Path) -> None:
    import subprocess

    who = lab.student("eve")
    run = lab.submit(who, BLOWUP)
    done = lab.finish(who, run["id"])
    assert done["status"] == "failed" and done["exit_code"] == 3, done
    scene = tmp_path / "blowup.json"
    scene.write_text(json.dumps(BLOWUP))
    direct = subprocess.run(
        [str(SEDSIM), str(scene), "-o", str(tmp_path / "direct")], capture_output=True, text=True
    )
    assert direct.returncode == 3
    assert done["message"] == engine_message(direct.stderr)
    assert done["message"].startswith("sedsim: numerical blow-up at step")
    assert done["timing"]["status"] == "blowup"


@pytest.mark.timeout(60)
def test_engine_exit_2_at_run_time_fails_verbatim(lab: Lab) -> None:
    """A queued scene the engine no longer accepts (say, queued before an engine update)."""
    who = lab.student("fay")
    parts = lab.app.state.lab
    stale = Run(
        id="0" * 32,
        owner="lab/fay",
        label="stale",
        status=RunStatus.QUEUED,
        ranks=1,
        mode="replicated",
        oversubscribe=False,
        wall_seconds=60,
        scene={"initial": {"position": [0, 0.05, -1]}},
        created=time.time(),
    )
    parts.store.add(stale)
    parts.runner.wake()
    done = lab.finish(who, stale.id)
    assert done["status"] == "failed" and done["exit_code"] == 2, done
    assert done["message"].startswith(
        "error: initial.position: z = -1 m puts the grain into the bed"
    )


@pytest.mark.timeout(60)
def test_downloads_wait_for_the_end(lab: Lab) -> None:
    who = lab.student("gus")
    run = lab.submit(who, LONG)
    lab.wait(who, run["id"], lambda r: r["status"] == "running", timeout=20)
    r = lab.client.get(f"{run['links']['self']}/files/vtk.zip", headers=who)
    assert r.status_code == 409 and "running" in r.json()["detail"]
    lab.client.delete(run["links"]["cancel"], headers=who)
    lab.finish(who, run["id"], timeout=20)


def test_run_list_is_oldest_first(lab: Lab) -> None:
    who = lab.student("hal")
    ids = [lab.submit(who, SHORT, exercise=name)["id"] for name in ("single-grain-run", "")]
    listed = lab.client.get("/api/runs", headers=who).json()
    assert [r["id"] for r in listed] == ids
    assert [r["exercise"] for r in listed] == ["single-grain-run", ""]  # the page's history
    r = lab.client.post("/api/runs", json={"scene": SHORT, "exercise": "No Such"}, headers=who)
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "exercise", r.text
    for i in ids:
        assert lab.finish(who, i)["status"] == "succeeded"


def test_progress_values_are_fractions(lab: Lab) -> None:
    who = lab.student("ida")
    run = lab.finish(who, lab.submit(who, SHORT)["id"])
    assert np.isclose(run["progress"], 1.0) and run["step"] == run["steps"] == 5000
