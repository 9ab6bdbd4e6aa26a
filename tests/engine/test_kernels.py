"""Unit checks of single engine kernels, compiled by `make build` from engine/tests/."""

from __future__ import annotations

import subprocess

from .conftest import ROOT


def test_tabulated_power_and_log_match_libm():
    binary = ROOT / "engine" / "build" / "test_fastmath"
    assert binary.exists(), "run `make build` first"
    p = subprocess.run([str(binary)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "max relative error" in p.stdout
