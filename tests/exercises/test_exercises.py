"""The exercise files: complete, in order, every open field within the engine's limits and the
table of sensible ranges, every preset running in its stated time, every range enforced."""

from __future__ import annotations

import json
import subprocess
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest

from sedlab import exercises
from sedlab.engine import SEDSIM, mpi_env
from sedlab.exercises import apply_changes, check_value, get_key, set_key
from server.settings import Settings

ROOT = Path(__file__).resolve().parents[2]
ENV = {**mpi_env(), "OMPI_MCA_ess_singleton_isolated": "1"}
CATALOG = exercises.load()
EXERCISES = CATALOG.exercises
PARAMS = CATALOG.ranges["parameters"]
LESSON = [
    "single-grain-run",
    "single-grain-study",
    "paraview",
    "colliding-grains",
    "parallel-timing",
    "amdahl-scaling",
    "size-distributions",
    "density-distributions",
    "fluid-properties",
    "velocity-profiles",
    "magnus-force",
    "soft-contacts",
]


@pytest.fixture(scope="module")
def schema() -> dict[str, Any]:
    done = subprocess.run([str(SEDSIM), "--schema"], capture_output=True, text=True, env=ENV)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def engine_limits(schema: dict[str, Any], key: str) -> dict[str, Any] | None:
    """minimum, maximum and enum of a scene key in the schema (numbers, vectors, distributions)."""
    section, name = key.split(".")
    prop = schema["properties"].get(section, {}).get("properties", {}).get(name)
    if prop is None:
        return None
    if "oneOf" in prop:
        prop = prop["oneOf"][0]
    if prop.get("type") == "array" and "items" in prop:
        prop = prop["items"]
    return prop


def test_every_lesson_exercise_is_there_in_order() -> None:
    assert [e["id"] for e in EXERCISES] == LESSON
    assert [e["order"] for e in EXERCISES] == list(range(1, len(LESSON) + 1))
    for ex in EXERCISES:
        assert ex["title"] and ex["text"] and ex["hand_in"] and ex["grading"]["method"], ex["id"]
        assert ex["preset"] and ex["expected_seconds"] > 0 and ex["fields"], ex["id"]


def test_report_rubric_comes_from_rubric_json_with_every_level() -> None:
    study = CATALOG.get("single-grain-study")
    assert study is not None and study["grading"]["method"] == "rubric"
    assert study["rubric"] == CATALOG.rubric["criteria"]
    assert [c["id"] for c in study["rubric"]] == ["A", "B"]
    for c in study["rubric"]:
        assert c["points"] == [1, 5]
        assert sorted(c["levels"]) == ["1", "2", "3", "4", "5"]
        assert all(len(text) > 40 for text in c["levels"].values())


def test_ranges_have_units_sources_and_lie_within_the_engine(schema: dict[str, Any]) -> None:
    settings = Settings()
    for key, row in PARAMS.items():
        assert row["source"] and "unit" in row, key
        if key.startswith("sweep."):
            if key in ("sweep.ranks",):
                assert row["max"] <= settings.max_ranks
            continue
        limits = engine_limits(schema, key)
        assert limits is not None, f"{key} is not an engine key"
        if "choices" in row:
            allowed = [True, False] if limits.get("type") == "boolean" else limits["enum"]
            assert all(c in allowed for c in row["choices"]), key
        else:
            assert limits["minimum"] <= row["min"] < row["max"] <= limits["maximum"], key
            for typical in row.get("typical", []):
                assert row["min"] <= typical["value"] <= row["max"], (key, typical)


def test_the_brief_values_are_in_the_table() -> None:
    assert (PARAMS["particles.diameter"]["min"], PARAMS["particles.diameter"]["max"]) == (
        6.25e-5,
        2e-3,
    )
    assert (PARAMS["fluid.density"]["min"], PARAMS["fluid.density"]["max"]) == (992.2, 999.97)
    assert (PARAMS["fluid.viscosity"]["min"], PARAMS["fluid.viscosity"]["max"]) == (
        6.53e-4,
        1.792e-3,
    )
    assert any(t["value"] == 2650 for t in PARAMS["particles.density"]["typical"])


@pytest.mark.parametrize("ex", EXERCISES, ids=lambda e: e["id"])
def test_open_fields_lie_within_ranges_and_the_engine(ex: dict[str, Any], schema: dict) -> None:
    for field in ex["fields"]:
        row = PARAMS[field["range"]]
        if "choices" in field:
            assert all(c in row["choices"] for c in field["choices"]), field
            continue
        assert row["min"] <= field["min"] < field["max"] <= row["max"], field
        if not field["key"].startswith("sweep."):
            limits = engine_limits(schema, field["key"])
            assert limits is not None, f"{field['key']} is not in sedsim --schema"
            assert limits["minimum"] <= field["min"] and field["max"] <= limits["maximum"]
        # the preset's own value (or the engine default) is allowed by its field
        value = get_key(ex["preset"], field["key"])
        if field["key"].startswith("sweep."):
            value = ex["sweep"][field["key"].removeprefix("sweep.")]
        if value is not None:
            assert check_value(field, value) is None, (field["key"], value)


