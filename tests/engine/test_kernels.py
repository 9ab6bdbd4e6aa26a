"""Unit checks of single engine kernels, compiled by `make build` from engine/tests/."""

from __future__ import annotations

import subprocess
import sys

from .conftest import ROOT


def test_fast_power_log_and_exp_match_libm():
    binary = ROOT / "engine" / "build" / "test_fastmath"
    assert binary.exists(), "run `make build` first"
    p = subprocess.run([str(binary)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "max relative error" in p.stdout


def test_fastmath_tables_are_what_their_generator_writes():
    """engine/src/fastmath_table.h is generated; a hand edit or a changed generator shows here."""
    script = ROOT / "engine" / "tools" / "fastmath_table.py"
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert p.stdout == (ROOT / "engine" / "src" / "fastmath_table.h").read_text()
