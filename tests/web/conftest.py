"""The real service in a subprocess on a free loopback port, and Debian's headless Chromium
(chromium-headless-shell) driving the page.

Screenshots of each step go to tests/output/web/ (git-ignored), to be looked at by a person.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest
from playwright.sync_api import (
    Browser,
    BrowserContext,
    ConsoleMessage,
    Page,
    expect,
    sync_playwright,
)

from sedlab.engine import MPI_ROOT_ENV
from tests.ports import free_port
from tests.server.signin import PASSWORD, enrol, sign_in

ROOT = Path(__file__).resolve().parents[2]
SHOTS = ROOT / "tests" / "output" / "web"
CHROMIUM = "/usr/bin/chromium-headless-shell"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
# a safety net: the browser tests start with the run, while the other worker starts its own
# service tests and a loaded machine takes its time importing the service
START_SECONDS = 120
TEACHER_TOKEN = "web-test-teacher"


class Service:
    """`python -m server` with its own var/ folder; `url` is where it answers."""

    def __init__(self, var: Path) -> None:
        port = free_port()
        self.url = f"http://127.0.0.1:{port}"
        self.log = var.parent / "service.log"
        env = {
            **os.environ,
            "SEDLAB_HOST": "127.0.0.1",
            "SEDLAB_PORT": str(port),
            "SEDLAB_VAR_DIR": str(var),
            "SEDLAB_CORES": "2",
            "SEDLAB_MAX_GRAINS": "150",  # a limit only the server knows, for the refusal test
            "SEDLAB_INSTRUCTOR_TOKEN": TEACHER_TOKEN,
            "SEDLAB_PASSWORD_MEMORY_KIB": "19456",  # the cheapest hash the lab allows
            "SEDLAB_PASSWORD_TIME_COST": "2",
            "SEDLAB_PROGRESS_INTERVAL_SECONDS": "0.1",
            "SEDLAB_CANCEL_GRACE_SECONDS": "2",
            **MPI_ROOT_ENV,
        }
        self._log_file = open(self.log, "w")  # noqa: SIM115 (closed in stop)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "server"],
            cwd=ROOT,
            env=env,
            stdout=self._log_file,
            stderr=subprocess.STDOUT,
        )
        deadline = time.monotonic() + START_SECONDS
        while True:
            if self.proc.poll() is not None:
                pytest.fail(f"the service exited at start:\n{self.log.read_text()}")
            try:
                if httpx.get(f"{self.url}/api/schema", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline:
                self.stop()
                pytest.fail(
                    f"the service did not answer in {START_SECONDS} s:\n{self.log.read_text()}"
                )
            time.sleep(0.2)

    def student(self, name: str) -> dict[str, str]:
        """A student on the roster, signed in through the API (its Bearer header)."""
        with httpx.Client(base_url=self.url) as client:
            return {"Authorization": f"Bearer {sign_in(client, TEACHER_TOKEN, name)}"}

    def enrol(self, name: str) -> str:
        """A student on the roster: the one-time code the page's first sign-in takes."""
        with httpx.Client(base_url=self.url) as client:
            return enrol(client, TEACHER_TOKEN, name)

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._log_file.close()


@pytest.fixture(scope="session")
def service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Service]:
    svc = Service(tmp_path_factory.mktemp("web") / "var")
    yield svc
    svc.stop()


@pytest.fixture(scope="session")
def browser() -> Iterator[Browser]:
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing: `make setup` installs chromium-headless-shell")
    with sync_playwright() as p:
        b = p.chromium.launch(
            executable_path=CHROMIUM,
            headless=True,
            args=CHROMIUM_ARGS,
            timeout=START_SECONDS * 1000,
        )
        yield b
        b.close()


@pytest.fixture(scope="session")
def shots() -> Path:
    shutil.rmtree(SHOTS, ignore_errors=True)
    SHOTS.mkdir(parents=True)
    return SHOTS


@pytest.fixture
def shot(shots: Path) -> Callable[[Page, str], Path]:
    def take(page: Page, name: str) -> Path:
        path = shots / f"{name}.png"
        page.screenshot(path=str(path), full_page=True)
        return path

    return take


def csrf_header(page: Page) -> dict[str, str]:
    """The header the page's own scripts send with each change (the sedlab_csrf cookie)."""
    value = next(c["value"] for c in page.context.cookies() if c["name"] == "sedlab_csrf")
    return {"X-CSRF-Token": value}


