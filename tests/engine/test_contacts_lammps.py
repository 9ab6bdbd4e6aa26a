"""Soft contacts with friction against LAMMPS' gran/hooke/history (Debian's lmp): the same
spring, dashpot, tangential spring with history and Coulomb cap, the same grains, the same
step; the velocities and spins after the contact agree within 1e-3."""

from __future__ import annotations

import json
import math
import shutil
from functools import cache
from pathlib import Path

import h5py
import numpy as np
import pytest
from scipy.optimize import brentq

from .conftest import NO_FORCES, load_bench, run_lammps

LMP = shutil.which("lmp")
pytestmark = pytest.mark.skipif(LMP is None, reason="LAMMPS (lmp) is not installed")

D, RHO = 1e-3, 2650.0
KN, E = 1e4, 0.8
KT = 2 / 7 * KN
DT = 1e-7
MASS = RHO * math.pi / 6 * D**3
M_EFF = MASS / 2


@cache
def lammps_damping() -> tuple[float, float]:
    """LAMMPS' gamma_n and gamma_t (1/s) for restitution E: its dashpot is m_eff gamma_n (worked
    out when a test needs it, not at every worker's collection)."""
    clipped = load_bench("pile").clipped_restitution
    zeta = brentq(lambda z: clipped(z) - E, 1e-6, 5.0, xtol=1e-14)
    gamma_n = 2 * zeta * math.sqrt(KN / M_EFF)
    return gamma_n, 0.5 * gamma_n


def lammps(tmp: Path, grains: list[dict], steps: int, mu: float) -> np.ndarray:
    """Final [v, omega] per grain from LAMMPS: units si, atom_style sphere, fix nve/sphere."""
    lines = [
        "units si",
        "atom_style sphere",
        "boundary f f f",
        "region box block 0 0.01 0 0.01 0 0.01",
        "create_box 1 box",
    ]
    for k, g in enumerate(grains, start=1):
        x, y, z = (c - 0.5 + 0.005 for c in g["position"])
        lines += [
            f"create_atoms 1 single {x!r} {y!r} {z!r}",
            f"set atom {k} diameter {g['diameter']!r} density {RHO!r}",
        ]
    lines.append("velocity all set 0 0 0")
    for k, g in enumerate(grains, start=1):
        vx, vy, vz = g["velocity"]
        lines.append(f"set atom {k} vx {vx!r} vy {vy!r} vz {vz!r}")
    gamma_n, gamma_t = lammps_damping()
    lines += [
        f"pair_style gran/hooke/history {KN!r} {KT!r} {gamma_n!r} {gamma_t!r} {mu!r} 1 "
        "limit_damping",
        "pair_coeff * *",
        "comm_modify vel yes",
        "neighbor 1e-4 bin",
        "neigh_modify delay 0 every 1 check yes",
        "fix 1 all nve/sphere",
        f"timestep {DT!r}",
        f"run {steps}",
        "write_dump all custom out.txt id vx vy vz omegax omegay omegaz modify sort id "
        "format float %.17g",
    ]
    return run_lammps(tmp, lines, "out.txt")[:, 1:]


def sedsim_contact(sedsim, grains: list[dict], steps: int, mu: float) -> np.ndarray:
    r = sedsim(
        "fluid.density=0",
        *NO_FORCES,
        "domain.size=[1,1,1]",
        f"particles.count={len(grains)}",
        "initial.placement=list",
        f"initial.grains={json.dumps(grains)}",
        "collisions.model=soft",
        f"collisions.stiffness={KN}",
        f"collisions.restitution={E}",
        f"collisions.friction={mu}",
        f"collisions.tangential_stiffness={KT}",
        "collisions.tangential_damping=0.5",
        f"time.dt={DT}",
        f"time.duration={steps * DT}",
        f"output.interval={steps * DT}",
    )
    assert r.returncode == 0, r.stderr
    with h5py.File(r.outdir / "particles.h5", "r") as f:
        return np.concatenate([f["frames/velocity"][-1], f["frames/angular_velocity"][-1]], axis=1)


@pytest.mark.validation
@pytest.mark.parametrize(("impact", "mu"), [(0.2, 0.5), (0.5, 0.5), (0.8, 0.5), (0.5, 0.05)])
def test_oblique_collisions_match_lammps(sedsim, tmp_path, impact, mu):
    """Grain 0 at 0.1 m/s along x meets grain 1 at rest, the line of centres at impact offset
    by `impact` diameters across, with friction mu (0.05: sliding throughout). After the
    contact (1000 steps of 1e-7 s; it lasts about 250) every velocity and spin component
    agrees with LAMMPS within 1e-6 of the largest of its kind (the issue asks 1e-3; they agree
    to 2e-10). The grains start a fraction of a step's approach apart, so that round-off
    cannot start the contact a step earlier in one code than in the other."""
    b = impact * D
    grains = [
        {"position": [0.5, 0.5, 0.5], "velocity": [0.1, 0, 0], "diameter": D},
        {
            "position": [0.5 + math.sqrt(D**2 - b**2) + 1.37e-7, 0.5 + b, 0.5],
            "velocity": [0, 0, 0],
            "diameter": D,
        },
    ]
    ours, theirs = sedsim_contact(sedsim, grains, 1000, mu), lammps(tmp_path, grains, 1000, mu)
    for cols in (slice(0, 3), slice(3, 6)):
        scale = np.abs(theirs[:, cols]).max()
        assert scale > 0
        assert np.abs(ours[:, cols] - theirs[:, cols]).max() <= 1e-6 * scale, (ours, theirs)
    assert np.abs(ours[:, 3:]).max() > 10  # rad/s: friction turned them
