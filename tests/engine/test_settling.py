"""Settling from rest: the analytic Stokes solution and terminal speeds under Schiller-Naumann."""

from __future__ import annotations

import math

import numpy as np
import pytest

from .conftest import MU, RHO_F, RHO_S, STILL_WATER, G

D_STOKES = 50e-6  # m: Stokes' law holds (Re_t ~ 0.1)
TAU = RHO_S * D_STOKES**2 / (18 * MU)  # s, Stokes response time
V_T = (RHO_S - RHO_F) * G * D_STOKES**2 / (18 * MU)  # m/s, Stokes terminal speed


def stokes_exact(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Height and vertical velocity of a grain released at rest at z = 0."""
    z = -V_T * (t - TAU * (1 - np.exp(-t / TAU)))
    vz = -V_T * (1 - np.exp(-t / TAU))
    return z, vz


def stokes_error(sedsim, integrator: str, dt: float) -> float:
    r = sedsim(
        *STILL_WATER,
        f"particles.diameter={D_STOKES}",
        "forces.drag=stokes",
        f"time.integrator={integrator}",
        f"time.dt={dt!r}",
        f"time.duration={10 * TAU!r}",
        "output.interval=0",
    )
    assert r.returncode == 0, r.stderr
    fr = r.frames()
    z_exact, _ = stokes_exact(fr["time"])
    return float(np.max(np.abs(fr["position"][:, 0, 2] - z_exact)) / (V_T * 10 * TAU))


def test_exponential_is_exact_for_stokes_drag(sedsim):
    for dt in (TAU / 20, TAU, 5 * TAU):
        assert stokes_error(sedsim, "exponential", dt) < 1e-12


@pytest.mark.parametrize("integrator,order", [("euler", 1), ("nsv", 1), ("verlet", 2), ("rk4", 4)])
def test_stokes_convergence_order(sedsim, integrator: str, order: int):
    coarse = stokes_error(sedsim, integrator, TAU / 10)
    fine = stokes_error(sedsim, integrator, TAU / 20)
    measured = math.log2(coarse / fine)
    assert abs(measured - order) < 0.3, f"{integrator}: order {measured:.2f}, errors {coarse, fine}"


def drag_force(d: float, speed: float) -> float:
    """Schiller-Naumann drag (N) on a sphere, written independently of the engine."""
    re = RHO_F * speed * d / MU
    cd = 24 / re * (1 + 0.15 * re**0.687) if re < 1000 else 0.44
    return 0.5 * cd * RHO_F * math.pi / 4 * d**2 * speed**2


def terminal_speed(d: float) -> float:
    """Root of net weight = drag, by bisection."""
    net_weight = (RHO_S - RHO_F) * G * math.pi / 6 * d**3
    lo, hi = 0.0, 10.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if drag_force(d, mid) < net_weight else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.validation
@pytest.mark.parametrize("d", [0.1e-3, 0.2e-3, 0.5e-3, 1e-3, 2e-3, 10e-3])  # 10 mm: Re ~ 7000
def test_terminal_speed_schiller_naumann(sedsim, d: float):
    v_ref = terminal_speed(d)
    r = sedsim(
        *STILL_WATER,
        f"particles.diameter={d}",
        "forces.drag=schiller-naumann",
        "time.dt=1e-4",
        "time.duration=3",
        "output.interval=0.5",
    )
    assert r.returncode == 0, r.stderr
    vz = -r.frames()["velocity"][-1, 0, 2]
    assert abs(vz - v_ref) / v_ref < 1e-3, f"d={d}: engine {vz}, reference {v_ref}"
