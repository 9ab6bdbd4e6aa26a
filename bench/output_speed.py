"""Output speed: seconds of frame output for 1e5 frames of one grain (issue 15, point 7).

Runs the default scene (one 0.5 mm grain) for 1 s at dt = 1e-5 s with a frame every step
(100 001 frames), reads timing.json's output_seconds (frames gathered, buffered, written and
flushed, progress lines) and steps' seconds (compute_seconds), and checks the file holds every
frame. Two settings: the default output.flush_interval (frames kept in memory and written in
batches) and output.flush_interval=0 (every frame written and flushed at once, as the engine
did before). Also a many-grain case, 1000 grains at 1001 frames, where each frame is large.
Each point: median of REPEATS runs.

Writes bench/results/output_speed.md and output_speed.json.

    .venv/bin/python bench/output_speed.py
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import h5py

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, SEDSIM, mpi_env, render  # noqa: E402

REPEATS = 3
TARGET_SECONDS = 0.5  # issue 15: 1e5 frames of one grain within 0.5 s of output

CASES: list[tuple[str, list[str], int]] = [
    # (label, engine keys, frames expected)
    (
        "1 grain, 100 001 frames, batched (default)",
        ["time.duration=1", "output.interval=0"],
        100_001,
    ),
    (
        "1 grain, 100 001 frames, output.flush_interval=0 (every frame flushed)",
        ["time.duration=1", "output.interval=0", "output.flush_interval=0"],
        100_001,
    ),
    (
        "1000 grains, 1001 frames, batched (default)",
        [
            "particles.count=1000",
            "initial.placement=random",
            "collisions.model=none",
            "time.duration=0.01",
            "output.interval=0",
        ],
        1001,
    ),
    (
        "1000 grains, 1001 frames, output.flush_interval=0",
        [
            "particles.count=1000",
            "initial.placement=random",
            "collisions.model=none",
            "time.duration=0.01",
            "output.interval=0",
            "output.flush_interval=0",
        ],
        1001,
    ),
]


def run_once(keys: list[str], frames: int) -> dict[str, float]:
    env = mpi_env()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        cmd = [str(SEDSIM), *keys, "-o", str(out)]
        subprocess.run(cmd, env=env, check=True, capture_output=True)
        timing = json.loads((out / "timing.json").read_text())
        with h5py.File(out / "particles.h5", "r") as f:
            got = f["frames/time"].shape[0]
            if got != frames or f["frames/position"].shape[0] != frames:
                raise RuntimeError(f"{cmd}: {got} frames in the file, expected {frames}")
        rank = timing["per_rank"][0]
        return {
            "output_seconds": float(rank["output_seconds"]),
            "compute_seconds": float(rank["compute_seconds"]),
            "wall_seconds": float(timing["wall_seconds"]),
        }


def markdown(rows: list[dict], cores: int | None, machine: str, load: float) -> str:
    """output_speed.md from the measured rows (batched first, every frame flushed second)."""
    table = []
    for r in rows:
        per = 1e6 * r["output_seconds"] / r["frames"]
        table.append(
            f"| {r['case']} | {r['frames']:,} | {r['output_seconds']:.3f} | {per:.2f} | "
            f"{r['compute_seconds']:.3f} |"
        )
    batched = rows[0]["output_seconds"]
    return render(
        "output_speed",
        cores=cores,
        machine=machine,
        load=f"{load:.1f}",
        repeats=REPEATS,
        rows="\n".join(table),
        target=TARGET_SECONDS,
        batched=f"{batched:.3f}",
        verdict="holds" if batched <= TARGET_SECONDS else "does not hold",
        ratio=f"{rows[1]['output_seconds'] / batched:.0f}",
    )


def main() -> int:
    rows = []
    for label, keys, frames in CASES:
        runs = [run_once(keys, frames) for _ in range(REPEATS)]
        median = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        rows.append({"case": label, "keys": keys, "frames": frames, **median, "runs": runs})
        print(f"{label}: output {median['output_seconds']:.3f} s", flush=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "output_speed.json").write_text(json.dumps(rows, indent=2) + "\n")
    report = markdown(rows, os.cpu_count(), platform.machine(), os.getloadavg()[0])
    (RESULTS / "output_speed.md").write_text(report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
