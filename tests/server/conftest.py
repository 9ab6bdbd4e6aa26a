"""Fixtures for the service tests: the real app over the real engine and mpirun, in a temp var/."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from sedlab.engine import REPO, SEDSIM
from server.app import create_app
from server.settings import Settings
from tests.server import signin

# A short run: 0.05 s simulated, 51 frames, under a second of wall time with mpirun's start.
SHORT = {"time": {"duration": 0.05}}
# Runs for minutes unless stopped (1e8 steps), writing a frame every 0.5 s of simulated time and
# a progress line every 1e4 steps (the most the engine allows), so that a test waiting for a step
# count goes on as soon as the run reaches it (the default 100 lines come 1e6 steps apart).
LONG = {"time": {"duration": 1000, "dt": 1e-5}, "output": {"interval": 0.5, "progress": 10_000}}
TEACHER_TOKEN = "teacher-secret"
TEACHER = {"Authorization": f"Bearer {TEACHER_TOKEN}"}
# Passes the engine's check (allowed past euler's stability limit), then blows up at step 4
# (exit 3).
BLOWUP = {
    "time": {"integrator": "euler", "dt": 1e-2, "allow_unstable": True},
    "particles": {"diameter": 1e-4},
    "forces": {"drag": "stokes"},
    "fluid": {"profile": "still"},
}

ROOT = REPO


@pytest.fixture(scope="session", autouse=True)
def built_engine() -> Path:
    if not SEDSIM.exists():
        pytest.fail(f"{SEDSIM} is missing: run `make build` first")
    return SEDSIM


def make_settings(var: Path, **overrides: Any) -> Settings:
    values: dict[str, Any] = {
        "var_dir": var,
        "cores": 2,
        "instructor_token": TEACHER_TOKEN,
        "web_dir": var / "web",
        "cancel_grace_seconds": 2,
        "progress_interval_seconds": 0.1,
        "password_memory_kib": 19456,  # the cheapest hash the lab allows
        "password_time_cost": 2,
    }
    return Settings(**{**values, **overrides})


class Lab:
    """A TestClient on the app plus helpers to act as a student."""

    def __init__(self, client: TestClient) -> None:
        self.client = client
        self.app = client.app

    def enrol(self, login: str, course: str = "lab") -> str:
        return signin.enrol(self.client, TEACHER_TOKEN, login, course)

    def sign_in(self, login: str, course: str = "lab", role: str = "student") -> dict[str, Any]:
        return signin.first_sign_in(self.client, TEACHER_TOKEN, login, course, role)

    def student(self, name: str, course: str = "lab", role: str = "student") -> dict[str, str]:
        token = self.sign_in(name, course, role)["token"]
        self.client.cookies.clear()  # each student speaks with its own bearer token
        return {"Authorization": f"Bearer {token}"}

    def submit(self, headers: dict[str, str], scene: dict[str, Any], **body: Any) -> dict:
        r = self.client.post("/api/runs", json={"scene": scene, **body}, headers=headers)
        assert r.status_code == 202, r.text
        return r.json()

    def wait(
        self, headers: dict[str, str], run_id: str, until: Callable[[dict], bool], timeout: float
    ) -> dict:
        deadline = time.monotonic() + timeout
        while True:
            run = self.client.get(f"/api/runs/{run_id}", headers=headers).json()
            if until(run) or time.monotonic() > deadline:
                return run
            time.sleep(0.1)

    def finish(self, headers: dict[str, str], run_id: str, timeout: float = 60) -> dict:
        return self.wait(
            headers, run_id, lambda r: r["status"] not in ("queued", "running"), timeout
        )


@pytest.fixture
def lab_factory(tmp_path: Path) -> Iterator[Callable[..., Lab]]:
    clients: list[TestClient] = []

    def make(**overrides: Any) -> Lab:
        client = TestClient(create_app(make_settings(tmp_path / "var", **overrides)))
        client.__enter__()
        clients.append(client)
        return Lab(client)

    yield make
    for c in clients:
        c.__exit__(None, None, None)


@pytest.fixture
def lab(lab_factory: Callable[..., Lab]) -> Lab:
    return lab_factory()


@pytest.fixture(scope="module")
def shared_lab(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Lab]:
    """One service for a module whose tests leave nothing behind that others would see."""
    var = tmp_path_factory.mktemp("lab") / "var"
    with TestClient(create_app(make_settings(var))) as client:
        yield Lab(client)


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Lab, dict, dict]]:
    """One short run that wrote a CSV series, shared by the download tests of a module."""
    var = tmp_path_factory.mktemp("shared") / "var"
    with TestClient(create_app(make_settings(var))) as client:
        lab = Lab(client)
        who = lab.student("dana")
        run = lab.submit(who, {**SHORT, "output": {"csv": True}})
        done = lab.finish(who, run["id"])
        assert done["status"] == "succeeded", done
        yield lab, who, done
