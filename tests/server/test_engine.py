"""The service's view of the engine: its schema, its check, and run sizes that match its runs."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from server.engine import Engine, EngineUnavailable, ScenePlan, parse_error_lines
from tests.server.conftest import SEDSIM


@pytest.fixture(scope="module")
def engine() -> Engine:
    return Engine(SEDSIM)


def test_schema_is_the_engines(engine: Engine) -> None:
    printed = subprocess.run([str(SEDSIM), "--schema"], capture_output=True, text=True, check=True)
    assert engine.schema == json.loads(printed.stdout)
    assert "replicated" in engine.enum("parallel", "mode")


def test_check_resolves_defaults(engine: Engine) -> None:
    resolved, errors = engine.check({"time": {"duration": 0.5}})
    assert errors == [] and resolved is not None
    assert resolved["time"]["duration"] == 0.5
    defaults = engine.schema["properties"]["time"]["properties"]["dt"]["default"]
    assert resolved["time"]["dt"] == defaults


def test_check_tells_faults_in_the_engines_words(engine: Engine, tmp_path: Path) -> None:
    scene = {"particles": {"density": "heavy", "bogus": 1}, "time": {"dt": 0}}
    resolved, errors = engine.check(scene)
    assert resolved is None
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(scene))
    direct = subprocess.run([str(SEDSIM), "--check", str(path)], capture_output=True, text=True)
    assert direct.returncode == 2
    assert errors[: len(parse_error_lines(direct.stderr))] == parse_error_lines(direct.stderr)
    assert {"particles.density", "particles.bogus", "time.dt"} <= {e.field for e in errors}


def test_structure_errors_fill_in_what_the_engine_does_not_name(engine: Engine) -> None:
    errors = engine.structure_errors({"time": {"dt": "x"}, "nope": 1})
    assert {e.field for e in errors} >= {"time.dt", "-"}


@pytest.mark.parametrize(
    "keys",
    [
        [],
        ["time.duration=0.05", "output.interval=0.0037"],
        ["time.duration=0.01", "output.interval=0"],
        ["time.duration=0.012345", "time.dt=3e-5"],
    ],
)
def test_plan_matches_what_the_engine_runs(engine: Engine, tmp_path: Path, keys: list[str]) -> None:
    run = subprocess.run(
        [str(SEDSIM), *keys, "output.progress=0", "-o", str(tmp_path / "out")],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    timing = json.loads((tmp_path / "out" / "timing.json").read_text())
    scene = {}
    for key in keys:
        path, value = key.split("=")
        section, name = path.split(".")
        scene.setdefault(section, {})[name] = json.loads(value)
    resolved, _ = engine.check(scene)
    plan = ScenePlan.of(resolved)
    assert plan.steps == timing["steps"]
    assert plan.frames == timing["frames"]


def test_missing_engine_is_unavailable(tmp_path: Path) -> None:
    with pytest.raises(EngineUnavailable):
        Engine(tmp_path / "no-sedsim")
