"""Stability where methods fail: explicit integrators diverge near dt = 2 tau; the engine stops
such a run with exit 3 and a message, and the exponential integrator stays accurate."""

from __future__ import annotations

import re

import numpy as np
import pytest

from .conftest import MU, RHO_F, RHO_S, STILL_WATER, G

D = 0.1e-3  # m
TAU = RHO_S * D**2 / (18 * MU)  # s: about 1.47 ms
V_T = (RHO_S - RHO_F) * G * D**2 / (18 * MU)


def run_at(sedsim, integrator: str, dt_over_tau: float, steps: int = 600):
    dt = dt_over_tau * TAU
    return sedsim(
        *STILL_WATER,
        f"particles.diameter={D}",
        "forces.drag=stokes",
        f"time.integrator={integrator}",
        f"time.dt={dt!r}",
        f"time.duration={steps * dt!r}",
        "output.interval=0",
    )


@pytest.mark.parametrize("integrator", ["euler", "nsv"])
def test_divergence_threshold_is_two_tau(sedsim, integrator: str):
    stable, unstable = 1.0, 3.0
    assert run_at(sedsim, integrator, stable).returncode == 0
    assert run_at(sedsim, integrator, unstable).returncode == 3
    for _ in range(6):  # bisect the threshold to 2/64 tau
        mid = 0.5 * (stable + unstable)
        code = run_at(sedsim, integrator, mid, steps=3000).returncode
        assert code in (0, 3)
        stable, unstable = (mid, unstable) if code == 0 else (stable, mid)
    threshold = 0.5 * (stable + unstable)
    assert threshold == pytest.approx(2.0, abs=0.05), f"{integrator} diverges at {threshold} tau"


def test_blowup_exits_3_with_a_useful_message_and_readable_frames(sedsim):
    r = run_at(sedsim, "euler", 2.5)
    assert r.returncode == 3
    m = re.search(r"numerical blow-up at step (\d+)", r.stderr)
    assert m, r.stderr
    assert f"time.dt = {2.5 * TAU:g} s" in r.stderr
    tau_text = re.search(r"tau = ([0-9.e+-]+) s", r.stderr)
    assert tau_text and float(tau_text.group(1)) == pytest.approx(TAU, rel=0.01)
    suggested = re.search(r"time\.dt <= ([0-9.e+-]+) s", r.stderr)
    assert suggested and float(suggested.group(1)) < 2 * TAU
    assert "time.integrator=exponential" in r.stderr
    fr = r.frames()  # the frames before the blow-up stay readable and finite
    assert 1 < len(fr["time"]) <= int(m.group(1))
    assert np.all(np.isfinite(fr["position"])) and np.all(np.isfinite(fr["velocity"]))
    assert r.timing()["status"] == "blowup"


def test_the_suggested_dt_runs(sedsim):
    r = run_at(sedsim, "euler", 2.5)
    dt = float(re.search(r"time\.dt <= ([0-9.e+-]+) s", r.stderr).group(1))
    assert run_at(sedsim, "euler", dt / TAU).returncode == 0


@pytest.mark.parametrize("dt_over_tau", [2.5, 10.0])
def test_exponential_stays_bounded_and_accurate(sedsim, dt_over_tau: float):
    r = run_at(sedsim, "exponential", dt_over_tau, steps=200)
    assert r.returncode == 0, r.stderr
    fr = r.frames()
    t = fr["time"]
    vz_exact = -V_T * (1 - np.exp(-t / TAU))
    assert np.max(np.abs(fr["velocity"][:, 0, 2] - vz_exact)) < 1e-12 * V_T * 1e3
