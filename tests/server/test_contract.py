"""The API against its own OpenAPI document: schemathesis (`--checks all`, a fixed seed, a
bounded number of cases) against the real service over HTTP, as a student and as the
instructor. No answer may be a server error, and every status code and body must be the
documented one; the checks whose findings are the lab's choice are counted, not failed on."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from tests.ports import free_port
from tests.server import signin
from tests.server.conftest import ROOT, TEACHER_TOKEN

SEED = 20261217
# checks that must find nothing: a server error, or an answer unlike its documentation
MUST_PASS = {
    "not_a_server_error",
    "status_code_conformance",
    "content_type_conformance",
    "response_schema_conformance",
    "response_headers_conformance",
}
# cases per operation: (phases, max examples) for each caller
BUDGET = {"instructor": ("examples,fuzzing", 3), "student": ("examples,fuzzing", 3)}


@pytest.fixture(scope="module")
def service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The lab as `python -m server` on a free port, small runs only (a fuzzed run that is
    accepted runs for real)."""
    var = tmp_path_factory.mktemp("contract") / "var"
    port = free_port()
    env = {
        **os.environ,
        "SEDLAB_VAR_DIR": str(var),
        "SEDLAB_PORT": str(port),
        "SEDLAB_INSTRUCTOR_TOKEN": TEACHER_TOKEN,
        "SEDLAB_CORES": "1",
        "SEDLAB_MAX_STEPS": "20000",
        "SEDLAB_MAX_WALL_SECONDS": "5",
        "SEDLAB_DEFAULT_WALL_SECONDS": "5",
        "SEDLAB_PASSWORD_MEMORY_KIB": "19456",
        "SEDLAB_PASSWORD_TIME_COST": "2",
    }
    log = open(var.parent / "service.log", "w")  # noqa: SIM115
    proc = subprocess.Popen(
        [sys.executable, "-m", "server"], cwd=ROOT, env=env, stdout=log, stderr=log
    )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                if httpx.get(f"{url}/health/ready", timeout=5).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if proc.poll() is not None or time.monotonic() > deadline:
                said = (var.parent / "service.log").read_text()[-2000:]
                pytest.fail(f"the service did not become ready: {said}")
            time.sleep(0.2)
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()
        tracebacks = (var.parent / "service.log").read_text().count("Traceback")
        assert tracebacks == 0, f"{tracebacks} tracebacks in {var.parent / 'service.log'}"


def schemathesis(url: str, token: str, who: str, out: Path) -> dict:
    phases, examples = BUDGET[who]
    report = out / f"{who}.ndjson"
    done = subprocess.run(
        [
            str(Path(sys.executable).with_name("schemathesis")),
            "run",
            f"{url}/openapi.json",
            "--checks",
            "all",
            "--seed",
            str(SEED),
            "--phases",
            phases,
            "--max-examples",
            str(examples),
            "--workers",
            "2",
            "--no-shrink",
            "--exclude-name",
            "DELETE /api/session",  # signing out would leave the rest unauthenticated
            "--generation-deterministic",
            "--request-timeout",
            "30",
            "-H",
            f"Authorization: Bearer {token}",
            "--report",
            "ndjson",
            "--report-ndjson-path",
            str(report),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=out,
    )
    return {"log": done.stdout + done.stderr, "events": read_events(report)}


def read_events(path: Path) -> dict[str, Counter]:
    """Counts from schemathesis's event stream: responses by status, failures by check (and
    by operation, for the message)."""
    statuses: Counter = Counter()
    failures: Counter = Counter()
    where: Counter = Counter()
    for line in path.read_text().splitlines():
        finished = json.loads(line).get("ScenarioFinished")
        if not finished:
            continue
        recorder = finished["recorder"]
        for interaction in recorder.get("interactions", {}).values():
            if interaction.get("response"):
                statuses[interaction["response"]["status_code"]] += 1
        for checks in recorder.get("checks", {}).values():
            for check in checks:
                if check["status"] == "failure":
                    failures[check["name"]] += 1
                    where[f"{check['name']}: {recorder['label']}"] += 1
    return {"statuses": statuses, "failures": failures, "where": where}


@pytest.mark.parametrize("who", ["student", "instructor"])
def test_no_server_error_and_every_answer_documented(
    service: str, who: str, tmp_path: Path
) -> None:
    if who == "student":
        with httpx.Client(base_url=service, timeout=30) as client:
            token = signin.sign_in(client, TEACHER_TOKEN, "fuzz")
    else:
        token = TEACHER_TOKEN
    got = schemathesis(service, token, who, tmp_path)
    statuses, failures = got["events"]["statuses"], got["events"]["failures"]
    print(f"{who}: {sum(statuses.values())} responses {dict(sorted(statuses.items()))}")
    print(f"{who}: failures by check {dict(sorted(failures.items()))}")
    for name, n in sorted(got["events"]["where"].items()):
        print(f"{who}:   {n} x {name}")
    assert sum(statuses.values()) > 100, got["log"][-3000:]
    assert not [s for s in statuses if s >= 500], got["log"][-6000:]
    broken = {k: v for k, v in failures.items() if k in MUST_PASS}
    assert not broken, got["log"][-6000:]