@pytest.mark.parametrize("ex", EXERCISES, ids=lambda e: e["id"])
def test_values_outside_a_fields_range_are_refused(ex: dict[str, Any]) -> None:
    for field in ex["fields"]:
        if "choices" in field:
            bad: Any = "no-such-choice"
        else:
            bad = field["max"] * 1.5 + 1
            if field.get("kind") == "list":
                bad = [bad]
            elif field.get("components"):
                bad = [bad] * len(field["components"])
        _, _, problems = apply_changes(ex, {field["key"]: bad})
        assert [p.field for p in problems] == [field["key"]], (field, problems)
    _, _, problems = apply_changes(ex, {"forces.gravity": 3.7})
    assert problems and "not open" in problems[0].message


def engine_run(
    scene: dict[str, Any], ranks: int = 1, timeout: float = 120, out: Path | None = None
) -> tuple[int, str]:
    """Runs a scene; its output goes to `out` when given (else to a folder that is removed)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scene.json"
        path.write_text(json.dumps(scene))
        cmd = [str(SEDSIM), str(path), "-o", str(out or Path(tmp) / "out")]
        if ranks > 1:
            cmd = ["mpirun", "-np", str(ranks), "--oversubscribe", "--bind-to", "none", *cmd]
        done = subprocess.run(cmd, capture_output=True, text=True, env=ENV, timeout=timeout)
        return done.returncode, done.stderr


def extremes(ex: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """The preset with each open scene field at its smallest and largest allowed value,
    run for a few steps: the engine's check and its set-up both see them."""
    out = []
    for field in ex["fields"]:
        if field["key"].startswith("sweep."):
            continue
        values = field.get("choices") or [field["min"], field["max"]]
        for v in values:
            if field.get("components"):
                v = [v] * len(field["components"])
            scene, _, problems = apply_changes(ex, {field["key"]: v})
            assert not problems, problems
            dt = get_key(scene, "time.dt") or 1e-5
            set_key(scene, "time.duration", 5 * dt)
            set_key(scene, "output.csv", False)
            if field["key"] == "initial.position":  # a lid at 0.1 m: keep the grain below it
                set_key(scene, "domain.size", [1, 0.1, 0.11])
            out.append((f"{ex['id']}: {field['key']}={v}", scene))
    return out


def test_every_open_field_extreme_is_accepted_by_the_engine() -> None:
    cases = [c for ex in EXERCISES for c in extremes(ex)]
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(lambda c: (c[0], *engine_run(c[1])), cases))
    refused = [(name, err.strip()) for name, code, err in results if code != 0]
    assert not refused, refused


# The slowest cost per particle-step a stated time may assume: about fifty times what the bench
# measures for the many-grain scenes, and above a single grain's per-step cost. Wall-clock times
# of the presets are measured by bench/presets.py, never asserted here.
STATED_SECONDS_PER_PARTICLE_STEP = 5e-7
SWEEP_SHARE = 20  # a timing study's point runs this fraction of its steps


@pytest.mark.parametrize("ex", EXERCISES, ids=lambda e: e["id"])
def test_preset_runs_and_its_work_fits_its_stated_time(ex: dict[str, Any], tmp_path: Path) -> None:
    ranks = ex.get("run", {}).get("ranks", 1)
    scene = ex["preset"]
    share = 1
    if "sweep" in ex:  # a timing study: its largest point on the most ranks of the machine, for
        # a part of its steps (sized to outweigh mpirun's start-up: test_timing_grid.py)
        scene = json.loads(json.dumps(scene))
        set_key(scene, "particles.count", max(ex["sweep"]["grains"]))
        share = SWEEP_SHARE
        set_key(scene, "time.duration", get_key(scene, "time.duration") / share)
        ranks = 2
    code, err = engine_run(
        scene, ranks, timeout=max(120, ex["expected_seconds"] * 10), out=tmp_path
    )
    assert code == 0, err
    timing = json.loads((tmp_path / "timing.json").read_text())
    work = timing["particles"] * timing["steps"] * share / ranks
    assert work * STATED_SECONDS_PER_PARTICLE_STEP < ex["expected_seconds"], (
        f"{ex['id']}: {work:.3g} particle-steps per rank do not fit {ex['expected_seconds']} s"
    )


def test_the_table_profile_and_the_magnus_force_are_open(schema: dict[str, Any]) -> None:
    """Once pending, now in the engine: exercise 10 offers the CFD table, 11 the Magnus fields."""
    assert not [ex["id"] for ex in EXERCISES if "pending" in ex]
    profiles = CATALOG.get("velocity-profiles")
    assert profiles is not None
    profile = next(f for f in profiles["fields"] if f["key"] == "fluid.profile")
    assert "table" in profile["choices"]
    done = subprocess.run(
        [
            str(ROOT / "bin" / "sedlab"),
            "profile",
            str(ROOT / "exercises/profiles/loglaw-sample.csv"),
        ],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert profiles["preset"]["fluid"]["table"] == json.loads(done.stdout)["fluid"]["table"]
    scene, _, problems = apply_changes(profiles, {"fluid.profile": "table"})
    assert not problems
    set_key(scene, "time.duration", 0.01)
    assert engine_run(scene)[0] == 0

    magnus = CATALOG.get("magnus-force")
    assert magnus is not None
    keys = [f["key"] for f in magnus["fields"]]
    assert {"forces.magnus", "initial.spin", "forces.magnus_coefficient"} <= set(keys)
    for key in keys:
        assert engine_limits(schema, key) is not None, key
    scene, _, problems = apply_changes(magnus, {"initial.spin": [0, -2000, 0]})
    assert not problems and scene["forces"]["magnus"] is True
    set_key(scene, "time.duration", 0.01)
    assert engine_run(scene)[0] == 0
