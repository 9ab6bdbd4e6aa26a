"""Scaling benchmark: nanoseconds per particle-step of sedsim against LAMMPS (issue 3, "Speed").

Runs the full sediment scene (log-law flow, Schiller-Naumann drag, shear lift, hard-sphere
collisions, rough bed, about 5 % solids) with the engine at N = 1e3 ... 1e6 grains, on 1 and 2 MPI
ranks, in both parallel modes (replicated and domain); at 1e5 and 1e6 on one rank with each other
kernel variant the CPU runs (the generic x86-64-v2 kernels; x86-64-v3 on an AVX-512 host), each
held to its own bound; a free-streaming floor without collisions;
the replicated all-pairs search at small N; and LAMMPS (pair gran/hooke, fix gravity, fix wall/gran,
drag and lift toward the flow through fix addforce, deck bench/lammps/in.sediment) on the same N,
box and number of steps.

Beside it, the active-collision rows: a bed in motion at 7.5 % solids with soft contacts and
friction, against LAMMPS gran/hooke/history (deck bench/lammps/in.active).

Writes bench/results/scaling.csv, scaling_active.csv, scaling.md, scaling.png, scaling.svg and
lammps_runs.log.

    .venv/bin/python bench/scaling.py           # the full set, about 15 minutes on 2 cores
    .venv/bin/python bench/scaling.py --quick   # N = 1e3 and 1e4 only, fewer steps
    .venv/bin/python bench/scaling.py --active-only --active-sizes 1e4   # those rows alone
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import MPI_ROOT_ENV, RESULTS, ROOT, SEDSIM, line_block, render  # noqa: E402
from machine import EngineKernels, engine_kernels, machine_line  # noqa: E402

from sedlab.results import read_frames  # noqa: E402

KERNELS = ROOT / "engine" / "build" / "bench_kernels"
DECK = ROOT / "bench" / "lammps" / "in.sediment"
# domain mode with forces.precision=single (the flow and the forces in single precision)
SINGLE_MODE = "domain-single"
# the domain scene at one N and one rank, run five times as many steps (see the caveats in
# templates/scaling.md)
LONG_MODE = "domain-long"
# domain mode on one rank with the engine's other kernel variants that this CPU runs
# (SEDSIM_KERNELS=...): the generic kernels, built for the build's target (x86-64-v2 by
# default, what a CPU without AVX2 runs), and x86-64-v3 (AVX2) on a host with AVX-512; the mode
# is this prefix and the variant's name
VARIANT_MODE = "domain@"

# The scene (SI units).
D = 5e-4  # grain diameter, m
RHO_S = 2650.0  # grain density, kg/m^3
RHO_F = 998.2  # water, kg/m^3
MU = 1.002e-3  # water, Pa s
G = 9.81  # m/s^2
USTAR = 0.03  # shear velocity of the log law, m/s
KS = 1.25e-3  # roughness height k_s, m (z0 = k_s/30)
DEPTH = 0.1  # flow depth, m
CL = 0.2  # lift coefficient
RESTITUTION = 0.65  # grain-grain and grain-bed
SOLIDS = 0.05  # solids volume fraction
LZ = 20 * D  # box height, m
DT = 1e-5  # time step, s
SEED = 1

# LAMMPS contact: Hooke spring, collision time resolved by about 13 steps of DT.
MASS = RHO_S * math.pi / 6 * D**3
KN = 50.0  # N/m
_OMEGA0 = math.sqrt(KN / (MASS / 2))
_LN_E = -math.log(RESTITUTION)
GAMMA_N = 2 * _OMEGA0 * _LN_E / math.sqrt(math.pi**2 + _LN_E**2)  # 1/s, gives e = RESTITUTION

# Linear drag for the cheap LAMMPS deck: Schiller-Naumann at the slip Re of the settling grain.
RE_LINEAR = 35.0
GAMMA_LINEAR = 3 * math.pi * MU * D * (1 + 0.15 * RE_LINEAR**0.687)  # kg/s
# Mean log-law speed over the box height, the uniform flow of the cheapest deck.
_Z0 = KS / 30
U_MEAN = USTAR / 0.41 * (math.log(LZ / _Z0) - 1 + _Z0 / LZ)  # m/s
# LAMMPS decks (bench/lammps/drag_*.in): mode name and what the drag is.
LAMMPS_DRAGS = {
    "viscous": "lammps",
    "linear": "lammps-linear",
    "sn": "lammps-sn",
}

MPI_ENV = MPI_ROOT_ENV


def variant_of(mode: str) -> str | None:
    """The kernel variant a VARIANT_MODE row runs, or None for the other modes."""
    return mode.removeprefix(VARIANT_MODE) if mode.startswith(VARIANT_MODE) else None


def ns_target(target: str) -> float:
    """Issue 18's bound on the full scene on one core (ns per particle-step) for kernels built
    for `target`: 16 for x86-64-v2 (two doubles a vector, no fused multiply-add) and older, 8
    for AVX2 and AVX-512 and any other."""
    return 16.0 if target in ("x86-64-v2", "x86-64") else 8.0


@dataclass
class Result:
    code: str  # sedsim | lammps
    mode: str  # replicated | domain | domain-single | free-stream | lammps
    search: str  # cells | all-pairs | none | neighbor-bin
    ranks: int
    n: int
    steps: int
    wall_seconds: float | None = None
    compute_seconds: float | None = None
    communication_seconds: float | None = None
    setup_seconds: float | None = None  # sedsim: before step 1, left out of wall_seconds
    rebuilds: int | None = None  # sedsim: neighbour-list rebuilds in the timed steps
    repeats: int = 0
    status: str = "ok"
    walls: list[float] = field(default_factory=list)

    @property
    def ns(self) -> float | None:
        if self.wall_seconds is None:
            return None
        return self.wall_seconds / (self.n * self.steps) * 1e9

    @property
    def label(self) -> str:
        if self.code == "lammps":
            kind = {"lammps": "uniform-flow drag", "lammps-linear": "log-law linear drag + lift"}
            what = kind.get(self.mode, "Schiller-Naumann + lift")
            return f"LAMMPS {what} {self.ranks} rank{'s' if self.ranks > 1 else ''}"
        if self.mode == "free-stream":
            return f"sedsim free-stream (no collisions) {self.ranks}r"
        if self.search == "all-pairs":
            return f"sedsim replicated all-pairs {self.ranks}r"
        ranks = f"{self.ranks} rank{'s' if self.ranks > 1 else ''}"
        if self.mode == LONG_MODE:
            return f"sedsim domain {ranks}, {self.steps} steps"
        if variant_of(self.mode) is not None:
            return f"sedsim domain {ranks}, {variant_of(self.mode)} kernels"
        mode = "domain, single-precision forces" if self.mode == SINGLE_MODE else self.mode
        return f"sedsim {mode} {ranks}"


def box(n: int) -> tuple[float, float, float]:
    """Box [Lx, Ly, Lz] with Lx = Ly, Lz = 20 d and SOLIDS volume fraction for n grains."""
    volume = n * math.pi / 6 * D**3 / SOLIDS
    side = math.sqrt(volume / LZ)
    return side, side, LZ


def steps_for(n: int, quick: bool) -> int:
    """The same number of steps at every N, so that every point covers the same simulated time
    (the same state of the flow: how far the grains have settled, how often the neighbour list
    is rebuilt) and only N differs."""
    return 50 if quick else 200


def repeats_for(n: int, quick: bool) -> int:
    """Runs per point; the fastest is kept (other work on the machine only ever slows a run).
    The runs of one N are made in rounds over all its configurations, so that a slow spell of
    the machine falls on every configuration alike rather than on one."""
    return 1 if quick else 7 if n <= 100_000 else 5


def fastest(runs: list[Result]) -> Result:
    """One point from several runs of it: the fastest run, with every run's wall time."""
    failed = [r for r in runs if r.status != "ok" or r.wall_seconds is None]
    if failed:
        return failed[0]
    done = runs
    best = min(done, key=lambda r: r.wall_seconds)
    best.walls = [w for r in done for w in r.walls]
    best.repeats = len(best.walls)
    return best


