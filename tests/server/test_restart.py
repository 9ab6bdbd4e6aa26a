"""SIGKILL the real service mid-run and start it again: states hold and no stored byte is lost."""

from __future__ import annotations

import hashlib
import os
import signal
import sqlite3
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import h5py
import httpx
import pytest

from tests.ports import free_port
from tests.server.conftest import LONG, ROOT, SHORT
from tests.server.routes.test_runs import group_alive
from tests.server.signin import sign_in

TOKEN = "restart-teacher"


class Service:
    """`python -m server` in a subprocess, on its own port and var/ folder."""

    def __init__(self, var: Path, env: dict[str, str] | None = None) -> None:
        self.var = var
        self.extra_env = env or {}
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        env = {
            **os.environ,
            "SEDLAB_VAR_DIR": str(self.var),
            "SEDLAB_PORT": str(self.port),
            "SEDLAB_CORES": "2",
            "SEDLAB_INSTRUCTOR_TOKEN": TOKEN,
            **self.extra_env,
        }
        log = open(self.var.parent / "service.log", "ab")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "server"], cwd=ROOT, env=env, stdout=log, stderr=log
        )
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"{self.url}/api/limits", timeout=1).status_code == 200:
                    return
            except httpx.HTTPError:
                time.sleep(0.1)
        raise AssertionError((self.var.parent / "service.log").read_text())

    def kill(self) -> None:
        assert self.proc is not None
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()

    def stop(self) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(timeout=30)


def digest(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def wait_for(client: httpx.Client, run_id: str, until, timeout: float = 60) -> dict:
    deadline = time.monotonic() + timeout
    while True:
        run = client.get(f"/api/runs/{run_id}").json()
        if until(run) or time.monotonic() > deadline:
            return run
        time.sleep(0.1)


def ended(run: dict) -> bool:
    return run["status"] not in ("queued", "running")


@pytest.fixture
def service(tmp_path: Path) -> Iterator[Service]:
    var = tmp_path / "var"
    var.mkdir()
    s = Service(var)
    s.start()
    yield s
    s.stop()


@pytest.mark.timeout(180)
def test_sigkill_mid_run_then_restart(service: Service) -> None:
    runs_dir = service.var / "runs"
    client = httpx.Client(base_url=service.url, timeout=30)
    token = sign_in(client, TOKEN, "ana")
    client.headers["Authorization"] = f"Bearer {token}"

    done = client.post("/api/runs", json={"scene": SHORT}).json()
    assert wait_for(client, done["id"], ended)["status"] == "succeeded"
    assert client.get(done["links"]["files"]["vtk.zip"]).status_code == 200
    done_bytes = digest(runs_dir / done["id"])

    # a frame every 5000 steps: by its progress line at step 20000 (each line comes after the
    # frames before it are flushed) the killed run has 5 frames kept, where LONG's interval
    # needed 100000 steps on two ranks for 3
    often = {**LONG, "output": {**LONG["output"], "interval": 0.05}}
    going = client.post("/api/runs", json={"scene": often, "ranks": 2}).json()
    waiting = client.post("/api/runs", json={"scene": SHORT}).json()
    assert "id" in waiting, waiting
    running = wait_for(client, going["id"], lambda r: r["step"] >= 20_000, timeout=30)
    assert running["status"] == "running"
    service.kill()

    with sqlite3.connect(service.var / "sedlab.sqlite3") as db:
        stored = dict(db.execute("SELECT id, status FROM runs").fetchall())
    assert stored == {done["id"]: "succeeded", going["id"]: "running", waiting["id"]: "queued"}

    service.start()
    lost = client.get(f"/api/runs/{going['id']}").json()
    assert lost["status"] == "lost" and "frames it wrote are kept" in lost["message"]
    assert not group_alive(runs_dir / going["id"])  # the orphaned mpirun was ended
    lost_bytes = digest(runs_dir / going["id"])
    with h5py.File(runs_dir / going["id"] / "out" / "particles.h5", "r") as f:
        frames = len(f["frames/time"])
    assert frames >= 2

    assert wait_for(client, waiting["id"], ended)["status"] == "succeeded"
    assert digest(runs_dir / done["id"]) == done_bytes
    assert client.get(f"/api/runs/{done['id']}").json()["status"] == "succeeded"
    h5 = client.get(lost["links"]["files"]["particles.h5"])
    assert h5.status_code == 200
    assert hashlib.sha256(h5.content).hexdigest() == lost_bytes["out/particles.h5"]
    assert client.get(lost["links"]["files"]["vtk.zip"]).status_code == 200
    after = digest(runs_dir / going["id"])
    assert {k: v for k, v in after.items() if not k.startswith("exports/")} == lost_bytes


@pytest.mark.timeout(60)
def test_sigterm_stops_runs_as_lost(service: Service) -> None:
    client = httpx.Client(base_url=service.url, timeout=30)
    client.headers["Authorization"] = f"Bearer {TOKEN}"
    going = client.post("/api/runs", json={"scene": LONG}).json()
    wait_for(client, going["id"], lambda r: r["step"] > 0, timeout=30)
    service.stop()
    assert "Application shutdown complete" in (service.var.parent / "service.log").read_text()
    assert not group_alive(service.var / "runs" / going["id"])
    service.start()
    run = client.get(f"/api/runs/{going['id']}").json()
    assert run["status"] == "lost" and run["finished"] is not None
