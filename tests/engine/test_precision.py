"""forces.precision=single: the flow and the forces in single precision, the rest in double."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

# the default scene's first flight (the grain leaves the bed and has not landed by then)
FLIGHT = ("time.duration=0.03", "output.interval=0.001")


@pytest.mark.parametrize("integrator", ["nsv", "rk4", "exponential"])
def test_single_precision_flies_as_double_does_to_its_rounding(sedsim, integrator):
    double = sedsim(*FLIGHT, f"time.integrator={integrator}")
    single = sedsim(*FLIGHT, f"time.integrator={integrator}", "forces.precision=single")
    assert double.returncode == 0 and single.returncode == 0, single.stderr
    a, b = double.frames()["position"][:, 0], single.frames()["position"][:, 0]
    hop = a[:, 2].max() - a[:, 2].min()
    apart = np.abs(a - b).max() / hop
    # single rounds each force to about 6e-8 of itself; over 3000 steps that adds up to about
    # 1e-6 of the hop here: far below what the drag and lift laws are known to
    assert 1e-12 < apart < 1e-5, apart
    with h5py.File(single.outdir / "particles.h5", "r") as f:
        assert json.loads(f.attrs["physics"])["precision"] == "single"


def test_single_precision_of_many_grains_of_many_sizes(sedsim):
    """The kernel for grains of different sizes, with collisions: close to double, not equal."""
    scene = (
        "particles.count=400",
        'particles.diameter={"distribution": "lognormal", "mean": 5e-4, "std": 1e-4, '
        '"min": 3e-4, "max": 8e-4}',
        "initial.placement=random",
        "domain.size=[0.02,0.02,0.01]",
        "bed.kind=rough",
        "collisions.model=hard-sphere",
        "time.integrator=nsv",
        "time.dt=1e-5",
        "time.duration=0.01",
        "output.interval=0.01",
    )
    double = sedsim(*scene)
    single = sedsim(*scene, "forces.precision=single")
    assert double.returncode == 0 and single.returncode == 0, single.stderr
    a, b = double.frames(), single.frames()
    assert np.array_equal(a["diameter"], b["diameter"])
    travel = np.abs(a["position"][-1] - a["position"][0]).max()
    apart = np.abs(a["position"][-1] - b["position"][-1]).max() / travel
    assert 1e-12 < apart < 1e-5, apart  # 1e-7 of the travel when this test was written


def test_precision_is_a_choice(sedsim):
    r = sedsim("forces.precision=half")
    assert r.returncode == 2
    assert "forces.precision" in r.stderr and "half" in r.stderr and "single" in r.stderr