# ----------------------------------------------------------------------------------------------
# LAMMPS


def lattice_positions(
    n: int, size: tuple[float, float, float], seed: int, solids: float = SOLIDS
) -> np.ndarray:
    """n non-overlapping grain centres: random sites of a box-filling lattice, jittered."""
    lx, ly, lz = size
    a0 = D * (math.pi / 6 / solids) ** (1 / 3)
    nz = max(1, int(lz // a0))
    nxy = math.ceil(math.sqrt(n / nz))
    ax, ay, az = lx / nxy, ly / nxy, lz / nz
    if min(ax, ay, az) <= D:
        raise ValueError("lattice too tight for the grains")
    rng = np.random.default_rng(seed)
    sites = rng.choice(nxy * nxy * nz, size=n, replace=False)
    ix, rest = np.divmod(sites, nxy * nz)
    iy, iz = np.divmod(rest, nz)
    jitter = 0.45 * (min(ax, ay, az) - D)
    centre = np.stack([(ix + 0.5) * ax, (iy + 0.5) * ay, (iz + 0.5) * az], axis=1)
    return centre + rng.uniform(-jitter, jitter, size=(n, 3))


def write_lammps_data(
    path: Path, pos: np.ndarray, size: tuple[float, float, float], vel: np.ndarray | None = None
) -> None:
    """A LAMMPS data file of n grains at pos (and their velocities, when given, spins 0)."""
    n = len(pos)
    lx, ly, lz = size
    head = (
        "sedlab scaling benchmark grains\n\n"
        f"{n} atoms\n1 atom types\n\n"
        f"0 {lx:.10g} xlo xhi\n0 {ly:.10g} ylo yhi\n0 {lz:.10g} zlo zhi\n\n"
        "Atoms # sphere\n\n"
    )
    table = np.column_stack(
        [np.arange(1, n + 1), np.ones(n), np.full(n, D), np.full(n, RHO_S), pos[:, 0], pos[:, 1]]
    )
    with path.open("w") as f:
        f.write(head)
        np.savetxt(
            f,
            np.column_stack([table, pos[:, 2]]),
            fmt=["%d", "%d", "%.6g", "%.6g", "%.10g", "%.10g", "%.10g"],
        )
        if vel is not None:
            f.write("\nVelocities\n\n")
            spins = np.zeros((n, 3))
            np.savetxt(
                f, np.column_stack([np.arange(1, n + 1), vel, spins]), fmt=["%d"] + ["%.10g"] * 6
            )


def mpirun(ranks: int) -> list[str]:
    cmd = ["mpirun", "-np", str(ranks)]
    if ranks > os.cpu_count() or ranks > 2:
        cmd.insert(1, "--oversubscribe")
    return cmd


def lammps_binary() -> str | None:
    for name in ("lmp", "lmp_mpi", "lmp_serial"):
        if shutil.which(name):
            return name
    return None


LOOP_RE = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")
SECTION_RE = re.compile(r"^(Pair|Neigh|Comm|Output|Modify|Other)\s*\|\s*([0-9.eE+-]+)\s*\|")
SECTION_AVG_RE = re.compile(
    r"^(Pair|Neigh|Comm|Output|Modify|Other)\s*\|\s*[0-9.eE+-]+\s*\|\s*([0-9.eE+-]+)\s*\|"
)


def parse_lammps(text: str) -> tuple[float, int, int, int, dict[str, float]]:
    """The last run of a deck: its Loop time, procs, steps, atoms and timing sections."""
    loops = list(LOOP_RE.finditer(text))
    if not loops:
        raise RuntimeError("no 'Loop time' line in the LAMMPS output")
    m = loops[-1]
    sections: dict[str, float] = {}
    for line in text[m.end() :].splitlines():
        s = SECTION_AVG_RE.match(line.strip()) or SECTION_RE.match(line.strip())
        if s:
            sections[s.group(1)] = float(s.group(2))
    return float(m.group(1)), int(m.group(2)), int(m.group(3)), int(m.group(4)), sections


def lammps_command(lmp: str, deck: Path, ranks: int, variables: dict[str, object]) -> list[str]:
    cmd = mpirun(ranks) + [lmp, "-nocite", "-log", "none", "-in", str(deck)]
    for k, v in variables.items():
        cmd += ["-var", k, str(v)]
    return cmd


def lammps_once(
    cmd: list[str], title: str, expect: tuple[int, int, int], log: list[str]
) -> tuple[str, float, dict[str, float], str]:
    """One LAMMPS run, logged: its status ("ok" when it ran the expected (procs, steps, atoms)),
    the Loop time of its last run, that run's timing sections and the output."""
    proc = subprocess.run(
        cmd, capture_output=True, text=True, env={**os.environ, **MPI_ENV}, timeout=1800
    )
    log.append(f"### {title}\n$ {' '.join(cmd)}\n{proc.stdout}")
    if proc.returncode != 0:
        return f"failed: LAMMPS exit {proc.returncode}: {proc.stderr.strip()[-300:]}", 0, {}, ""
    loop, procs, nsteps, atoms, sections = parse_lammps(proc.stdout)
    if (procs, nsteps, atoms) != expect:
        return f"failed: LAMMPS ran {procs} procs, {nsteps} steps, {atoms} atoms", 0, {}, ""
    return "ok", loop, sections, proc.stdout


def run_lammps(
    lmp: str, data: Path, n: int, steps: int, ranks: int, log: list[str], repeats: int, drag: str
) -> Result:
    """drag: viscous (the main comparison), linear or sn (see bench/lammps/drag_*.in)."""
    res = Result("lammps", LAMMPS_DRAGS[drag], "neighbor-bin", ranks, n, steps)
    variables = {
        "datafile": str(data),
        "dragfile": str(DECK.parent / f"drag_{drag}.in"),
        "gamma": f"{GAMMA_LINEAR:.6g}",
        "uflow": f"{U_MEAN:.6g}",
        "steps": steps,
        "dt": DT,
        "d": D,
        "kn": KN,
        "gn": f"{GAMMA_N:.6g}",
        "geff": f"{G * (1 - RHO_F / RHO_S):.6g}",
        "ustar": USTAR,
        "ks": KS,
        "depth": DEPTH,
        "rhof": RHO_F,
        "mu": MU,
        "cl": CL,
        "skin": 0.2 * D,
    }
    cmd = lammps_command(lmp, DECK, ranks, variables)
    sections_all: list[dict[str, float]] = []
    for _ in range(repeats):
        title = f"{res.mode} N={n} ranks={ranks} steps={steps}"
        res.status, loop, sections, _ = lammps_once(cmd, title, (ranks, steps, n), log)
        if res.status != "ok":
            return res
        res.walls.append(loop)
        sections_all.append(sections)
    pick = res.walls.index(min(res.walls))
    res.wall_seconds = res.walls[pick]
    sec = sections_all[pick]
    res.communication_seconds = sec.get("Comm")
    res.compute_seconds = sum(sec.get(k, 0.0) for k in ("Pair", "Neigh", "Modify", "Other"))
    res.repeats = repeats
    return res


# ----------------------------------------------------------------------------------------------
# sedsim


def sedsim_schema() -> dict[str, dict]:
    """Flattened parameter table of the engine: {"a.b": {"enum": [...], ...}}."""
    out = subprocess.run([str(SEDSIM), "--schema"], capture_output=True, text=True, check=True)
    flat: dict[str, dict] = {}

    def walk(node: dict, prefix: str) -> None:
        for key, sub in node.get("properties", {}).items():
            path = f"{prefix}{key}"
            if sub.get("type") == "object" and "properties" in sub:
                walk(sub, path + ".")
            else:
                flat[path] = sub

    walk(json.loads(out.stdout), "")
    return flat


def sedsim_overrides(
    n: int, steps: int, mode: str, collisions: str, search: str, precision: str = "double"
) -> dict[str, str]:
    lx, ly, lz = box(n)
    duration = steps * DT
    over = {
        "particles.count": str(n),
        "particles.diameter": str(D),
        "particles.density": str(RHO_S),
        "initial.placement": "random",
        "initial.seed": str(SEED),
        "initial.velocity": "[0,0,0]",
        "collisions.model": collisions,
        "bed.kind": "lattice",
        "bed.friction": "0",
        "bed.restitution": str(RESTITUTION),
        "parallel.mode": mode,
        "domain.size": f"[{lx:.10g},{ly:.10g},{lz:.10g}]",
        "domain.top": "open",
        "fluid.profile": "log",
        "fluid.shear_velocity": str(USTAR),
        "fluid.roughness": str(KS),
        "fluid.depth": str(DEPTH),
        "forces.drag": "schiller-naumann",
        "forces.lift": "true",
        "forces.lift_coefficient": str(CL),
        "time.dt": str(DT),
        "time.duration": f"{duration:.10g}",
        "time.integrator": "nsv",
        "forces.precision": precision,
        "output.interval": f"{duration:.10g}",
        "output.progress": "0",
    }
    if collisions != "none":
        over["collisions.restitution"] = str(RESTITUTION)
        over["collisions.search"] = search
    return over


def missing_keys(schema: dict[str, dict], over: dict[str, str]) -> list[str]:
    missing = []
    for key, value in over.items():
        if key not in schema:
            missing.append(key)
        elif "enum" in schema[key] and value not in [str(e) for e in schema[key]["enum"]]:
            missing.append(f"{key}={value}")
    return missing


def run_sedsim(
    schema: dict[str, dict],
    n: int,
    steps: int,
    ranks: int,
    mode: str,
    collisions: str,
    search: str,
    tmp: Path,
    repeats: int,
) -> Result:
    label_mode = "free-stream" if collisions == "none" else mode
    res = Result("sedsim", label_mode, search if collisions != "none" else "none", ranks, n, steps)
    precision = "single" if mode == SINGLE_MODE else "double"
    variant = variant_of(mode)
    engine_mode = "domain" if mode in (SINGLE_MODE, LONG_MODE) or variant else mode
    env = {**os.environ, **MPI_ENV}
    if variant:
        env["SEDSIM_KERNELS"] = variant
    over = sedsim_overrides(n, steps, engine_mode, collisions, search, precision)
    missing = missing_keys(schema, over)
    if missing:
        res.status = "not available: engine lacks " + ", ".join(missing)
        return res
    args = [f"{k}={v}" for k, v in over.items()]
    check = subprocess.run([str(SEDSIM), "--check", *args], capture_output=True, text=True)
    if check.returncode != 0:
        res.status = "not available: " + " ".join(check.stderr.split())[:300]
        return res
    computes, comms, setups, rebuilds = [], [], [], []
    for rep in range(repeats):
        outdir = tmp / f"sedsim-{label_mode}-{search}-{ranks}-{n}-{rep}"
        cmd = mpirun(ranks) + [str(SEDSIM), *args, "-o", str(outdir)]
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
        if proc.returncode != 0:
            res.status = f"failed: exit {proc.returncode}: " + " ".join(proc.stderr.split())[-300:]
            return res
        timing = json.loads((outdir / "timing.json").read_text())
        if int(timing["particles"]) != n or int(timing["steps"]) != steps:
            res.status = f"failed: timing.json has {timing['particles']} grains, {timing['steps']}"
            return res
        if int(timing["ranks"]) != ranks:
            res.status = f"failed: timing.json says {timing['ranks']} ranks"
            return res
        if variant and timing.get("kernels") != variant:
            res.status = f"failed: timing.json says kernels {timing.get('kernels')}"
            return res
        per_rank = timing.get("per_rank", [])
        # the step loop without writing the first and last frames (rank 0 writes them; the others
        # wait for it inside the loop's next exchange, which this keeps) and without the setup
        # before step 1 (the first sort and neighbour list), as LAMMPS' Loop time leaves out its
        # setup; both are kept apart in the csv
        output = float(per_rank[0].get("output_seconds", 0.0)) if per_rank else 0.0
        setup = float(per_rank[0].get("setup_seconds", 0.0)) if per_rank else 0.0
        res.walls.append(float(timing["wall_seconds"]) - output - setup)
        setups.append(setup)
        builds = int(timing.get("counters", {}).get("neighbour_list_builds", 0))
        rebuilds.append(max(0, builds - 1) if collisions != "none" else 0)  # less the setup's
        computes.append(max((r.get("compute_seconds", 0.0) for r in per_rank), default=None))
        comms.append(max((r.get("communication_seconds", 0.0) for r in per_rank), default=None))
        shutil.rmtree(outdir, ignore_errors=True)
    pick = res.walls.index(min(res.walls))
    res.wall_seconds = res.walls[pick]
    res.compute_seconds = computes[pick]
    res.communication_seconds = comms[pick]
    res.setup_seconds = setups[pick]
    res.rebuilds = rebuilds[pick]
    res.repeats = repeats
    return res


# ----------------------------------------------------------------------------------------------
# Active collisions: a bed in motion, where grains touch all the time (issue 18, point 3)

# 7.5 % solids, grains started at the log-law speed of their height plus a Gaussian spread,
# soft contacts with friction (Cundall-Strack spring with history and Coulomb cap), dt a
# twentieth of the undamped contact time, ACTIVE_STEPS timed steps after ACTIVE_WARMUP.
ACTIVE_SOLIDS = 0.075
ACTIVE_SPREAD = 0.05  # m/s, standard deviation of each velocity component about u(z)
ACTIVE_KN = 100.0  # N/m
ACTIVE_E = 0.9
ACTIVE_MU = 0.5  # grain-grain and grain-bed friction
ACTIVE_KT = 2 / 7 * ACTIVE_KN  # N/m, the engine's and LAMMPS' default
_ACTIVE_M_EFF = MASS / 2
ACTIVE_TC = math.pi * math.sqrt(_ACTIVE_M_EFF / ACTIVE_KN)  # s, undamped contact time
ACTIVE_DT = ACTIVE_TC / 20
_LN_E_ACTIVE = -math.log(ACTIVE_E)
_ACTIVE_OMEGA0 = math.sqrt(ACTIVE_KN / _ACTIVE_M_EFF)
# LAMMPS' gamma_n (1/s, its dashpot is m_eff gamma_n) for e = ACTIVE_E; gamma_t = gamma_n / 2,
# as the engine's collisions.tangential_damping = 0.5
ACTIVE_GN = 2 * _ACTIVE_OMEGA0 * _LN_E_ACTIVE / math.sqrt(math.pi**2 + _LN_E_ACTIVE**2)
ACTIVE_WARMUP = 200
ACTIVE_STEPS = 2000
ACTIVE_DECK = ROOT / "bench" / "lammps" / "in.active"
ACTIVE_MODE = "active"


@dataclass
class ActiveResult:
    code: str  # sedsim | lammps
    ranks: int
    n: int
    walls: list[float] = field(default_factory=list)  # s, the ACTIVE_STEPS timed steps per run
    contacts_per_step: float | None = None  # touching pairs, mean over the run
    rebuilds: int | None = None  # sedsim: neighbour-list builds in the whole run
    kernels: str = ""
    status: str = "ok"

    @property
    def ns(self) -> float | None:
        return min(self.walls) / (self.n * ACTIVE_STEPS) * 1e9 if self.walls else None


def active_box(n: int) -> tuple[float, float, float]:
    volume = n * math.pi / 6 * D**3 / ACTIVE_SOLIDS
    side = math.sqrt(volume / LZ)
    return side, side, LZ


def active_scene(n: int) -> dict:
    """The engine places the grains (random, seeded, no overlaps, filling the box) and starts
    each at the log law's u(z) of its height plus the spread (initial.with_flow); LAMMPS is
    given the same grains from the engine's first frame (active_lammps_data)."""
    lx, ly, lz = active_box(n)
    steps = ACTIVE_WARMUP + ACTIVE_STEPS
    duration = steps * ACTIVE_DT
    return {
        "particles": {"count": n, "diameter": D, "density": RHO_S},
        "initial": {
            "placement": "random",
            "seed": SEED,
            "with_flow": True,
            "velocity": [0, 0, 0],
            "velocity_spread": ACTIVE_SPREAD,
        },
        "collisions": {
            "model": "soft",
            "stiffness": ACTIVE_KN,
            "restitution": ACTIVE_E,
            "friction": ACTIVE_MU,
        },
        # a plane at z = 0 as LAMMPS' wall/gran (the grains fill the box from z = 0 up, which a
        # rough bed's grains would overlap)
        "bed": {"kind": "flat", "friction": ACTIVE_MU, "restitution": ACTIVE_E},
        "domain": {"size": [lx, ly, lz], "top": "open"},
        "fluid": {
            "profile": "log",
            "shear_velocity": USTAR,
            "roughness": KS,
            "depth": DEPTH,
        },
        "forces": {"drag": "schiller-naumann", "lift": True, "lift_coefficient": CL},
        # the timed steps from the progress lines: one every ACTIVE_WARMUP steps
        "time": {"dt": ACTIVE_DT, "duration": duration, "integrator": "nsv"},
        "output": {"interval": duration, "progress": steps // ACTIVE_WARMUP},
    }


def active_lammps_data(scene_file: Path, data: Path, n: int, tmp: Path) -> bool:
    """LAMMPS' data file of the grains the engine starts from: its frame at t = 0 (a run of no
    steps). False when the engine does not take the scene."""
    outdir = tmp / f"active-start-{n}"
    p = subprocess.run(
        [str(SEDSIM), str(scene_file), "time.duration=0", "output.progress=0", "-o", str(outdir)],
        capture_output=True,
        text=True,
        env={**os.environ, **MPI_ENV},
    )
    if p.returncode != 0:
        return False
    start = read_frames(outdir / "particles.h5")
    order = np.argsort(start.ids)
    pos, vel = start.position[0][order], start.velocity[0][order]
    write_lammps_data(data, pos, active_box(n), vel)
    shutil.rmtree(outdir, ignore_errors=True)
    return True


def run_sedsim_active(
    n: int, ranks: int, scene_file: Path, tmp: Path, repeats: int
) -> ActiveResult:
    """The timed steps are those between the progress lines of steps ACTIVE_WARMUP and the last,
    timed as they arrive (the engine flushes stdout after each)."""
    res = ActiveResult("sedsim", ranks, n)
    steps = ACTIVE_WARMUP + ACTIVE_STEPS
    check = subprocess.run(
        [str(SEDSIM), "--check", str(scene_file)], capture_output=True, text=True
    )
    if check.returncode != 0:
        res.status = "not available: " + " ".join(check.stderr.split())[:300]
        return res
    for rep in range(repeats):
        outdir = tmp / f"active-{ranks}-{n}-{rep}"
        cmd = mpirun(ranks) + [
            str(SEDSIM),
            str(scene_file),
            "parallel.mode=domain",
            "-o",
            str(outdir),
        ]
        marks: dict[int, float] = {}
        with subprocess.Popen(
            cmd,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, **MPI_ENV},
        ) as proc:
            assert proc.stdout is not None and proc.stderr is not None
            for line in proc.stdout:
                m = re.match(r"progress step=(\d+) ", line)
                if m:
                    marks[int(m.group(1))] = time.perf_counter()
            err = proc.stderr.read()
        if proc.returncode != 0 or ACTIVE_WARMUP not in marks or steps not in marks:
            res.status = f"failed: exit {proc.returncode}: " + " ".join(err.split())[-300:]
            return res
        timing = json.loads((outdir / "timing.json").read_text())
        res.walls.append(marks[steps] - marks[ACTIVE_WARMUP])
        counters = timing.get("counters", {})
        # touching pairs summed over every step of the run (each pair once: timing.json's
        # counter is already the pairs, not the grains' contacts)
        res.contacts_per_step = float(counters.get("contacts", 0.0)) / steps
        res.rebuilds = int(counters.get("neighbour_list_builds", 0))
        res.kernels = str(timing.get("kernels", ""))
        shutil.rmtree(outdir, ignore_errors=True)
    return res


THERMO_RE = re.compile(r"^\s*(\d+)\s+(\d+)\s+([0-9.eE+-]+)\s+([0-9.eE+-]+)\s*$", re.MULTILINE)


def run_lammps_active(
    lmp: str, data: Path, n: int, ranks: int, log: list[str], repeats: int
) -> ActiveResult:
    """bench/lammps/in.active: gran/hooke/history and the uniform-flow drag of drag_viscous.in;
    the Loop time of its second run (the timed steps, after the warm-up run)."""
    res = ActiveResult("lammps", ranks, n)
    variables = {
        "datafile": str(data),
        "dragfile": str(DECK.parent / "drag_viscous.in"),
        "gamma": f"{GAMMA_LINEAR:.6g}",
        "uflow": f"{U_MEAN:.6g}",
        "warmup": ACTIVE_WARMUP,
        "steps": ACTIVE_STEPS,
        "dt": f"{ACTIVE_DT:.10g}",
        "kn": ACTIVE_KN,
        "kt": f"{ACTIVE_KT:.10g}",
        "gn": f"{ACTIVE_GN:.10g}",
        "gt": f"{ACTIVE_GN / 2:.10g}",
        "mu": ACTIVE_MU,
        "geff": f"{G * (1 - RHO_F / RHO_S):.6g}",
        "skin": 0.4 * D,
    }
    cmd = lammps_command(lmp, ACTIVE_DECK, ranks, variables)
    for _ in range(repeats):
        title = f"active N={n} ranks={ranks}"
        res.status, loop, _, out = lammps_once(cmd, title, (ranks, ACTIVE_STEPS, n), log)
        if res.status != "ok":
            return res
        res.walls.append(loop)
        # c_touching sums each grain's contacts: every touching pair twice. Each thermo step
        # once, from step 0 to the last: the timed run's first line repeats the warm-up's last
        # step, and reads 0 there
        touching: dict[int, float] = {}
        for m in THERMO_RE.finditer(out):
            touching.setdefault(int(m.group(1)), float(m.group(4)) / 2)
        res.contacts_per_step = float(np.mean(list(touching.values()))) if touching else None
    return res


def active_repeats_for(n: int, quick: bool) -> int:
    """Rounds per N: three (the fastest kept), one at 1e6, where a round takes minutes (LAMMPS
    alone 9 on a loaded 2-core host) and one run of 2000 steps spans the machine's slow spells."""
    return 1 if quick or n > 100_000 else 3


def active_rows(
    sizes: list[int], lmp: str | None, tmp: Path, quick: bool, log: list[str]
) -> list[ActiveResult]:
    """sedsim on 1 and 2 ranks (domain mode) and LAMMPS on 1 rank, at each N, in rounds."""
    runs: dict[tuple[str, int, int], ActiveResult] = {}
    for n in sizes:
        repeats = active_repeats_for(n, quick)
        scene_file = tmp / f"active-{n}.json"
        scene_file.write_text(json.dumps(active_scene(n)))
        data = tmp / f"active-{n}.data"
        if lmp is not None and not active_lammps_data(scene_file, data, n, tmp):
            lmp_n = None
        else:
            lmp_n = lmp
        for _ in range(repeats):
            for ranks in (1, 2):
                r = run_sedsim_active(n, ranks, scene_file, tmp, 1)
                kept = runs.setdefault(("sedsim", ranks, n), r)
                if kept is not r:
                    kept.walls += r.walls
                    if r.status != "ok":
                        kept.status = r.status
            if not runs[("sedsim", 1, n)].walls:  # no sedsim row to compare: LAMMPS' minutes saved
                runs[("lammps", 1, n)] = ActiveResult(
                    "lammps", 1, n, status="not run: sedsim did not run this N"
                )
                break
            if lmp_n is not None:
                r = run_lammps_active(lmp_n, data, n, 1, log, 1)
                kept = runs.setdefault(("lammps", 1, n), r)
                if kept is not r:
                    kept.walls += r.walls
                    if r.status != "ok":
                        kept.status = r.status
        if lmp is None and ("lammps", 1, n) not in runs:
            r = ActiveResult("lammps", 1, n, status="not available: no LAMMPS binary (lmp)")
            runs[("lammps", 1, n)] = r
        scene_file.unlink()
        data.unlink(missing_ok=True)
    return list(runs.values())


def active_section(rows: list[ActiveResult]) -> str:
    """The active-collision section of scaling.md: table, ratios and the issue's targets."""

    def get(code: str, ranks: int, n: int) -> ActiveResult | None:
        return next((r for r in rows if (r.code, r.ranks, r.n) == (code, ranks, n)), None)

    table = [
        f"| {r.code} | {r.ranks} | {r.n} | {len(r.walls)} | {fmt(r.ns)} | "
        f"{fmt(r.contacts_per_step, '.4g')} | {'' if r.rebuilds is None else r.rebuilds} | "
        f"{r.kernels} | {r.status} |"
        for r in rows
    ]
    verdicts = []
    for n in sorted({r.n for r in rows}):
        one, two, lam = get("sedsim", 1, n), get("sedsim", 2, n), get("lammps", 1, n)
        ns1, ns2, nsl = ns_of_active(one), ns_of_active(two), ns_of_active(lam)
        if n == 100_000:
            verdicts.append(
                f"| <= 10 ns/particle-step at N={n:.0e}, 1 rank | {fmt(ns1)} ns | "
                + ("not available" if ns1 is None else "holds" if ns1 <= 10 else "does not hold")
                + " |"
            )
        ratio = None if ns1 is None or nsl is None else nsl / ns1
        verdicts.append(
            f"| >= 4x faster than LAMMPS gran/hooke/history, N={n:.0e}, 1 rank | "
            f"LAMMPS {fmt(nsl)} ns / sedsim {fmt(ns1)} ns = {fmt(ratio, '.2f')}x | "
            + ("not available" if ratio is None else "holds" if ratio >= 4 else "does not hold")
            + " |"
        )
        speedup = None if ns1 is None or ns2 is None else ns1 / ns2
        verdicts.append(
            f"| domain mode 2 ranks >= 1.7x faster than 1 rank, N={n:.0e} | "
            f"{fmt(speedup, '.2f')}x | "
            + (
                "not available"
                if speedup is None
                else "holds"
                if speedup >= 1.7
                else "does not hold"
            )
            + " |"
        )
    return render(
        "scaling_active",
        solids=f"{ACTIVE_SOLIDS:.1%}",
        spread_cm=f"{ACTIVE_SPREAD * 100:g}",
        kn=f"{ACTIVE_KN:g}",
        e=ACTIVE_E,
        mu=ACTIVE_MU,
        dt_us=f"{ACTIVE_DT * 1e6:.3g}",
        steps=ACTIVE_STEPS,
        warmup=ACTIVE_WARMUP,
        rows=line_block(table),
        targets=line_block(verdicts),
    )


def ns_of_active(r: ActiveResult | None) -> float | None:
    return None if r is None else r.ns


def write_active_csv(rows: list[ActiveResult], path: Path) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            [
                "code",
                "ranks",
                "N",
                "steps",
                "runs",
                "wall_seconds",
                "ns_per_particle_step",
                "contacts_per_step",
                "list_builds",
                "kernels",
                "status",
            ]
        )
        for r in rows:
            w.writerow(
                [
                    r.code,
                    r.ranks,
                    r.n,
                    ACTIVE_STEPS,
                    len(r.walls),
                    f"{min(r.walls):.6g}" if r.walls else "",
                    "" if r.ns is None else f"{r.ns:.4g}",
                    "" if r.contacts_per_step is None else f"{r.contacts_per_step:.6g}",
                    "" if r.rebuilds is None else r.rebuilds,
                    r.kernels,
                    r.status,
                ]
            )


# ----------------------------------------------------------------------------------------------
# Output


def fmt(x: float | None, spec: str = ".3g") -> str:
    return "not available" if x is None else format(x, spec)


def write_csv(results: list[Result], path: Path) -> None:
    cols = [
        "code",
        "mode",
        "search",
        "ranks",
        "N",
        "steps",
        "repeats",
        "wall_seconds",
        "ns_per_particle_step",
        "ns_per_particle_step_per_core",
        "compute_seconds",
        "communication_seconds",
        "setup_seconds",
        "list_rebuilds",
        "status",
    ]
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in results:
            w.writerow(
                [
                    r.code,
                    r.mode,
                    r.search,
                    r.ranks,
                    r.n,
                    r.steps,
                    r.repeats,
                    "" if r.wall_seconds is None else f"{r.wall_seconds:.6g}",
                    "" if r.ns is None else f"{r.ns:.4g}",
                    "" if r.ns is None else f"{r.ns * r.ranks:.4g}",
                    "" if r.compute_seconds is None else f"{r.compute_seconds:.6g}",
                    "" if r.communication_seconds is None else f"{r.communication_seconds:.6g}",
                    "" if r.setup_seconds is None else f"{r.setup_seconds:.6g}",
                    "" if r.rebuilds is None else r.rebuilds,
                    r.status,
                ]
            )


def find(
    results: list[Result], code: str, mode: str, ranks: int, n: int, search: str | None = None
) -> Result | None:
    for r in results:
        if (r.code, r.mode, r.ranks, r.n) == (code, mode, ranks, n) and (
            search is None or r.search == search
        ):
            return r
    return None


def ns_of(r: Result | None) -> float | None:
    return None if r is None else r.ns


def targets(
    results: list[Result], sizes: list[int], kernels: EngineKernels | None = None
) -> list[tuple[str, str, str]]:
    """(target, measured, verdict) rows; `kernels`: the engine's variants, which set the bound
    on the full scene (ns_target) and name the rows (None: 8 ns, unnamed)."""
    rows = []
    big = [n for n in (100_000, 1_000_000) if n in sizes]
    chosen = f" ({kernels.chosen} kernels)" if kernels else ""
    bound = ns_target(kernels.target_of(kernels.chosen)) if kernels else 8.0
    variants = sorted({v for r in results if (v := variant_of(r.mode)) is not None})
    modes = ("replicated", "domain", SINGLE_MODE)
    full_scene = [(mode, f"{mode}{chosen}", bound) for mode in modes]
    for v in variants:
        target = kernels.target_of(v) if kernels else v
        name = f"domain, {v} kernels" + (f" (built for {target})" if target != v else "")
        full_scene.append((VARIANT_MODE + v, name, ns_target(target)))
    for mode, name, limit in full_scene:
        vals = {n: ns_of(find(results, "sedsim", mode, 1, n, "cells")) for n in big}
        if not big:
            verdict, meas = "not measured (--quick)", "-"
        elif any(v is None for v in vals.values()):
            verdict = "not available"
            meas = ", ".join(f"N={n:.0e}: {fmt(v)}" for n, v in vals.items())
        else:
            verdict = "holds" if all(v <= limit for v in vals.values()) else "does not hold"
            meas = ", ".join(f"N={n:.0e}: {v:.3g} ns" for n, v in vals.items())
        label = f"full scene <= {limit:g} ns/particle-step/core, 1 rank, {name}"
        rows.append((label, meas, verdict))
    for mode in ("replicated", "domain"):
        lo, hi = 10_000, 1_000_000
        if lo not in sizes or hi not in sizes:
            rows.append(
                (f"cost within x1.3 from N=1e4 to 1e6 ({mode}, 1 rank)", "-", "not measured")
            )
            continue
        vals = [ns_of(find(results, "sedsim", mode, 1, n, "cells")) for n in sizes if lo <= n <= hi]
        if any(v is None for v in vals):
            rows.append(
                (f"cost within x1.3 from N=1e4 to 1e6 ({mode}, 1 rank)", "-", "not available")
            )
            continue
        spread = max(vals) / min(vals)
        rows.append(
            (
                f"cost within x1.3 from N=1e4 to 1e6 ({mode}, 1 rank)",
                f"max/min = {spread:.2f}",
                "holds" if spread <= 1.3 else "does not hold",
            )
        )
    for mode, n in [(mode, n) for mode in ("domain", SINGLE_MODE) for n in big]:
        one = find(results, "sedsim", mode, 1, n, "cells")
        two = find(results, "sedsim", mode, 2, n, "cells")
        name = f"{mode} mode 2 ranks >= 1.7x faster than 1 rank, N={n:.0e}"
        if one is None or two is None or one.wall_seconds is None or two.wall_seconds is None:
            rows.append((name, "-", "not available"))
        else:
            s = one.wall_seconds / two.wall_seconds
            rows.append((name, f"speed-up {s:.2f}x", "holds" if s >= 1.7 else "does not hold"))
    ap = [r for r in results if r.search == "all-pairs" and r.ns is not None]
    if len(ap) >= 2:
        ap.sort(key=lambda r: r.n)
        slope = math.log(ap[-1].ns / ap[0].ns) / math.log(ap[-1].n / ap[0].n)
        rows.append(
            (
                "all-pairs shows O(N^2) growth (ns/particle-step ~ N^1)",
                f"ns/particle-step grows as N^{slope:.2f} from N={ap[0].n} to {ap[-1].n}",
                "shown" if slope > 0.7 else "not shown",
            )
        )
    else:
        rows.append(("all-pairs shows O(N^2) growth", "-", "not available"))
    return rows


def kernel_costs() -> dict[str, object] | None:
    """engine/build/bench_kernels on the scene's force law and integrator (grains in the caches)."""
    if not KERNELS.exists():
        subprocess.run(["make", "-C", str(ROOT / "engine"), "build/bench_kernels"], check=True)
    costs: dict[str, object] = {}
    for precision in ("double", "single"):
        over = sedsim_overrides(4096, 200, "replicated", "none", "cells", precision)
        args = [f"{k}={v}" for k, v in over.items() if k != "particles.count"]
        proc = subprocess.run([str(KERNELS), *args], capture_output=True, text=True, timeout=600)
        if proc.returncode != 0:
            print("bench_kernels failed:", proc.stderr.strip(), file=sys.stderr)
            return None
        measured = json.loads(proc.stdout)
        if precision == "double":
            costs.update(measured)
        else:
            costs["advance_in_cache_single"] = measured["advance_in_cache"]
            costs["force_law_single"] = measured["force_law_ns"]
    return costs


KERNEL_ROWS = [
    (
        "advance_in_cache",
        "one step of a grain whose data is in the caches: the integrator with "
        "the force law, the bed and wrap corrections, the checks (advance_grains)",
    ),
    (
        "advance_in_cache_single",
        "the same with forces.precision=single (the flow and the forces in single precision)",
    ),
    (
        "force_law_ns",
        "the force law alone as the advance takes it (forces_of_grains on blocks of 256 grains: "
        "the flow at centre, top and bottom, then the drag, then lift and weight)",
    ),
    ("force_law_single", "the same with forces.precision=single"),
    ("fluid_sample", "the flow alone: the log law at the grain's centre, top and bottom"),
    ("fast_log", "one ln (fastmath.h)"),
    ("fast_exp", "one exp (fastmath.h)"),
    ("fast_power", "one x^0.687 (fastmath.h: ln, then exp; the drag law takes Re^0.687 so)"),
    ("sqrt", "one square root, for comparison (the drag law works with |u|^2 and takes none)"),
    ("libm_log", "one ln from the C library, for comparison"),
    ("libm_exp", "one exp from the C library"),
    ("libm_pow", "one pow from the C library"),
    (
        "memory_pass",
        "reading and writing the six state arrays of 1e6 grains once, nothing "
        "else: the floor of any step that touches every grain's state",
    ),
]


def kernel_section(costs: dict[str, object] | None) -> str:
    """Where the time goes: bench_kernels' costs per grain, or that it did not run."""
    if costs is None:
        return render("scaling_no_kernels")
    rows = []
    for key, what in KERNEL_ROWS:
        value = costs.get(key)
        ns = fmt(value if isinstance(value, float) else None)
        rows.append(f"| {key.removesuffix('_ns')} | {ns} | {what} |")
    law = costs.get("force_law_ns")
    law = law if isinstance(law, float) else float("nan")
    return render(
        "scaling_kernels",
        grains=costs["grains_in_cache"],
        force_law=costs["force_law"],
        integrator=costs["integrator"],
        rows=line_block(rows),
        law_sentence=(
            f"The force law alone ({law:.3g} ns) already costs more than the 8 ns target."
            if law > 8.0
            else f"The force law alone takes {law:.3g} of the 8 ns of the target."
        ),
        law=f"{law:.3g}",
        law_verdict="holds." if law <= 4.0 else "does not hold.",
    )


def write_md(
    results: list[Result],
    sizes: list[int],
    path: Path,
    quick: bool,
    elapsed: float,
    costs: dict[str, object] | None = None,
    active: list[ActiveResult] | None = None,
) -> None:
    table = [
        f"| {r.code} | {r.mode} | {r.search} | {r.ranks} | {r.n} | {r.steps} | "
        f"{fmt(r.wall_seconds)} | {fmt(r.ns)} | "
        f"{fmt(None if r.ns is None else r.ns * r.ranks)} | {fmt(r.compute_seconds)} | "
        f"{fmt(r.communication_seconds)} | {'' if r.rebuilds is None else r.rebuilds} | "
        f"{r.status} |"
        for r in results
    ]
    ratios = []
    for deck in LAMMPS_DRAGS.values():
        for ranks in (1, 2):
            for n in sizes:
                lam_r = find(results, "lammps", deck, ranks, n)
                if lam_r is None:
                    continue
                lam = ns_of(lam_r)
                rep = ns_of(find(results, "sedsim", "replicated", ranks, n, "cells"))
                dom = ns_of(find(results, "sedsim", "domain", ranks, n, "cells"))
                sgl = ns_of(find(results, "sedsim", SINGLE_MODE, ranks, n, "cells"))
                r1 = None if lam is None or rep is None else lam / rep
                r2 = None if lam is None or dom is None else lam / dom
                r3 = None if lam is None or sgl is None else lam / sgl
                ratios.append(
                    f"| {n:.0e} | {ranks} | {deck} | {fmt(lam)} | {fmt(rep)} | {fmt(r1, '.2f')} "
                    f"| {fmt(dom)} | {fmt(r2, '.2f')} | {fmt(sgl)} | {fmt(r3, '.2f')} |"
                )
    decks = []
    for deck in LAMMPS_DRAGS.values():
        vals = [ns_of(r) for r in results if r.mode == deck and r.ranks == 1]
        vals = [v for v in vals if v is not None]
        if vals:
            decks.append(
                f"- `{deck}` on one core: {min(vals):.3g} to {max(vals):.3g} ns per particle-step."
            )
    missing = sorted({r.status for r in results if r.status != "ok"})
    repeats = (
        "; each point is run once."
        if quick
        else f"; each point is run {repeats_for(100_000, quick)} times "
        f"({repeats_for(1_000_000, quick)} at N = 1e6), in rounds over every size and"
        " configuration, and the fastest run is shown: other work on the machine only ever"
        " slows a run down, and its slow spells fall on every size alike."
    )
    text = render(
        "scaling",
        quick_flag=" --quick" if quick else "",
        elapsed=f"{elapsed:.0f}",
        machine=machine_line(),
        ustar=USTAR,
        ks=KS,
        depth=DEPTH,
        cl=CL,
        restitution=RESTITUTION,
        dt=f"{DT:g}",
        single_mode=SINGLE_MODE,
        kn=KN,
        re_linear=f"{RE_LINEAR:g}",
        gamma_linear=f"{GAMMA_LINEAR:.3g}",
        u_mean=f"{U_MEAN:.3g}",
        steps=", ".join(f"N={n:.0e}: {steps_for(n, quick)}" for n in sizes),
        repeats=repeats,
        results=line_block(table),
        ratios=line_block(ratios),
        decks=line_block(decks),
        targets=line_block(
            f"| {t} | {m} | {v} |" for t, m, v in targets(results, sizes, engine_kernels())
        ),
        active=active_section(active) if active else "",
        kernels=kernel_section(costs),
        missing=render("scaling_missing", items=line_block(f"- {s}" for s in missing))
        if missing
        else "",
    )
    path.write_text(text)


def plot(results: list[Result], sizes: list[int], stem: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13, 7.5))
    series: dict[str, list[Result]] = {}
    for r in results:
        if r.wall_seconds is not None and r.mode != LONG_MODE:  # one point: in the table only
            series.setdefault(r.label, []).append(r)

    def style_of(r: Result) -> dict:
        dashed = "--" if r.ranks > 1 else "-"
        if r.code == "lammps":
            marker = {"lammps": "s", "lammps-linear": "D", "lammps-sn": "P"}[r.mode]
            color = {"lammps": "k", "lammps-linear": "0.45", "lammps-sn": "tab:purple"}[r.mode]
            return dict(color=color, marker=marker, ls=dashed)
        if r.mode == "free-stream":
            return dict(color="tab:green", marker="v", ls=":")
        if r.search == "all-pairs":
            return dict(color="tab:red", marker="x", ls="-")
        if variant_of(r.mode) is not None:
            return dict(color="tab:cyan", marker="s", ls=":")
        color = {"replicated": "tab:blue", "domain": "tab:orange"}.get(r.mode, "tab:brown")
        return dict(color=color, marker="o" if r.mode == "replicated" else "^", ls=dashed)

    for label, rs in sorted(series.items()):
        rs.sort(key=lambda r: r.n)
        ax.loglog(
            [r.n for r in rs],
            [r.wall_seconds / r.steps for r in rs],
            label=label,
            **style_of(rs[0]),
        )
    nn = np.array([min(sizes), max(sizes)], dtype=float)
    ax.loglog(nn, 10e-9 * nn, color="0.6", lw=0.8, label="10 ns x N (linear reference)")
    if not any(r.code == "sedsim" and r.wall_seconds is not None for r in results):
        ax.text(
            0.02,
            0.97,
            "sedsim: not available (engine lacks the many-grain keys)",
            transform=ax.transAxes,
            va="top",
            fontsize=9,
            color="tab:red",
        )
    ax.set_xlabel("number of grains N")
    ax.set_ylabel("wall time per step (s)")
    ax.set_title("Cost per time step, full sediment scene")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)

    any_ratio = False
    for ranks, ls in ((1, "-"), (2, "--")):
        for mode, color in (
            ("replicated", "tab:blue"),
            ("domain", "tab:orange"),
            (SINGLE_MODE, "tab:brown"),
        ):
            xs, ys = [], []
            for n in sizes:
                lam = ns_of(find(results, "lammps", "lammps", ranks, n))
                sed = ns_of(find(results, "sedsim", mode, ranks, n, "cells"))
                if lam is not None and sed is not None:
                    xs.append(n)
                    ys.append(lam / sed)
            if xs:
                any_ratio = True
                bx.loglog(
                    xs,
                    ys,
                    ls=ls,
                    marker="o",
                    color=color,
                    label=f"LAMMPS / sedsim {mode}, {ranks} rank{'s' if ranks > 1 else ''}",
                )
    bx.axhline(1.0, color="0.5", lw=0.8)
    if not any_ratio:
        bx.set_xscale("log")
        bx.set_yscale("log")
        bx.set_xlim(min(sizes) / 2, max(sizes) * 2)
        bx.set_ylim(0.1, 10)
        bx.text(0.5, 0.5, "sedsim not available:\nno ratio", transform=bx.transAxes, ha="center")
    else:
        bx.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)
    bx.set_xlabel("number of grains N")
    bx.set_ylabel("LAMMPS / sedsim time per particle-step (-)")
    bx.set_title("Speed ratio (> 1: sedsim faster)")
    bx.grid(True, which="both", alpha=0.3)
    fig.suptitle(f"sedlab scaling benchmark: d = 0.5 mm, 5 % solids, dt = {DT:g} s")
    fig.tight_layout()
    fig.savefig(stem.with_suffix(".png"), dpi=130)
    fig.savefig(stem.with_suffix(".svg"))
    plt.close(fig)