def sign_in_page(page: Page, service: Service, name: str) -> None:
    """The first sign-in on the page: login, the code from the roster and a new password."""
    code = service.enrol(name)
    page.goto(service.url)
    page.get_by_label("Your login").fill(name)
    page.get_by_label("Password").fill(PASSWORD)
    page.get_by_label("Sign-in code (first time only)").fill(code)
    page.get_by_role("button", name="Sign in").click()


def wait_until(page: Page, expression: str, timeout_ms: float = 15_000) -> None:
    """Poll a page expression from here: Playwright's wait_for_function evaluates its text with
    `new Function` inside the page, which the lab's CSP (no 'unsafe-eval') refuses."""
    deadline = time.monotonic() + timeout_ms / 1000
    while not page.evaluate(expression):
        if time.monotonic() > deadline:
            raise AssertionError(f"{expression} still false after {timeout_ms:g} ms")
        page.wait_for_timeout(50)


def console_error(message: ConsoleMessage) -> bool:
    """A script's error; the browser's note of an HTTP refusal the page expects is not one."""
    return message.type == "error" and not message.text.startswith("Failed to load resource")


@pytest.fixture
def new_page(browser: Browser, service: Service) -> Iterator[Callable[..., Page]]:
    """A fresh browser context (its own cookies) per call; failed page scripts fail the test."""
    contexts = []
    problems: list[str] = []

    def make(width: int = 1280, height: int = 900, accept_downloads: bool = True) -> Page:
        ctx = browser.new_context(
            viewport={"width": width, "height": height}, accept_downloads=accept_downloads
        )
        contexts.append(ctx)
        page = ctx.new_page()
        page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
        page.on("console", lambda m: problems.append(m.text) if console_error(m) else None)
        page.set_default_timeout(15_000)
        return page

    yield make
    for ctx in contexts:
        ctx.close()
    assert not problems, problems


# A finished run of many grains of many sizes, for the 3D view and the accessibility check.
GRAINS_3D = 150  # the web tests' service takes no more (SEDLAB_MAX_GRAINS)
SCENE_3D = {
    "particles": {
        "count": GRAINS_3D,
        "diameter": {"distribution": "uniform", "min": 8e-4, "max": 2e-3},
    },
    "domain": {"size": [0.05, 0.05, 0.02]},
    "fluid": {"depth": 0.02},
    "initial": {"placement": "random", "velocity": [0.1, 0, 0], "velocity_spread": 0.05},
    "time": {"duration": 0.1},
    "output": {"interval": 0.005},
}
EXERCISE_3D = "colliding-grains"
RUN_3D_SECONDS = 30


@dataclass
class ShownRun:
    """A signed-in page of its own (its context's cookies) and the finished run it shows."""

    page: Page
    run: dict[str, Any]
    context: BrowserContext
    problems: list[str]

    def show(self, service: Service) -> None:
        """The exercise's page, freshly loaded, showing the run's result."""
        page = self.page
        page.goto(f"{service.url}/#{EXERCISE_3D}")
        page.reload()
        page.locator(f'#history-table tr[data-run="{self.run["id"]}"]').get_by_role(
            "button"
        ).click()
        expect(page.locator("#result-message")).to_contain_text("The run finished.")


@pytest.fixture(scope="session")
def grains_run(browser: Browser, service: Service) -> Iterator[ShownRun]:
    ctx = browser.new_context(viewport={"width": 1280, "height": 1000})
    page = ctx.new_page()
    problems: list[str] = []
    page.on("pageerror", lambda e: problems.append(str(e)))
    page.on("console", lambda m: problems.append(m.text) if console_error(m) else None)
    page.set_default_timeout(15_000)
    sign_in_page(page, service, "vera")
    expect(page.locator("#who")).to_have_text("Signed in as vera")
    r = page.request.post(
        f"{service.url}/api/runs",
        data={"scene": SCENE_3D, "label": "150 grains in 3D", "exercise": EXERCISE_3D},
        headers=csrf_header(page),
    )
    assert r.status == 202, r.text()
    run = r.json()
    deadline = time.monotonic() + RUN_3D_SECONDS
    while page.request.get(f"{service.url}/api/runs/{run['id']}").json()["status"] != "succeeded":
        assert time.monotonic() < deadline, f"the run did not finish in {RUN_3D_SECONDS} s"
        page.wait_for_timeout(200)
    yield ShownRun(page, run, ctx, problems)
    ctx.close()
