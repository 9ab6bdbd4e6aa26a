"""Unit checks of single engine kernels, compiled by `make build` from engine/tests/."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from .conftest import MPI_ENV, ROOT, Result, load_bench


def test_fast_power_log_and_exp_match_libm():
    binary = ROOT / "engine" / "build" / "test_fastmath"
    assert binary.exists(), "run `make build` first"
    p = subprocess.run([str(binary)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "max relative error" in p.stdout


@pytest.mark.parametrize("part", ["h", "c"])
def test_fastmath_tables_are_what_their_generator_writes(part: str):
    """engine/src/fastmath_table.h and .c are generated; a hand edit or a changed generator
    shows here."""
    script = ROOT / "engine" / "tools" / "fastmath_table.py"
    p = subprocess.run(
        [sys.executable, str(script), part], capture_output=True, text=True, timeout=60
    )
    assert p.returncode == 0, p.stderr
    assert p.stdout == (ROOT / "engine" / "src" / f"fastmath_table.{part}").read_text()


def engine_kernels():
    """The engine's kernel variants as `sedsim --version` names them (bench/machine.py reads
    that text, for the tests as for the benches)."""
    load_bench("common")  # what machine.py imports
    kernels = load_bench("machine").engine_kernels()
    assert kernels is not None, "sedsim --version names no kernels"
    return kernels


def kernel_variants() -> tuple[list[str], str]:
    """The advance's variants this binary holds that this CPU runs, and the one it picks."""
    kernels = engine_kernels()
    return kernels.runs_here, kernels.chosen


# the sediment scene with collisions, mixed sizes, so that every kernel path is taken
MIXED = (
    "particles.count=400",
    "initial.placement=random",
    'particles.diameter={"distribution": "lognormal", "mean": 5e-4, "std": 1e-4, '
    '"min": 3e-4, "max": 8e-4}',
    "bed.kind=rough",
    "collisions.model=hard-sphere",
    "domain.size=[0.01,0.01,0.01]",
    "time.duration=0.004",
    "output.interval=0.002",
)


# the saltation's forces (bench/saltation.py), whose kernels are compiled too: every grain
# spins (bed friction) and carries its own constants
MAGNUS = ("forces.magnus=true", "forces.added_mass=true", "bed.friction=0.5")


@pytest.mark.parametrize("forces", ["lesson", "magnus"])
@pytest.mark.parametrize("precision", ["double", "single"])
@pytest.mark.parametrize("integrator", ["nsv", "exponential", "rk4"])
def test_every_kernel_variant_gives_the_generic_trajectories(
    sedsim, monkeypatch, precision: str, integrator: str, forces: str
) -> None:
    """Each variant the CPU runs (x86-64-v3, v4) against the generic kernels, as picked with
    SEDSIM_KERNELS: the same trajectories but for rounding (fused multiply-adds)."""
    variants, chosen = kernel_variants()
    assert chosen in variants and "generic" in variants
    extra = MAGNUS if forces == "magnus" else ()
    runs = {}
    for variant in variants:
        monkeypatch.setenv("SEDSIM_KERNELS", variant)
        r = sedsim(*MIXED, *extra, f"forces.precision={precision}", f"time.integrator={integrator}")
        assert r.returncode == 0, r.stderr
        assert r.timing()["kernels"] == variant
        runs[variant] = {**r.frames(), "spin": r.spins()} if extra else r.frames()
    base = runs["generic"]
    scale = {"double": 1e-9, "single": 1e-5}[precision]
    keys = ("position", "velocity") + (("spin",) if extra else ())
    for variant, fr in runs.items():
        for key in keys:
            err = np.abs(fr[key] - base[key]).max()
            assert err <= scale * np.abs(base[key]).max(), (variant, key, err)


# soft contacts with friction in a dense patch of mixed grains thrown about over a rough bed:
# thousands of contacts, their springs' history, spin, and the list rebuilt every few steps
SOFT_CROWD = (
    "particles.count=400",
    "initial.placement=random",
    "initial.region_max=[0.01,0.01,0.002]",
    "initial.velocity_spread=0.2",
    'particles.diameter={"distribution": "lognormal", "mean": 5e-4, "std": 1e-4, '
    '"min": 3e-4, "max": 8e-4}',
    "domain.size=[0.01,0.01,0.01]",
    "fluid.depth=0.01",
    "bed.kind=rough",
    "collisions.model=soft",
    "collisions.stiffness=100",
    "collisions.friction=0.5",
    "time.dt=4e-6",
    "time.duration=0.004",
    "output.interval=0.002",
    "output.progress=0",
)


