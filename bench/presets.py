"""How long each exercise's preset takes, against the time its exercise states.

The exercises tell students how long a run takes (`expected_seconds`); this measures it, median
of three runs, on the host that runs it (the largest point of a timing study on 2 ranks, as
tests/exercises runs it). The tests check only that each preset's work fits its stated time at a
slow cost per particle-step, never the clock.

    .venv/bin/python bench/presets.py       # writes bench/results/presets.md
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, SEDSIM, mpi_env, render  # noqa: E402
from machine import machine_line  # noqa: E402

from sedlab.exercises import load, set_key  # noqa: E402

RESULT = RESULTS / "presets.md"
ENV = mpi_env()
REPEATS = 3


def run_once(scene: dict, ranks: int) -> tuple[float, dict]:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scene.json"
        path.write_text(json.dumps(scene))
        cmd = [str(SEDSIM), str(path), "output.progress=0", "-o", f"{tmp}/out"]
        if ranks > 1:
            cmd = ["mpirun", "-np", str(ranks), "--oversubscribe", "--bind-to", "none", *cmd]
        start = time.monotonic()
        done = subprocess.run(cmd, capture_output=True, text=True, env=ENV, timeout=600)
        took = time.monotonic() - start
        if done.returncode != 0:
            raise SystemExit(f"preset failed: {done.stderr}")
        return took, json.loads(Path(f"{tmp}/out/timing.json").read_text())


def markdown(rows: list[str], machine: str) -> str:
    """presets.md from its table rows and the machine's line."""
    return render("presets", machine=machine, rows="\n".join(rows))


def main() -> int:
    rows = []
    for ex in load().exercises:
        scene, ranks = json.loads(json.dumps(ex["preset"])), ex.get("run", {}).get("ranks", 1)
        if "sweep" in ex:
            set_key(scene, "particles.count", max(ex["sweep"]["grains"]))
            ranks = 2
        runs = [run_once(scene, ranks) for _ in range(REPEATS)]
        wall = statistics.median(t for t, _ in runs)
        timing = runs[0][1]
        rows.append(
            f"| {ex['id']} | {timing['particles']} | {timing['steps']} | {ranks} | "
            f"{wall:.2f} | {ex['expected_seconds']} | "
            f"{'yes' if wall <= ex['expected_seconds'] else '**no**'} |"
        )
        print(rows[-1], flush=True)
    RESULT.write_text(markdown(rows, machine_line()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
