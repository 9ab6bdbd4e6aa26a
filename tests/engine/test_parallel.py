"""The parallel modes under Open MPI's mpirun: the same scene and seed give the same grains in
serial, replicated and domain mode at 1, 2 and 3 ranks, and no grain is lost or duplicated."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import h5py
import numpy as np
import pytest

from sedlab.results import read_frames, read_timing

from .conftest import MPI_ENV, SEDSIM

# A dense, flowing scene: grains cross slab boundaries and collide often.
SCENE = (
    "particles.count=300",
    "initial.placement=random",
    "initial.seed=3",
    "domain.size=[0.02,0.01,0.01]",
    "fluid.depth=0.01",
    "bed.kind=rough",
    "collisions.model=hard-sphere",
    "initial.velocity_spread=0.05",
    "time.dt=2e-5",
    "time.duration=0.02",
    "output.interval=0.01",
    "output.progress=0",
)


def mpirun(outdir: Path, ranks: int, *args: str) -> subprocess.CompletedProcess:
    cmd = ["mpirun", "--oversubscribe", "-np", str(ranks), str(SEDSIM), *args, "-o", str(outdir)]
    return subprocess.run(
        cmd, capture_output=True, text=True, timeout=300, env={**os.environ, **MPI_ENV}
    )


def final_state(outdir: Path) -> np.ndarray:
    with h5py.File(outdir / "particles.h5", "r") as f:
        assert f["particles/id"][:].tolist() == list(range(f["particles/id"].shape[0]))
        return np.concatenate([f["frames/position"][-1], f["frames/velocity"][-1]], axis=1)


@pytest.fixture(scope="module")
def serial_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("serial") / "run"
    p = subprocess.run(
        [str(SEDSIM), *SCENE, "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, **MPI_ENV},
    )
    assert p.returncode == 0, p.stderr
    return out


@pytest.fixture(scope="module")
def serial(serial_run) -> np.ndarray:
    return final_state(serial_run)


@pytest.mark.parametrize("mode", ["replicated", "domain"])
@pytest.mark.parametrize("ranks", [1, 2, 3])
def test_same_result_in_every_mode_and_rank_count(tmp_path, serial, mode, ranks):
    p = mpirun(tmp_path / "run", ranks, *SCENE, f"parallel.mode={mode}")
    assert p.returncode == 0, p.stderr
    state = final_state(tmp_path / "run")
    scale = np.abs(serial).max(axis=0)
    assert np.all(np.abs(state - serial) <= 1e-12 * scale), np.abs(state - serial).max(axis=0)
    timing = read_timing(tmp_path / "run")
    assert timing["ranks"] == ranks and len(timing["per_rank"]) == ranks
    particle_steps = timing["particles"] * timing["steps"]
    assert timing["particles"] == 300
    assert timing["particle_steps_per_second"] == pytest.approx(
        particle_steps / timing["wall_seconds"], rel=1e-9
    )
    for rank in timing["per_rank"]:
        assert rank["compute_seconds"] > 0
        assert rank["communication_seconds"] == pytest.approx(
            rank["waiting_seconds"] + rank["transfer_seconds"]
        )


@pytest.mark.parametrize(("mode", "ranks"), [("replicated", 2), ("domain", 3)])
def test_single_precision_is_the_same_in_every_mode(tmp_path, mode, ranks):
    """forces.precision=single rounds the same way wherever a grain is stored or advanced."""
    single = (*SCENE, "forces.precision=single")
    p = mpirun(tmp_path / "serial", 1, *single)
    q = mpirun(tmp_path / "run", ranks, *single, f"parallel.mode={mode}")
    assert p.returncode == 0 and q.returncode == 0, p.stderr + q.stderr
    serial, state = final_state(tmp_path / "serial"), final_state(tmp_path / "run")
    scale = np.abs(serial).max(axis=0)
    assert np.all(np.abs(state - serial) <= 1e-12 * scale), np.abs(state - serial).max(axis=0)


@pytest.fixture(scope="module")
def one_sided(tmp_path_factory) -> Path:
    """Domain mode on 2 ranks with every grain in rank 0's slab (still water: they only settle),
    so that rank 1 holds none of its own."""
    out = tmp_path_factory.mktemp("one_sided") / "run"
    p = mpirun(
        out,
        2,
        "particles.count=3000",
        "initial.placement=random",
        "initial.region_max=[0.008,0.01,0.01]",
        "domain.size=[0.02,0.01,0.01]",
        "fluid.profile=still",
        "collisions.model=hard-sphere",
        "parallel.mode=domain",
        "time.duration=0.01",
        "output.interval=0",
        "output.progress=0",
    )
    assert p.returncode == 0, p.stderr
    return out


def test_a_rank_whose_slab_is_empty_runs(one_sided):
    with h5py.File(one_sided / "particles.h5", "r") as f:
        assert f["particles/id"][:].tolist() == list(range(3000))
        assert np.all(f["frames/position"][-1][:, 0] < 0.01)


def test_waiting_is_the_time_a_rank_spends_on_the_slowest(one_sided):
    # rank 1 has no grain to advance and waits at each step's checks for rank 0: its time
    # shows as waiting, not as transfer
    timing = read_timing(one_sided)
    busy, idle = timing["per_rank"]
    assert idle["waiting_seconds"] > 0.5 * busy["compute_seconds"], timing["per_rank"]
    assert idle["waiting_seconds"] > 3 * idle["transfer_seconds"], timing["per_rank"]


@pytest.mark.parametrize("ranks", [2, 3])
def test_grains_move_across_slabs(serial_run, ranks):
    # most grains end the run in another rank's slab than they began in, and grains touch one
    # another, so the domain runs above really migrated grains between ranks, with contacts
    # across slab boundaries, and still kept every id once
    x = read_frames(serial_run / "particles.h5").position[:, :, 0]  # unwrapped: back in the box
    slab = np.floor(np.mod(x, 0.02) / (0.02 / ranks))
    assert np.count_nonzero(slab[0] != slab[-1]) > x.shape[1] / 2
    timing = read_timing(serial_run)
    assert timing["counters"]["contacts"] >= 10, timing["counters"]


def test_the_lessons_command_line(tmp_path):
    p = mpirun(tmp_path / "run", 4, "16", "output.progress=0")
    assert p.returncode == 0, p.stderr
    with h5py.File(tmp_path / "run" / "particles.h5", "r") as f:
        assert f["frames/position"].shape[1] == 16


def test_too_many_ranks_for_the_box_is_refused(tmp_path):
    p = mpirun(tmp_path / "run", 3, *SCENE, "domain.size=[0.002,0.01,0.01]", "particles.count=5")
    assert p.returncode == 2 and "parallel.mode" in p.stderr
    assert not (tmp_path / "run").exists()


def shared_memory_eager_limit(tmp_path: Path, *mpirun_args: str) -> str:
    """The shared-memory eager limit the ranks ran with, as Open MPI reports its parameters."""
    cmd = ["mpirun", "--oversubscribe", "-np", "2", *mpirun_args, str(SEDSIM), "16"]
    # a short run: the parameters are printed at MPI_Init, and each step waits on the other rank
    cmd += ["time.duration=0.001", "output.progress=0", "-o", str(tmp_path / "run")]
    env = {**os.environ, **MPI_ENV, "OMPI_MCA_mpi_show_mca_params": "all"}
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
    assert p.returncode == 0, p.stderr
    found = [
        line for line in (p.stdout + p.stderr).splitlines() if "btl_vader_eager_limit=" in line
    ]
    assert found, p.stderr[-2000:]
    return found[0].split("btl_vader_eager_limit=")[1].split()[0]


def test_the_halo_messages_go_eagerly_unless_the_user_says_otherwise(tmp_path):
    # a halo refresh is a few tens of KiB per neighbour: the engine raises Open MPI's 4 KiB
    # default before MPI_Init, and a value given to mpirun still wins
    assert shared_memory_eager_limit(tmp_path / "default") == "32768"
    given = ("--mca", "btl_vader_eager_limit", "8192")
    assert shared_memory_eager_limit(tmp_path / "given", *given) == "8192"


def test_a_direct_run_never_starts_mpi(tmp_path):
    # without mpirun (or another launcher) the engine is one rank and skips MPI_Init, whose
    # singleton start-up costs about 0.4 s; Open MPI prints its parameters when MPI starts
    cmd = [str(SEDSIM), "16", "output.progress=0", "-o", str(tmp_path / "run")]
    env = {**os.environ, **MPI_ENV, "OMPI_MCA_mpi_show_mca_params": "all"}
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
    assert p.returncode == 0, p.stderr
    assert "eager_limit=" not in p.stdout + p.stderr
    with h5py.File(tmp_path / "run" / "particles.h5", "r") as f:
        assert f["frames/position"].shape[1] == 16
