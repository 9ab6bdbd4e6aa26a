"""Domain mode's halo refresh between regroups carries only the halo copies the neighbour list
names: the others cannot touch an own grain before the next regroup."""

from __future__ import annotations

import json

import h5py
import numpy as np

from .test_contacts_soft import soft_pile
from .test_parallel import mpirun


def test_the_refresh_carries_only_the_listed_copies(tmp_path):
    """On two ranks the cells search (which trims the refresh to the listed copies) gives the
    frames of the all-pairs search (which refreshes every copy) to the bit, contacts across the
    slab faces and frictional springs included, and sends well under the bytes."""
    scene = soft_pile("parallel.mode=domain", "time.duration=0.004", "output.interval=0.002")
    runs = {}
    for search in ("cells", "all-pairs"):
        out = tmp_path / search
        p = mpirun(out, 2, *scene, f"collisions.search={search}")
        assert p.returncode == 0, p.stderr
        with h5py.File(out / "particles.h5", "r") as f:
            frames = {k: f[f"frames/{k}"][:] for k in ("position", "velocity", "angular_velocity")}
        runs[search] = (frames, json.loads((out / "timing.json").read_text()))
    (cells, t_cells), (every, t_every) = runs["cells"], runs["all-pairs"]
    assert t_cells["counters"]["neighbour_list_builds"] >= 2  # trimmed after each regroup
    assert t_cells["counters"]["contacts"] == t_every["counters"]["contacts"] > 0
    assert np.abs(cells["angular_velocity"][-1]).max() > 1  # rad/s: the springs turned them
    for k in cells:
        assert np.array_equal(cells[k], every[k]), k
    for trimmed, whole in zip(t_cells["per_rank"], t_every["per_rank"], strict=True):
        assert trimmed["message_bytes"] < 0.8 * whole["message_bytes"], (trimmed, whole)
