"""`--verify`: re-run a sample of a report's runs through the engine and compare the numbers.

A report's summary numbers must be what its scenes give: the grader runs a few of its scenes
again and compares them with grading.summary.compare (tolerance in grading/summary.py). A
student's scene is untrusted, so it runs only within limits, in a fresh temporary folder, with
a wall-time cap, and a scene naming a file (fluid.table as a path) is refused.
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from grading.bundle import Bundle
from grading.checks import runs_of
from grading.summary import REL_TOL, SummaryError, compare, describe, summarize

ENGINE = Path(__file__).resolve().parents[1] / "engine" / "build" / "sedsim"
MAX_GRAINS = 50
MAX_STEPS = 2_000_000
MAX_FRAMES = 100_000
WALL_SECONDS = 60


@dataclass
class Check:
    run: str
    ok: bool
    text: str


def sample(bundle: Bundle, k: int) -> list[dict[str, Any]]:
    """k of the report's runs, picked the same way each time for the same student."""
    runs = runs_of(bundle)
    rng = random.Random(f"{bundle.student.get('id')}/{bundle.report.get('exercise')}")
    return runs if len(runs) <= k else rng.sample(runs, k)


def _refusal(scene: dict[str, Any]) -> str | None:
    p, t, o = scene.get("particles", {}), scene.get("time", {}), scene.get("output", {})
    try:
        count = int(p.get("count", 1))
        steps = float(t.get("duration", 1)) / float(t.get("dt", 1e-5))
        interval = float(o.get("interval", 1e-3))
        frames = float(t.get("duration", 1)) / interval if interval > 0 else steps
    except (TypeError, ValueError, ZeroDivisionError):
        return "its time or grain settings are not numbers"
    if count > MAX_GRAINS:
        return f"{count} grains; a re-run takes at most {MAX_GRAINS}"
    if steps > MAX_STEPS:
        return f"{steps:.3g} steps; a re-run takes at most {MAX_STEPS:,}"
    if frames > MAX_FRAMES:
        return f"{frames:.3g} frames; a re-run stores at most {MAX_FRAMES:,}"
    if isinstance(scene.get("fluid", {}).get("table"), str):
        return "fluid.table names a file; a report's scene must carry the table itself"
    return None


def rerun(scene: dict[str, Any], engine: Path = ENGINE) -> dict[str, Any]:
    """The summary numbers the engine gives for `scene` now."""
    if why := _refusal(scene):
        raise SummaryError(f"not re-run: {why}")
    with tempfile.TemporaryDirectory(prefix="sedlab-verify-") as tmp:
        scene = {**scene, "output": {**scene.get("output", {}), "csv": False}}
        (Path(tmp) / "scene.json").write_text(json.dumps(scene))
        env = {**os.environ, "OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"}
        try:
            done = subprocess.run(
                [str(engine), "scene.json", "output.progress=0", "-o", "out"],
                cwd=tmp,
                capture_output=True,
                text=True,
                timeout=WALL_SECONDS,
                env=env,
            )
        except subprocess.TimeoutExpired as e:
            raise SummaryError(f"the re-run took over {WALL_SECONDS} s") from e
        except OSError as e:
            raise SummaryError(f"the engine cannot be started: {e}") from e
        if done.returncode != 0:
            last = (done.stderr.strip().splitlines() or ["no message"])[-1]
            raise SummaryError(f"the engine refused the scene (exit {done.returncode}): {last}")
        return summarize(Path(tmp) / "out" / "particles.h5")


def verify(bundle: Bundle, k: int = 2, engine: Path = ENGINE) -> list[Check]:
    out = []
    for run in sample(bundle, k):
        name = run.get("label") or run["id"]
        try:
            fresh = rerun(run["scene"], engine)
        except SummaryError as e:
            out.append(Check(run["id"], False, f"run {name}: {e}"))
            continue
        wrong = compare(run["summary"], fresh)
        if not wrong:
            out.append(
                Check(
                    run["id"],
                    True,
                    f"run {name}: a re-run of its scene gives the "
                    f"report's numbers (within {REL_TOL:.1%})",
                )
            )
        else:
            parts = [
                f"{m.name} is {describe(m.name, m.reported)} in the report but "
                f"{describe(m.name, m.rerun)} from its scene"
                for m in wrong
            ]
            out.append(Check(run["id"], False, f"run {name}: " + "; ".join(parts)))
    return out