@pytest.mark.parametrize("ranks", [1, 2])
def test_every_collision_kernel_variant_gives_the_generic_trajectories(
    tmp_path, ranks: int
) -> None:
    """The collisions' kernels (neighbour list, contacts, kicks: collision_kernels.h) of each
    variant the CPU runs, with the advance's, against the generic ones, serial and in domain
    mode on 2 ranks (halo copies in the list): the same trajectories but for rounding."""
    variants, _ = kernel_variants()
    runs, contacts = {}, {}
    for variant in variants:
        out = tmp_path / variant
        cmd = [str(ROOT / "engine" / "build" / "sedsim"), *SOFT_CROWD, "-o", str(out)]
        if ranks > 1:
            cmd = ["mpirun", "-np", str(ranks), "--oversubscribe", "--bind-to", "none", *cmd]
            cmd.append("parallel.mode=domain")
        env = {**os.environ, **MPI_ENV, "SEDSIM_KERNELS": variant}
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
        assert p.returncode == 0, p.stderr
        r = Result(p.returncode, p.stdout, p.stderr, out)
        assert r.timing()["kernels"] == variant
        contacts[variant] = r.timing()["counters"]["contacts"]
        runs[variant] = {**r.frames(), "angular_velocity": r.spins()}
    base = runs["generic"]
    assert contacts["generic"] > 5000  # the contact kernels did the work
    for variant, fr in runs.items():
        assert contacts[variant] == contacts["generic"], variant
        for key in ("position", "velocity", "angular_velocity"):
            err = np.abs(fr[key] - base[key]).max()
            assert err <= 1e-9 * np.abs(base[key]).max(), (variant, key, err)


def test_version_names_what_the_generic_kernels_are_built_for() -> None:
    """`sedsim --version` says which instruction set the generic kernels take (the bench holds
    each variant to its own bound): x86-64-v2 in the default x86-64 build, which adds v3, v4."""
    kernels = engine_kernels()
    if "x86-64-v3" in kernels.built:
        assert kernels.generic_target == "x86-64-v2"
    else:
        assert kernels.generic_target in (
            "x86-64",
            "x86-64-v2",
            "x86-64-v3",
            "x86-64-v4",
            "aarch64",
            "aarch64 (SVE)",
        )
    assert "generic" in kernels.runs_here


def test_a_kernel_variant_the_cpu_cannot_run_is_refused(sedsim, monkeypatch) -> None:
    monkeypatch.setenv("SEDSIM_KERNELS", "x86-64-v9")
    r = sedsim()
    assert r.returncode == 2
    assert "SEDSIM_KERNELS=x86-64-v9" in r.stderr and "allowed: generic" in r.stderr
    assert not r.outdir.exists()


def test_force_loop_gives_what_one_grain_at_a_time_gives() -> None:
    """The force loop as vector code (forces_of_grains) against the same law evaluated for one
    grain at a time, in both precisions (engine/tests/test_force_loop.c)."""
    binary = ROOT / "engine" / "build" / "test_force_loop"
    assert binary.exists(), "run `make build` first"
    p = subprocess.run([str(binary)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "largest relative difference" in p.stdout


def force_loop_lines() -> list[int]:
    """The lines of forces_of_grains' loops over grains in forces_real.h."""
    text = (ROOT / "engine" / "src" / "forces_real.h").read_text().splitlines()
    start = next(k for k, line in enumerate(text) if "REAL_NAME(forces_of_grains)(" in line)
    return [
        k + 1
        for k, line in enumerate(text)
        if k > start and line.strip().startswith("for (size_t j = 0; j < n; j++)")
    ]


CROSS = shutil.which("aarch64-linux-gnu-gcc")
QEMU = shutil.which("qemu-aarch64")


# each aarch64 build (engine/Makefile's AARCH64_TARGETS): the compiler's word for its vector
# code, and the CPUs it is run on under qemu-aarch64 (SVE's at vector lengths of 128, 256 and
# 512 bits, as on Neoverse V2, V1 and A64FX: the code is the same for every length)
AARCH64_BUILDS = {
    "aarch64": ("using 16 byte vectors", [[]]),
    "aarch64-sve": (
        "using variable length vectors",
        [["-cpu", f"max,sve-default-vector-length={n}"] for n in (16, 32, 64)],
    ),
}


@pytest.mark.skipif(
    CROSS is None or QEMU is None, reason="no aarch64 cross compiler or qemu-aarch64"
)
@pytest.mark.parametrize("target", sorted(AARCH64_BUILDS))
def test_aarch64_build_makes_vector_code_of_the_force_loop_and_runs(target: str) -> None:
    """`make -C engine aarch64`: every loop of forces_of_grains becomes NEON vector code, and SVE
    code in the SVE build (the compiler's own report), and the cross-built kernels pass under
    qemu-aarch64."""
    build = ROOT / "engine" / "build" / target
    p = subprocess.run(
        ["make", "-C", str(ROOT / "engine"), "aarch64"], capture_output=True, text=True, timeout=300
    )
    assert p.returncode == 0, p.stdout + p.stderr
    vector_code, cpus = AARCH64_BUILDS[target]
    report = (build / "test_force_loop.vec").read_text()
    lines = force_loop_lines()
    assert len(lines) == 3  # the flow, the drag, the other forces
    vectorised = [x for x in report.splitlines() if f"loop vectorized {vector_code}" in x]
    for line in lines:
        assert any(f"forces_real.h:{line}:" in x for x in vectorised), (line, report)
    for cpu in cpus:
        for cmd in (["test_force_loop"], ["test_fastmath", "100000"]):
            run = subprocess.run(
                [str(QEMU), *cpu, str(build / cmd[0]), *cmd[1:]],
                capture_output=True,
                text=True,
                timeout=300,
            )
            assert run.returncode == 0, (cpu, run.stdout + run.stderr)