# ----------------------------------------------------------------------------------------------


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 1e3 and 1e4 only, fewer steps")
    parser.add_argument(
        "--active-only",
        action="store_true",
        help="only the active-collision rows, printed (bench/results is left alone)",
    )
    parser.add_argument(
        "--active-sizes",
        type=lambda text: [int(float(x)) for x in text.split(",")],
        default=None,
        help="N of the active-collision rows, e.g. 1e4,1e5 (default 1e4,1e5,1e6; 1e4 with --quick)",
    )
    opts = parser.parse_args()
    quick: bool = opts.quick
    active_sizes = opts.active_sizes or ([10_000] if quick else [10_000, 100_000, 1_000_000])
    if opts.active_only:
        with tempfile.TemporaryDirectory(prefix="sedlab-active-") as tmpname:
            rows = active_rows(active_sizes, lammps_binary(), Path(tmpname), quick, [])
        print(f"on {machine_line()}")
        print(active_section(rows), end="")
        return 0
    sizes = [1_000, 10_000] if quick else [1_000, 10_000, 100_000, 1_000_000]
    allpairs = [1_000, 2_000] if quick else [1_000, 2_000, 4_000]
    t0 = time.time()
    RESULTS.mkdir(parents=True, exist_ok=True)
    if not SEDSIM.exists():
        subprocess.run(["make", "-C", str(ROOT / "engine")], check=True)
    schema = sedsim_schema()
    lmp = lammps_binary()
    kernels = engine_kernels()
    # the other kernel variants this CPU runs, each at the sizes of the full scene's target
    other_kernels = [v for v in kernels.runs_here if v != kernels.chosen] if kernels else []
    results: list[Result] = []
    lammps_log: list[str] = []

    def note(r: Result) -> None:
        results.append(r)
        print(
            f"{r.label:44s} N={r.n:>8d} steps={r.steps:>5d} wall={fmt(r.wall_seconds):>13s} s "
            f"ns/ps={fmt(r.ns):>13s}  {'' if r.status == 'ok' else r.status[:90]}",
            flush=True,
        )

    with tempfile.TemporaryDirectory(prefix="sedlab-scaling-") as tmpname:
        tmp = Path(tmpname)
        configs = [
            (mode, ranks, "hard-sphere")
            for mode in ("replicated", "domain", SINGLE_MODE)
            for ranks in (1, 2)
        ] + [("replicated", 1, "none")]
        for n in sizes:
            if lmp is not None:
                write_lammps_data(
                    tmp / f"grains-{n}.data", lattice_positions(n, box(n), SEED), box(n)
                )
        # rounds over every size and configuration: the machine has slow spells of a minute or
        # more, and spread over the whole run they cannot hold back every run of one size
        runs: dict[tuple, list[Result]] = {}
        for k in range(max(repeats_for(n, quick) for n in sizes)):
            for n in sizes:
                if k >= repeats_for(n, quick):
                    continue
                steps = steps_for(n, quick)
                variants = [(VARIANT_MODE + v, 1, "hard-sphere") for v in other_kernels]
                for mode, ranks, collisions in configs + (variants if n >= 100_000 else []):
                    r = run_sedsim(schema, n, steps, ranks, mode, collisions, "cells", tmp, 1)
                    runs.setdefault((n, "sedsim", mode, ranks, collisions), []).append(r)
                if lmp is not None:
                    data = tmp / f"grains-{n}.data"
                    for ranks in (1, 2):
                        r = run_lammps(lmp, data, n, steps, ranks, lammps_log, 1, "viscous")
                        runs.setdefault((n, "lammps", ranks), []).append(r)
        for n in sizes:
            steps = steps_for(n, quick)
            for key in [key for key in runs if key[0] == n]:
                note(fastest(runs[key]))
            if lmp is None:
                for ranks in (1, 2):
                    r = Result("lammps", "lammps", "neighbor-bin", ranks, n, steps)
                    r.status = "not available: no LAMMPS binary (lmp) on PATH"
                    note(r)
                continue
            data = tmp / f"grains-{n}.data"
            # Atom-style variables cost LAMMPS far more per grain: fewer steps for these.
            lin_steps = max(10, steps // 8)
            for ranks in (1, 2):
                note(run_lammps(lmp, data, n, lin_steps, ranks, lammps_log, 1, "linear"))
            if n <= (1_000 if quick else 10_000):
                sn_steps = max(10, round((2e5 if quick else 1e6) / n))
                note(run_lammps(lmp, data, n, sn_steps, 1, lammps_log, 1, "sn"))
            data.unlink()
        # a longer run of one point: the bench's 200 steps start from rest, and the list is
        # rebuilt more often as the flow speeds the grains up and spreads their velocities
        long_n = max([n for n in sizes if n <= 100_000], default=None)
        if long_n is not None:
            long_steps = 5 * steps_for(long_n, quick)
            note(
                run_sedsim(
                    schema,
                    long_n,
                    long_steps,
                    1,
                    LONG_MODE,
                    "hard-sphere",
                    "cells",
                    tmp,
                    min(3, repeats_for(long_n, quick)),
                )
            )
        for n in allpairs:
            steps = min(steps_for(n, quick), max(5, round((2e7 if quick else 2e8) / (n * n / 2))))
            note(
                run_sedsim(
                    schema,
                    n,
                    steps,
                    1,
                    "replicated",
                    "hard-sphere",
                    "all-pairs",
                    tmp,
                    repeats_for(n, quick),
                )
            )
        active = active_rows(active_sizes, lmp, tmp, quick, lammps_log)
        for r in active:
            print(f"active {r.code} {r.ranks}r N={r.n}: {fmt(r.ns)} ns/ps {r.status}", flush=True)
    costs = kernel_costs()
    elapsed = time.time() - t0
    write_csv(results, RESULTS / "scaling.csv")
    write_active_csv(active, RESULTS / "scaling_active.csv")
    write_md(results, sizes, RESULTS / "scaling.md", quick, elapsed, costs, active)
    plot(results, sizes, RESULTS / "scaling")
    (RESULTS / "lammps_runs.log").write_text("\n".join(lammps_log))
    print(f"wrote {RESULTS}/scaling.csv, scaling.md, scaling.png, scaling.svg, lammps_runs.log")
    print(f"total {elapsed:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
